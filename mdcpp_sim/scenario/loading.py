"""Reading scenario files: YAML, then overrides, then validation.

:func:`load_scenario` reads a file, applies dotted overrides and validates every field; a user's
mistake becomes a :class:`~mdcpp_sim.errors.ScenarioError` whose message names the file and the
field path, e.g. ``scenarios/x.yaml: robots.team[2].v_det: must be > 0``.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import yaml
from pydantic import TypeAdapter, ValidationError

from mdcpp_sim.api.grid import is_point
from mdcpp_sim.errors import Problem, ScenarioError
from mdcpp_sim.scenario.budget import DEFAULT_BUDGET, Budget
from mdcpp_sim.scenario.maps import map_config, resolve_map
from mdcpp_sim.scenario.overrides import apply_overrides, blame_overrides, switch_algorithm
from mdcpp_sim.scenario.schema import Scenario
from mdcpp_sim.scenario.validation import check_numbers, load_yaml, validate, yaml_problem


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping from ``path``, as a :class:`ScenarioError` on any problem."""
    p = Path(path)
    if not p.exists():
        raise ScenarioError(f"{path}: no such file")
    if not p.is_file():
        raise ScenarioError(f"{path}: not a file")
    try:
        data = load_yaml(p.read_text(encoding="utf-8"))
    except yaml.YAMLError as e:
        problem, where = yaml_problem(e)
        raise ScenarioError(f"{path}: YAML syntax error{where}: {problem}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"{path}: cannot read: {e}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ScenarioError(f"{path}: a scenario must be a YAML mapping, not {type(data).__name__}")
    return data


STUDY_KEYS = ("base", "arms")
"""Keys a study file has and a scenario never does."""
SCENARIO_KEYS = ("grid", "robots")
"""Keys a scenario has and a study file never does."""


def refuse_other_kind(data: dict[str, Any], path: str | Path, want: str) -> None:
    """A :class:`ScenarioError` saying which command takes ``path`` when its ``data`` is a study
    file and ``want`` is ``"scenario"``, or a scenario and ``want`` is ``"study"`` (instead of
    a line for every key of the other kind)."""
    mine, theirs, command = ((SCENARIO_KEYS, STUDY_KEYS, "mdcpp study") if want == "scenario"
                             else (STUDY_KEYS, SCENARIO_KEYS, "mdcpp run"))
    if all(k in data for k in theirs) and not any(k in data for k in mine):
        other = "study" if want == "scenario" else "scenario"
        raise ScenarioError(f"{path}: this is a {other} file (it has {' and '.join(theirs)}), "
                            f"not a {want}: {command} takes it")


def validate_scenario(data: dict[str, Any], source: str = "<scenario>",
                      budget: Budget | None = DEFAULT_BUDGET,
                      say: Callable[[str], None] | None = None) -> Scenario:
    """Validate plain data as a :class:`Scenario`; errors name ``source`` and the field path.

    A run over ``budget`` (:mod:`~mdcpp_sim.scenario.budget`; None: no budget) is refused
    before anything of its size is built. With a ``grid.map``, the whole scenario is checked
    first without it (but for the reach of the free cells, and for positions in the map's
    frame) and against the budget, then the map is read, relative to ``source``'s folder, into
    ``grid.blocked`` and ``grid.origin`` (:func:`~mdcpp_sim.scenario.maps.resolve_map`; ``say``
    is told what it found that the user should know), then the scenario with its cells is
    checked again. With ``frame: map``, every position is moved into the grid's frame before
    that last check (:func:`in_grid_frame`)."""
    grid = data.get("grid") if isinstance(data, dict) else None
    if not (isinstance(grid, dict) and "map" in grid):
        data, frame = in_grid_frame(data)
        return validate(Scenario, data, source, context={"budget": budget, "frame": frame})
    check_numbers(data, source)  # with their whole field path, before the map's own checks
    cfg = map_config(grid["map"], source)
    if "origin" in grid:
        raise ScenarioError.of([Problem(source, "grid.origin", "with a grid.map, the grid's "
                                        "corner in the map's frame is grid.map.origin (by "
                                        "default the map's own origin)")])
    bare = {**data, "grid": {k: v for k, v in grid.items() if k != "map"}}
    first = validate(Scenario, bare, source, context={"budget": budget, "map": True})
    resolved, frame = in_grid_frame(resolve_map(bare, first, cfg, source, budget, say))
    try:
        return validate(Scenario, resolved, source,
                        context={"frame": frame, "map_file": cfg.file})
    except ScenarioError as e:
        note = f" (grid.blocked holds the cells of grid.map.file {cfg.file})"
        raise ScenarioError.of([Problem(p.source, p.path, p.what + note) for p in e.problems]
                               ) from None


def in_grid_frame(data: Any) -> tuple[Any, str]:
    """``data`` with its positions in the grid's frame, and the frame they were read in.

    With ``frame: map`` and a ``grid.origin`` (the grid's corner in the map's frame), every
    position a scenario gives (``robots.start`` if given, ``robots.team[k].start``,
    ``events[k].start``) is moved by minus the corner and ``frame`` becomes ``grid``
    (docs/scenario.md, "The map's frame"). Anything else is left as it is, for the schema to
    judge (a position that is not two numbers, ``frame: map`` without a corner)."""
    if not isinstance(data, dict) or data.get("frame") != "map":
        return data, "grid"
    grid, robots = data.get("grid"), data.get("robots")
    origin = as_point(grid.get("origin") if isinstance(grid, dict) else None)
    if origin is None:
        return data, "map"

    def moved(p: Any) -> Any:
        q = as_point(p)
        return p if q is None else [q[0] - origin[0], q[1] - origin[1]]

    def with_start(item: Any) -> Any:
        if isinstance(item, dict) and "start" in item:
            return {**item, "start": moved(item["start"])}
        return item

    out = {**data, "frame": "grid"}
    if isinstance(robots, dict):
        out["robots"] = dict(with_start(robots))  # a copy: the caller's team stays as given
        if isinstance(robots.get("team"), list):
            out["robots"]["team"] = [with_start(r) for r in robots["team"]]
    if isinstance(data.get("events"), list):
        out["events"] = [with_start(e) for e in data["events"]]
    return out, "map"


_POINT = TypeAdapter(tuple[float, float])


def as_point(p: Any) -> tuple[float, float] | None:
    """``p`` as the schema reads a point (numbers, or text that is one, as for every number
    field), or None if the schema would refuse it (a boolean, not two finite numbers): so a
    position written ``["1", "1"]`` is moved into the grid's frame like ``[1, 1]``."""
    if isinstance(p, list | tuple) and any(isinstance(v, bool) for v in p):
        return None
    try:
        q = _POINT.validate_python(p)
    except ValidationError:
        return None
    return q if is_point(q) else None


def load_scenario(
    path: str | Path, overrides: list[str] | None = None, seed: int | None = None,
    algorithm: str | None = None, budget: Budget | None = DEFAULT_BUDGET,
    say: Callable[[str], None] | None = None,
) -> Scenario:
    """Read, override and validate a scenario file (against ``budget``, telling ``say`` what
    its map holds that the user should know, as :func:`validate_scenario` does);
    ``algorithm`` runs another algorithm than the file's
    (:func:`~mdcpp_sim.scenario.overrides.switch_algorithm`), before the overrides."""
    data = copy.deepcopy(read_yaml(path))
    refuse_other_kind(data, path, "scenario")
    return scenario_with(data, str(path), overrides or (), seed=seed, algorithm=algorithm,
                         budget=budget, say=say)


def scenario_with(data: dict[str, Any], source: str, overrides: Sequence[str] = (), *,
                  seed: int | None = None, algorithm: str | None = None,
                  budget: Budget | None = DEFAULT_BUDGET,
                  say: Callable[[str], None] | None = None) -> Scenario:
    """``data`` (changed in place) with ``algorithm``, then ``overrides``, then ``seed``
    applied, validated as :func:`validate_scenario` does; a problem in a field an override
    set names that ``--set``, not ``source`` (:func:`blame_overrides`), and one in the seed
    given names that ``--seed``."""
    if algorithm is not None:
        switch_algorithm(data, algorithm)
    applied = apply_overrides(data, overrides)
    if seed is not None:
        data["seed"] = seed
    try:
        return validate_scenario(data, source, budget, say)
    except ScenarioError as e:
        e = blame_overrides(e, applied)
        if seed is None:
            raise e from None
        raise ScenarioError.of([Problem(f"--seed {seed}", p.path, p.what) if p.path == "seed"
                                else p for p in e.problems]) from None
