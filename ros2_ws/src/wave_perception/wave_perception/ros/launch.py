"""Node processes, as ``ros2 launch`` starts them on a full install: an installed package's share
directory and executables, and child processes with a name, a log file and a clean stop.

Children get SIGTERM when their parent dies, even by SIGKILL (PR_SET_PDEATHSIG), so no node is
left behind by a runner or a test that was killed.
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import time
from pathlib import Path

_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """preexec_fn: the child gets SIGTERM when the runner dies, even by SIGKILL."""
    try:
        ctypes.CDLL('libc.so.6', use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


def package_share(package: str) -> Path:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        return Path(get_package_share_directory(package))
    except PackageNotFoundError:
        raise ValueError(f'package {package} is not built or not sourced') from None


def package_executable(package: str, executable: str) -> Path:
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        path = Path(get_package_prefix(package)) / 'lib' / package / executable
    except PackageNotFoundError:
        raise ValueError(f'package {package} is not built or not sourced') from None
    if not path.exists():
        raise ValueError(f'package {package} has no executable {executable} ({path})')
    return path


class ManagedProcess:
    """A child process with a name, restart accounting and a clean stop."""

    def __init__(self, name: str, argv: list[str], restart_limit: int = 0, log_dir: Path | None = None) -> None:
        self.name = name
        self.argv = argv
        self.restart_limit = restart_limit
        self.restarts = 0
        self.log_dir = log_dir
        self.proc: subprocess.Popen | None = None
        self._log = None

    def start(self) -> None:
        if self.log_dir is not None and self._log is None:
            self._log = open(self.log_dir / f'{self.name}.log', 'ab')
        self.proc = subprocess.Popen(
            self.argv,
            stdin=subprocess.DEVNULL,
            stdout=self._log or None,
            stderr=subprocess.STDOUT if self._log else None,
            start_new_session=True,
            preexec_fn=_die_with_parent,
        )

    def poll(self) -> int | None:
        return None if self.proc is None else self.proc.poll()

    def signal(self, sig: int) -> None:
        if self.proc is not None and self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                pass

    def close_log(self) -> None:
        if self._log is not None:
            self._log.close()
            self._log = None


def stop_all(processes: list[ManagedProcess], grace_s: float = 1.5) -> None:
    """SIGINT every process group, SIGKILL what is still alive after ``grace_s``."""
    for p in processes:
        p.signal(signal.SIGINT)
    deadline = time.monotonic() + grace_s
    for p in processes:
        if p.proc is None:
            continue
        try:
            p.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.signal(signal.SIGKILL)
            p.proc.wait()
    for p in processes:
        p.close_log()
