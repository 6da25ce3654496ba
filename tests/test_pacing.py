"""The wall clock's pace (:mod:`mdcpp_sim.kernel.pacing`): where simulated time has reached, and
how far a caller fell behind it."""

from __future__ import annotations

import time

from mdcpp_sim.kernel.pacing import Pacer


def test_a_pacer_reaches_simulated_time_at_its_speed_and_says_how_far_a_caller_fell_behind():
    p = Pacer(1000.0)
    assert p.reached() == 0.0 and p.behind_s == 0.0  # not started
    p.start()
    time.sleep(0.05)  # the caller is busy for at least 50 ms
    reached = p.reached()
    assert reached >= 50.0  # 0.05 wall s at 1000 x
    assert list(p.ticks(1.0)) == [] and p.shown == 1.0  # due at 1 ms: long past, no wait
    assert p.behind_s >= 0.049
    list(p.ticks(p.reached() + 20.0))  # 20 ms ahead: it waits, and is behind no further
    assert 0.049 <= p.behind_s < reached / 1000.0 + 1.0
