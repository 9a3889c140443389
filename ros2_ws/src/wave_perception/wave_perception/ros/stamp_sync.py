"""Pair left/right items (e.g. stereo images) by capture stamp; pure Python, no rclpy.

message_filters is not available from the pip wheels, so this replaces its
ExactTime / ApproximateTime policies for two inputs.

Behaviour
---------
* Stamps are integer nanoseconds (``header.stamp.sec * 10**9 + nanosec``, see
  ``stamp_to_ns``). All time-outs are measured in *stamp* time (newest stamp seen on
  either input), never wall time, so bag replays and ``use_sim_time`` behave the same.
* Pairing happens immediately when the second item of a pair arrives (no added
  latency). The partner is the queued item on the other input whose stamp is nearest,
  provided ``|t_left - t_right| <= tolerance_ns`` (``tolerance_ns = 0`` is exact-time
  matching). Ties go to the older item. Items may arrive out of order.
  With ``tolerance_ns`` below half the frame period each item has at most one
  candidate, so greedy pairing is also the optimal one.
* A paired item leaves its queue at once: no item is ever paired twice.
* Each queue holds at most ``queue_size`` unmatched items; adding one more drops the
  oldest-stamped (counted as overflow).
* Unmatched items whose stamp is older than ``newest_stamp - timeout_ns`` are dropped
  (counted as timeout), including a newly added item that is already that old.
* A new item with the same stamp as an unmatched item of the same input is dropped
  (counted as duplicate): the first one wins.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Generic, TypeVar

__all__ = ['StampPair', 'SyncStats', 'StampSynchronizer', 'stamp_to_ns']

L = TypeVar('L')
R = TypeVar('R')


def stamp_to_ns(sec: int, nanosec: int) -> int:
    """builtin_interfaces/Time (sec, nanosec) as integer nanoseconds."""
    if int(nanosec) != nanosec or int(sec) != sec or not (0 <= nanosec < 1_000_000_000):
        raise ValueError(f'stamp: need integer sec and nanosec in [0, 1e9), got {sec}, {nanosec}')
    return int(sec) * 1_000_000_000 + int(nanosec)


@dataclass(frozen=True)
class StampPair(Generic[L, R]):
    """A matched pair; stamps in ns."""

    left_stamp_ns: int
    right_stamp_ns: int
    left: L
    right: R

    @property
    def stamp_ns(self) -> int:
        """The pair's stamp: the left (reference camera) item's stamp."""
        return self.left_stamp_ns


@dataclass
class SyncStats:
    """Counters since construction or ``reset``."""

    pairs: int = 0
    timeout_left: int = 0
    timeout_right: int = 0
    overflow_left: int = 0
    overflow_right: int = 0
    duplicate_left: int = 0
    duplicate_right: int = 0

    @property
    def dropped(self) -> int:
        """All items dropped for any reason."""
        return (
            self.timeout_left
            + self.timeout_right
            + self.overflow_left
            + self.overflow_right
            + self.duplicate_left
            + self.duplicate_right
        )


class StampSynchronizer(Generic[L, R]):
    """Two-input stamp synchroniser (see the module docstring for the exact rules)."""

    def __init__(self, tolerance_ns: int = 0, queue_size: int = 10, timeout_ns: int = 1_000_000_000) -> None:
        for name, v in (('tolerance_ns', tolerance_ns), ('queue_size', queue_size), ('timeout_ns', timeout_ns)):
            if isinstance(v, bool) or int(v) != v:
                raise ValueError(f'StampSynchronizer: {name} must be an integer, got {v!r}')
        if tolerance_ns < 0:
            raise ValueError(f'StampSynchronizer: tolerance_ns must be >= 0, got {tolerance_ns}')
        if queue_size < 1:
            raise ValueError(f'StampSynchronizer: queue_size must be >= 1, got {queue_size}')
        if timeout_ns <= 0 or timeout_ns < tolerance_ns:
            raise ValueError(f'StampSynchronizer: timeout_ns must be > 0 and >= tolerance_ns, got {timeout_ns}')
        self.tolerance_ns = int(tolerance_ns)
        self.queue_size = int(queue_size)
        self.timeout_ns = int(timeout_ns)
        self._queues: tuple[dict[int, Any], dict[int, Any]] = ({}, {})
        self._newest: int | None = None
        self.stats = SyncStats()

    # ------------------------------------------------------------------ public
    def add_left(self, stamp_ns: int, item: L) -> StampPair[L, R] | None:
        """Queue a left item; returns the pair it completes, if any."""
        return self._add(0, stamp_ns, item)

    def add_right(self, stamp_ns: int, item: R) -> StampPair[L, R] | None:
        """Queue a right item; returns the pair it completes, if any."""
        return self._add(1, stamp_ns, item)

    @property
    def pending_left(self) -> int:
        """Unmatched left items currently queued."""
        return len(self._queues[0])

    @property
    def pending_right(self) -> int:
        """Unmatched right items currently queued."""
        return len(self._queues[1])

    def reset(self) -> None:
        """Forget queued items, newest stamp and counters (e.g. after a bag loop)."""
        self._queues[0].clear()
        self._queues[1].clear()
        self._newest = None
        self.stats = SyncStats()

    # ------------------------------------------------------------------ internals
    def _count(self, reason: str, side: int, n: int = 1) -> None:
        name = f'{reason}_{"left" if side == 0 else "right"}'
        setattr(self.stats, name, getattr(self.stats, name) + n)

    def _expire(self) -> None:
        assert self._newest is not None
        limit = self._newest - self.timeout_ns
        for side, q in enumerate(self._queues):
            old = [t for t in q if t < limit]
            for t in old:
                del q[t]
            if old:
                self._count('timeout', side, len(old))

    def _add(self, side: int, stamp_ns: int, item: Any) -> StampPair | None:
        if isinstance(stamp_ns, bool) or int(stamp_ns) != stamp_ns:
            raise ValueError(f'StampSynchronizer: stamp must be integer ns, got {stamp_ns!r}')
        stamp = int(stamp_ns)
        if stamp < 0:
            raise ValueError(f'StampSynchronizer: stamp must be >= 0 ns, got {stamp}')
        if self._newest is None or stamp > self._newest:
            self._newest = stamp
        self._expire()
        if stamp < self._newest - self.timeout_ns:
            self._count('timeout', side)
            return None
        mine, other = self._queues[side], self._queues[1 - side]
        if stamp in mine:
            self._count('duplicate', side)
            return None
        best = None
        for t in other:
            dt = abs(t - stamp)
            if dt <= self.tolerance_ns and (best is None or (dt, t) < (abs(best - stamp), best)):
                best = t
        if best is not None:
            partner = other.pop(best)
            self.stats.pairs += 1
            if side == 0:
                return StampPair(stamp, best, item, partner)
            return StampPair(best, stamp, partner, item)
        mine[stamp] = item
        if len(mine) > self.queue_size:
            del mine[min(mine)]
            self._count('overflow', side)
        return None
