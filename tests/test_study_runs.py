"""Running studies: common random numbers, resume after a kill, refusing a different study,
failed runs recorded, and the dask executor giving the local pool's rows."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from conftest import scenario_dict

from mdcpp_sim.cli import main
from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.scenario import validate_scenario
from mdcpp_sim.studies.plan import make_plan, trial_seed
from mdcpp_sim.studies.spec import load_study
from mdcpp_sim.studies.store import RunStore, study_columns
from mdcpp_sim.studies.trial import execute_run, targets_digest

COLUMNS = list(study_columns(["sweeping", "mdcpp"]))

ROOT = Path(__file__).resolve().parents[1]


def tiny_base(**changes) -> dict:
    """5 x 5 cells, 6 random clustered targets, two Table 1 robots, jitter 0.5."""
    return scenario_dict(grid={"nx": 5, "ny": 5, "cell": 10.0},
                         targets={"random": {"count": 6, "layout": "clustered"}},
                         robots={"start": [0.0, 0.0], "jitter": 0.5,
                                 "team": scenario_dict()["robots"]["team"]},
                         limits={"max_time_s": 20000}, **changes)


def make_study(folder: Path, trials: int, arms: list[dict] | None = None, **changes) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.yaml").write_text(yaml.safe_dump(tiny_base()), encoding="utf-8")
    study = {"name": "tiny", "base": "base.yaml", "seed": 11, "trials": trials,
             "baseline": "Sweeping",
             "arms": arms or [{"label": "Sweeping", "algorithm": "sweeping"},
                              {"label": "MDCPP", "algorithm": "mdcpp"}]}
    study.update(changes)
    path = folder / "study.yaml"
    path.write_text(yaml.safe_dump(study), encoding="utf-8")
    return path


def read_rows(out: Path) -> list[dict[str, str]]:
    with (out / "runs.csv").open(encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


def deterministic(rows: list[dict[str, str]]) -> set[tuple[str, ...]]:
    """Rows without their wall time, as a set (runs finish in any order)."""
    return {tuple(r[c] for c in COLUMNS if c != "wall_s") for r in rows}


@pytest.mark.processes
def test_common_random_numbers_across_arms(tmp_path, capsys):
    arms = [{"label": "Sweeping", "algorithm": "sweeping"},
            {"label": "Sweeping-r30", "algorithm": "sweeping", "set": ["comm.range=30"]},
            {"label": "MDCPP", "algorithm": "mdcpp"}]
    path = make_study(tmp_path, trials=3, arms=arms)
    out = tmp_path / "out"
    assert main(["study", str(path), "--out", str(out), "--workers", "2"]) == 0
    rows = read_rows(out)
    assert len(rows) == 9
    by = {(r["arm"], int(r["trial"])): r for r in rows}
    for k in range(3):
        trial = [by[(a["label"], k)] for a in arms]
        assert {r["seed"] for r in trial} == {str(trial_seed(11, k))}
        assert len({r["targets_sha"] for r in trial}) == 1  # the same target cells in every arm
        # sweeping sends nothing, so its range is irrelevant: same targets and same jitter
        # draws give the very same run
        assert trial[0]["coverage_time_s"] == trial[1]["coverage_time_s"]
        assert trial[0]["total_distance_m"] == trial[1]["total_distance_m"]
    assert len({by[("Sweeping", k)]["targets_sha"] for k in range(3)}) == 3
    assert len({by[("Sweeping", k)]["coverage_time_s"] for k in range(3)}) == 3
    # the recorded digest is that of the cells the kernel draws for the trial's seed
    task = next(t for t in make_plan(load_study(path), 3) if t.key == ("MDCPP", "", 2))
    with Simulation(validate_scenario(task.scenario)) as sim:
        assert targets_digest(sim.targets) == by[("MDCPP", 2)]["targets_sha"]
    summary = json.loads((out / "summary.json").read_text())
    assert [g["arm"] for g in summary["groups"]] == ["Sweeping", "Sweeping-r30", "MDCPP"]
    assert summary["groups"][1]["reduction_vs_baseline"]["reduction"] == 0.0
    assert (out / "tiny.png").stat().st_size > 10_000  # the figure is named for the study
    assert "| MDCPP | 3/3 |" in capsys.readouterr().out


def _start(path: Path, out: Path, log: Path) -> subprocess.Popen:
    """``mdcpp study`` in a subprocess of its own process group (so it can be killed whole)."""
    return subprocess.Popen(
        [sys.executable, "-m", "mdcpp_sim.cli", "study", str(path), "--out", str(out),
         "--workers", "2"], cwd=ROOT, stdout=log.open("w"), stderr=subprocess.STDOUT,
        start_new_session=True)


def _rows_on_disk(out: Path) -> int:
    """Rows in ``runs.csv`` so far (0 before it exists)."""
    try:
        return (out / "runs.csv").read_bytes().count(b"\n") - 1
    except FileNotFoundError:
        return 0


def _wait_rows(out: Path, at_least: int, proc: subprocess.Popen, timeout: float = 90) -> None:
    """Wait for the study to record its ``at_least``-th row (the study appends and fsyncs each
    row, so the file is the event); fails if the study exits first."""
    end = time.monotonic() + timeout
    while _rows_on_disk(out) < at_least:
        assert proc.poll() is None, "the study ended before it could be interrupted"
        assert time.monotonic() < end, f"fewer than {at_least} rows after {timeout} s"
        time.sleep(0.01)  # a poll interval, not a wait for luck


def _freeze(proc: subprocess.Popen, total: int, out: Path) -> int:
    """Stop the whole study (main process and pool) where it is, and check it had not finished:
    still running, fewer than ``total`` rows. Returns the rows recorded at that moment."""
    os.killpg(proc.pid, signal.SIGSTOP)
    assert proc.poll() is None, "the study had finished before it was frozen"
    n = _rows_on_disk(out)
    assert n < total, "the study had recorded every run before it was frozen"
    return n


def _workers(pid: int) -> list[int]:
    """The pool's worker processes among ``pid``'s children (not the resource tracker)."""
    kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    return [int(k) for k in kids
            if b"spawn_main" in Path(f"/proc/{k}/cmdline").read_bytes()]


@pytest.mark.processes
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc to find workers")
def test_resume_after_killed_worker_and_killed_study(tmp_path, capsys):
    trials = 60
    path = make_study(tmp_path, trials=trials)
    out = tmp_path / "out"
    total = 2 * trials

    # 1. kill one worker of the pool: the study stops (exit 1), keeping every finished run
    proc = _start(path, out, tmp_path / "log1")
    _wait_rows(out, 1, proc)
    frozen = _freeze(proc, total, out)
    victims = _workers(proc.pid)
    assert victims, "no worker process found"
    os.kill(victims[0], signal.SIGKILL)
    os.killpg(proc.pid, signal.SIGCONT)
    assert proc.wait(timeout=60) == 1
    assert "run the same command again to resume" in (tmp_path / "log1").read_text()
    first = read_rows(out)
    assert 1 <= frozen <= len(first) < total

    # 2. resume, then kill the whole study (main process and pool) mid-way
    proc = _start(path, out, tmp_path / "log2")
    _wait_rows(out, len(first) + 1, proc)
    frozen = _freeze(proc, total, out)
    os.killpg(proc.pid, signal.SIGKILL)
    assert proc.wait(timeout=30) == -signal.SIGKILL
    second = read_rows(out)
    assert len(first) < frozen == len(second) < total
    with (out / "runs.csv").open("ab") as f:  # what a kill in the middle of a write leaves
        f.write(b"MDCPP,,59,123,mdcpp,tr")

    # 3. resume to the end: the torn line is dropped, nothing is lost or duplicated
    assert main(["study", str(path), "--out", str(out), "--workers", "2"]) == 0
    err = capsys.readouterr().err
    assert "dropped a torn last line" in err
    assert f"{len(second)} already in" in err
    final = read_rows(out)
    keys = [(r["arm"], int(r["trial"])) for r in final]
    assert len(final) == total
    assert sorted(keys) == sorted((a, k) for a in ("Sweeping", "MDCPP") for k in range(trials))
    assert deterministic(second) <= deterministic(final)  # finished runs kept as they were
    assert all(r["completed"] == "true" for r in final)
    assert (out / "runs.csv").read_bytes().endswith(b"\n")

    # 4. running the finished study again runs nothing and rewrites the same summary
    before = (out / "summary.json").read_bytes()
    assert main(["study", str(path), "--out", str(out), "--workers", "2"]) == 0
    assert f"{total} already in" in capsys.readouterr().err
    assert (out / "summary.json").read_bytes() == before
    assert len(read_rows(out)) == total


@pytest.mark.slow
def test_refuses_a_folder_of_another_study_and_extends_trials(tmp_path, capsys):
    path = make_study(tmp_path, trials=2, arms=[{"label": "Sweeping", "algorithm": "sweeping"}])
    out = tmp_path / "out"
    assert main(["study", str(path), "--out", str(out), "--workers", "1"]) == 0
    capsys.readouterr()
    # more trials is the same study: only the new trial runs
    assert main(["study", str(path), "--out", str(out), "--workers", "1", "--trials", "3"]) == 0
    assert "3 runs (3 trials), 2 already in" in capsys.readouterr().err
    assert len(read_rows(out)) == 3
    # a changed arm is another study
    make_study(tmp_path, trials=2, arms=[{"label": "Sweeping", "algorithm": "sweeping",
                                          "set": ["robots.jitter=0.1"]}])
    assert main(["study", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{out}: holds results of a different study definition" in err
    assert "differs in: arms" in err and "Traceback" not in err
    # so is a changed base scenario, even with the same study file
    make_study(tmp_path, trials=2, arms=[{"label": "Sweeping", "algorithm": "sweeping"}])
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(tiny_base(seed=5)), encoding="utf-8")
    assert main(["study", str(path), "--out", str(out)]) == 2
    assert "differs in: base_scenario" in capsys.readouterr().err
    assert len(read_rows(out)) == 3
    # a runs.csv without study.json is not ours to resume
    (out / "study.json").unlink()
    assert main(["study", str(path), "--out", str(out)]) == 2
    assert "has a runs.csv but no study.json" in capsys.readouterr().err


def test_a_run_that_raises_is_a_failed_row(tmp_path, monkeypatch):
    path = make_study(tmp_path, trials=1)
    task = make_plan(load_study(path), 1)[1]

    def boom(self, keep_partial=False):  # noqa: ANN001, ANN202
        raise RuntimeError("agent exploded\nsecond line")

    monkeypatch.setattr(Simulation, "run", boom)
    row = execute_run(task)
    assert row["completed"] == "false" and row["reason"] == "error"
    assert row["error"].startswith("RuntimeError: agent exploded | second line at ")
    assert (row["arm"], row["trial"], row["seed"]) == ("MDCPP", "0", str(task.seed))
    columns = study_columns(["mdcpp"])
    store, start = RunStore.read(tmp_path / "runs.csv", columns)
    start()
    store.append(row)
    again, _ = RunStore.read(tmp_path / "runs.csv", columns)
    # one line per row, even with a newline in it; the columns a failed run has no figure for
    # are empty
    assert list(again.rows.values()) == [{c: row.get(c, "") for c in columns}]


@pytest.mark.processes
def test_dask_executor_gives_the_local_pool_rows(tmp_path, capsys):
    pytest.importorskip("distributed", reason="dask[distributed] is not installed: pip install "
                                              "-e '.[dask]' (CI installs it with '.[test]')")
    from dask.distributed import LocalCluster

    path = make_study(tmp_path, trials=3, sweep={"key": "comm.latency.value",
                                                 "values": [0.02, 0.5]},
                      arms=[{"label": "Sweeping", "algorithm": "sweeping", "sweep": False},
                            {"label": "MDCPP", "algorithm": "mdcpp",
                             "set": ["comm.latency={model: constant, value: 0.05}"]}])
    local, dask = tmp_path / "local", tmp_path / "dask"
    assert main(["study", str(path), "--out", str(local), "--workers", "2"]) == 0
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                      host="127.0.0.1", dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        assert main(["study", str(path), "--out", str(dask), "--executor", "dask",
                     "--scheduler", cluster.scheduler_address]) == 0
    rows = read_rows(local)
    assert len(rows) == 3 * (1 + 2)
    assert deterministic(read_rows(dask)) == deterministic(rows)
    assert json.loads((dask / "summary.json").read_text()) == json.loads(
        (local / "summary.json").read_text())
    assert (dask / "tiny.png").exists()


@pytest.mark.slow
def test_resume_moves_bad_and_duplicated_rows_aside_and_runs_them_again(tmp_path, capsys):
    path = make_study(tmp_path, trials=3)
    out = tmp_path / "out"
    assert main(["study", str(path), "--out", str(out), "--workers", "2"]) == 0
    good = read_rows(out)
    summary = (out / "summary.json").read_bytes()
    capsys.readouterr()
    lines = (out / "runs.csv").read_text(encoding="utf-8").splitlines(keepends=True)
    bad = {2: ("completed", "maybe"), 3: ("coverage_time_s", "abc"), 4: ("arm", "Ghost"),
           5: ("seed", "12345")}
    corrupt = list(lines)
    for n, (col, value) in bad.items():
        fields = next(csv.reader([lines[n - 1]]))
        fields[COLUMNS.index(col)] = value
        corrupt[n - 1] = ",".join(fields) + "\n"
    corrupt.append(lines[6])  # a duplicate of line 7: line 8
    (out / "runs.csv").write_text("".join(corrupt), encoding="utf-8")

    assert main(["study", str(path), "--out", str(out), "--workers", "2"]) == 0
    err = capsys.readouterr().err
    assert "line 2: column completed: 'maybe' is not true or false" in err
    assert "line 3: column coverage_time_s: 'abc' is not a number" in err
    assert "line 4: columns arm, sweep_value: ('Ghost', '') is not a run of this study" in err
    assert "line 5: column seed: 12345 is not trial" in err
    assert "line 8: a duplicate of line 7" in err
    assert "Traceback" not in err and f"{len(good) - 4} already in" in err
    # the bad rows ran again: the same rows and the same summary as the undisturbed study
    assert len(read_rows(out)) == len(good)
    assert deterministic(read_rows(out)) == deterministic(good)
    assert (out / "summary.json").read_bytes() == summary
    # nothing is lost: the rejected lines, as they were, with their line numbers
    with (out / "runs.rejected.csv").open(encoding="utf-8", newline="") as f:
        rejected = list(csv.DictReader(f))
    assert [int(r["line"]) for r in rejected] == [2, 3, 4, 5, 8]
    assert [r["text"] + "\n" for r in rejected] == [corrupt[n - 1] for n in (2, 3, 4, 5, 8)]


@pytest.mark.processes
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc to find workers")
def test_a_terminated_study_reaps_its_workers(tmp_path):
    path = make_study(tmp_path, trials=60)
    out = tmp_path / "out"
    proc = _start(path, out, tmp_path / "log")
    _wait_rows(out, 1, proc)
    workers = _workers(proc.pid)
    assert workers, "no worker process found"
    os.kill(workers[0], signal.SIGSTOP)  # a worker that will not end its run by itself
    os.kill(proc.pid, signal.SIGTERM)  # the main process only, as `kill PID` does
    assert proc.wait(timeout=60) == 143
    for pid in workers:  # terminated, killed if need be, and reaped by the study
        assert not Path(f"/proc/{pid}").exists(), f"worker {pid} was left behind"
    assert "run the same command again to resume" in (tmp_path / "log").read_text()
