"""The run budget and the checks before any map is read (docs/scenario.md, "The run budget").

Every hostile scenario is one ``mdcpp: error: ...`` line and exit 2 from ``mdcpp validate``,
quickly: the memory bombs in a process of their own limited to 2 GiB of address space (a
regression fails there instead of swapping), the rest in-process. The estimate's figures are
checked against a hand calculation; the shipped scenarios are within the default budget.
"""

from __future__ import annotations

import math
import resource
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import TABLE1, scenario_dict

from mdcpp_sim.cli import main
from mdcpp_sim.errors import InputError
from mdcpp_sim.runner.runs import run
from mdcpp_sim.scenario import algorithm_spec, installed, load_scenario, validate_scenario
from mdcpp_sim.scenario.budget import DEFAULT_BUDGET, Budget, estimate
from mdcpp_sim.studies.spec import load_study

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
OFFICE = SCENARIOS / "maps" / "office.yaml"
FIELD = SCENARIOS / "maps" / "field.geojson"
MEMORY_LIMIT = 2 * 2**30


def _team(n: int) -> list[dict]:
    return [{"id": k, "alpha": 1.0, "v_max": 3.0, "v_det": 1.0, "v_int": 0.1}
            for k in range(1, n + 1)]


def _write(tmp_path: Path, data: dict | str, name: str = "s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(data if isinstance(data, str) else yaml.safe_dump(data), encoding="utf-8")
    return p


def _mdcpp(algorithm: str | dict = "mdcpp", **changes: object) -> dict:
    """The conftest scenario (4 x 4 cells, two robots) run by ``algorithm`` (a name, or the
    whole section), with changes."""
    section = algorithm if isinstance(algorithm, dict) else {"name": algorithm}
    return scenario_dict(algorithm=section, **changes)


def _map_server(tmp_path: Path, name: str, header: str, **meta: object) -> str:
    """A map_server map ``name``: its YAML in ``tmp_path`` (returned, relative) and its PGM
    image, of which only the ``header`` is written (the pixels are never read)."""
    (tmp_path / f"{name}.pgm").write_bytes(header.encode())
    fields = {"image": f"{name}.pgm", "resolution": 0.5, "origin": [0.0, 0.0, 0.0],
              "negate": 0, "occupied_thresh": 0.65, "free_thresh": 0.196, **meta}
    (tmp_path / f"{name}.yaml").write_text(yaml.safe_dump(fields), encoding="utf-8")
    return f"{name}.yaml"


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mdcpp: error: "), err
    assert "Traceback" not in err
    return lines[0]


# --- memory bombs: a process of their own, 2 GiB of address space --------------------------


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def _validate_in_a_process(path: Path, *args: str) -> tuple[int, str]:
    proc = subprocess.run([sys.executable, "-m", "mdcpp_sim.cli", "validate", str(path), *args],
                          capture_output=True, text=True, timeout=60, cwd=path.parent,
                          preexec_fn=_limit_memory)
    return proc.returncode, proc.stderr


def _bombs(tmp_path: Path) -> dict[str, tuple[dict, str]]:
    office = str(OFFICE)
    return {
        "blocked range far outside": (
            _mdcpp(grid={"nx": 8, "ny": 8, "cell": 10.0,
                         "blocked": [{"from": [0, 0], "to": [100000, 100000]}]}),
            "grid.blocked[0]: cell [100000, 100000] is outside the 8 x 8 grid"),
        "nx 1e6 with a map": (
            _mdcpp(grid={"nx": 1e6, "ny": 20, "cell": 10.0, "map": {"file": office}}),
            "grid.nx: must be <= 10000 (got 1000000.0)"),
        "10000 x 10000 cells": (
            _mdcpp(grid={"nx": 10000, "ny": 10000, "cell": 10.0}),
            "(run budget): 10000 x 10000 cells, 2 robots, 2 targets, algorithm mdcpp: the run "
            "would need about 398 GiB of memory, over the budget of 2 GiB"),
        "polygon map on 5000 x 5000 cells": (
            _mdcpp(grid={"nx": 5000, "ny": 5000, "cell": 10.0, "map": {"file": str(FIELD)}}),
            "(run budget): 5000 x 5000 cells"),
        "PGM header of 20000 x 20000": (
            _mdcpp(grid={"nx": 20, "ny": 20, "cell": 10.0,
                         "map": {"file": _map_server(tmp_path, "bomb", "P5\n20000 20000\n255\n")}}),
            "image: "),
        "resolution 0.001": (
            _mdcpp(grid={"nx": 20, "ny": 20, "cell": 10.0,
                         "map": {"file": _map_server(tmp_path, "fine", "P5\n20 20\n255\n",
                                                     resolution=0.001)}}),
            "the grid at the map's resolution (0.001 m, 10000 pixels a cell) is 4e+10 pixels, "
            "over the cap of 16777216"),
        "cell of 1e6 m on a map": (
            _mdcpp(grid={"nx": 20, "ny": 20, "cell": 1e6, "map": {"file": office}}),
            "the grid at the map's resolution (0.5 m, 2e+06 pixels a cell) is 1.6e+15 pixels"),
    }


BOMBS = ["blocked range far outside", "nx 1e6 with a map", "10000 x 10000 cells",
         "polygon map on 5000 x 5000 cells", "PGM header of 20000 x 20000", "resolution 0.001",
         "cell of 1e6 m on a map"]


@pytest.mark.parametrize("case", BOMBS)
def test_a_memory_bomb_is_one_line_in_2_gib(tmp_path, case):
    data, expected = _bombs(tmp_path)[case]
    code, err = _validate_in_a_process(_write(tmp_path, data))
    line = _one_error_line(err)
    assert code == 2 and expected in line, err


# --- the rest: in-process, through the command line -------------------------------------------


def _validate(path: Path, capsys, *args: str) -> tuple[int, str]:
    code = main(["validate", str(path), *args])
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return code, err


def _hostile(tmp_path: Path) -> dict[str, tuple[dict | str, str]]:
    office = str(OFFICE)
    origin_nan = _map_server(tmp_path, "nan", "P5\n20 20\n255\n", origin=[float("nan"), 0.0, 0.0])
    (tmp_path / "inf.geojson").write_text(
        '{"type": "Polygon", "coordinates": [[[0, 0], [Infinity, 0], [200, 200], [0, 200], '
        '[0, 0]]]}', encoding="utf-8")
    (tmp_path / "inf.wkt").write_text("POLYGON ((0 0, inf 0, 200 200, 0 200, 0 0))",
                                      encoding="utf-8")
    paper = [dict(r) for r in TABLE1]
    crawler = [{**paper[0], "v_max": 1e-300, "v_det": 1e-300, "v_int": 1e-300}, *paper[1:]]
    huge = "1" + "0" * 5000
    over = "the run would take about"
    return {
        "an integer of 5001 digits": (
            yaml.safe_dump(_mdcpp()).replace("nx: 4", f"nx: {huge}"),
            "grid.nx: an integer of more than 4300 digits: no field takes one"),
        "nx NaN with a map": (_mdcpp(grid={"nx": math.nan, "ny": 20, "cell": 10.0,
                                           "map": {"file": office}}),
                              "grid.nx: nan is not a finite number"),
        "nx inf with a map": (_mdcpp(grid={"nx": math.inf, "ny": 20, "cell": 10.0,
                                           "map": {"file": office}}),
                              "grid.nx: inf is not a finite number"),
        "nx negative with a map": (_mdcpp(grid={"nx": -5, "ny": 20, "cell": 10.0,
                                                "map": {"file": office}}),
                                   "grid.nx: must be >= 1 (got -5)"),
        "cell inf with a map": (_mdcpp(grid={"nx": 20, "ny": 20, "cell": math.inf,
                                             "map": {"file": office}}),
                                "grid.cell: inf is not a finite number"),
        "grid.map.origin NaN": (_mdcpp(grid={"nx": 20, "ny": 20, "cell": 10.0,
                                             "map": {"file": office, "origin": [math.nan, 0]}}),
                                "grid.map.origin[0]: nan is not a finite number"),
        "map origin NaN": (_mdcpp(grid={"nx": 20, "ny": 20, "cell": 10.0,
                                        "map": {"file": origin_nan}}),
                           "'origin' must be [x, y, yaw]"),
        "GeoJSON with inf": (_mdcpp(grid={"nx": 20, "ny": 20, "cell": 10.0,
                                          "map": {"file": "inf.geojson"}}),
                             "the point (inf, 0.0) is not finite"),
        "WKT with inf": (_mdcpp(grid={"nx": 20, "ny": 20, "cell": 10.0,
                                      "map": {"file": "inf.wkt"}}),
                         "the point (inf, 0.0) is not finite"),
        "3000 x 3000 cells": (_mdcpp(grid={"nx": 3000, "ny": 3000, "cell": 10.0}),
                              "(run budget): 3000 x 3000 cells, 2 robots, 2 targets, algorithm "
                              "mdcpp: the run would need about 35.9 GiB of memory"),
        "speeds of 1e-300": (_mdcpp(robots={"start": [0.0, 0.0], "team": crawler}), over),
        "a slow factor of 1e-300": (
            _mdcpp(robots={"start": [0.0, 0.0], "team": paper},
                   events=[{"t": 1.0, "do": "slow", "robot": 1, "factor": 1e-300}]), over),
        "eta_s 1e-9": (_mdcpp(algorithm={"name": "mdcpp", "trigger": "predicted",
                                         "eta_s": 1e-9}), over),
        "heartbeat_s 1e-9": (_mdcpp(algorithm={"name": "mdcpp", "failures": "reclaim",
                                               "heartbeat_s": 1e-9}), over),
        "heartbeat_s of the smallest float": (
            _mdcpp(algorithm={"name": "mdcpp", "failures": "reclaim", "heartbeat_s": 5e-324}),
            "the run would take about inf events"),
        "1000 robots": (_mdcpp(grid={"nx": 100, "ny": 100, "cell": 10.0},
                               robots={"start": [0.0, 0.0], "team": _team(1000)}), over),
        "5000 robots": (_mdcpp(grid={"nx": 100, "ny": 100, "cell": 10.0},
                               robots={"start": [0.0, 0.0], "team": _team(5000)}),
                        "5000 robots, 2 targets, algorithm mdcpp: the run would need about"),
        "4M targets": (_mdcpp(grid={"nx": 2000, "ny": 2000, "cell": 10.0},
                              targets={"random": {"count": 4_000_000, "layout": "uniform"}}),
                       "2000 x 2000 cells, 2 robots, 4000000 targets"),
    }


HOSTILE = ["an integer of 5001 digits", "nx NaN with a map", "nx inf with a map",
           "nx negative with a map", "cell inf with a map", "grid.map.origin NaN",
           "map origin NaN", "GeoJSON with inf", "WKT with inf", "3000 x 3000 cells",
           "speeds of 1e-300", "a slow factor of 1e-300", "eta_s 1e-9", "heartbeat_s 1e-9",
           "heartbeat_s of the smallest float", "1000 robots", "5000 robots", "4M targets"]


@pytest.mark.parametrize("case", HOSTILE)
def test_a_hostile_scenario_is_one_line(tmp_path, capsys, case):
    data, expected = _hostile(tmp_path)[case]
    code, err = _validate(_write(tmp_path, data), capsys)
    line = _one_error_line(err)
    assert code == 2 and expected in line, err


def test_an_override_or_a_study_file_with_a_number_no_field_takes_is_one_line(tmp_path, capsys):
    p = _write(tmp_path, _mdcpp())
    code, err = _validate(p, capsys, "--set", "seed=1" + "0" * 5000)
    assert code == 2 and "seed: an integer of more than 4300 digits" in _one_error_line(err)
    study = _write(tmp_path, f"name: s\nbase: {p.name}\ntrials: .nan\n"
                             "arms: [{label: A, algorithm: sweeping}]\n", "study.yaml")
    code = main(["study", str(study), "--out", str(tmp_path / "o")])
    line = _one_error_line(capsys.readouterr().err)
    assert code == 2 and "trials: nan is not a finite number" in line
    assert not (tmp_path / "o").exists()


def test_the_budget_refusal_says_how_to_run_it_anyway(tmp_path, capsys):
    data, _ = _hostile(tmp_path)["heartbeat_s 1e-9"]
    line = _one_error_line(_validate(_write(tmp_path, data), capsys)[1])
    assert line.endswith('over the budget of 2e+06 (docs/scenario.md, "The run budget"); give '
                         "--budget-factor F (budget=Budget.scaled(F)) or --no-budget "
                         "(budget=None) to run it anyway")


# --- the estimate, by hand ---------------------------------------------------------------------


def test_the_estimate_of_a_small_run_by_hand():
    """4 x 4 cells of 10 m, 2 targets, robots 1 and 2 of Table 1, no jitter (a stretch of
    cell / 2 = 5 m), MDCPP with failures: reclaim (beacons every heartbeat_s = 10 s)."""
    sc = validate_scenario(_mdcpp(algorithm={"name": "mdcpp", "failures": "reclaim"}))
    est = estimate(sc)
    # 64 MiB + 16 cells x 4 KiB + 2 robots x 1 MiB + 32 robot-cells x 88 B
    assert est.memory_bytes == 67_108_864 + 65_536 + 2_097_152 + 2_816
    # work: 14 cells x 5 m / 1.8 m/s + 2 x 5 / 0.22 + 16 x 10 m / 5 m/s; T_work = 3 x work,
    # longer than either robot's slowest cell (229.4 s, 205.8 s): no idle time
    t_work = 3 * (14 * 5 / 1.8 + 2 * 5 / 0.22 + 16 * 10 / 5)
    assert est.end_s == pytest.approx(t_work, rel=1e-12) and t_work == pytest.approx(349.0303, 1e-6)
    assert est.idle_s == 0.0
    # 8 x 16 cells + 4 x 2^2 pairs + 2 robots x (2 beacons heard / 10 s) x T_end
    assert est.events == pytest.approx(128 + 16 + 2 * 0.2 * t_work, rel=1e-12)


def test_a_slowed_robot_makes_the_team_wait_and_retry():
    """The same run with robot 1 slowed to half at t = 100 s: the run lasts until its slowest
    cell at that speed, and the time after T_work is idle: retried rounds every
    backoff_max_s / 2 = 5 s, heard and answered by both robots."""
    sc = validate_scenario(_mdcpp(algorithm={"name": "mdcpp", "failures": "reclaim"},
                                  events=[{"t": 100.0, "do": "slow", "robot": 1,
                                           "factor": 0.5}]))
    est = estimate(sc)
    slowest = 2 * (math.hypot(10, 10) / 3.0 + 5 * 2 * (1 / 1.0 + 1 / 0.10))  # robot 1's cell
    t_end = 100.0 + slowest / 0.5
    t_work = 3 * (14 * 5 / 1.8 + 2 * 5 / 0.22 + 16 * 10 / 5)
    assert est.end_s == pytest.approx(t_end, rel=1e-12) and t_end == pytest.approx(558.855, 1e-5)
    assert est.idle_s == pytest.approx(t_end - t_work, rel=1e-12)
    idle_rate = 0.2 + 2 * 2 / 5.0
    assert est.events == pytest.approx(144 + 2 * 0.2 * t_end + 2 * idle_rate * (t_end - t_work),
                                       rel=1e-12)


@pytest.mark.parametrize(("failures", "waits"), [("ignore", True), ("reclaim", False)])
def test_a_pause_makes_the_team_wait_only_if_nobody_takes_its_cells_over(failures, waits):
    """Robot 2 paused at t = 100 s until t = 1e9 s: with failures: ignore its cells wait for it,
    and the run may last its whole time limit (1e6 s, idle after T_work); with reclaim the team
    takes them over and the pause costs no more than a failure at 100 s."""
    sc = validate_scenario(_mdcpp(algorithm={"name": "mdcpp", "failures": failures},
                                  events=[{"t": 100.0, "do": "pause", "robot": 2,
                                           "until": 1e9}],
                                  limits={"max_time_s": 1e6}), budget=None)
    est = estimate(sc)
    t_work = 3 * (14 * 5 / 1.8 + 2 * 5 / 0.22 + 16 * 10 / 5)
    assert est.end_s == pytest.approx(1e6 if waits else t_work, rel=1e-12)
    assert est.idle_s == pytest.approx(1e6 - t_work if waits else 0.0, rel=1e-12)


def test_the_estimate_stops_at_the_time_limit():
    sc = validate_scenario(_mdcpp(algorithm={"name": "mdcpp", "failures": "reclaim"},
                                  limits={"max_time_s": 100.0}))
    est = estimate(sc)
    assert est.end_s == 100.0 and est.idle_s == 0.0
    assert est.events == pytest.approx(144 + 2 * 0.2 * 100.0, rel=1e-12)


def test_an_algorithm_without_periodic_events_costs_its_cells_and_pairs():
    est = estimate(validate_scenario(_mdcpp("sweeping")))
    assert algorithm_spec("sweeping").event_rates(validate_scenario(_mdcpp("sweeping")).algorithm,
                                                  2) == (0.0, 0.0)
    assert est.events == 8 * 16 + 4 * 2 * 2


def test_a_budget_scales_both_figures():
    assert Budget.scaled(4) == Budget(4 * DEFAULT_BUDGET.memory_bytes, 4 * DEFAULT_BUDGET.events)
    assert DEFAULT_BUDGET == Budget(2 * 2**30, 2_000_000)
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError):
            Budget.scaled(bad)


# --- the override --------------------------------------------------------------------------


def test_the_flags_let_a_scenario_over_the_budget_through(tmp_path, capsys):
    """50 robots, each hearing 50 beacons every 0.25 s for 229 s (a robot's slowest cell at
    half speed; idle, retrying rounds, after the first 55 s): 4.2e6 events, over the default
    budget, and valid."""
    p = _write(tmp_path, _mdcpp(algorithm={"name": "mdcpp", "failures": "reclaim",
                                           "heartbeat_s": 0.25},
                                grid={"nx": 10, "ny": 10, "cell": 10.0},
                                robots={"start": [0.0, 0.0], "team": _team(50)}))
    code, err = _validate(p, capsys)
    assert code == 2 and "over the budget of 2e+06" in _one_error_line(err)
    for flags in (["--budget-factor", "3"], ["--no-budget"]):
        code, err = _validate(p, capsys, *flags)
        assert code == 0, err
    code, err = _validate(p, capsys, "--budget-factor", "2")
    assert code == 2 and "about 4.22e+06 events (over 229 simulated s), over the budget of " \
        "4e+06" in err


def test_the_flags_are_exclusive_and_the_factor_positive(tmp_path, capsys):
    p = _write(tmp_path, _mdcpp())
    for flags in (["--budget-factor", "2", "--no-budget"], ["--budget-factor", "0"],
                  ["--budget-factor", "nan"]):
        with pytest.raises(SystemExit) as e:
            main(["validate", str(p), *flags])
        assert e.value.code == 2
        capsys.readouterr()


def test_the_run_api_takes_a_budget(tmp_path):
    """run() refuses before writing anything; budget=None runs it."""
    data = _mdcpp("sweeping")
    with pytest.raises(InputError, match=r"\(run budget\)"):
        run(data, out=tmp_path / "refused", figures=False, report=False,
            budget=Budget(memory_bytes=2**30, events=100))
    assert not (tmp_path / "refused").exists()
    r = run(data, out=tmp_path / "ran", figures=False, report=False, budget=None)
    assert (r.out / "result.json").is_file()


# --- what ships is within the budget --------------------------------------------------------


def _is_study(path: Path) -> bool:
    return "arms" in (yaml.safe_load(path.read_text()) or {})


SCENARIO_FILES = [p for p in sorted(SCENARIOS.glob("*.yaml")) if not _is_study(p)]
STUDY_FILES = [p for p in sorted(SCENARIOS.glob("*.yaml")) if _is_study(p)]


@pytest.mark.parametrize("algorithm", installed())
@pytest.mark.parametrize("path", SCENARIO_FILES, ids=lambda p: p.name)
def test_every_shipped_scenario_is_within_the_budget(path, algorithm):
    """With each installed algorithm (the examples run them with --algorithm), by a margin."""
    sc = load_scenario(path, algorithm=algorithm)  # the default budget
    est = estimate(sc)
    assert est.memory_bytes < DEFAULT_BUDGET.memory_bytes / 4
    assert est.events < DEFAULT_BUDGET.events / 4


@pytest.mark.parametrize("path", STUDY_FILES, ids=lambda p: p.name)
def test_every_shipped_study_is_within_the_budget(path):
    load_study(path)  # every arm and sweep value, against the default budget
