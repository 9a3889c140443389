"""The code's shape: import-linter's contracts (.importlinter) hold on the tree, they break on a
deliberate violation, every module is either an algorithm the ROS-free contract checks or an
adapter by its name, every node sits in a module named after its executable, and the linter
(ruff) is clean on the whole tree."""

from __future__ import annotations

import configparser
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from wavetest import ROOT

SRC = ROOT / 'ros2_ws' / 'src'
PACKAGES = {
    'wave_perception': SRC / 'wave_perception' / 'wave_perception',
    'horizon_imu': SRC / 'horizon_imu' / 'horizon_imu',
}
CONFIG = ROOT / '.importlinter'
LINT_IMPORTS = Path(sys.executable).parent / 'lint-imports'
#: adapter modules by name: nodes, command lines, evaluations, benchmarks, bag writers of the simulator
ADAPTER_SUFFIXES = ('_node', '_cli', '_bag', '_eval')
ADAPTER_NAMES = {'cli', 'eval', 'bench', 'soak', '__init__'}
#: packages that are adapters as a whole (ROS glue, bag tools, the operator's tools)
ADAPTER_PACKAGES = {'wave_perception.ros', 'wave_perception.bag', 'wave_perception.operator'}


def _modules() -> list[str]:
    out = []
    for name, folder in PACKAGES.items():
        for path in sorted(folder.rglob('*.py')):
            rel = path.relative_to(folder).with_suffix('')
            out.append('.'.join([name, *rel.parts]))
    return out


def _lint(cwd: Path, pythonpath: str) -> subprocess.CompletedProcess:
    env = {**os.environ, 'PYTHONPATH': pythonpath}
    return subprocess.run(
        [str(LINT_IMPORTS), str(CONFIG)], cwd=cwd, env=env, capture_output=True, text=True, timeout=120
    )


def _contract_lists(key: str) -> dict[str, set[str]]:
    parser = configparser.ConfigParser()
    parser.read(CONFIG)
    return {section: set(parser[section][key].split()) for section in parser.sections() if key in parser[section]}


def test_the_import_contracts_hold():
    result = _lint(ROOT, os.environ.get('PYTHONPATH', ''))
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'Contracts: 4 kept, 0 broken.' in result.stdout, result.stdout


def test_the_contracts_break_on_deliberate_violations(tmp_path):
    """A copy of the packages with an algorithm importing rclpy, the shared geometry importing the
    operator's runner, and two modules importing each other: three contracts break."""
    for name, folder in PACKAGES.items():
        shutil.copytree(folder, tmp_path / name, ignore=shutil.ignore_patterns('__pycache__'))
    with open(tmp_path / 'wave_perception' / 'waves' / 'tracker.py', 'a') as f:
        f.write('\nimport rclpy  # deliberate violation\n')
    with open(tmp_path / 'wave_perception' / 'geometry' / 'attitude.py', 'a') as f:
        f.write('\n\ndef _violation():\n    from wave_perception.operator import runner  # noqa: F401\n')
    with open(tmp_path / 'wave_perception' / 'waves' / 'line_segments.py', 'a') as f:
        f.write('\n\ndef _cycle():\n    from wave_perception.waves import lines  # noqa: F401\n')
    result = _lint(tmp_path, f'{tmp_path}{os.pathsep}{os.environ.get("PYTHONPATH", "")}')
    assert result.returncode != 0, result.stdout
    text = ' '.join(result.stdout.split())
    assert 'Contracts: 1 kept, 3 broken.' in text, text
    assert 'wave_perception.waves.tracker is not allowed to import rclpy' in text
    assert 'wave_perception.geometry.attitude -> wave_perception.operator.runner' in text
    assert '.lines -> .line_segments' in text


def _is_adapter(module: str) -> bool:
    leaf = module.rsplit('.', 1)[-1]
    return (
        leaf in ADAPTER_NAMES
        or leaf.endswith(ADAPTER_SUFFIXES)
        or any(module == p or module.startswith(p + '.') for p in ADAPTER_PACKAGES)
    )


def test_every_module_is_an_adapter_by_name_or_a_checked_algorithm():
    """A new algorithm module cannot escape the ROS-free contract by not being listed in it."""
    checked = _contract_lists('source_modules')['importlinter:contract:algorithms-without-ros']
    unclassified = [
        m for m in _modules() if not _is_adapter(m) and not any(m == c or m.startswith(c + '.') for c in checked)
    ]
    assert not unclassified, (
        f'list these in .importlinter (algorithms-without-ros) or name them as adapters: {unclassified}'
    )
    # a node or a command line is not an algorithm (a pure module may live in an adapter package)
    adapters_listed = sorted(c for c in checked if _is_adapter(c.rsplit('.', 1)[-1]))
    assert not adapters_listed, adapters_listed


def test_docstrings_fit_a_screen():
    """Module docstrings say what, units, frames and why in at most 25 lines, every other one in at
    most 30; measured history lives in docs/<capability>.md."""
    import ast

    long = []
    for path in [*SRC.rglob('*.py'), *(ROOT / 'tests').rglob('*.py')]:
        if {'build', 'install', 'log'} & set(path.relative_to(ROOT).parts):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
                text = ast.get_docstring(node, clean=False)
                limit = 25 if isinstance(node, ast.Module) else 30
                if text and text.count('\n') + 1 > limit:
                    long.append(f'{path.relative_to(ROOT)}:{getattr(node, "name", "<module>")}')
    assert not long, long


def test_top_folder_stays_small():
    top = sorted(p.name for p in PACKAGES['wave_perception'].glob('*.py'))
    assert len(top) <= 10, top


@pytest.mark.parametrize('package', sorted(PACKAGES))
def test_each_node_lives_in_a_module_named_after_its_executable(package):
    text = (SRC / package / 'setup.py').read_text()
    scripts = [line.strip().strip("',") for line in text.splitlines() if ' = ' in line and ':main' in line]
    assert scripts, text
    for script in scripts:
        executable, target = (s.strip() for s in script.split('='))
        module = target.split(':')[0]
        if executable == 'wave_cli':
            assert module == 'wave_perception.cli'
            continue
        assert module.rsplit('.', 1)[-1] == f'{executable}_node', script


def test_ruff_is_clean_on_the_whole_tree():
    ruff = Path(sys.executable).parent / 'ruff'
    result = subprocess.run(
        [str(ruff), 'check', '--no-cache', str(ROOT)], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stdout + result.stderr
    result = subprocess.run(
        [str(ruff), 'format', '--check', '--no-cache', str(ROOT)], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stdout + result.stderr
