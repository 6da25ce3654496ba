"""When the robot decides: at every event, or at the ticks of a periodic controller.

``algorithm.control: event`` (the default) decides the moment something happens: a leg ends, a
message arrives, a timer is due. ``control: periodic`` models a controller that runs at
``algorithm.control_hz``: what happens between ticks waits for the next tick ``k / control_hz``,
and the robot acts (starts legs, sends, runs its timers) only at ticks. Both are event-driven
underneath: an idle robot sleeps until the tick after its next event, it never polls.
"""

from __future__ import annotations

import math

EVENT, PERIODIC = "event", "periodic"
_ON_TICK = 1e-6  # a wake-up this close to a tick (in periods) is on it: float sums drift


class ControlRate:
    """The instants at which a robot may act."""

    def __init__(self, mode: str, hz: float | None) -> None:
        """``mode`` is ``algorithm.control``; ``hz``, ``algorithm.control_hz``, is needed for
        periodic control only."""
        if mode not in (EVENT, PERIODIC):
            raise ValueError(f"control must be {EVENT!r} or {PERIODIC!r}, got {mode!r}")
        if mode == PERIODIC and not (hz is not None and hz > 0 and math.isfinite(hz)):
            raise ValueError(f"periodic control needs a rate > 0, got {hz!r}")
        self.mode, self.hz = mode, hz

    def wait(self, now: float) -> float:
        """How long after ``now`` the robot may next act: 0 if it may act now."""
        if self.mode == EVENT:
            return 0.0
        assert self.hz is not None
        delay = math.ceil(now * self.hz - _ON_TICK) / self.hz - now
        return delay if delay * self.hz > _ON_TICK else 0.0
