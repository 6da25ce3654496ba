"""A study folder is checked whole before a resume writes to it: every corruption is reported
with its place (the file, the line, the field), never a traceback; a bad row runs again, a
folder that cannot be resumed is refused with nothing written. ``--out`` keeps runs and
studies apart, and ``--force`` removes only the files a run writes."""

from __future__ import annotations

import csv
import json
import os
import shutil
from pathlib import Path

import pytest
import yaml
from conftest import scenario_dict

from mdcpp_sim.cli import main
from mdcpp_sim.studies.spec import load_study
from mdcpp_sim.studies.store import clear_study, write_record


def run_cli(args: list[str], capsys) -> tuple[int, str]:
    code = main(args)
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err, err
    return code, err


def the_error(code: int, err: str) -> str:
    """The one message of a refused command (exit 2)."""
    assert code == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("mdcpp: error: "), err
    return lines[0].removeprefix("mdcpp: error: ")


def snapshot(folder: Path) -> dict[str, object]:
    """Everything under ``folder``: each file's bytes, each link's target, each folder."""
    seen: dict[str, object] = {}
    for path in sorted(folder.rglob("*")):
        name = path.relative_to(folder).as_posix()
        seen[name] = (f"-> {os.readlink(path)}" if path.is_symlink() else
                      "folder" if path.is_dir() else
                      path.read_bytes() if path.is_file() else "special")  # a FIFO: not read
    return seen


def write_study(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.yaml").write_text(yaml.safe_dump(scenario_dict()), encoding="utf-8")
    study = {"name": "tiny", "base": "base.yaml", "seed": 3, "trials": 2, "baseline": "S",
             "arms": [{"label": "S", "algorithm": "sweeping"},
                      {"label": "T", "algorithm": "sweeping",
                       "set": ["robots.team[0].v_max=2.0"]}]}
    path = folder / "study.yaml"
    path.write_text(yaml.safe_dump(study), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> tuple[Path, Path]:
    """A study file and the folder of its finished study (4 runs), to copy and damage."""
    where = tmp_path_factory.mktemp("finished")
    study = write_study(where)
    assert main(["study", str(study), "--out", str(where / "out"), "--workers", "1"]) == 0
    return study, where / "out"


@pytest.fixture
def damaged(finished, tmp_path) -> tuple[Path, Path]:
    """The study file, and a copy of its finished folder to damage."""
    study, done = finished
    out = tmp_path / "out"
    shutil.copytree(done, out, symlinks=True)
    return study, out


def resume(study: Path, out: Path, capsys) -> tuple[int, str]:
    return run_cli(["study", str(study), "--out", str(out), "--workers", "1"], capsys)


def set_field(out: Path, line: int, column: str, value: str) -> str:
    """Put ``value`` in ``column`` of ``line`` (1 is the header) of ``runs.csv``; returns the
    line as it is now."""
    lines = (out / "runs.csv").read_text(encoding="utf-8").splitlines(keepends=True)
    names = next(csv.reader([lines[0]]))
    fields = next(csv.reader([lines[line - 1]]))
    fields[names.index(column)] = value
    lines[line - 1] = ",".join(fields) + "\n"
    (out / "runs.csv").write_text("".join(lines), encoding="utf-8")
    return lines[line - 1]


def rows(out: Path) -> set[tuple[str, ...]]:
    """The rows of ``runs.csv`` without their wall time."""
    with (out / "runs.csv").open(encoding="utf-8", newline="") as f:
        return {tuple(v for k, v in r.items() if k != "wall_s") for r in csv.DictReader(f)}


def strict(text: str) -> object:
    def refuse(name: str) -> None:
        raise ValueError(f"non-strict JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


# --- a bad row runs again, reported with its line and column ---------------------------------

BAD_ROWS = {
    "nan coverage time": ("coverage_time_s", "nan",
                          "column coverage_time_s: 'nan' is not a finite number"),
    "inf coverage time": ("coverage_time_s", "inf",
                          "column coverage_time_s: 'inf' is not a finite number"),
    "-inf end time": ("end_time_s", "-inf", "column end_time_s: '-inf' is not a finite number"),
    "negative distance": ("total_distance_m", "-5", "column total_distance_m: '-5' is negative"),
    "a field over 128 KiB": ("error", "x" * (128 * 1024 + 1),
                             "not a CSV row (field larger than field limit (131072))"),
    "a long arm": ("arm", "A" * 100_000,
                   "columns arm, sweep_value: ('" + "A" * 80 + "'... (100000 characters), '') "
                   "is not a run of this study"),
}


@pytest.mark.processes
@pytest.mark.parametrize("case", sorted(BAD_ROWS))
def test_a_bad_row_is_reported_with_its_place_and_runs_again(case, finished, damaged, capsys):
    (study, done), (_, out) = finished, damaged
    column, value, problem = BAD_ROWS[case]
    line = set_field(out, 3, column, value)
    code, err = resume(study, out, capsys)
    assert code == 0, err
    assert (f"mdcpp study: {out / 'runs.csv'}: line 3: {problem}; moved to runs.rejected.csv, "
            f"its run runs again") in err.splitlines()
    assert len(err) < 2_000  # the field is not repeated on stderr
    # the row ran again: the rows and the summary of the undamaged study, strict JSON
    assert rows(out) == rows(done)
    assert (out / "summary.json").read_bytes() == (done / "summary.json").read_bytes()
    strict((out / "summary.json").read_text(encoding="utf-8"))
    # and nothing is lost: the line, as it was, is in runs.rejected.csv
    limit = csv.field_size_limit(1 << 20)  # the process's: restored for the next resume
    try:
        with (out / "runs.rejected.csv").open(encoding="utf-8", newline="") as f:
            rejected = list(csv.DictReader(f))
    finally:
        csv.field_size_limit(limit)
    assert [(r["line"], r["problem"], r["text"] + "\n") for r in rejected] == \
        [("3", problem, line)]


# --- a folder that cannot be resumed is refused, nothing written -----------------------------


def study_json(out: Path, change) -> None:
    record = out / "study.json"
    data = json.loads(record.read_text(encoding="utf-8"))
    record.write_text(change(data), encoding="utf-8")


RECORDS = {
    "a list": (lambda d: "[]", "a JSON list, not an object"),
    "null": (lambda d: "null", "a JSON null, not an object"),
    "a string definition": (lambda d: json.dumps({**d, "definition": "tiny"}),
                            "field definition: not an object"),
    "no fingerprint": (lambda d: json.dumps({k: v for k, v in d.items() if k != "fingerprint"}),
                       "field fingerprint: not a text"),
    "a number base_scenario": (lambda d: json.dumps({**d, "base_scenario": 1}),
                               "field base_scenario: not an object"),
    "not JSON": (lambda d: '{"fingerprint": ', "not JSON: Expecting value: line 1 column 17 "
                                              "(char 16)"),
    "nested too deep": (lambda d: "[" * 100_000 + "]" * 100_000, "not JSON: nested too deep"),
}


@pytest.mark.parametrize("case", sorted(RECORDS))
def test_a_study_json_mdcpp_did_not_write_is_refused(case, damaged, capsys):
    study, out = damaged
    change, problem = RECORDS[case]
    study_json(out, change)
    before = snapshot(out)
    message = the_error(*resume(study, out, capsys))
    assert message == (f"{out / 'study.json'}: not a study.json mdcpp wrote ({problem}); give "
                       f"another --out, or remove {out} to start again")
    assert snapshot(out) == before


def as_folder(out: Path, name: str) -> None:
    (out / name).unlink(missing_ok=True)
    (out / name).mkdir()
    (out / name / "mine.txt").write_text("the user's\n", encoding="utf-8")


def as_devnull(out: Path, name: str) -> None:
    (out / name).unlink(missing_ok=True)
    (out / name).symlink_to(os.devnull)


IN_THE_WAY = {
    "runs.rejected.csv a folder": (lambda out: as_folder(out, "runs.rejected.csv"),
                                   "runs.rejected.csv", "a folder"),
    "summary.json a folder": (lambda out: as_folder(out, "summary.json"), "summary.json",
                              "a folder"),
    "runs.csv a link to /dev/null": (lambda out: as_devnull(out, "runs.csv"), "runs.csv",
                                     "a symbolic link"),
    "study.json a link to /dev/null": (lambda out: as_devnull(out, "study.json"), "study.json",
                                       "a symbolic link"),
    "a FIFO as report.html.part": (lambda out: os.mkfifo(out / "report.html.part"),
                                   "report.html.part", "not a regular file"),
    "tiny.png.part.png a folder": (lambda out: as_folder(out, "tiny.png.part.png"),
                                   "tiny.png.part.png", "a folder"),
}


@pytest.mark.parametrize("case", sorted(IN_THE_WAY))
def test_a_file_of_the_study_that_is_not_a_file_is_refused(case, damaged, capsys):
    study, out = damaged
    damage, name, what = IN_THE_WAY[case]
    damage(out)
    set_field(out, 2, "coverage_time_s", "abc") if name != "runs.csv" else None  # a bad row
    before = snapshot(out)
    message = the_error(*resume(study, out, capsys))
    assert message == (f"{out / name}: {what}, not a file this study writes; move it away, or "
                       f"give another --out")
    assert snapshot(out) == before  # the bad row is still there: nothing was written


def test_every_file_in_the_way_is_named_at_once(damaged, capsys):
    study, out = damaged
    as_folder(out, "runs.rejected.csv")
    as_folder(out, "summary.json")
    as_devnull(out, "summary.md")
    before = snapshot(out)
    message = the_error(*resume(study, out, capsys))
    assert message == (
        f"{out}: 3 names of the files this study writes are not files: "
        f"{out / 'runs.rejected.csv'} is a folder; {out / 'summary.json'} is a folder; "
        f"{out / 'summary.md'} is a symbolic link; move them away, or give another --out")
    assert snapshot(out) == before


def test_a_runs_csv_refused_leaves_the_folder_as_it_was(damaged, capsys):
    """study.json is not rewritten (with another trial count), nor a torn line cut, before the
    header of runs.csv is found to be another version's."""
    study, out = damaged
    text = (out / "runs.csv").read_text(encoding="utf-8")
    (out / "runs.csv").write_text(text.replace("schema_version,", "version,", 1) + "2,S,",
                                  encoding="utf-8")
    before = snapshot(out)
    code, err = run_cli(["study", str(study), "--out", str(out), "--trials", "5"], capsys)
    assert the_error(code, err).startswith(f"{out / 'runs.csv'}: schema_version 1, written by "
                                           f"an older mdcpp study; this study writes")
    assert snapshot(out) == before


def test_a_runs_csv_of_nul_bytes_is_refused_naming_its_line(damaged, capsys):
    study, out = damaged
    (out / "runs.csv").write_bytes(b"\0" * 64 + b"\n")
    before = snapshot(out)
    message = the_error(*resume(study, out, capsys))
    assert message == (f"{out / 'runs.csv'}: line 1: not a runs.csv header "
                       f"({chr(0) * 64!r}); use another --out")
    assert snapshot(out) == before


# --- --out keeps runs and studies apart ------------------------------------------------------


def test_a_study_refuses_a_runs_folder(tmp_path, capsys):
    study = write_study(tmp_path)
    run_out = tmp_path / "run"
    assert run_cli(["run", str(tmp_path / "base.yaml"), "--out", str(run_out), "--no-figures"],
                   capsys)[0] == 0
    before = snapshot(run_out)
    message = the_error(*resume(study, run_out, capsys))
    assert message == (f"--out {run_out}: holds a run's records (result.json, timing.json, "
                       f"trace.jsonl), not a study's: give the study another --out")
    assert snapshot(run_out) == before


@pytest.mark.parametrize("force", [False, True])
def test_a_run_refuses_a_study_folder_even_with_force(force, finished, damaged, capsys):
    study, out = damaged
    before = snapshot(out)
    args = ["run", str(study.parent / "base.yaml"), "--out", str(out)]
    message = the_error(*run_cli(args + ["--force"] * force, capsys))
    assert message == (f"--out {out}: a study's folder (study.json, runs.csv, summary.json, "
                       f"summary.md), not a run's: give the run another --out")
    assert snapshot(out) == before  # its report.html too


def test_force_removes_a_study_s_records_and_its_figures_of_every_name(tmp_path):
    """The study's files, the figure of the study its study.json names, and the figure's
    names of earlier versions (fig4.png, sweep.png); study.json last; nothing else."""
    study = load_study(write_study(tmp_path))
    out = tmp_path / "out"
    write_record(out, study, 2)
    ours = ["runs.csv", "summary.json", "summary.md", "report.html", "tiny.png", "fig4.png",
            "sweep.png", "sweep.png.part", "runs.csv.part"]
    for name in [*ours, "notes.txt", "other.png"]:
        (out / name).write_text("x", encoding="utf-8")
    clear_study(out, study)
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "other.png"]


# --- --force removes only the files a run writes ---------------------------------------------


@pytest.fixture
def earlier_run(tmp_path, capsys) -> tuple[Path, Path]:
    scenario = tmp_path / "s.yaml"
    scenario.write_text(yaml.safe_dump(scenario_dict()), encoding="utf-8")
    out = tmp_path / "out"
    assert run_cli(["run", str(scenario), "--out", str(out)], capsys)[0] == 0
    return scenario, out


def test_force_refuses_a_folder_named_result_json_with_the_users_files(earlier_run, capsys):
    scenario, out = earlier_run
    (out / "result.json").unlink()
    (out / "result.json").mkdir()
    (out / "result.json" / "thesis.tex").write_text("mine\n", encoding="utf-8")
    before = snapshot(out)
    message = the_error(*run_cli(["run", str(scenario), "--out", str(out), "--force"], capsys))
    assert message == (f"--out {out}: --force removes only the files a run writes, and "
                       f"{out / 'result.json'} is a folder with files in it: move it away, or "
                       f"give another --out")
    assert snapshot(out) == before  # refused before anything was removed


def test_force_refuses_a_partitions_folder_with_other_files(earlier_run, capsys):
    scenario, out = earlier_run
    (out / "partitions").mkdir(exist_ok=True)
    (out / "partitions" / "partition_000.png").write_bytes(b"a map")
    (out / "partitions" / "notes.txt").write_text("mine\n", encoding="utf-8")
    before = snapshot(out)
    message = the_error(*run_cli(["run", str(scenario), "--out", str(out), "--force"], capsys))
    assert message == (f"--out {out}: --force removes only the files a run writes, and "
                       f"{out / 'partitions'} holds others (notes.txt): move them away, or give "
                       f"another --out")
    assert snapshot(out) == before


def test_force_removes_a_link_not_what_it_points_to(earlier_run, tmp_path, capsys):
    scenario, out = earlier_run
    theirs = tmp_path / "precious.jsonl"
    theirs.write_text("keep me\n", encoding="utf-8")
    (out / "trace.jsonl").unlink()
    (out / "trace.jsonl").symlink_to(theirs)
    (out / "notes.md").write_text("mine\n", encoding="utf-8")
    code, err = run_cli(["run", str(scenario), "--out", str(out), "--force"], capsys)
    assert code == 0, err
    assert theirs.read_text(encoding="utf-8") == "keep me\n"
    assert not (out / "trace.jsonl").is_symlink() and (out / "trace.jsonl").is_file()
    assert (out / "notes.md").read_text(encoding="utf-8") == "mine\n"


@pytest.mark.parametrize("force", [[], ["--force"]])
@pytest.mark.parametrize("kind", ["file", "dangling link"])
def test_an_out_that_is_not_a_folder_is_refused_with_or_without_force(tmp_path, capsys, kind,
                                                                      force):
    study = write_study(tmp_path / "s")
    out = tmp_path / "o"
    if kind == "file":
        out.write_text("mine", encoding="utf-8")
    else:
        out.symlink_to(tmp_path / "nowhere")
    code, err = run_cli(["study", str(study), "--out", str(out), "--workers", "1", "--quiet",
                         *force], capsys)
    assert the_error(code, err) == f"--out {out}: not a folder"
    assert out.is_symlink() or out.read_text(encoding="utf-8") == "mine"
