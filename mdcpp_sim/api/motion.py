"""A leg part: one straight, constant-speed stretch of a robot's motion.

The kernel's bodies move in leg parts (:mod:`mdcpp_sim.kernel.motion` says how a leg is split);
an agent host mirrors its robot's position from the parts the kernel reports, so the type lives
here, where both sides can import it.
"""

from __future__ import annotations

from dataclasses import dataclass

from mdcpp_sim.api.grid import Point, distance


@dataclass(frozen=True)
class LegPart:
    """One straight, constant-speed stretch of a leg."""

    mode: str  # TRANSIT, DETECT or INTERACT
    start: Point
    end: Point
    speed: float  # the jittered speed, m/s
    duration: float  # nominal length / speed, s (d - c/2 for transit, c/2 in-cell)

    @property
    def travelled(self) -> float:
        """Distance actually moved (an in-cell part of a short leg moves less than its length)."""
        return distance(self.start, self.end)

    def position(self, elapsed: float) -> Point:
        """Where the robot is ``elapsed`` seconds into this part."""
        if self.duration <= 0 or elapsed >= self.duration:
            return self.end
        s = max(0.0, elapsed) / self.duration
        return (
            self.start[0] + s * (self.end[0] - self.start[0]),
            self.start[1] + s * (self.end[1] - self.start[1]),
        )
