"""Reading scenario files: YAML, then overrides, then validation.

:func:`load_scenario` reads a file, applies dotted overrides and validates every field; a user's
mistake becomes a :class:`~mdcpp_sim.errors.ScenarioError` whose message names the file and the
field path, e.g. ``scenarios/x.yaml: robots.team[2].v_det: must be > 0``.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from mdcpp_sim.errors import ScenarioError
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
                      budget: Budget | None = DEFAULT_BUDGET) -> Scenario:
    """Validate plain data as a :class:`Scenario`; errors name ``source`` and the field path.

    A run over ``budget`` (:mod:`~mdcpp_sim.scenario.budget`; None: no budget) is refused
    before anything of its size is built. With a ``grid.map``, the whole scenario is checked
    first without it (but for the reach of the free cells) and against the budget, then the
    map is read, relative to ``source``'s folder, into ``grid.blocked``
    (:func:`~mdcpp_sim.scenario.maps.resolve_map`), then the scenario with its cells is checked
    again."""
    grid = data.get("grid") if isinstance(data, dict) else None
    if not (isinstance(grid, dict) and "map" in grid):
        return validate(Scenario, data, source, context={"budget": budget})
    check_numbers(data, source)  # with their whole field path, before the map's own checks
    cfg = map_config(grid["map"], source)
    bare = {**data, "grid": {k: v for k, v in grid.items() if k != "map"}}
    first = validate(Scenario, bare, source, context={"budget": budget, "map": True})
    resolved = resolve_map(bare, first, cfg, source, budget)
    try:
        return validate(Scenario, resolved, source)
    except ScenarioError as e:
        raise ScenarioError(f"{e} (grid.blocked holds the cells of grid.map.file {cfg.file})"
                            ) from None


def load_scenario(
    path: str | Path, overrides: list[str] | None = None, seed: int | None = None,
    algorithm: str | None = None, budget: Budget | None = DEFAULT_BUDGET,
) -> Scenario:
    """Read, override and validate a scenario file (against ``budget``, as
    :func:`validate_scenario` does); ``algorithm`` runs another algorithm than the file's
    (:func:`~mdcpp_sim.scenario.overrides.switch_algorithm`), before the overrides."""
    data = copy.deepcopy(read_yaml(path))
    refuse_other_kind(data, path, "scenario")
    return scenario_with(data, str(path), overrides or (), seed=seed, algorithm=algorithm,
                         budget=budget)


def scenario_with(data: dict[str, Any], source: str, overrides: Sequence[str] = (), *,
                  seed: int | None = None, algorithm: str | None = None,
                  budget: Budget | None = DEFAULT_BUDGET) -> Scenario:
    """``data`` (changed in place) with ``algorithm``, then ``overrides``, then ``seed``
    applied, validated as :func:`validate_scenario` does; a problem in a field an override
    set names that ``--set``, not ``source`` (:func:`blame_overrides`)."""
    if algorithm is not None:
        switch_algorithm(data, algorithm)
    applied = apply_overrides(data, overrides)
    if seed is not None:
        data["seed"] = seed
    try:
        return validate_scenario(data, source, budget)
    except ScenarioError as e:
        raise blame_overrides(e, applied) from None
