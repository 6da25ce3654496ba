"""The kernel carries out the scenario's team events (docs/model.md, "Team events").

Each event is a SimPy timeout at its time ``t``, so it happens before any host is stepped at
``t``. The robots are never told: a robot that fails or pauses stops where it is and its radio
falls silent (a robot blackout from ``t``: for good, or until the pause ends), a slowed robot's
next leg parts are slower, and a robot that joins is silent and not stepped before its time.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import simpy

from mdcpp_sim.scenario.events import TeamEvent

if TYPE_CHECKING:
    from mdcpp_sim.kernel.simulation import Simulation


def schedule(sim: Simulation, events: list[TeamEvent]) -> None:
    """Schedule ``events`` on ``sim``'s clock (in time order; the scenario forbids two events
    of one robot at one time). A robot that joins later is silent until it does."""
    for e in sorted(events, key=lambda e: e.t):
        if e.do == "join":
            sim.bus.router.blackouts.silence(e.robot, 0.0, math.nextafter(e.t, -math.inf))
        ev = sim.env.timeout(e.t)
        ev.callbacks.append(_action(sim, e))


def _action(sim: Simulation, e: TeamEvent) -> Callable[[simpy.Event], None]:
    body = sim.bodies[e.robot]

    def apply(_: simpy.Event) -> None:
        now = sim.env.now
        if not body.alive:  # its agent was lost before: nothing of it is left to change
            return
        if e.do == "fail":
            sim.fail(e.robot, f"do: fail at t={e.t:g} s (scenario event)")
            return
        if e.do == "pause":
            assert e.until is not None
            body.pause(e.until)
            sim.bus.router.blackouts.silence(e.robot, now, e.until)
            sim.world.emit({"t": now, "type": "paused", "robot": e.robot, "until": e.until})
        elif e.do == "slow":
            assert e.factor is not None
            body.slow(e.factor)
            sim.world.emit({"t": now, "type": "slowed", "robot": e.robot, "factor": e.factor})
        elif e.do == "join":
            sim.world.emit({"t": now, "type": "joined", "robot": e.robot,
                            "at": list(body.position())})

    return apply
