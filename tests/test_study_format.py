"""Study files: bad ones exit 2 naming the file and the field; the plan and its seeds (CRN)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from conftest import scenario_dict

from mdcpp_sim.cli import main
from mdcpp_sim.studies.plan import make_plan, trial_seed
from mdcpp_sim.studies.spec import load_study


def write_study(tmp_path: Path, study: dict | str, base: dict | None = None) -> Path:
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base or scenario_dict()), encoding="utf-8")
    p = tmp_path / "study.yaml"
    p.write_text(study if isinstance(study, str) else yaml.safe_dump(study), encoding="utf-8")
    return p


def good(**changes) -> dict:
    s = {"name": "t", "base": "base.yaml", "seed": 3, "trials": 2, "baseline": "Sweeping",
         "arms": [{"label": "Sweeping", "algorithm": "sweeping"},
                  {"label": "MDCPP", "algorithm": "mdcpp", "set": ["comm.range=50"]}]}
    s.update(changes)
    return s


BAD = {
    "missing trials": ({k: v for k, v in good().items() if k != "trials"},
                       "trials: required key is missing"),
    "typo at top": (good(trails=3), "trails: unknown key (did you mean 'trials'?)"),
    "typo in arm": (good(arms=[{"label": "A", "algorithm": "sweeping", "sett": []}]),
                    "arms[0].sett: unknown key (did you mean 'set'?)"),
    "bad algorithm": (good(arms=[{"label": "A", "algorithm": "swept"}], baseline=None),
                      "arms[0].algorithm: 'swept' is not an installed algorithm (did you mean "
                      "'sweeping'?); installed: mdcpp, static, sweeping"),
    "no arms": (good(arms=[], baseline=None), "arms: list should have at least 1 item"),
    "zero trials": (good(trials=0), "trials: must be >= 1 (got 0)"),
    "duplicate label": (good(arms=[{"label": "A", "algorithm": "sweeping"},
                                   {"label": "A", "algorithm": "mdcpp"}], baseline="A"),
                        "arms[1].label: 'A' is used by another arm"),
    "unknown baseline": (good(baseline="Sweep"),
                         "baseline: no arm labelled 'Sweep' (did you mean 'Sweeping'?)"),
    "bad name": (good(name="a b/c"), "name: use letters, digits"),
    "missing base": (good(base="nope.yaml"), "base: no scenario file"),
    "bad arm override": (
        good(arms=[{"label": "Sweeping", "algorithm": "sweeping"},
                   {"label": "M", "algorithm": "mdcpp", "set": ["comm.rang=80"]}]),
        "arms[1] (M): {dir}/base.yaml: comm.rang: unknown key (did you mean 'range'?)"),
    "bad sweep value": (
        good(sweep={"key": "comm.loss", "values": [{"model": "bernoulli", "p": 0.2},
                                                   {"model": "bernoulli", "p": 1.5}]}),
        "arms[0] (Sweeping) at sweep value {\"model\":\"bernoulli\",\"p\":1.5}: "
        "{dir}/base.yaml: comm.loss.p: must be <= 1.0 (got 1.5)"),
    "repeated sweep value": (good(sweep={"key": "comm.range", "values": [10, 20, 10]}),
                             "sweep.values[2]: 10 is listed twice"),
    "everyone opts out": (
        good(sweep={"key": "comm.range", "values": [10]},
             arms=[{"label": "Sweeping", "algorithm": "sweeping", "sweep": False}]),
        "arms: every arm opts out of the sweep"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_study_exits_2_naming_the_field(case, tmp_path, capsys):
    data, expected = BAD[case]
    path = write_study(tmp_path, data)
    code = main(["study", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2, err
    assert f"{path}: {expected.replace('{dir}', str(tmp_path))}" in err
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()  # nothing is written for a study that is not valid


def test_yaml_syntax_error_in_study(tmp_path, capsys):
    path = write_study(tmp_path, "name: t\narms: [\n")
    assert main(["study", str(path)]) == 2
    assert f"{path}: YAML syntax error (line" in capsys.readouterr().err


@pytest.mark.parametrize(("args", "expected"), [
    (["--trials", "0"], "--trials 0: must be >= 1"),
    (["--workers", "0"], "--workers 0: must be >= 1"),
    (["--executor", "dask"], "--executor dask needs --scheduler ADDRESS"),
    (["--scheduler", "tcp://127.0.0.1:1"], "--scheduler is only for --executor dask"),
])
def test_bad_command_line(args, expected, tmp_path, capsys):
    path = write_study(tmp_path, good())
    assert main(["study", str(path), "--out", str(tmp_path / "o"), *args]) == 2
    assert expected in capsys.readouterr().err


def test_dask_missing_is_a_clear_error(tmp_path, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # import fails as if absent
    path = write_study(tmp_path, good())
    code = main(["study", str(path), "--out", str(tmp_path / "o"), "--executor", "dask",
                 "--scheduler", "tcp://127.0.0.1:1"])
    assert code == 2
    assert "pip install 'mdcpp-sim[dask]'" in capsys.readouterr().err


def test_plan_seeds_depend_on_trial_not_arm(tmp_path):
    study = load_study(write_study(tmp_path, good(
        trials=5, sweep={"key": "comm.range", "values": [20, 40]},
        arms=[{"label": "Sweeping", "algorithm": "sweeping", "sweep": False},
              {"label": "MDCPP", "algorithm": "mdcpp"}])))
    plan = make_plan(study, 5)
    assert len(plan) == 5 * (1 + 2)
    assert len({t.key for t in plan}) == len(plan)
    for k in range(5):
        runs = [t for t in plan if t.trial == k]
        assert {t.seed for t in runs} == {trial_seed(3, k)}
        assert {t.scenario["seed"] for t in runs} == {trial_seed(3, k)}
        assert sorted((t.arm, t.sweep_value) for t in runs) == [
            ("MDCPP", "20"), ("MDCPP", "40"), ("Sweeping", "")]
        for t in runs:
            expected = {"Sweeping": "unlimited"}.get(t.arm, t.sweep_value and int(t.sweep_value))
            assert t.scenario["comm"]["range"] == expected
            assert t.scenario["algorithm"]["name"] == t.algorithm
    assert len({trial_seed(3, k) for k in range(1000)}) == 1000
    assert trial_seed(3, 0) != trial_seed(4, 0)
    # whole trials first: every run of trial 0 comes before any run of trial 1
    assert [t.trial for t in plan] == sorted(t.trial for t in plan)
