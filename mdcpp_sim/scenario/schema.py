"""Scenario files: loading, ``--set`` overrides and validation.

A scenario is a YAML mapping (see ``docs/scenario.md``). :func:`load_scenario` reads it, applies
dotted overrides, and validates every field; a user's mistake becomes a :class:`ScenarioError`
whose message names the file and the field path, e.g.
``scenarios/x.yaml: robots.team[2].v_det: must be > 0``.
"""

from __future__ import annotations

import copy
import difflib
import math
import re
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

ALGORITHMS = ("sweeping", "mdcpp")


class ScenarioError(Exception):
    """A scenario that cannot be used, with a message meant for the user."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


PosFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Prob = Annotated[float, Field(ge=0, le=1)]


# --- grid, targets, robots -------------------------------------------------------------------


class GridConfig(_Strict):
    nx: Annotated[int, Field(ge=1, le=10_000)]
    ny: Annotated[int, Field(ge=1, le=10_000)]
    cell: PosFloat


class RandomTargets(_Strict):
    count: Annotated[int, Field(ge=0)]
    layout: Literal["uniform", "clustered"] = "uniform"
    clusters: Annotated[int, Field(ge=1)] = 3  # clustered: number of cluster centres
    spread: PosFloat = 2.0  # clustered: standard deviation around a centre, in cells


class TargetsConfig(_Strict):
    cells: list[tuple[int, int]] | None = None
    random: RandomTargets | None = None

    @model_validator(mode="after")
    def _one_source(self) -> TargetsConfig:
        if (self.cells is None) == (self.random is None):
            raise ValueError("give exactly one of 'cells' or 'random'")
        return self


class RobotConfig(_Strict):
    id: Annotated[int, Field(ge=1)]
    alpha: PosFloat = 1.0
    v_max: PosFloat
    v_det: PosFloat
    v_int: PosFloat


class RobotsConfig(_Strict):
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


class ConstantLatency(_Strict):
    model: Literal["constant"]
    value: PosFloat


class UniformLatency(_Strict):
    model: Literal["uniform"]
    low: PosFloat
    high: PosFloat

    @model_validator(mode="after")
    def _ordered(self) -> UniformLatency:
        if self.high < self.low:
            raise ValueError("'high' must be >= 'low'")
        return self


class ExponentialLatency(_Strict):
    """``min`` plus an exponential delay of mean ``mean`` (so the mean latency is min + mean)."""

    model: Literal["exponential"]
    min: PosFloat
    mean: PosFloat


Latency = Annotated[
    ConstantLatency | UniformLatency | ExponentialLatency, Field(discriminator="model")
]


class NoLoss(_Strict):
    model: Literal["none"]


class BernoulliLoss(_Strict):
    model: Literal["bernoulli"]
    p: Prob


class GilbertElliottLoss(_Strict):
    """Two-state bursty loss per directed link: good -> bad w.p. ``p_gb`` per message, bad -> good
    w.p. ``p_bg``; a message is lost w.p. ``loss_good`` / ``loss_bad`` in that state."""

    model: Literal["gilbert_elliott"]
    p_gb: Prob
    p_bg: Annotated[float, Field(gt=0, le=1)]
    loss_good: Prob = 0.0
    loss_bad: Prob = 1.0


Loss = Annotated[NoLoss | BernoulliLoss | GilbertElliottLoss, Field(discriminator="model")]


class Blackout(_Strict):
    """A robot (all it sends and receives) or a link (both directions) silent over [from, to]."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)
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


class ZenohConfig(_Strict):
    """How the run's zenoh session is opened. The default is an embedded peer on loopback."""

    mode: Literal["peer", "client"] = "peer"
    listen: list[str] = Field(default_factory=lambda: ["tcp/127.0.0.1:0"])
    connect: list[str] = Field(default_factory=list)
    multicast_scouting: bool = False
    config_file: str | None = None  # a zenoh JSON5 file, applied before the keys above
    lease_ms: Annotated[int, Field(ge=100)] | None = None  # link lease: how fast a frozen
    # peer is noticed (zenoh's default: 10000 ms)


class CommConfig(_Strict):
    range: float | Literal["unlimited"] = "unlimited"
    latency: Latency = ConstantLatency(model="constant", value=0.05)
    loss: Loss = NoLoss(model="none")
    blackouts: list[Blackout] = Field(default_factory=list)
    zenoh: ZenohConfig = ZenohConfig()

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


class AlgorithmConfig(_Strict):
    name: Literal["sweeping", "mdcpp"]
    n0: Annotated[int, Field(ge=1)] = 2
    control: Literal["event", "periodic"] = "event"  # decide at every event, or at ticks
    control_hz: PosFloat | None = Field(default=None, validate_default=True)  # periodic only
    tour: Literal["nearest_neighbour", "two_opt"] = "nearest_neighbour"
    reserve: Annotated[int, Field(ge=0)] = 1  # path cells kept out of a round beyond the leg's
    give_up_s: PosFloat = 120.0  # how long a leader repeats a verdict not yet confirmed
    prepare_tries: Annotated[int, Field(ge=0)] = 6  # repeats of prepare before a leader aborts
    backoff_max_s: PosFloat = 10.0  # longest wait before retrying a round
    idle: Literal["wait", "seek"] = "wait"  # a robot with no cells and nobody in reach
    seek_hop_m: PosFloat = 20.0  # idle: seek moves this far at a time towards the next goal
    rho_scale: NonNegFloat = 1.0  # Lloyd's power weights: rho_k = rho_scale * alpha_k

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


class LimitsConfig(_Strict):
    max_time_s: PosFloat = 1.0e6  # a run still going at this simulated time stops, incomplete
    handover_bound_s: PosFloat = 30.0  # longest a cell may be in hand-over before it is a violation


class Scenario(_Strict):
    name: Annotated[str, Field(min_length=1)]
    seed: Annotated[int, Field(ge=0)] = 0
    grid: GridConfig
    targets: TargetsConfig
    robots: RobotsConfig
    comm: CommConfig = CommConfig()
    algorithm: AlgorithmConfig
    limits: LimitsConfig = LimitsConfig()

    @model_validator(mode="after")
    def _cross_checks(self) -> Scenario:
        nx, ny, c = self.grid.nx, self.grid.ny, self.grid.cell
        if self.targets.cells is not None:
            seen: set[tuple[int, int]] = set()
            for k, (i, j) in enumerate(self.targets.cells):
                if not (0 <= i < nx and 0 <= j < ny):
                    raise _FieldError(
                        f"targets.cells[{k}]",
                        f"cell [{i}, {j}] is outside the {nx} x {ny} grid",
                    )
                if (i, j) in seen:
                    raise _FieldError(f"targets.cells[{k}]", f"cell [{i}, {j}] is listed twice")
                seen.add((i, j))
        elif self.targets.random is not None and self.targets.random.count > nx * ny:
            raise _FieldError(
                "targets.random.count", f"{self.targets.random.count} > {nx * ny} cells in the grid"
            )
        x, y = self.robots.start
        if not (0 <= x <= nx * c and 0 <= y <= ny * c):
            raise _FieldError(
                "robots.start", f"({x}, {y}) is outside E0 [0, {nx * c}] x [0, {ny * c}]"
            )
        if len(self.robots.team) > nx * ny:
            raise _FieldError("robots.team", f"{len(self.robots.team)} robots for {nx * ny} cells")
        ids = {r.id for r in self.robots.team}
        for k, b in enumerate(self.comm.blackouts):
            for rid in [b.robot] if b.robot is not None else list(b.link or ()):
                if rid not in ids:
                    raise _FieldError(f"comm.blackouts[{k}]", f"no robot with id {rid}")
        return self

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as plain data."""
        return self.model_dump(mode="json", by_alias=True)

    def meaning(self) -> dict[str, Any]:
        """What determines a run's result: the resolved scenario without ``comm.zenoh``, which
        only says how the bus is deployed (as written into ``result.json``)."""
        data = self.to_dict()
        del data["comm"]["zenoh"]
        return data


class _FieldError(ValueError):
    """A cross-field problem that belongs to one field path."""

    def __init__(self, path: str, msg: str) -> None:
        super().__init__(msg)
        self.path = path
        self.msg = msg


# --- loading ---------------------------------------------------------------------------------

_INDEX = re.compile(r"^(.*)\[(\d+)\]$")


def parse_override(text: str) -> tuple[list[str | int], Any]:
    """Parse ``dotted.key=value`` (value in YAML) into a key path and a value.

    List elements are addressed as ``robots.team[2].v_det`` or ``robots.team.2.v_det``.
    """
    if "=" not in text:
        raise ScenarioError(f"--set {text!r}: expected KEY=VALUE, e.g. comm.range=80")
    key, raw = text.split("=", 1)
    path: list[str | int] = []
    for part in key.strip().split("."):
        indices: list[int] = []
        while (m := _INDEX.match(part)) is not None:
            part, idx = m.group(1), int(m.group(2))
            indices.insert(0, idx)
        if part:
            path.append(int(part) if part.isdigit() else part)
        path.extend(indices)
    if not path:
        raise ScenarioError(f"--set {text!r}: empty key")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError as e:
        raise ScenarioError(f"--set {text!r}: value is not valid YAML ({e})") from None
    return path, value


def apply_override(data: dict[str, Any], path: list[str | int], value: Any) -> None:
    """Set ``data[path] = value`` in place, creating mappings on the way."""
    node: Any = data
    for depth, key in enumerate(path[:-1]):
        nxt = path[depth + 1]
        if isinstance(key, int):
            if not isinstance(node, list) or key >= len(node):
                raise ScenarioError(
                    f"--set {_fmt_path(path)}: no element {_fmt_path(path[: depth + 1])}"
                )
            node = node[key]
        else:
            if not isinstance(node, dict):
                raise ScenarioError(
                    f"--set {_fmt_path(path)}: {_fmt_path(path[:depth])} is not a mapping"
                )
            if key not in node or node[key] is None:
                node[key] = [] if isinstance(nxt, int) else {}
            node = node[key]
    last = path[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            raise ScenarioError(f"--set {_fmt_path(path)}: no element {_fmt_path(path)}")
        node[last] = value
    else:
        if not isinstance(node, dict):
            raise ScenarioError(f"--set {_fmt_path(path)}: parent is not a mapping")
        node[last] = value


def _fmt_path(path: list[str | int] | tuple[Any, ...]) -> str:
    out = ""
    for p in path:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += ("." if out else "") + str(p)
    return out or "(top level)"


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping from ``path``, as a :class:`ScenarioError` on any problem."""
    p = Path(path)
    if not p.exists():
        raise ScenarioError(f"{path}: no such file")
    if not p.is_file():
        raise ScenarioError(f"{path}: not a file")
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except yaml.YAMLError as e:
        where = ""
        mark = getattr(e, "problem_mark", None)
        if mark is not None:
            where = f" (line {mark.line + 1}, column {mark.column + 1})"
        problem = getattr(e, "problem", None) or str(e)
        raise ScenarioError(f"{path}: YAML syntax error{where}: {problem}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"{path}: cannot read: {e}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ScenarioError(f"{path}: a scenario must be a YAML mapping, not {type(data).__name__}")
    return data


def validate_scenario(data: dict[str, Any], source: str = "<scenario>") -> Scenario:
    """Validate plain data as a :class:`Scenario`; errors name ``source`` and the field path."""
    try:
        return Scenario.model_validate(data)
    except ValidationError as e:
        raise ScenarioError(_format_errors(e, data, source)) from None
    except _FieldError as e:  # raised directly when pydantic does not wrap it
        raise ScenarioError(f"{source}: {e.path}: {e.msg}") from None


def load_scenario(
    path: str | Path, overrides: list[str] | None = None, seed: int | None = None
) -> Scenario:
    """Read, override and validate a scenario file."""
    data = read_yaml(path)
    data = copy.deepcopy(data)
    for text in overrides or []:
        key_path, value = parse_override(text)
        apply_override(data, key_path, value)
    if seed is not None:
        data["seed"] = seed
    return validate_scenario(data, str(path))


# --- error messages --------------------------------------------------------------------------

_TAG_KEYS = ("model",)


def _clean_loc(loc: tuple[Any, ...], data: Any) -> list[str | int]:
    """Drop the discriminator tags and type names pydantic puts into union error locations."""
    out: list[str | int] = []
    node = data
    for part in loc:
        if isinstance(node, dict) and isinstance(part, str) and part not in node:
            tagged = any(node.get(k) == part for k in _TAG_KEYS)
            if tagged or _looks_like_type_name(part):
                continue
        out.append(part)
        if isinstance(node, dict):
            node = node.get(part)
        elif isinstance(node, list) and isinstance(part, int) and part < len(node):
            node = node[part]
        else:
            node = None
    return out


def _looks_like_type_name(part: str) -> bool:
    return part in {
        "float",
        "int",
        "str",
        "literal['unlimited']",
        "tuple[int, int]",
    } or part.startswith(("literal[", "tuple[", "list[", "function-"))


def _fields_at(path: list[str | int]) -> list[str]:
    """Known keys of the model that sits at ``path`` (for "did you mean")."""
    model: Any = Scenario
    for part in path:
        if isinstance(part, int):
            continue
        field = getattr(model, "model_fields", {}).get(part)
        if field is None:
            return []
        ann = field.annotation
        model = _model_in(ann)
        if model is None:
            return []
    return list(getattr(model, "model_fields", {}).keys())


def _model_in(ann: Any) -> Any:
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    for arg in getattr(ann, "__args__", ()) or ():
        m = _model_in(arg)
        if m is not None:
            return m
    return None


def _message(err: dict[str, Any], path: list[str | int]) -> str:
    kind = err["type"]
    ctx = err.get("ctx") or {}
    if kind == "missing":
        return "required key is missing"
    if kind == "extra_forbidden":
        known = _fields_at(path[:-1])
        hint = difflib.get_close_matches(str(path[-1]), known, n=1)
        suggestion = f" (did you mean '{hint[0]}'?)" if hint else ""
        return f"unknown key{suggestion}"
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op = {
            "greater_than": ">",
            "greater_than_equal": ">=",
            "less_than": "<",
            "less_than_equal": "<=",
        }[kind]
        bound = next(iter(ctx.values()), "")
        return f"must be {op} {bound} (got {err.get('input')!r})"
    if kind == "literal_error":
        return f"must be one of {ctx.get('expected', '')} (got {err.get('input')!r})"
    if kind == "union_tag_invalid":
        return f"unknown model {ctx.get('tag')!r}; expected one of {ctx.get('expected_tags')}"
    if kind == "union_tag_not_found":
        return f"missing '{ctx.get('discriminator', 'model').strip(chr(39))}' key"
    if kind == "value_error":
        return str(ctx.get("error", err["msg"]))
    return err["msg"][0].lower() + err["msg"][1:]


def _format_errors(e: ValidationError, data: Any, source: str) -> str:
    lines = []
    seen: set[str] = set()
    for err in e.errors():
        path = _clean_loc(tuple(err["loc"]), data)
        exc = (err.get("ctx") or {}).get("error")
        if isinstance(exc, _FieldError):
            line = f"{source}: {exc.path}: {exc.msg}"
        else:
            line = f"{source}: {_fmt_path(path)}: {_message(err, path)}"
        if line not in seen:
            seen.add(line)
            lines.append(line)
    return "\n".join(lines)
