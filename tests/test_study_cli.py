"""``mdcpp study``'s own options (--set, --seed, --quiet, --force) and what every picture of a
study shares: the figure named for the study, each arm's colour, the change against the
baseline worded one way."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
import yaml
from conftest import scenario_dict
from PIL import Image

from mdcpp_sim.cli import main
from mdcpp_sim.output.comparison import arm_colours, change_text
from mdcpp_sim.output.report import study_report_data
from mdcpp_sim.studies.figures import write_study_figures
from mdcpp_sim.studies.plan import make_plan, trial_seed
from mdcpp_sim.studies.spec import load_study
from mdcpp_sim.studies.stats import markdown_table, summarise
from mdcpp_sim.studies.store import RUNS_SCHEMA, study_columns

ARMS = [{"label": "S", "algorithm": "sweeping"},
        {"label": "T", "algorithm": "sweeping", "set": ["robots.team[0].v_max=2.0"]}]


def write_study(folder: Path, **changes) -> Path:
    """A study of two sweeping arms on a 4 x 4 grid (study seed 3, one trial)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.yaml").write_text(yaml.safe_dump(scenario_dict()), encoding="utf-8")
    study = {"name": "tiny", "base": "base.yaml", "seed": 3, "trials": 1, "baseline": "S",
             "arms": ARMS, **changes}
    path = folder / "study.yaml"
    path.write_text(yaml.safe_dump(study), encoding="utf-8")
    return path


def run_cli(args: list[str], capsys) -> tuple[int, str, str]:
    code = main(args)
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err, err
    return code, out, err


# --- --set and --seed, checked before anything runs ------------------------------------------


@pytest.mark.parametrize(("override", "said"), [
    ("robots.team[0].v_max=3", "arms[1] (T) sets robots.team[0].v_max"),
    ("robots.team=[]", "arms[1] (T) sets robots.team[0].v_max"),  # holds what the arm sets
    ("algorithm.name=mdcpp", "every arm's algorithm sets algorithm.name"),
    ("algorithm={name: sweeping}", "every arm's algorithm sets algorithm.name"),
    ("comm.loss={model: none}", "the sweep varies comm.loss.p"),
])
def test_a_set_of_what_the_arms_or_the_sweep_vary_is_refused(override, said, tmp_path, capsys):
    path = write_study(tmp_path, arms=[{**ARMS[0], "sweep": False}, ARMS[1]],
                       set=["comm.loss={model: bernoulli, p: 0}"],  # may be overridden
                       sweep={"key": "comm.loss.p", "values": [0.0, 0.1]})
    out = tmp_path / "out"
    code, _, err = run_cli(["study", str(path), "--out", str(out), "--set", override], capsys)
    assert (code, err) == (2, f"mdcpp: error: --set {override}: {path}: {said}; a --set may "
                              f"not change what the arms or the sweep vary (edit the study "
                              f"file, or a copy of it)\n")
    assert not out.exists()


@pytest.mark.parametrize(("override", "said"), [
    ("comm.range=80m", "comm.range: must be a positive number of metres or 'unlimited' (got "
                       "'80m')"),
    ("comm.rang=80", "comm.rang: unknown key (did you mean 'range'?)"),
])
def test_a_bad_set_names_the_set_and_the_arm(override, said, tmp_path, capsys):
    path = write_study(tmp_path)
    code, _, err = run_cli(["study", str(path), "--out", str(tmp_path / "o"), "--set",
                            override], capsys)
    assert (code, err) == (2, f"mdcpp: error: {path}: arms[0] (S): --set {override}: {said}\n")


def test_a_set_of_the_seed_is_refused_pointing_to_seed(tmp_path, capsys):
    code, _, err = run_cli(["study", str(write_study(tmp_path)), "--set", "seed=5"], capsys)
    assert (code, err) == (2, "mdcpp: error: --set seed=5: a study's run seeds derive from the "
                              "study seed (each trial's): give --seed N to change it\n")


def test_a_set_of_an_algorithm_option_reaches_each_arm_s_algorithm(tmp_path, capsys):
    """The base runs sweeping; the arms run MDCPP: the option reaches them. An arm whose
    algorithm has no such option refuses it, naming the arm."""
    mdcpp = [{"label": "M", "algorithm": "mdcpp"},
             {"label": "N", "algorithm": "mdcpp", "set": ["comm.range=30"]}]
    plan = make_plan(load_study(write_study(tmp_path, arms=mdcpp, baseline="M"),
                                overrides=["algorithm.idle=seek"]), 1)
    assert [t.scenario["algorithm"]["idle"] for t in plan] == ["seek", "seek"]
    path = write_study(tmp_path, arms=[*ARMS, *mdcpp])
    code, _, err = run_cli(["study", str(path), "--set", "algorithm.idle=seek"], capsys)
    assert (code, err) == (2, f"mdcpp: error: {path}: arms[0] (S): --set algorithm.idle=seek: "
                              f"algorithm.idle: unknown key: not an option of sweeping "
                              f"(mdcpp algorithms sweeping lists its options; --algorithm "
                              f"sweeping runs it with its defaults)\n")


def test_a_negative_seed_is_refused(tmp_path, capsys):
    code, _, err = run_cli(["study", str(write_study(tmp_path)), "--seed", "-1"], capsys)
    assert (code, err) == (2, "mdcpp: error: --seed -1: seed: must be >= 0 (got -1)\n")


def test_set_and_seed_reach_every_run_after_the_file_s_set(tmp_path):
    path = write_study(tmp_path, set=["comm.range=50", "grid.nx=5"])
    plan = make_plan(load_study(path, overrides=["comm.range=30"], seed=5), 3)
    assert len(plan) == 6
    for task in plan:
        assert task.seed == trial_seed(5, task.trial) == task.scenario["seed"]
        assert task.scenario["comm"]["range"] == 30  # the command line's over the file's
        assert task.scenario["grid"]["nx"] == 5
    assert len({t.seed for t in plan}) == 3


def test_the_fingerprint_tells_seeds_and_sets_apart(tmp_path):
    path = write_study(tmp_path)
    print_of = {load_study(path, overrides=o, seed=s).fingerprint()
                for o, s in [((), None), ((), 3), ((), 4), (("comm.range=30",), None)]}
    assert len(print_of) == 3  # --seed 3 is the file's seed: the same study


# --- one colour per arm, one wording of the change -------------------------------------------


def test_an_arm_takes_its_algorithm_s_colour_and_further_arms_shades_of_it():
    rows = [{"arm": "Sweeping", "algorithm": "sweeping"}, {"arm": "M80", "algorithm": "mdcpp"},
            {"arm": "M", "algorithm": "mdcpp"}, {"arm": "M", "algorithm": "mdcpp"}]
    # MDCPP's plugin colour #1f77b4 = (31, 119, 180); the second MDCPP arm 35 % towards black:
    # (20.15, 77.35, 117) -> #144d75; sweeping's #7f7f7f
    assert arm_colours(["Sweeping", "M80", "M"], rows) == {
        "Sweeping": "#7f7f7f", "M80": "#1f77b4", "M": "#144d75"}
    assert arm_colours(["M", "Sweeping"], rows) == {"M": "#1f77b4", "Sweeping": "#7f7f7f"}


def test_the_change_is_signed_as_the_change_of_the_mean_time():
    red = {"reduction": 0.475, "ci95": [0.45, 0.5]}
    assert change_text(red) == "-47.5 % [-50.0, -45.0]"  # 47.5 % less time
    assert change_text(red, interval=False) == "-47.5 %"
    assert change_text({"reduction": -0.1, "ci95": None}) == "+10.0 %"
    assert change_text({"reduction": -0.0, "ci95": None}) == "+0.0 %"
    assert change_text(None) == "-"


def _rows(times: dict[str, list[float]]) -> list[dict[str, str]]:
    algorithm = {"B": "sweeping", "A1": "mdcpp", "A2": "mdcpp"}
    out = []
    for arm, ts in times.items():
        for k, t in enumerate(ts):
            r = dict.fromkeys(study_columns(["sweeping", "mdcpp"]), "0")
            r.update(schema_version=str(RUNS_SCHEMA), arm=arm, sweep_value="", trial=str(k),
                     seed=str(k), algorithm=algorithm[arm], completed="true", reason="",
                     coverage_time_s=repr(t), total_distance_m="100.0", fluid_bound_s="50.0",
                     blind_bound_s="60.0", error="", ratio_to_fluid_bound="",
                     ratio_to_blind_bound="", targets_sha="t", wall_s="0.1")
            out.append(r)
    return out


def test_the_figure_page_and_table_show_an_arm_and_its_change_alike(tmp_path):
    """Baseline B 100 and 120 s; A1 50 and 60 s: 50 % less time, paired differences 50 and
    60 over a baseline mean of 110."""
    rows = _rows({"B": [100.0, 120.0], "A1": [50.0, 60.0], "A2": [90.0, 100.0]})
    study = load_study(write_study(tmp_path, name="three", baseline="B", arms=[
        {"label": "B", "algorithm": "sweeping"}, {"label": "A1", "algorithm": "mdcpp"},
        {"label": "A2", "algorithm": "mdcpp"}]))
    summary = summarise(rows, study.layout(), "three", 2, seed=3, overrides=["grid.nx=4"])
    assert summary["groups"][1]["reduction_vs_baseline"]["reduction"] == 0.5
    table = markdown_table(summary)
    assert "| A1 | 2/2 | 55 +- 7 | -50.0 % [" in table
    assert table.endswith("\n\nStudy three: 2 trials per arm, study seed 3, --set grid.nx=4.\n")
    page = study_report_data(summary, rows, tmp_path)
    assert page["colours"] == {"B": "#7f7f7f", "A1": "#1f77b4", "A2": "#144d75"}
    a1 = next(line for line in table.splitlines() if line.startswith("| A1 |"))
    assert page["changes"][1] == a1.split(" | ")[3]  # the table's words, on the page
    assert page["caption"] == table.splitlines()[-1]
    (path,) = write_study_figures(tmp_path, summary, rows, study.layout())
    assert path == tmp_path / "three.png"
    # each bar is its arm's colour at alpha 0.45 over white: 0.45 * c + 0.55 * 255
    seen = {c for _, c in Image.open(path).convert("RGB").getcolors(1 << 20)}
    for colour in page["colours"].values():
        rgb = tuple(round(0.45 * int(colour[i:i + 2], 16) + 0.55 * 255) for i in (1, 3, 5))
        assert any(all(abs(a - b) <= 1 for a, b in zip(px, rgb, strict=True)) for px in seen), \
            colour


def test_an_edited_summary_gives_a_page_of_what_is_well_formed(tmp_path, capsys):
    """``mdcpp report STUDY_DIR`` trusts nothing in summary.json: an interval that is not
    numbers is left out, overrides that are not a list of strings are none, a group that is not
    a map is dropped, and the page's groups and their changes stay aligned."""
    rows = _rows({"B": [100.0, 120.0], "A1": [50.0, 60.0]})
    study = load_study(write_study(tmp_path, name="two", baseline="B", arms=[
        {"label": "B", "algorithm": "sweeping"}, {"label": "A1", "algorithm": "mdcpp"}]))
    summary = summarise(rows, study.layout(), "two", 2, seed=3, overrides=[])
    summary["groups"][1]["reduction_vs_baseline"]["ci95"] = ["a", "b"]
    summary["groups"].insert(0, "not a group")
    summary["overrides"] = 5
    (tmp_path / "summary.json").write_text(json.dumps(summary), encoding="utf-8")
    with (tmp_path / "runs.csv").open("w", encoding="utf-8", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    code, _, err = run_cli(["report", str(tmp_path)], capsys)
    assert (code, err) == (0, "")
    page = study_report_data(json.loads((tmp_path / "summary.json").read_text()), rows,
                             tmp_path)
    assert [g["arm"] for g in page["summary"]["groups"]] == ["B", "A1"]
    assert page["changes"] == ["-", "-50.0 %"]
    assert page["caption"] == "Study two: 2 trials per arm, study seed 3, no --set."
    assert change_text({"reduction": 10**400}) == "-"


# --- a real study: what it records, --quiet, resume and --force ------------------------------


def _read(out: Path, name: str) -> dict:
    return json.loads((out / name).read_text(encoding="utf-8"))


@pytest.mark.processes
def test_set_seed_quiet_then_force_starts_afresh(tmp_path, capsys):
    path = write_study(tmp_path)
    out = tmp_path / "out"
    args = ["study", str(path), "--out", str(out), "--workers", "1"]
    code, stdout, err = run_cli([*args, "--set", "comm.range=30", "--seed", "5", "--quiet"],
                                capsys)
    assert code == 0, err
    assert stdout == ""  # no table
    assert len(err.splitlines()) == 1 and err.startswith("mdcpp study tiny: 2 runs in ")
    assert _read(out, "study.json")["overrides"] == ["comm.range=30"]
    assert _read(out, "study.json")["definition"]["seed"] == 5
    assert (_read(out, "summary.json")["seed"], _read(out, "summary.json")["overrides"]) == (
        5, ["comm.range=30"])
    with (out / "runs.csv").open(encoding="utf-8", newline="") as f:
        assert {r["seed"] for r in csv.DictReader(f)} == {str(trial_seed(5, 0))}
    assert (out / "summary.md").read_text().endswith(", study seed 5, --set comm.range=30.\n")

    code, _, err = run_cli(args, capsys)  # another study: refused, nothing changes
    assert code == 2 and "differs in: overrides, seed" in err and "--force" in err
    (out / "notes.txt").write_text("mine\n", encoding="utf-8")
    (out / "runs.rejected.csv").write_text("line,problem,text\n", encoding="utf-8")
    code, _, err = run_cli([*args, "--force", "--quiet"], capsys)
    assert code == 0, err
    assert (out / "notes.txt").read_text() == "mine\n"  # not a study's: kept
    assert not (out / "runs.rejected.csv").exists()  # the old study's: removed
    assert _read(out, "study.json")["overrides"] == []
    with (out / "runs.csv").open(encoding="utf-8", newline="") as f:
        assert {r["seed"] for r in csv.DictReader(f)} == {str(trial_seed(3, 0))}
    code, _, err = run_cli(args, capsys)  # the same study again: resumed, nothing to run
    assert code == 0 and "2 already in" in err
