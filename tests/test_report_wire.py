"""A report from the network is unpacked only if it has a report's shape."""

from __future__ import annotations

import math

import msgpack
import pytest
import simpy

from mdcpp_sim.deploy.records import Cover, Move, Owned, Trace
from mdcpp_sim.deploy.stepping import Report, ReportError, advance

GOOD = Report([Cover((1, 2)), Move((0.5, 3.0)), Owned(((1, 2), (3, 4)), ((0, 0),)),
               Trace("round", {"n": 1})], 7, math.inf)


def test_a_packed_report_round_trips():
    assert Report.unpack(GOOD.pack()) == GOOD
    assert msgpack.unpackb(GOOD.pack())[0] == [
        ["cover", 1, 2], ["move", 0.5, 3.0], ["owned", [[1, 2], [3, 4]], [[0, 0]]],
        ["trace", "round", {"n": 1}]]  # the wire form (docs/agents.md)
    assert Report.unpack(Report([], 0, 2.5, "boom").pack()) == Report([], 0, 2.5, "boom")


@pytest.mark.parametrize("data", [
    12345, "text", None, b"", b"\xc1", msgpack.packb(12345), msgpack.packb([1, 2]),
    msgpack.packb({"a": 1}), msgpack.packb([[], 0, None, None]) + b"extra",
    msgpack.packb(["cover", 0, None, None]), msgpack.packb([[[]], 0, None, None]),
    msgpack.packb([[["cover", "x", 1]], 0, None, None]),
    msgpack.packb([[["cover", 1, 2, 3]], 0, None, None]),
    msgpack.packb([[["cover", True, 2]], 0, None, None]),
    msgpack.packb([[["move", float("nan"), 1.0]], 0, None, None]),
    msgpack.packb([[["owned", [[1, 2, 3]], []]], 0, None, None]),
    msgpack.packb([[["owned", [[1, 2]]]], 0, None, None]),  # the whole set: the old form
    msgpack.packb([[["owned", 5]], 0, None, None]),
    msgpack.packb([[["trace", 1, {}]], 0, None, None]),
    msgpack.packb([[["trace", "x", {1: 2}]], 0, None, None]),
    msgpack.packb([[["fly", 1, 2]], 0, None, None]),
    msgpack.packb([[], -1, None, None]), msgpack.packb([[], 1.5, None, None]),
    msgpack.packb([[], 0, "soon", None]), msgpack.packb([[], 0, float("nan"), None]),
    msgpack.packb([[], 0, None, 3]),
])
def test_anything_else_is_a_report_error(data):
    with pytest.raises(ReportError):
        Report.unpack(data)


def _events_after(jump) -> list[tuple[float, str]]:  # noqa: ANN001
    """What a SimPy world logs when its clock is brought to 2.5 by ``jump`` and then run."""
    env = simpy.Environment()
    log: list[tuple[float, str]] = []

    def note(name: str) -> None:
        log.append((env.now, name))

    env.timeout(5.0).callbacks.append(lambda ev: note("late"))
    jump(env, 2.5)
    assert env.now == 2.5
    for name in ("a", "b"):
        env.timeout(0.0).callbacks.append(lambda ev, n=name: note(n))
    env.timeout(2.5).callbacks.append(lambda ev: note("tie"))
    env.run()
    return log


def test_advance_is_run_until_when_nothing_comes_first():
    """``advance`` brings the clock where ``run(until=t)`` does, and what is scheduled after it
    runs in the same order; it refuses to jump over a scheduled event."""
    assert _events_after(lambda env, t: env.run(until=t)) == _events_after(advance) == [
        (2.5, "a"), (2.5, "b"), (5.0, "late"), (5.0, "tie")]
    env = simpy.Environment()
    env.timeout(1.0)
    with pytest.raises(ValueError, match="an event is scheduled at t=1.0"):
        advance(env, 2.0)
