"""When the robot decides: at every event, or at the ticks of a periodic controller
(``algorithm.control``).

:class:`EventControl` (``control: event``, the default) decides the moment something happens: a
leg ends, a message arrives, a timer is due. :class:`PeriodicControl` (``control: periodic``)
models a controller that runs at ``algorithm.control_hz``: what happens between ticks waits for
the next tick ``k / control_hz``, and the robot acts (starts legs, sends, runs its timers) only
at ticks. Both are event-driven underneath: an idle robot sleeps until the tick after its next
event, it never polls.
"""

from __future__ import annotations

import math

_ON_TICK = 1e-6  # a wake-up this close to a tick (in periods) is on it: float sums drift


class EventControl:
    """The robot may act at any instant."""

    def wait(self, now: float) -> float:
        """How long after ``now`` the robot may next act: 0 if it may act now."""
        return 0.0


class PeriodicControl(EventControl):
    """The robot acts at the ticks ``k / hz`` only."""

    def __init__(self, hz: float) -> None:
        if not (hz > 0 and math.isfinite(hz)):
            raise ValueError(f"periodic control needs a rate > 0, got {hz!r}")
        self.hz = hz

    def wait(self, now: float) -> float:
        delay = math.ceil(now * self.hz - _ON_TICK) / self.hz - now
        return delay if delay * self.hz > _ON_TICK else 0.0
