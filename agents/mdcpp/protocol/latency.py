"""How long to wait for an answer: a timeout from the latency the robot observes."""

from __future__ import annotations


class LatencyEstimate:
    """Smoothed one-way latency and its deviation (as TCP estimates RTT), for timeouts."""

    def __init__(self, initial: float = 0.25) -> None:
        self.mean, self.dev = initial, initial / 2

    def observe(self, sample: float) -> None:
        """One message's ``now - sent_at``."""
        err = sample - self.mean
        self.mean += err / 8
        self.dev += (abs(err) - self.dev) / 4

    def timeout(self) -> float:
        """Long enough for a request and its answer, with margin."""
        return min(30.0, max(0.05, 2 * (self.mean + 4 * self.dev)) + 0.02)
