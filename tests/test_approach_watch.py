"""The hover approach's progress watch (groundstation/approach_watch.py) on synthetic distances."""

from __future__ import annotations

import itertools

import pytest

from groundstation.approach_watch import ApproachWatch


def test_a_steady_approach_never_stalls():
    watch = ApproachWatch()
    assert max(watch.update(0.1 * k, 200.0 - 0.5 * k, 5.0) for k in range(390)) < 1.0 + 1e-9


def test_hovering_short_of_the_target_counts_from_the_last_progress():
    watch = ApproachWatch()
    assert [watch.update(t, d, 5.0) for t, d in ((0.0, 100.0), (1.0, 90.0), (2.0, 80.0))] == [
        0.0
    ] * 3
    stalled = [watch.update(2.0 + 0.5 * k, 80.0 + 0.5 * (k % 2), 5.0) for k in range(1, 121)]
    assert stalled[-1] == 60.0  # on the spot 80 m off since t = 2 s
    assert all(b > a for a, b in itertools.pairwise(stalled))
    # creeping 4 m in a minute is no progress by a 5 m step; 6 m is
    creep = ApproachWatch()
    creep.update(0.0, 100.0, 5.0)
    assert creep.update(60.0, 96.0, 5.0) == 60.0
    assert creep.update(61.0, 94.0, 5.0) == 0.0


def test_waiting_at_the_target_is_no_stall_and_a_reset_starts_again():
    watch = ApproachWatch()
    assert all(watch.update(float(k), 3.0, 5.0) == 0.0 for k in range(200))
    # blown off the target: counted from the last time there (t = 199 s)
    watch.update(200.0, 50.0, 5.0)
    assert watch.update(300.0, 50.0, 5.0) == 101.0
    watch.reset()
    assert watch.update(301.0, 50.0, 5.0) == 0.0


def test_the_step_must_be_positive():
    with pytest.raises(ValueError, match="approach step"):
        ApproachWatch().update(0.0, 100.0, 0.0)
