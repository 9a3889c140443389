"""StampSynchronizer: exact / approximate pairing, bounded queues, time-outs, drops."""

import random

import pytest

from wave_perception.ros.stamp_sync import StampSynchronizer, SyncStats, stamp_to_ns

MS = 1_000_000


def test_stamp_to_ns():
    assert stamp_to_ns(12, 345) == 12 * 10**9 + 345
    with pytest.raises(ValueError, match='nanosec'):
        stamp_to_ns(1, 10**9)


def test_exact_pairs_only_equal_stamps():
    s = StampSynchronizer(tolerance_ns=0)
    assert s.add_left(100, 'L100') is None
    assert s.add_right(101, 'R101') is None  # 1 ns off: no exact match
    p = s.add_right(100, 'R100')
    assert (p.left, p.right, p.stamp_ns, p.right_stamp_ns) == ('L100', 'R100', 100, 100)
    assert s.pending_left == 0 and s.pending_right == 1
    # right arriving first works the same way
    p = s.add_left(101, 'L101')
    assert (p.left, p.right) == ('L101', 'R101')
    assert s.stats.pairs == 2 and s.stats.dropped == 0


def test_approximate_picks_nearest_within_tolerance():
    s = StampSynchronizer(tolerance_ns=5 * MS)
    s.add_right(100 * MS, 'R100')
    s.add_right(104 * MS, 'R104')
    s.add_right(130 * MS, 'R130')
    p = s.add_left(103 * MS, 'L103')
    assert p.right == 'R104'  # 1 ms away beats 3 ms away
    p = s.add_left(102 * MS, 'L102')  # out of order is fine; R104 is already used
    assert p.right == 'R100'
    assert s.add_left(120 * MS, 'L120') is None  # 10 ms from R130: outside tolerance
    assert s.pending_left == 1 and s.pending_right == 1


def test_tie_goes_to_older_item():
    s = StampSynchronizer(tolerance_ns=10)
    s.add_left(90, 'old')
    s.add_left(110, 'new')
    assert s.add_right(100, 'R').left == 'old'


def test_never_pairs_an_item_twice_random_streams():
    rng = random.Random(4)
    s = StampSynchronizer(tolerance_ns=4 * MS, queue_size=50, timeout_ns=2000 * MS)
    events = []
    for k in range(300):
        t = 10**9 + k * 33 * MS
        events.append(('L', t + rng.randint(-2, 2) * MS, f'L{k}'))
        if rng.random() > 0.1:  # some right frames lost
            events.append(('R', t + rng.randint(-2, 2) * MS, f'R{k}'))
    head = events[:40]
    rng.shuffle(head)  # some disorder at the start
    events[:40] = head
    pairs = []
    for side, t, item in events:
        p = (s.add_left if side == 'L' else s.add_right)(t, item)
        if p is not None:
            pairs.append(p)
    lefts = [p.left for p in pairs]
    rights = [p.right for p in pairs]
    assert len(set(lefts)) == len(lefts) and len(set(rights)) == len(rights)
    # tolerance 4 ms (= worst jitter) < half period 16.5 ms: every pair is the true pair
    assert all(p.left[1:] == p.right[1:] for p in pairs)
    assert all(abs(p.left_stamp_ns - p.right_stamp_ns) <= 4 * MS for p in pairs)
    n_right = sum(1 for e in events if e[0] == 'R')
    assert len(pairs) == n_right == s.stats.pairs


def test_timeout_drops_and_counts_old_unmatched_items():
    s = StampSynchronizer(tolerance_ns=0, timeout_ns=100 * MS)
    s.add_left(0, 'L0')
    s.add_left(50 * MS, 'L50')
    s.add_right(120 * MS, 'R120')  # newest is 120 ms: L0 (older than 20 ms) expires
    assert s.stats.timeout_left == 1 and s.pending_left == 1
    assert s.add_right(50 * MS, 'R50').left == 'L50'  # 70 ms old: still inside timeout
    assert s.add_right(10 * MS, 'R10') is None  # arrives already stale
    assert s.stats.timeout_right == 1 and s.pending_right == 1
    assert s.stats.dropped == 2


def test_queue_bound_drops_oldest():
    s = StampSynchronizer(queue_size=3, timeout_ns=10**12)
    for t in (10, 20, 30, 40):
        s.add_left(t, f'L{t}')
    assert s.pending_left == 3 and s.stats.overflow_left == 1
    assert s.add_right(10, 'R10') is None  # L10 was dropped
    assert s.add_right(20, 'R20').left == 'L20'


def test_duplicate_stamp_keeps_first():
    s = StampSynchronizer()
    s.add_left(5, 'first')
    assert s.add_left(5, 'second') is None
    assert s.stats.duplicate_left == 1
    assert s.add_right(5, 'R').left == 'first'


def test_reset_clears_state():
    s = StampSynchronizer(timeout_ns=10)
    s.add_left(1000, 'a')
    s.add_right(5000, 'b')
    s.reset()
    assert s.pending_left == s.pending_right == 0 and s.stats == SyncStats()
    assert s.add_left(0, 'x') is None and s.pending_left == 1  # old stamps welcome again


@pytest.mark.parametrize(
    'kwargs, word',
    [
        ({'tolerance_ns': -1}, 'tolerance_ns'),
        ({'queue_size': 0}, 'queue_size'),
        ({'timeout_ns': 0}, 'timeout_ns'),
        ({'tolerance_ns': 10, 'timeout_ns': 5}, 'timeout_ns'),
        ({'tolerance_ns': 0.5}, 'integer'),
    ],
)
def test_bad_parameters(kwargs, word):
    with pytest.raises(ValueError, match=word):
        StampSynchronizer(**kwargs)


def test_bad_stamp():
    s = StampSynchronizer()
    with pytest.raises(ValueError, match='stamp'):
        s.add_left(1.5, 'x')
    with pytest.raises(ValueError, match='stamp'):
        s.add_right(-3, 'x')
