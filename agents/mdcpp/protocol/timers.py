"""The robot's own timers: callbacks due at simulated times, run in (time, creation) order.

One heap for the whole robot, so that timers set by different sides of the protocol run in
one well-defined order; the agent's loop sleeps until the earliest (``next_due``).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable

from mdcpp_sim.api.robot import Clock


class Timers:
    """Callbacks to run once their time has come; ties run in the order they were set."""

    def __init__(self, clock: Clock) -> None:
        self._clock = clock
        self._heap: list[tuple[float, int, Callable[[], None]]] = []
        self._seq = 0

    def after(self, delay: float, fn: Callable[[], None]) -> None:
        """Run ``fn`` ``delay`` seconds from now."""
        self._seq += 1
        heapq.heappush(self._heap, (self._clock.now + delay, self._seq, fn))

    def next_due(self) -> float:
        """When the earliest timer is due (infinity if none is set)."""
        return self._heap[0][0] if self._heap else math.inf

    def run_due(self) -> None:
        """Run every timer due by now, including those a callback sets for now."""
        now = self._clock.now
        while self._heap and self._heap[0][0] <= now:
            _, _, fn = heapq.heappop(self._heap)
            fn()
