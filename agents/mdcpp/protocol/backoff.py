"""When a robot may start its next round, and how often it repeats a round's messages."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from agents.mdcpp.protocol.latency import LatencyEstimate
from agents.mdcpp.protocol.timers import Timers
from mdcpp_sim.api.robot import Clock


class Backoff:
    """A randomised, doubling wait after rounds that did not help, reset by one that did.

    ``while_waiting`` runs each time the robot backs off: what it does meanwhile (``idle: seek``
    moves a hop; see :meth:`agents.mdcpp.driving.Driver.seek`).
    """

    def __init__(self, clock: Clock, rng: np.random.Generator, latency: LatencyEstimate,
                 timers: Timers, max_s: float, while_waiting: Callable[[], None]) -> None:
        self._clock, self._rng, self._latency, self._timers = clock, rng, latency, timers
        self.max_s = max_s
        self._while_waiting = while_waiting
        self.failures = 0
        self.next_try = 0.0

    def expired(self) -> bool:
        """May the robot start a round now?"""
        return self._clock.now >= self.next_try

    def back_off(self) -> None:
        """Wait ``min(max_s, timeout x 2^failures)`` times a factor in [0.5, 1.5] (one draw)."""
        now = self._clock.now
        self.failures += 1
        base = min(self.max_s, self._latency.timeout() * 2 ** min(self.failures, 12))
        self.next_try = now + base * float(self._rng.uniform(0.5, 1.5))
        self._timers.after(self.next_try - now, lambda: None)  # wake up to retry
        self._while_waiting()

    def reset(self) -> None:
        """The robot has work again: the next shortage may start a round at once."""
        self.failures, self.next_try = 0, 0.0

    def retry_now(self) -> None:
        """Somewhere new (a seeking hop ended): ask again at once, keeping the failure count."""
        self.next_try = self._clock.now

    def retry_delay(self) -> float:
        """How often a round's messages are repeated until answered: every timeout, without
        growing, so that a hand-over settles quickly even under heavy loss."""
        return min(self.max_s, self._latency.timeout())
