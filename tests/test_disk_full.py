"""A record that cannot be written (a full disk, a file over its size limit): one line on
stderr, exit 1, ``error.txt`` where it fits, and every record left whole or not there.

The always-run form needs no privilege: the command runs in a process whose files may not grow
past ``RLIMIT_FSIZE`` bytes (SIGXFSZ ignored, so a write past it fails with EFBIG, as a full disk
fails with ENOSPC). With root and ``mount``, the same sweep runs on a real small tmpfs too.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import scenario_dict

ROOT = Path(__file__).resolve().parents[1]
FIG3 = ROOT / "scenarios" / "paper_fig3.yaml"

LIMITED = """\
import resource, signal, sys
limit = int(sys.argv[1])
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG
resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
from mdcpp_sim.cli import main
sys.exit(main(sys.argv[2:]))
"""


def mdcpp(args: list[str], limit: int | None = None) -> subprocess.CompletedProcess:
    """``mdcpp ARGS`` in a process of its own, its files limited to ``limit`` bytes each."""
    cmd = [sys.executable, "-c", LIMITED, str(limit), *args] if limit is not None \
        else [sys.executable, "-m", "mdcpp_sim.cli", *args]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=300,
                          env=os.environ.copy())


def _strict(text: str) -> object:
    def refuse(name: str) -> None:
        raise ValueError(f"non-strict JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def assert_whole(folder: Path) -> set[str]:
    """Every record in ``folder`` is complete (strict JSON, whole lines, whole CSV rows, whole
    PNG and HTML files) and no ``.part`` is left; returns the names of the records there."""
    names = set()
    for path in sorted(folder.rglob("*")):
        if path.is_dir():
            continue
        name = path.relative_to(folder).as_posix()
        names.add(name)
        assert ".part" not in path.name, f"{name}: a half-written file is left"
        data = path.read_bytes()
        if path.suffix == ".json":
            _strict(data.decode("utf-8"))
        elif path.suffix in (".jsonl", ".csv", ".txt", ".md"):
            assert data.endswith(b"\n"), f"{name}: ends in a torn line"
            if path.suffix == ".jsonl":
                for line in data.decode("utf-8").splitlines():
                    _strict(line)
            if path.suffix == ".csv":
                rows = list(csv.reader(data.decode("utf-8").splitlines()))
                assert {len(r) for r in rows} == {len(rows[0])}, f"{name}: a row torn"
        elif path.suffix == ".png":
            assert data.endswith(b"IEND\xaeB`\x82"), f"{name}: not a whole PNG"
        elif path.suffix == ".html":
            assert data.rstrip().endswith(b"</html>"), f"{name}: not a whole page"
    return names


def assert_clean_ending(proc: subprocess.CompletedProcess, folder: Path) -> str | None:
    """The command ended as a full disk must end it: 0 with every record, or 1 with one line
    naming the file it could not write, never a traceback; returns that file's name."""
    assert "Traceback" not in proc.stderr, proc.stderr
    names = assert_whole(folder) if folder.is_dir() else set()
    if proc.returncode == 0:
        return None
    assert proc.returncode == 1, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("mdcpp:")]
    assert len(errors) == 1, proc.stderr
    if "run" in proc.args:  # mdcpp run; a study also says how to resume, on a line of its own
        assert lines == errors, proc.stderr
    line = errors[0]
    assert line.startswith("mdcpp: error: cannot write "), line
    assert "(EFBIG)" in line or "(ENOSPC)" in line, line
    failed = Path(line.removeprefix("mdcpp: error: cannot write ").split(":")[0])
    if failed.name != "runs.csv":  # not left half-written (runs.csv is appended to: its
        assert failed.relative_to(folder).as_posix() not in names  # rows are whole, above)
    if line.endswith(f"(details in {folder / 'error.txt'})"):
        assert (folder / "error.txt").read_text(encoding="utf-8").startswith(
            f"cannot write {failed}: ")
    else:  # it did not fit either, and is not there half-written
        assert "(no error.txt either: cannot write " in line, line
        assert not (folder / "error.txt").exists()
    return failed.name


def tiny_run_scenario(tmp_path: Path) -> Path:
    """6 x 6 cells, MDCPP: a trace of about 20 KB, partition maps and a report of 33 KB."""
    path = tmp_path / "tiny.yaml"
    data = scenario_dict(grid={"nx": 6, "ny": 6, "cell": 10.0}, algorithm={"name": "mdcpp"})
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


RUN_LIMITS = (1_000, 4_000, 12_000, 19_000, 24_000, 30_000, 64_000, 1_000_000)


@pytest.mark.processes
def test_a_run_whose_files_cannot_grow_ends_with_one_line_and_whole_records(tmp_path):
    scenario = tiny_run_scenario(tmp_path)
    failed: dict[int, str | None] = {}
    for limit in RUN_LIMITS:
        out = tmp_path / f"run-{limit}"
        proc = mdcpp(["run", str(scenario), "--out", str(out)], limit)
        failed[limit] = assert_clean_ending(proc, out)
        if failed[limit] is None:
            assert {"result.json", "timing.json", "trace.jsonl", "report.html"} <= \
                assert_whole(out)
        else:
            assert (out / "error.txt").is_file()  # a few hundred bytes: it fits every limit
    # the sweep reaches the trace as it streams, the records written after the run, and success
    assert failed[1_000] == failed[12_000] == "trace.jsonl"
    assert failed[24_000] == "report.html"
    assert failed[1_000_000] is None
    # a successful run's result.json is the bytes it is without a limit
    free = tmp_path / "free"
    assert mdcpp(["run", str(scenario), "--out", str(free)]).returncode == 0
    assert (free / "result.json").read_bytes() == \
        (tmp_path / "run-1000000" / "result.json").read_bytes()


def tiny_study(tmp_path: Path, trials: int = 8) -> Path:
    """Two arms of a 5 x 5 scenario, ``trials`` trials: a study.json of 1.3 KB, a runs.csv of
    0.3 KB and 150 bytes a row (2.6 KB), a summary.json of 3 KB."""
    base = scenario_dict(grid={"nx": 5, "ny": 5, "cell": 10.0},
                         targets={"random": {"count": 4, "layout": "uniform"}})
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base), encoding="utf-8")
    study = {"name": "tiny", "base": "base.yaml", "seed": 5, "trials": trials,
             "baseline": "Sweeping",
             "arms": [{"label": "Sweeping", "algorithm": "sweeping"},
                      {"label": "Static", "algorithm": "static"}]}
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(study), encoding="utf-8")
    return path


STUDY_LIMITS = (600, 2_000, 2_600, 3_200, 6_000, 20_000, 1_000_000)


@pytest.mark.processes
def test_a_study_whose_files_cannot_grow_ends_with_one_line_and_resumes(tmp_path):
    study = tiny_study(tmp_path)
    failed: dict[int, str | None] = {}
    for limit in STUDY_LIMITS:
        out = tmp_path / f"study-{limit}"
        proc = mdcpp(["study", str(study), "--out", str(out), "--workers", "1"], limit)
        failed[limit] = assert_clean_ending(proc, out)
        if failed[limit] == "runs.csv":
            assert "run the same command again to resume" in proc.stderr
    assert failed[600] == "study.json"
    assert failed[2_000] == "runs.csv"  # a row that did not fit, cut off again
    assert failed[1_000_000] is None
    # a study stopped by a full runs.csv resumes to the rows of one never stopped
    torn = next(limit for limit, name in failed.items() if name == "runs.csv")
    out = tmp_path / f"study-{torn}"
    proc = mdcpp(["study", str(study), "--out", str(out), "--workers", "1"])
    assert proc.returncode == 0, proc.stderr
    assert "moved to runs.rejected.csv" not in proc.stderr and "torn" not in proc.stderr
    assert not (out / "error.txt").exists()  # the failure it told of is over
    done = tmp_path / "study-1000000"

    def rows(folder: Path) -> set[tuple[str, ...]]:
        with (folder / "runs.csv").open(encoding="utf-8", newline="") as f:
            return {tuple(v for k, v in r.items() if k != "wall_s") for r in csv.DictReader(f)}

    assert rows(out) == rows(done) and len(rows(done)) == 16
    assert (out / "summary.json").read_bytes() == (done / "summary.json").read_bytes()


@contextlib.contextmanager
def small_tmpfs(where: Path, kib: int):
    """A tmpfs of ``kib`` KiB mounted at ``where`` (skips the test without the privilege)."""
    where.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root")
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={kib}k", "tmpfs", str(where)],
                          capture_output=True, text=True)
    if made.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {made.stderr.strip()}")
    try:
        yield where
    finally:
        subprocess.run(["umount", str(where)], check=True)


@pytest.mark.processes
def test_a_run_on_a_full_tmpfs_ends_with_one_line_and_whole_records(tmp_path):
    failed = {}
    for kib in (64, 128, 260, 300, 500, 700, 2048):
        with small_tmpfs(tmp_path / f"fs-{kib}", kib) as fs:
            out = fs / "run"
            proc = mdcpp(["run", str(FIG3), "--out", str(out)])
            failed[kib] = assert_clean_ending(proc, out)
            if kib >= 260:  # the trace and result.json fit: the figures after them did not
                assert {"result.json", "timing.json", "trace.jsonl"} <= assert_whole(out)
    assert failed[64] == failed[128] == "trace.jsonl" and failed[2048] is None
    assert len(set(failed.values())) >= 3  # the trace, a figure, ...: not always the same file
