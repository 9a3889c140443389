"""The operator's run: the demo from a fresh clone, a node that dies, Ctrl-C (issue 8)."""

from __future__ import annotations

import os
import signal
import subprocess
import time
import uuid
from pathlib import Path

import cv2
import pytest
from rclpy.serialization import deserialize_message
from wavetest import ROOT

from wave_perception.bag.bagio import open_bag
from wave_stereo_msgs.msg import HorizonLine

PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'


def _tagged_processes(tag: str) -> list[int]:
    """PIDs of live processes whose environment carries WAVE_TEST_TAG=tag."""
    pids = []
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            env = (entry / 'environ').read_bytes()
            state = (entry / 'stat').read_text().split()[2]
        except OSError:
            continue
        if f'WAVE_TEST_TAG={tag}'.encode() in env and state != 'Z':
            pids.append(int(entry.name))
    return pids


def test_demo_from_a_fresh_clone(tmp_path):
    """./wave demo in a fresh clone: workspace build, kernels, graph, report. The clone shares this
    tree's Python environment (a symlink; ./wave hashes the requirements by content, so it does not
    reinstall): installing it from nothing took half of this test (594 s of a 32-minute run on a
    loaded machine), and every CI run does that install itself, in its own clean clone."""
    clone = tmp_path / 'clone'
    subprocess.run(['git', 'clone', '-q', str(ROOT), str(clone)], check=True, timeout=120)
    for venv in ('.venv', '.venv-ros'):
        if (ROOT / venv).is_dir():
            os.symlink(ROOT / venv, clone / venv)
    # the clone has to find the team's shared folder beside it, as a fresh checkout would
    os.symlink(Path(os.environ['WAVE_SHARED']), tmp_path / 'shared')
    result = subprocess.run([str(clone / 'wave'), 'demo'], capture_output=True, text=True, timeout=900, cwd=clone)
    assert result.returncode == 0, result.stderr[-3000:]
    out = result.stdout
    for needle in (
        'waves tracked',
        'next impact',
        'camera-IMU alignment',
        'horizon vs IMU',
        'TANK',
        'ZERO-UPCROSSING WAVE PARAMETERS',
        'SPECTRAL PARAMETERS',
        'probe',
    ):
        assert needle in out, (needle, out)
    assert 'report.html' in result.stderr
    report = clone / 'out' / 'demo' / 'report.html'
    html = report.read_text()
    for figure in (
        'tti.png',
        'disparity.png',
        'confidence.png',
        'attitude.png',
        'tank_elevation.png',
        'tank_spectrum.png',
    ):
        assert f'src="{figure}"' in html, figure
        png = report.parent / figure
        assert png.read_bytes()[:8] == PNG_SIGNATURE, figure
        image = cv2.imread(str(png))
        assert image is not None and image.shape[0] > 100 and image.shape[1] > 100, figure
        assert image.std() > 5, f'{figure} is blank'


def test_a_node_that_dies_is_restarted_and_the_graph_keeps_publishing(tmp_path):
    out = tmp_path / 'out'
    tag = uuid.uuid4().hex
    run = subprocess.Popen(
        [str(ROOT / 'wave'), 'run', '--bag', str(ROOT / 'bags' / 'sea'), '--out', str(out), '--rate', '0.3'],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, 'WAVE_TEST_TAG': tag},
    )
    killed_at = None
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and killed_at is None:
            time.sleep(0.5)
            # the horizon node: its executable path ends in lib/horizon_imu/horizon
            for pid in _tagged_processes(tag):
                try:
                    cmd = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
                except OSError:
                    continue
                if any(part.endswith(b'lib/horizon_imu/horizon') for part in cmd) and log_has_output(out):
                    os.kill(pid, signal.SIGKILL)
                    killed_at = time.time_ns()
                    break
        stdout, stderr = run.communicate(timeout=120)
    finally:
        if run.poll() is None:
            run.kill()
    assert killed_at is not None, 'the horizon node never came up'
    assert run.returncode == 0, stderr
    assert 'node horizon exited' in stderr and 'restarting (1/3)' in stderr, stderr
    horizons = [
        (t, deserialize_message(bytes(d), HorizonLine)) for c, t, d in open_bag(out).messages() if c.topic == '/horizon'
    ]
    before = [t for t, _ in horizons if t < killed_at]
    after = [t for t, _ in horizons if t > killed_at + 1_000_000_000]
    assert before and after, (len(before), len(after))


def log_has_output(out: Path) -> bool:
    """The bag has been playing for a while (so the horizon node has published)."""
    log = out.parent / f'{out.name}_logs' / 'bag_player.log'
    if not log.exists() or 'playing ' not in log.read_text(errors='replace'):
        return False
    first = getattr(log_has_output, 'seen', None)
    if first is None:
        log_has_output.seen = time.monotonic()
        return False
    return time.monotonic() - first > 2.0


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_stops_everything_within_two_seconds(tmp_path, sig):
    tag = uuid.uuid4().hex
    run = subprocess.Popen(
        [str(ROOT / 'wave'), 'run', '--bag', str(ROOT / 'bags' / 'tank'), '--out', str(tmp_path / 'out')],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, 'WAVE_TEST_TAG': tag},
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and len(_tagged_processes(tag)) < 8:
            time.sleep(0.2)
        assert len(_tagged_processes(tag)) >= 8, 'the graph did not come up'
        time.sleep(1.0)
        t0 = time.monotonic()
        os.killpg(run.pid, sig)  # what a terminal does on Ctrl-C: the whole foreground group
        run.wait(timeout=10)
        stopped_in = time.monotonic() - t0
        time.sleep(0.3)
        left = _tagged_processes(tag)
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)
    assert stopped_in < 2.0, stopped_in
    assert left == [], f'processes left behind: {left}'
