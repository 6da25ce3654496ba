"""The scenario schema: every field a scenario file may have, with its bounds and defaults.

``docs/scenario.md`` lists every field. Reading files, overrides and error messages are in
:mod:`~mdcpp_sim.scenario.loading`, :mod:`~mdcpp_sim.scenario.overrides` and
:mod:`~mdcpp_sim.scenario.validation`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Annotated, Any, Literal

from pydantic import (
    BeforeValidator,
    Field,
    PrivateAttr,
    SerializeAsAny,
    SerializerFunctionWrapHandler,
    ValidationInfo,
    field_validator,
    model_serializer,
    model_validator,
)

from mdcpp_sim.api.grid import Grid
from mdcpp_sim.api.params import (
    AlgorithmParams,
    FieldError,
    KeyPathError,
    ScenarioFacts,
    StrictModel,
)
from mdcpp_sim.scenario.algorithms import AlgorithmUnavailable, algorithm_spec, installed
from mdcpp_sim.scenario.budget import Budget, estimate, refusal, target_count
from mdcpp_sim.scenario.events import TeamEvent, check_events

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
    # the grid's corner in the map's frame, metres (docs/scenario.md, "The map's frame"): a map
    # file gives it when it is read; None: there is no map frame
    origin: tuple[float, float] | None = None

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
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        """Without ``origin`` when there is no map frame (the records of such a grid are as
        they were before there was one)."""
        data = handler(self)
        if data.get("origin") is None:
            data.pop("origin", None)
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


PORT_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")
"""The zenoh link protocols whose endpoints are ``<protocol>/<host>:<port>``."""


def endpoint_problem(endpoint: str) -> str | None:
    """What is wrong with a zenoh endpoint's port (``tcp/127.0.0.1:99999``), or None: zenoh
    takes such an endpoint into its configuration and fails only when the session opens. An
    endpoint of another protocol (``unixsock-stream/PATH``) is left to zenoh."""
    protocol, slash, rest = endpoint.partition("/")
    if not slash or protocol not in PORT_PROTOCOLS:
        return None
    address = re.split(r"[?#]", rest, maxsplit=1)[0]
    host, colon, port = address.rpartition(":")
    if not colon or not host or host.endswith(":"):  # no port, or an IPv6 address alone
        return f"{endpoint!r}: give {protocol}/HOST:PORT (a port from 0 to 65535)"
    if not (port.isascii() and port.isdigit()) or int(port) > 65535:
        return f"{endpoint!r}: the port {port!r} is not a whole number from 0 to 65535"
    return None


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

    @field_validator("listen", "connect")
    @classmethod
    def _endpoints(cls, endpoints: list[str]) -> list[str]:
        for k, endpoint in enumerate(endpoints):
            why = endpoint_problem(endpoint)
            if why is not None:
                raise KeyPathError([k], why)
        return endpoints


class CommConfig(StrictModel):
    range: float | Literal["unlimited"] = "unlimited"
    latency: Latency = ConstantLatency(model="constant", value=0.05)
    loss: Loss = NoLoss(model="none")
    blackouts: list[Blackout] = Field(default_factory=list)
    # on a map: does a blocked cell between two robots stop their radio? (docs/bus.md)
    walls: Literal["ignore", "block"] = "ignore"
    zenoh: ZenohConfig = ZenohConfig()


    @field_validator("range", mode="before")
    @classmethod
    def _range(cls, v: Any) -> Any:
        """A positive number (or its text) or 'unlimited'; anything else is one sentence with
        the value as written (not each form's complaint of it)."""
        if v == "unlimited":
            return v
        try:
            x = float(v) if isinstance(v, int | float | str) else math.nan
        except (ValueError, OverflowError):  # not a number; an integer beyond any float
            x = math.nan
        if not (x > 0 and math.isfinite(x)):
            raise ValueError(f"must be a positive number of metres or 'unlimited' (got {v!r})")
        return v

    @property
    def range_m(self) -> float:
        return math.inf if self.range == "unlimited" else float(self.range)


# --- algorithm and limits --------------------------------------------------------------------


def _algorithm_params(v: Any) -> Any:
    """The ``algorithm`` section, validated by the model of the plugin its ``name`` names
    (:mod:`mdcpp_sim.scenario.algorithms`); its problems are reported under ``algorithm``."""
    if not isinstance(v, dict):
        return v  # an instance already, or not a mapping (reported as such)
    name = v.get("name")
    if name is None:
        raise FieldError("algorithm.name", "required key is missing (installed algorithms: "
                         f"{', '.join(installed())})")
    if not isinstance(name, str):
        raise FieldError("algorithm.name", f"must be the name of an algorithm (got {name!r})")
    try:
        model = algorithm_spec(name).params
    except AlgorithmUnavailable as e:
        raise FieldError("algorithm.name", str(e)) from None
    return model.model_validate(v)


AlgorithmSection = Annotated[SerializeAsAny[AlgorithmParams], BeforeValidator(_algorithm_params)]
"""``algorithm``: its plugin's own model (``name`` picks it), kept as that model."""




class LimitsConfig(StrictModel):
    max_time_s: PosFloat = 1.0e6  # a run still going at this simulated time stops, incomplete
    handover_bound_s: PosFloat = 30.0  # longest a cell may be in hand-over before it is a violation


class Scenario(StrictModel):
    name: str
    seed: Annotated[int, Field(ge=0, le=SEED_MAX)] = 0
    # the frame of every position the file gives (docs/scenario.md, "The map's frame"); a
    # validated scenario's positions are always in the grid's: "map" ones are moved there first
    frame: Literal["grid", "map"] = "grid"
    grid: GridConfig
    targets: TargetsConfig
    robots: RobotsConfig
    comm: CommConfig = CommConfig()
    algorithm: AlgorithmSection
    limits: LimitsConfig = LimitsConfig()
    events: list[TeamEvent] = Field(default_factory=list)  # scheduled team events
    # the algorithm section as given, before resolve: what a changed copy resolves again
    _given_algorithm: AlgorithmParams | None = PrivateAttr(None)
    _map_file: str | None = PrivateAttr(None)  # the grid.map file its cells were read from

    @model_validator(mode="after")
    def _algorithm_defaults(self) -> Scenario:
        """The algorithm's options with the defaults that depend on the scenario chosen
        (:meth:`AlgorithmParams.resolve`), before the checks that read them (the run budget):
        what the agents receive and ``result.json`` records. Runs first of the validators
        after the fields (pydantic runs them in the order they are defined). Set in place, as
        a frozen dataclass's ``__post_init__`` does, so that ``Scenario(...)`` resolves them
        too (pydantic cannot replace the instance ``__init__`` makes). The section as given
        is kept for :meth:`to_dict` ``(as_given=True)``."""
        self._given_algorithm = self.algorithm
        resolved = self.algorithm.resolve(self.facts())
        if resolved != self.algorithm:
            object.__setattr__(self, "algorithm", resolved)
        return self

    def facts(self) -> ScenarioFacts:
        """What this scenario says that an algorithm's defaults may depend on: which robots
        fail (:meth:`robots_lost`), and whether one pauses and resumes within the run."""
        end = self.limits.max_time_s
        return ScenarioFacts(comm_range_m=self.comm.range_m, robot_fails=bool(self.robots_lost()),
                             robot_pauses=any(e.do == "pause" and e.t < end
                                              and not self._for_good(e) for e in self.events))

    def robots_lost(self) -> list[int]:
        """The robots that stop for good within the run, in id order: a ``fail``, or a
        ``pause`` that lasts to the end of the run (``until`` at or after
        ``limits.max_time_s``), at a time before that end (an event at or after it never
        happens)."""
        end = self.limits.max_time_s
        return sorted({e.robot for e in self.events if e.t < end and self._for_good(e)})

    def _for_good(self, e: TeamEvent) -> bool:
        """Whether team event ``e``, if it happens, stops its robot to the end of the run."""
        return e.do == "fail" or (e.do == "pause" and e.until is not None
                                  and e.until >= self.limits.max_time_s)

    @model_validator(mode="after")
    def _cross_checks(self, info: ValidationInfo) -> Scenario:
        """The checks across fields, cheapest first: what the scenario asks for is checked
        against the run budget (``context["budget"]``, if given) before anything of its size
        is built; with ``context["map"]`` (a map's cells are still to come) the reach of the
        free cells, and positions in the map's frame, are left for the check with them;
        ``context["frame"]`` is the frame the positions were read in, for the errors;
        ``context["map_file"]`` the map file ``grid.blocked`` holds the cells of
        (:attr:`map_file`)."""
        context = info.context or {}
        self._map_file = context.get("map_file")
        if not re.match(NAME_PATTERN, self.name):
            raise FieldError("name", f"{self.name!r}: use 1-80 letters, digits, '.', '_' and '-', "
                                     "starting with a letter or digit (it names the run's folder)")
        nx, ny, c = self.grid.nx, self.grid.ny, self.grid.cell
        for k, b in enumerate(self.grid.blocked):
            corners = [b.start, b.end] if isinstance(b, CellRange) else [b]
            for i, j in corners:
                if not (0 <= i < nx and 0 <= j < ny):
                    raise FieldError(f"grid.blocked[{k}]",
                                     f"cell [{i}, {j}] is outside the {nx} x {ny} grid")
        if context.get("budget") is not None:
            self._check_budget(context["budget"])
        blocked = self.grid.blocked_cells()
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
        if self.frame == "map" and not context.get("map"):
            raise FieldError("frame", "map gives positions in the map's frame: it needs "
                             "a grid.map, or grid.origin (the grid's corner in that frame)"
                             if self.grid.origin is None else "map: validate the "
                             "scenario with validate_scenario, which moves its positions into "
                             "the grid's frame")
        frame = Positions((nx * c, ny * c), self.grid.origin if context.get("frame") == "map"
                          else None, bool(context.get("map")) or self.grid.origin is not None)
        # with frame: map, before the map says where the grid is: checked once it has
        later = self.frame == "map"
        starts = [("robots.start", self.robots.start)] + [
            (f"robots.team[{k}].start", r.start)
            for k, r in enumerate(self.robots.team) if r.start is not None]
        for where, p in starts:
            if not later and (why := frame.outside(p)):
                raise FieldError(where, why)
        if len(self.robots.team) > n_free:
            raise FieldError("robots.team", f"{len(self.robots.team)} robots for {n_free} "
                             + ("free " if blocked else "") + "cells")
        ids = {r.id for r in self.robots.team}
        check_events(self.events, sorted(ids), (lambda p: None) if later else frame.outside)
        if blocked and not context.get("map"):  # the starts robots use: their own, else
            # robots.start; joiners' too
            used = [w for w in starts[1:]]
            if any(r.start is None for r in self.robots.team):
                used.insert(0, starts[0])
            used += [(f"events[{k}].start", e.start) for k, e in enumerate(self.events)
                     if e.start is not None]
            _check_map(Grid(nx, ny, c, blocked), used, frame)
        for k, b in enumerate(self.comm.blackouts):
            for robot_id in [b.robot] if b.robot is not None else list(b.link or ()):
                if robot_id not in ids:
                    raise FieldError(f"comm.blackouts[{k}]", f"no robot with id {robot_id}")
        return self

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        """Without ``frame``: a validated scenario's positions are in the grid's frame."""
        data = handler(self)
        data.pop("frame", None)
        return data

    def _check_budget(self, budget: Budget) -> None:
        """Refuse a run whose estimate (:mod:`~mdcpp_sim.scenario.budget`) is over
        ``budget``, before its grid, targets or paths are built."""
        targets = target_count(self)
        if targets > self.grid.nx * self.grid.ny:
            return  # refused below, with its field
        why = refusal(estimate(self), budget)
        if why is not None:
            raise FieldError("(run budget)", f"{self.grid.nx} x {self.grid.ny} cells, "
                             f"{len(self.robots.team)} robots, {targets} targets, algorithm "
                             f"{self.algorithm.name}: {why}")

    @property
    def map_file(self) -> str | None:
        """The ``grid.map`` file whose cells ``grid.blocked`` holds, as the scenario named it,
        when it was validated from one (:func:`~mdcpp_sim.scenario.validate_scenario`); None
        for any other grid, one with a ``grid.origin`` of its own too."""
        return self._map_file

    def grid_model(self) -> Grid:
        """The grid the run is on, with its blocked cells."""
        g = self.grid
        return Grid(g.nx, g.ny, g.cell, g.blocked_cells())

    def to_dict(self, *, as_given: bool = False) -> dict[str, Any]:
        """The resolved scenario as plain data. ``as_given``: with the algorithm section as it
        was given, its scenario-dependent defaults (``auto``) not yet chosen: the data to
        change (an override, a seed) and validate again, so that they are chosen for the
        changed scenario."""
        data = self.model_dump(mode="json", by_alias=True)
        if as_given and self._given_algorithm is not None:
            data["algorithm"] = self._given_algorithm.model_dump(mode="json", by_alias=True)
        return data

    def meaning(self) -> dict[str, Any]:
        """What determines a run's result: the resolved scenario without ``comm.zenoh``, which
        only says how the bus is deployed (as written into ``result.json``)."""
        data = self.to_dict()
        del data["comm"]["zenoh"]
        return data



@dataclass(frozen=True)
class Positions:
    """How a scenario's errors give a position: as the file gave it, in its frame."""

    size: tuple[float, float]  # E0's width and height, metres
    origin: tuple[float, float] | None  # positions read in the map's frame: the grid's corner
    # there (a position given is the grid's plus it); None: read in the grid's
    named: bool  # the scenario has a map frame: say which frame a position was read in

    def point(self, p: tuple[float, float]) -> str:
        """``p`` (in the grid's frame) as the file gave it, and in which frame."""
        if self.origin is None:
            return f"({p[0]}, {p[1]})" + (" in the grid's frame (frame: grid)" if self.named
                                          else "")
        x, y = (round(a + o, 9) for a, o in zip(p, self.origin, strict=True))
        return f"({x}, {y}) in the map's frame (frame: map)"

    def outside(self, p: tuple[float, float]) -> str | None:
        """Why ``p`` (in the grid's frame) is not in E0, or None."""
        (x, y), (w, h) = p, self.size
        if math.isfinite(x) and math.isfinite(y) and 0 <= x <= w and 0 <= y <= h:
            return None
        if self.origin is None:
            return f"{self.point(p)} is outside E0 [0, {w}] x [0, {h}]"
        ox, oy = self.origin
        return (f"{self.point(p)} is outside the grid, [{ox:g}, {ox + w:g}] x "
                f"[{oy:g}, {oy + h:g}] in that frame")


def _check_map(grid: Grid, starts: list[tuple[str, tuple[float, float]]],
               frame: Positions) -> None:
    """A start inside an obstacle, and free cells no robot can reach from its start (an
    enclosed pocket), are errors: such a run could never complete. ``frame`` says the
    positions as the file gave them."""
    from scipy.sparse.csgraph import connected_components  # only a map needs scipy

    from mdcpp_sim.api.paths import PathMap

    for where, p in starts:
        if not grid.free_point(p):
            raise FieldError(where, f"{frame.point(p)} is inside a blocked cell")
    pm = PathMap(grid)
    _, labels = connected_components(pm.graph, directed=False)
    where, p = starts[0]
    home = int(labels[pm.index(grid.touching(p)[0])])
    stuck = [c for c in grid.cells() if int(labels[pm.index(c)]) != home]
    if stuck:
        i, j = stuck[0]
        raise FieldError("grid.blocked", f"{len(stuck)} free cell{'s' * (len(stuck) > 1)} "
                         f"cannot be reached from "
                         f"{where} {frame.point(p)} (enclosed by blocked cells), e.g. [{i}, {j}]; "
                         "block them too or open a way in")
