"""Helpers for the end-to-end tests: run ./wave, start helper processes, build small bags."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HELPERS = Path(__file__).resolve().parent / 'helpers'


def wave(*args: str, timeout: float = 120, env: dict | None = None) -> subprocess.CompletedProcess:
    """Run ``./wave ARGS`` and return the finished process (text output)."""
    return subprocess.run(
        [str(ROOT / 'wave'), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env or os.environ.copy(),
        stdin=subprocess.DEVNULL,
    )


def start_helper(script: str, *args: str, env: dict | None = None) -> subprocess.Popen:
    """Start a helper script from tests/helpers and wait until it prints READY."""
    proc = subprocess.Popen(
        [sys.executable, str(HELPERS / script), *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env or os.environ.copy(),
    )
    line = proc.stdout.readline()
    if line.strip() != 'READY':
        proc.kill()
        raise AssertionError(f'{script} did not start: {line!r} {proc.stderr.read()}')
    return proc


def assert_one_line_error(result: subprocess.CompletedProcess, *needles: str) -> None:
    """A command failed cleanly: non-zero exit, one error line naming ``needles``, no traceback."""
    assert result.returncode != 0, result
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert 'Traceback' not in result.stderr, result.stderr
    errors = [ln for ln in lines if 'error' in ln.lower()]
    assert len(errors) == 1, result.stderr
    for needle in needles:
        assert needle in errors[0], (needle, errors[0])
