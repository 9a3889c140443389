"""ROS 2 domain ids that no other process on this machine holds (test runs, offline replays).

A domain is taken by an exclusive lock on ``/tmp/wave-ros-domains/<id>.lock``, held until the
process exits, so two test runs or two demos on one machine never hear each other's nodes,
and an offline replay never mixes with a live graph in the default domain.
"""

from __future__ import annotations

import fcntl
import random
import tempfile
from pathlib import Path

LOCK_DIR = Path(tempfile.gettempdir()) / 'wave-ros-domains'
_held: list = []


def acquire_domain_id(low: int = 1, high: int = 101) -> int:
    """A ROS_DOMAIN_ID in [low, high] that no other live holder has; held until this process exits."""
    LOCK_DIR.mkdir(exist_ok=True)
    candidates = list(range(low, high + 1))
    random.shuffle(candidates)
    for domain in candidates:
        handle = open(LOCK_DIR / f'{domain}.lock', 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _held.append(handle)
        return domain
    raise RuntimeError(f'no free ROS_DOMAIN_ID between {low} and {high}')
