"""A report from the network is unpacked only if it has a report's shape (issue 12)."""

from __future__ import annotations

import math

import msgpack
import pytest

from mdcpp_sim.deploy.stepping import Report, ReportError

GOOD = Report([["cover", 1, 2], ["move", 0.5, 3.0], ["owned", [[1, 2], [3, 4]], [[0, 0]]],
               ["trace", "round", {"n": 1}]], 7, math.inf)


def test_a_packed_report_round_trips():
    assert Report.unpack(GOOD.pack()) == GOOD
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
