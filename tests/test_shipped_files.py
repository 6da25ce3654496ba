"""Every scenario and study file the project ships is valid, and the studies plan what they say."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from mdcpp_sim.scenario import load_scenario
from mdcpp_sim.studies.plan import make_plan
from mdcpp_sim.studies.spec import load_study

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
FILES = sorted(SCENARIOS.glob("*.yaml"))


def is_study(path: Path) -> bool:
    return "arms" in (yaml.safe_load(path.read_text()) or {})


def differences(given: object, got: object, where: str = "") -> list[str]:
    """Where ``got`` does not hold what ``given`` sets (keys ``given`` leaves out are defaults)."""
    if isinstance(given, dict):
        if not isinstance(got, dict):
            return [f"{where}: {given!r} became {got!r}"]
        return [d for k, v in given.items()
                for d in (differences(v, got[k], f"{where}.{k}") if k in got
                          else [f"{where}.{k}: dropped"])]
    if isinstance(given, list):
        if not isinstance(got, list | tuple) or len(got) != len(given):
            return [f"{where}: {given!r} became {got!r}"]
        return [d for i, (a, b) in enumerate(zip(given, got, strict=True))
                for d in differences(a, b, f"{where}[{i}]")]
    return [] if given == got else [f"{where}: {given!r} became {got!r}"]


@pytest.mark.parametrize("path", [p for p in FILES if not is_study(p)], ids=lambda p: p.name)
def test_scenario_files_validate(path):
    sc = load_scenario(path)
    # every value the file sets is the scenario's value, and the scenario's plain form
    # validates back to the same scenario; a map file is read into grid.blocked (docs/scenario.md)
    # and positions in the map's frame are in the grid's, the map's corner in grid.origin
    given = yaml.safe_load(path.read_text())
    if given["grid"].pop("map", None) is not None:
        assert sc.to_dict()["grid"]["blocked"] and "map" not in sc.to_dict()["grid"]
        assert sc.grid.origin is not None
    if given.pop("frame", "grid") == "map":
        ox, oy = sc.grid.origin
        for robot in [given["robots"], *given["robots"]["team"]]:
            if "start" in robot:
                robot["start"] = [robot["start"][0] - ox, robot["start"][1] - oy]
    assert differences(given, sc.to_dict()) == []
    assert type(sc).model_validate(sc.to_dict()).to_dict() == sc.to_dict()


@pytest.mark.parametrize("path", [p for p in FILES if is_study(p)], ids=lambda p: p.name)
def test_study_files_validate_and_plan(path):
    study = load_study(path)
    spec = study.spec
    plan = make_plan(study, spec.trials)
    per_trial = sum(len(spec.sweep.values) if spec.sweep and a.sweep else 1 for a in spec.arms)
    assert len(plan) == per_trial * spec.trials
    assert len({(t.arm, t.sweep_value, t.trial) for t in plan}) == len(plan)


def test_fig4_studies_have_the_papers_arms():
    for name in ("paper_fig4.yaml", "paper_fig4_seek.yaml", "paper_fig4_rendezvous.yaml"):
        spec = load_study(SCENARIOS / name).spec
        ablation = ["Static"] if name == "paper_fig4.yaml" else []  # the static plugin's arm
        assert [a.label for a in spec.arms] == ["Sweeping", *ablation, "MDCPP80", "MDCPP100",
                                                 "MDCPP120", "MDCPP150", "MDCPP"]
        assert spec.trials == 100 and spec.baseline == "Sweeping"
