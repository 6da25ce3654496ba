"""Simulated time paced to the wall clock: for a run whose robots are real (ROS 2 bodies,
``--time-scale``) and for the views that show a run as it goes (``--live``, ``--ros2``).

The kernel, or a view, calls :meth:`Pacer.ticks` before it lets events at simulated time ``t``
happen: it sleeps until the wall clock has reached ``t`` at ``speed`` times real time, and every
:data:`TICK_S` wall seconds meanwhile it hands the caller the simulated time reached, so that a
view moves its robots and its clock between events. A view's pacing only delays: the kernel
steps the same events in the same order, and agents never see the wall clock.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

TICK_S = 0.1
"""Wall seconds between the ticks of a view that waits."""


class Pacer:
    """Simulated time at ``speed`` simulated seconds per wall second, from :meth:`start` (the
    first :meth:`ticks` starts it)."""

    def __init__(self, speed: float) -> None:
        self.speed = speed
        self.wall0: float | None = None
        self.shown = 0.0
        """The simulated time the view has reached."""
        self.behind_s = 0.0
        """The most wall seconds a :meth:`ticks` started after its time was due: how far the
        caller fell behind the wall clock."""

    def reached(self) -> float:
        """The simulated time the wall clock has reached (0 before :meth:`start`)."""
        if self.wall0 is None:
            return 0.0
        return (time.monotonic() - self.wall0) * self.speed

    def start(self) -> None:
        """Simulated time 0 is now."""
        self.wall0 = time.monotonic()

    def ticks(self, t: float) -> Iterator[float]:
        """Sleep until the wall clock reaches simulated time ``t``, yielding the simulated time
        reached (:attr:`shown`) after each tick; :attr:`shown` is ``t`` once it ends."""
        if self.wall0 is None:
            self.start()
        assert self.wall0 is not None
        due = self.wall0 + t / self.speed
        self.behind_s = max(self.behind_s, time.monotonic() - due)
        while (now := time.monotonic()) < due:
            time.sleep(min(TICK_S, due - now))
            self.shown = max(self.shown, min(t, (time.monotonic() - self.wall0) * self.speed))
            yield self.shown
        self.shown = max(self.shown, t)
