"""Scheduled team events: robots that fail, slow down, pause or join while the mission runs.

A scenario's ``events`` list (docs/scenario.md, "Team events"; semantics in docs/model.md,
"Team events")::

    events:
      - {t: 900,  robot: 3, do: fail}                  # stops moving and talking, for good
      - {t: 1200, robot: 2, do: slow, factor: 0.4}     # mean speeds x0.4 from now on
      - {t: 1500, robot: 5, do: join, start: [0, 0]}   # not in the team before t
      - {t: 400,  robot: 1, do: pause, until: 700}     # stops and is silent, then resumes

The kernel carries them out (:mod:`mdcpp_sim.kernel.team_events`); robots are never told of
them and learn of a team mate's failure only from its silence.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

from pydantic import SerializerFunctionWrapHandler, model_serializer, model_validator

from mdcpp_sim.api.params import FieldError, StrictModel

Action = Literal["fail", "slow", "join", "pause"]
USES = {"fail": (), "slow": ("factor",), "pause": ("until",), "join": ("start",)}
"""The fields each action takes (``start`` is optional)."""


class TeamEvent(StrictModel):
    """One scheduled change to one robot at simulated time ``t``."""

    t: float
    robot: int
    do: Action
    factor: float | None = None  # slow: the speed factor (> 0), applied to the mean speeds
    until: float | None = None  # pause: when the robot resumes (> t)
    start: tuple[float, float] | None = None  # join: where it appears (default: its start)

    @model_validator(mode="after")
    def _fields(self) -> TeamEvent:
        if not (0 <= self.t < float("inf")):
            raise ValueError(f"t = {self.t}: the time must be a finite number >= 0")
        used = USES[self.do]
        for name in ("factor", "until", "start"):
            given = getattr(self, name) is not None
            if given and name not in used:
                raise ValueError(f"'{name}' is not used by do: {self.do}")
            if not given and name in used and name != "start":
                raise ValueError(f"do: {self.do} needs '{name}'")
        if self.factor is not None and not (0 < self.factor < float("inf")):
            raise ValueError(f"factor = {self.factor}: it must be a finite number > 0")
        if self.until is not None and not (self.t < self.until < float("inf")):
            raise ValueError(f"until = {self.until}: it must be a finite time after t = {self.t}")
        if self.do == "join" and self.t <= 0:
            raise ValueError("a join at t = 0 is a robot of the offline team: drop the event")
        return self

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        """Only the fields the action uses."""
        return {k: v for k, v in handler(self).items() if v is not None}


def check_events(events: Sequence[TeamEvent], robot_ids: Sequence[int],
                 inside: Any) -> None:
    """Raise :class:`FieldError` for events that name no robot of the team, contradict each
    other (a second join, a join that is not the robot's first event, anything after a fail,
    two events of one robot at one time, an event inside the robot's pause), would leave no
    robot at work (every robot fails), or place a joiner outside the area (``inside(point)``
    gives the reason a point is not in E0, or None)."""
    ids = set(robot_ids)
    by_robot: dict[int, list[tuple[int, TeamEvent]]] = {}
    for k, e in enumerate(events):
        if e.robot not in ids:
            raise FieldError(f"events[{k}].robot", f"no robot with id {e.robot} in the team")
        if e.start is not None and (why := inside(e.start)):
            raise FieldError(f"events[{k}].start", why)
        by_robot.setdefault(e.robot, []).append((k, e))
    failing = set()
    for robot_id, mine in by_robot.items():
        mine.sort(key=lambda ke: ke[1].t)
        busy_until, last_t = -1.0, None
        for n, (k, e) in enumerate(mine):
            where = f"events[{k}]"
            if e.t == last_t:
                raise FieldError(where, f"robot {robot_id} has two events at t = {e.t:g}")
            if robot_id in failing:
                raise FieldError(where, f"robot {robot_id} has already failed (do: fail) before "
                                        f"t = {e.t:g}")
            if e.do == "join" and n > 0:
                raise FieldError(where, f"robot {robot_id} joins at t = {e.t:g}, but an earlier "
                                        f"event says it is already in the team")
            if e.t < busy_until:
                raise FieldError(where, f"robot {robot_id} is paused until t = {busy_until:g} "
                                        f"(pauses may not overlap other events of the robot)")
            if e.do == "pause":
                busy_until = e.until if e.until is not None else busy_until
            if e.do == "fail":
                failing.add(robot_id)
            last_t = e.t
    if ids and failing == ids:
        raise FieldError("events", "every robot fails: nobody would be left to cover the rest")
    if ids and {robot_id for robot_id, mine in by_robot.items() if mine[0][1].do == "join"} == ids:
        raise FieldError("events", "every robot joins later: nobody is in the team at t = 0")
