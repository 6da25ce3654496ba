"""The scenario schema: every field a scenario file may have, with its bounds and defaults.

``docs/scenario.md`` lists every field. Reading files, overrides and error messages are in
:mod:`~mdcpp_sim.scenario.loading`, :mod:`~mdcpp_sim.scenario.overrides` and
:mod:`~mdcpp_sim.scenario.validation`.
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Any, Literal

from pydantic import (
    Field,
    SerializationInfo,
    SerializerFunctionWrapHandler,
    ValidationInfo,
    field_validator,
    model_serializer,
    model_validator,
)

from mdcpp_sim.api.grid import Grid
from mdcpp_sim.scenario.algorithms import AlgorithmName
from mdcpp_sim.scenario.events import TeamEvent, check_events
from mdcpp_sim.scenario.validation import FieldError, StrictModel

ROBOT_ID_MAX = 999_999_999
"""The largest robot id (nine digits): ids name zenoh keys and travel in every message."""
INT_MAX = 2**63 - 1
"""The largest integer of any field: a signed 64-bit integer, as every reader of the records
can hold it, and as every deployment (in-process, spawned, external agents) can send it (the
kernel sends agents the resolved scenario in msgpack)."""
SEED_MAX = INT_MAX
"""The largest seed."""
Count = Annotated[int, Field(ge=0, le=INT_MAX)]
NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,79}$"
"""A scenario's name: it starts the name of a run's folder, so it is one plain path component."""
CELL_MAX_M = 1.0e6
"""The largest cell side in metres (1000 km): beyond it squared distances lose all precision."""
CELL_MIN_M = 1.0e-3
"""The smallest cell side in metres (1 mm): below it positions no longer name their cells."""
SPEED_MAX = 1.0e4
"""The largest robot speed in m/s (10 km/s): beyond it a leg takes no simulated time at all."""
BACKOFF_MIN_S = 0.1
"""The smallest ``algorithm.backoff_max_s`` (0.1 s): robots with nothing to do retry a round
at most this often, so a shorter one floods a run with retries (paper_fig3 at 0.01 s ran for
minutes instead of 2 s, at 1e-300 for ever)."""

PosFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Prob = Annotated[float, Field(ge=0, le=1)]
Speed = Annotated[float, Field(gt=0, le=SPEED_MAX, allow_inf_nan=False)]


# --- grid, targets, robots -------------------------------------------------------------------


def _is_cell(v: Any) -> bool:
    return isinstance(v, list | tuple) and len(v) == 2 and all(type(x) is int for x in v)


class CellRange(StrictModel):
    """A rectangle of cells, ``from`` and ``to`` included (``grid.blocked``)."""

    start: tuple[int, int] = Field(alias="from")
    end: tuple[int, int] = Field(alias="to")  # checked >= from by GridConfig._blocked_shapes


class GridConfig(StrictModel):
    nx: Annotated[int, Field(ge=1, le=10_000)]
    ny: Annotated[int, Field(ge=1, le=10_000)]
    cell: Annotated[float, Field(ge=CELL_MIN_M, le=CELL_MAX_M, allow_inf_nan=False)]
    # obstacles (docs/scenario.md, "Maps"): cells [i, j] and rectangles {from: [i, j], to: [i, j]};
    # a `map` file given in a scenario is read into this list when the scenario is loaded
    blocked: list[tuple[int, int] | CellRange] = Field(default_factory=list)

    @field_validator("blocked", mode="before")
    @classmethod
    def _blocked_shapes(cls, v: Any) -> Any:
        """Each entry is a cell ``[i, j]`` or a rectangle ``{from: [i, j], to: [i, j]}``: said
        once per entry, not once per arm of the union."""
        if not isinstance(v, list):
            return v
        for k, item in enumerate(v):
            where = f"grid.blocked[{k}]"
            if isinstance(item, dict):
                if set(item) != {"from", "to"}:
                    raise FieldError(where, "a rectangle has exactly the keys 'from' and 'to'")
                for key in ("from", "to"):
                    if not _is_cell(item[key]):
                        raise FieldError(f"{where}.{key}", f"must be a cell [i, j] of two whole "
                                         f"numbers (got {item[key]!r})")
                (i0, j0), (i1, j1) = item["from"], item["to"]
                if i1 < i0 or j1 < j0:
                    raise FieldError(where, "'to' must be >= 'from' in both i and j")
            elif not (isinstance(item, CellRange) or _is_cell(item)):
                raise FieldError(where, "must be a cell [i, j] of two whole numbers or a "
                                 f"rectangle {{from: [i, j], to: [i, j]}} (got {item!r})")
        return v

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler,
              info: SerializationInfo) -> dict[str, Any]:
        """Without ``blocked`` when there is none, so that the resolved scenario (and the
        ``config`` of ``result.json``) of an open grid is what it was before grids had maps."""
        data = handler(self)
        if not self.blocked:
            data.pop("blocked", None)
        return data

    def blocked_cells(self) -> frozenset[tuple[int, int]]:
        """Every blocked cell, rectangles expanded."""
        out: set[tuple[int, int]] = set()
        for b in self.blocked:
            if isinstance(b, CellRange):
                out.update((i, j) for i in range(b.start[0], b.end[0] + 1)
                           for j in range(b.start[1], b.end[1] + 1))
            else:
                out.add((int(b[0]), int(b[1])))
        return frozenset(out)


class RandomTargets(StrictModel):
    count: Count
    layout: Literal["uniform", "clustered"] = "uniform"
    clusters: Annotated[int, Field(ge=1, le=INT_MAX)] = 3  # clustered: cluster centres (<= cells)
    spread: PosFloat = 2.0  # clustered: standard deviation around a centre, in cells


class TargetsConfig(StrictModel):
    cells: list[tuple[int, int]] | None = None
    random: RandomTargets | None = None

    @model_validator(mode="after")
    def _one_source(self) -> TargetsConfig:
        if (self.cells is None) == (self.random is None):
            raise ValueError("give exactly one of 'cells' or 'random'")
        return self


class RobotConfig(StrictModel):
    id: Annotated[int, Field(ge=1, le=ROBOT_ID_MAX)]
    alpha: PosFloat = 1.0
    v_max: Speed
    v_det: Speed
    v_int: Speed
    start: tuple[float, float] | None = None  # where this robot starts; None: robots.start

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler,
              info: SerializationInfo) -> dict[str, Any]:
        """Without ``start`` when it is not given, so that the resolved scenario (and the
        ``config`` of ``result.json``) of a team without own start points is what it was
        before robots had one."""
        data = handler(self)
        if self.start is None:
            data.pop("start", None)
        return data


class RobotsConfig(StrictModel):
    start: tuple[float, float] = (0.0, 0.0)
    jitter: Annotated[float, Field(ge=0, lt=1)] = 0.0
    team: Annotated[list[RobotConfig], Field(min_length=1)]

    @field_validator("team")
    @classmethod
    def _unique_ids(cls, team: list[RobotConfig]) -> list[RobotConfig]:
        seen: set[int] = set()
        for r in team:
            if r.id in seen:
                raise ValueError(f"duplicate robot id {r.id}")
            seen.add(r.id)
        return team


# --- communication ---------------------------------------------------------------------------


class ConstantLatency(StrictModel):
    model: Literal["constant"]
    value: PosFloat


class UniformLatency(StrictModel):
    model: Literal["uniform"]
    low: PosFloat
    high: PosFloat

    @model_validator(mode="after")
    def _ordered(self) -> UniformLatency:
        if self.high < self.low:
            raise ValueError("'high' must be >= 'low'")
        return self


class ExponentialLatency(StrictModel):
    """``min`` plus an exponential delay of mean ``mean`` (so the mean latency is min + mean)."""

    model: Literal["exponential"]
    min: PosFloat
    mean: PosFloat


Latency = Annotated[
    ConstantLatency | UniformLatency | ExponentialLatency, Field(discriminator="model")
]


class NoLoss(StrictModel):
    model: Literal["none"]


class BernoulliLoss(StrictModel):
    model: Literal["bernoulli"]
    p: Prob


class GilbertElliottLoss(StrictModel):
    """Two-state bursty loss per directed link: good -> bad w.p. ``p_gb`` per message, bad -> good
    w.p. ``p_bg``; a message is lost w.p. ``loss_good`` / ``loss_bad`` in that state."""

    model: Literal["gilbert_elliott"]
    p_gb: Prob
    p_bg: Annotated[float, Field(gt=0, le=1)]
    loss_good: Prob = 0.0
    loss_bad: Prob = 1.0


Loss = Annotated[NoLoss | BernoulliLoss | GilbertElliottLoss, Field(discriminator="model")]


class Blackout(StrictModel):
    """A robot (all it sends and receives) or a link (both directions) silent over [from, to]."""

    robot: int | None = None
    link: tuple[int, int] | None = None
    start: NonNegFloat = Field(alias="from")
    end: NonNegFloat = Field(alias="to")

    @model_validator(mode="after")
    def _check(self) -> Blackout:
        if (self.robot is None) == (self.link is None):
            raise ValueError("give exactly one of 'robot' or 'link'")
        if self.end < self.start:
            raise ValueError("'to' must be >= 'from'")
        return self


class ZenohConfig(StrictModel):
    """How the run's zenoh session is opened. The default is an embedded peer on loopback."""

    mode: Literal["peer", "client"] = "peer"
    listen: list[str] = Field(default_factory=lambda: ["tcp/127.0.0.1:0"])
    connect: list[str] = Field(default_factory=list)
    multicast_scouting: bool = False
    config_file: str | None = None  # a zenoh JSON5 file, applied before the keys above
    # the link lease: how fast a frozen peer is noticed (zenoh's default: 10000 ms)
    lease_ms: Annotated[int, Field(ge=100, le=INT_MAX)] | None = None
    tls: str | None = None  # a folder made by `mdcpp certs`: mutual TLS and the kernel's access
    # control (secure LAN mode, docs/agents.md)


class CommConfig(StrictModel):
    range: float | Literal["unlimited"] = "unlimited"
    latency: Latency = ConstantLatency(model="constant", value=0.05)
    loss: Loss = NoLoss(model="none")
    blackouts: list[Blackout] = Field(default_factory=list)
    # on a map: does a blocked cell between two robots stop their radio? (docs/bus.md)
    walls: Literal["ignore", "block"] = "ignore"
    zenoh: ZenohConfig = ZenohConfig()

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler,
              info: SerializationInfo) -> dict[str, Any]:
        """Without ``walls`` when it is ``ignore`` (the default), so that the resolved scenario
        of a run without walls is what it was before walls existed."""
        data = handler(self)
        if self.walls == "ignore":
            data.pop("walls", None)
        return data

    @field_validator("range")
    @classmethod
    def _range(cls, v: float | str) -> float | str:
        if v != "unlimited" and not (isinstance(v, int | float) and v > 0 and math.isfinite(v)):
            raise ValueError("must be a positive number of metres or 'unlimited'")
        return v

    @property
    def range_m(self) -> float:
        return math.inf if self.range == "unlimited" else float(self.range)


# --- algorithm and limits --------------------------------------------------------------------


class AlgorithmConfig(StrictModel):
    name: AlgorithmName
    n0: Annotated[int, Field(ge=1, le=INT_MAX)] = 2
    control: Literal["event", "periodic"] = "event"  # decide at every event, or at ticks
    control_hz: PosFloat | None = Field(default=None, validate_default=True)  # periodic only
    tour: Literal["nearest_neighbour", "two_opt"] = "nearest_neighbour"
    reserve: Count = 1  # path cells kept out of a round beyond the leg's
    give_up_s: PosFloat = 120.0  # how long a leader repeats a verdict not yet confirmed
    prepare_tries: Count = 6  # repeats of prepare before a leader aborts
    backoff_max_s: Annotated[float, Field(ge=BACKOFF_MIN_S, allow_inf_nan=False)] = 10.0
    # the longest wait before retrying a round
    # a robot with no cells and nobody in reach: waits, seeks the others' goals, or goes to
    # meet the teammate with the most work left (docs/protocol.md, "Idle robots")
    idle: Literal["wait", "seek", "rendezvous"] = "wait"
    seek_hop_m: PosFloat = 20.0  # idle: seek moves this far at a time towards the next goal
    rho_scale: NonNegFloat = 1.0  # Lloyd's power weights: rho_k = rho_scale * alpha_k
    # how many hops a round's discover travels from its trigger (1: no relaying)
    max_hops: int | Literal["unlimited"] = "unlimited"
    # rounds pool a component's cells at its smallest id (pooled), or are Algorithm 2's
    # literal exchanges between neighbours, the smaller id computing each pair's swap (pairwise)
    protocol: Literal["pooled", "pairwise"] = "pooled"
    # a teammate presumed dead (silent while it should be heard): its cells stay uncovered
    # (ignore, the paper's) or the team takes them over in a round (reclaim; docs/protocol.md,
    # "Failures"); heartbeat_s: how often robots beacon ``alive`` when beacons are on;
    # presume_s: how long a teammate in reach must be silent before it may be presumed dead
    failures: Literal["ignore", "reclaim"] = "ignore"
    heartbeat_s: PosFloat = 10.0
    presume_s: PosFloat = 60.0
    # reclaim: how many cells a robot may cover that no teammate is known to have heard of
    # before it stops and goes to be heard (a witness); unlimited: it covers on out of
    # everybody's range, faster, and the cells it covers then are covered again if it fails
    unreported_cells: int | Literal["unlimited"] = 1
    # beyond the paper: docs/algorithms.md, "Balance by predicted finish time". A round's
    # capacities by alpha (count, the paper's) or so that the members' predicted finish times
    # come out equal (predicted); rounds start when a robot is short of cells (starve, the
    # paper's) or also when its predicted finish is trigger_gap_s off a neighbour's
    # (predicted: again only once every gap fell below trigger_rearm_s, and at least
    # trigger_interval_s after its last such round; robots broadcast their finish every eta_s)
    balance: Literal["count", "predicted"] = "count"
    trigger: Literal["starve", "predicted"] = "starve"
    trigger_gap_s: PosFloat = 120.0
    trigger_rearm_s: PosFloat = 60.0
    trigger_interval_s: PosFloat = 120.0
    eta_s: PosFloat = 30.0

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler,
              info: SerializationInfo) -> dict[str, Any]:
        """Without the beacon knobs (``failures``, ``heartbeat_s``, ``presume_s``) that are at
        their defaults, so that the resolved scenario (and ``result.json``'s ``config``) of a
        run without beacons is what it was before them; with context ``{"all": True}`` (what
        robots are given, :func:`mdcpp_sim.deploy.stepping.task_info`) every knob."""
        data = handler(self)
        if not (info.context or {}).get("all"):
            for name in (*_BEACON_KNOBS, *_PREDICT_KNOBS):
                if data.get(name) == AlgorithmConfig.model_fields[name].default:
                    data.pop(name, None)
        return data

    @model_validator(mode="after")
    def _presume_after_heartbeats(self) -> AlgorithmConfig:
        if self.presume_s < 2 * self.heartbeat_s:
            raise FieldError("algorithm.presume_s",
                             f"{self.presume_s:g} s is shorter than two heartbeats "
                             f"(algorithm.heartbeat_s = {self.heartbeat_s:g} s): one lost "
                             f"beacon would be taken for a failure")
        return self

    @model_validator(mode="after")
    def _predicted_knobs(self) -> AlgorithmConfig:
        for name in ("balance", "trigger"):
            if getattr(self, name) == "predicted" and self.protocol == "pairwise":
                raise FieldError(f"algorithm.{name}",
                                 "'predicted' needs pooled rounds (algorithm.protocol: pooled):"
                                 " a pairwise exchange keeps a settled pair's cells as they are")
        if self.trigger_rearm_s >= self.trigger_gap_s:
            raise FieldError("algorithm.trigger_rearm_s",
                             f"{self.trigger_rearm_s:g} s must be below algorithm.trigger_gap_s "
                             f"({self.trigger_gap_s:g} s): the hysteresis re-arms below the gap")
        return self

    @field_validator("max_hops", "unreported_cells", mode="before")
    @classmethod
    def _whole_or_unlimited(cls, v: Any, info: ValidationInfo) -> Any:
        what = {"max_hops": "hops", "unreported_cells": "cells"}[info.field_name]
        if v != "unlimited" and not (type(v) is int and 1 <= v <= INT_MAX):
            raise ValueError(f"must be a whole number of {what} >= 1 or 'unlimited' (got {v!r})")
        return v

    @field_validator("control_hz")
    @classmethod
    def _rate_of_periodic_control(cls, hz: float | None, info: ValidationInfo) -> float | None:
        """``control_hz`` is the rate of ``control: periodic`` (10 unless given) and means
        nothing to event-driven control, so setting it there is an error, not a silent no-op."""
        if "control" not in info.data:
            return hz  # ``control`` itself is invalid: that is the error to report
        if info.data["control"] == "periodic":
            return 10.0 if hz is None else hz
        if hz is not None:
            raise ValueError("only used with algorithm.control: periodic (the default, event, "
                             "decides at every event); set control: periodic or drop control_hz")
        return None


_BEACON_KNOBS = ("failures", "heartbeat_s", "presume_s", "unreported_cells")
_PREDICT_KNOBS = ("balance", "trigger", "trigger_gap_s", "trigger_rearm_s", "trigger_interval_s",
                  "eta_s")


class LimitsConfig(StrictModel):
    max_time_s: PosFloat = 1.0e6  # a run still going at this simulated time stops, incomplete
    handover_bound_s: PosFloat = 30.0  # longest a cell may be in hand-over before it is a violation


class Scenario(StrictModel):
    name: str
    seed: Annotated[int, Field(ge=0, le=SEED_MAX)] = 0
    grid: GridConfig
    targets: TargetsConfig
    robots: RobotsConfig
    comm: CommConfig = CommConfig()
    algorithm: AlgorithmConfig
    limits: LimitsConfig = LimitsConfig()
    events: list[TeamEvent] = Field(default_factory=list)  # scheduled team events

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler,
              info: SerializationInfo) -> dict[str, Any]:
        """Without ``events`` when there are none, so that the resolved scenario (and the
        ``config`` of ``result.json``) of a fixed team is what it was before team events."""
        data = handler(self)
        if not self.events:
            data.pop("events", None)
        return data

    @model_validator(mode="after")
    def _cross_checks(self) -> Scenario:
        if not re.match(NAME_PATTERN, self.name):
            raise FieldError("name", f"{self.name!r}: use 1-80 letters, digits, '.', '_' and '-', "
                                     "starting with a letter or digit (it names the run's folder)")
        nx, ny, c = self.grid.nx, self.grid.ny, self.grid.cell
        blocked = self.grid.blocked_cells()
        for k, b in enumerate(self.grid.blocked):
            corners = [b.start, b.end] if isinstance(b, CellRange) else [b]
            for i, j in corners:
                if not (0 <= i < nx and 0 <= j < ny):
                    raise FieldError(f"grid.blocked[{k}]",
                                     f"cell [{i}, {j}] is outside the {nx} x {ny} grid")
        n_free = nx * ny - len(blocked)
        if n_free == 0:
            raise FieldError("grid.blocked", "every cell is blocked")
        if self.targets.cells is not None:
            seen: set[tuple[int, int]] = set()
            for k, (i, j) in enumerate(self.targets.cells):
                if not (0 <= i < nx and 0 <= j < ny):
                    raise FieldError(
                        f"targets.cells[{k}]",
                        f"cell [{i}, {j}] is outside the {nx} x {ny} grid",
                    )
                if (i, j) in seen:
                    raise FieldError(f"targets.cells[{k}]", f"cell [{i}, {j}] is listed twice")
                if (i, j) in blocked:
                    raise FieldError(f"targets.cells[{k}]", f"cell [{i}, {j}] is blocked")
                seen.add((i, j))
        elif self.targets.random is not None and self.targets.random.count > n_free:
            raise FieldError(
                "targets.random.count", f"{self.targets.random.count} > {n_free} "
                + ("free " if blocked else "") + "cells in the grid"
            )
        elif self.targets.random is not None and self.targets.random.clusters > nx * ny:
            raise FieldError("targets.random.clusters",
                             f"{self.targets.random.clusters} > {nx * ny} cells in the grid")
        starts = [("robots.start", self.robots.start)] + [
            (f"robots.team[{k}].start", r.start)
            for k, r in enumerate(self.robots.team) if r.start is not None]
        for where, (x, y) in starts:
            if not (math.isfinite(x) and math.isfinite(y)):
                raise FieldError(where, f"({x}, {y}): the coordinates must be finite numbers")
            if not (0 <= x <= nx * c and 0 <= y <= ny * c):
                raise FieldError(
                    where, f"({x}, {y}) is outside E0 [0, {nx * c}] x [0, {ny * c}]"
                )
        if len(self.robots.team) > n_free:
            raise FieldError("robots.team", f"{len(self.robots.team)} robots for {n_free} "
                             + ("free " if blocked else "") + "cells")
        ids = {r.id for r in self.robots.team}

        def outside(p: tuple[float, float]) -> str | None:
            x, y = p
            if math.isfinite(x) and math.isfinite(y) and 0 <= x <= nx * c and 0 <= y <= ny * c:
                return None
            return f"({x}, {y}) is outside E0 [0, {nx * c}] x [0, {ny * c}]"

        check_events(self.events, sorted(ids), outside)
        if blocked:  # the starts robots use: their own, else robots.start; joiners' too
            used = [w for w in starts[1:]]
            if any(r.start is None for r in self.robots.team):
                used.insert(0, starts[0])
            used += [(f"events[{k}].start", e.start) for k, e in enumerate(self.events)
                     if e.start is not None]
            _check_map(Grid(nx, ny, c, blocked), used)
        for k, b in enumerate(self.comm.blackouts):
            for rid in [b.robot] if b.robot is not None else list(b.link or ()):
                if rid not in ids:
                    raise FieldError(f"comm.blackouts[{k}]", f"no robot with id {rid}")
        return self

    def grid_model(self) -> Grid:
        """The grid the run is on, with its blocked cells."""
        g = self.grid
        return Grid(g.nx, g.ny, g.cell, g.blocked_cells())

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as plain data."""
        return self.model_dump(mode="json", by_alias=True)

    def meaning(self) -> dict[str, Any]:
        """What determines a run's result: the resolved scenario without ``comm.zenoh``, which
        only says how the bus is deployed (as written into ``result.json``)."""
        data = self.to_dict()
        del data["comm"]["zenoh"]
        return data



def _check_map(grid: Grid, starts: list[tuple[str, tuple[float, float]]]) -> None:
    """A start inside an obstacle, and free cells no robot can reach from its start (an
    enclosed pocket), are errors: such a run could never complete."""
    from scipy.sparse.csgraph import connected_components  # only a map needs scipy

    from mdcpp_sim.api.paths import PathMap

    for where, p in starts:
        if not grid.free_point(p):
            raise FieldError(where, f"({p[0]}, {p[1]}) is inside a blocked cell")
    pm = PathMap(grid)
    _, labels = connected_components(pm.graph, directed=False)
    where, p = starts[0]
    home = int(labels[pm.index(grid.touching(p)[0])])
    stuck = [c for c in grid.cells() if int(labels[pm.index(c)]) != home]
    if stuck:
        i, j = stuck[0]
        raise FieldError("grid.blocked", f"{len(stuck)} free cell{'s' * (len(stuck) > 1)} "
                         f"cannot be reached from "
                         f"{where} ({p[0]}, {p[1]}) (enclosed by blocked cells), e.g. [{i}, {j}]; "
                         "block them too or open a way in")
