"""What ``mdcpp report``, ``mdcpp mcap`` and the run page make of a run folder, whatever it holds
(``docs/records.md``, "What the tools accept"): a bad ``result.json`` or a file that cannot be
read is one error line (exit 2), a trace line that is not an event of the run is skipped and
counted in one warning line (exit 0), and the page shows the records' text as text.

Each case is a real small run's folder (``fuzz_targets.base_run_folder``) with one thing
changed; ``tests/test_fuzz.py`` runs the ``run_folder`` target over many such changes.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import TABLE1, scenario_dict
from fuzz_targets import (
    CI,
    base_run_folder,
    check_folder_commands,
    make_run_folder,
    run_cli,
    run_folder_edits,
)
from hypothesis import given, settings
from test_report_page import CHROMIUM, playwright_or_skip

from mdcpp_sim import RESULT_SCHEMA
from mdcpp_sim.output.replay import team_event_line
from mdcpp_sim.output.run_folder import MAX_RESULT_BYTES, blocked_mask
from mdcpp_sim.runner import run

ROOT = Path(__file__).resolve().parents[1]


def _copy(tmp_path: Path, edits: list | None = None) -> Path:
    return make_run_folder(edits or [], tmp_path / "run")


def _edit_result(folder: Path, change) -> None:  # noqa: ANN001
    data = json.loads((folder / "result.json").read_text(encoding="utf-8"))
    change(data)
    (folder / "result.json").write_text(json.dumps(data), encoding="utf-8")


def _insert_line(folder: Path, k: int, line: bytes) -> None:
    """``line`` as the trace's line ``k + 1``."""
    lines = (folder / "trace.jsonl").read_bytes().splitlines()
    lines.insert(k, line)
    (folder / "trace.jsonl").write_bytes(b"\n".join(lines) + b"\n")


def _error(folder: Path, command: str) -> str:
    code, err = run_cli([command, str(folder)])
    assert code == 2, err
    assert len(err.splitlines()) == 1 and err.startswith(f"mdcpp: error: {folder}"), err
    return err


def _both_fail(folder: Path) -> str:
    """The one error line ``mdcpp report`` and ``mdcpp mcap`` both give (the same)."""
    err = _error(folder, "report")
    assert _error(folder, "mcap") == err
    return err


def test_an_unedited_folder_gives_the_run_s_own_page_and_mcap_without_a_word(tmp_path):
    folder = _copy(tmp_path)
    for name, command in (("report.html", "report"), ("run.mcap", "mcap")):
        (folder / name).unlink()
        code, err = run_cli([command, str(folder)])
        assert (code, err) == (0, "")
        assert (folder / name).read_bytes() == (base_run_folder() / name).read_bytes()


# --- trace lines: skipped, counted, and the rest as if they were not there ---------------------

BAD_LINES = [
    (b"\xff\xfe\x00 binary junk \x80", "not UTF-8 text"),
    (b'{"t": 1.0, "type": "cov', "not JSON"),
    (b'{"t": NaN, "type": "covered", "robot": 1, "cell": [0, 0]}', "NaN is not a number"),
    (b'{"t": 1.0, "type": "move", "robot": 1, "mode": "transit", "from": [0, 1e999], '
     b'"to": [0, 0], "until": 2.0}', "number 1e999 out of range"),
    (b"[" * 100_000 + b"]" * 100_000, "nested too deep"),
    (b'{"t": 1, "type": "messages", "sent": 1' + b"0" * 5000 + b', "dropped": {}}',
     "not JSON"),
    (b"[1, 2]", "not a map"),
    (b'{"t": 1.0, "robot": 1}', "no 'type'"),
    (b'{"t": -5.0, "type": "covered", "robot": 1, "cell": [0, 0]}', "'t' is not a time"),
    (b'{"t": "1", "type": "covered", "robot": 1, "cell": [0, 0]}', "'t' is not a time"),
    (b'{"t": 1' + b"0" * 400 + b', "type": "covered", "robot": 1, "cell": [0, 0]}',
     "'t' is not a time"),  # an integer no float holds
    (b'{"t": 1.0, "type": "covered", "robot": 99, "cell": [0, 0]}',
     "'robot' is not a robot of the team"),
    (b'{"t": 1.0, "type": "covered", "robot": 1, "cell": [99, 0]}',
     "'cell' is not a cell of the grid"),
    (b'{"t": 1.0, "type": "move", "robot": 1, "mode": "transit", "from": "x", "to": [0, 0], '
     b'"until": 2.0}', "'from' and 'to' are not points"),
    (b'{"t": 1.0, "type": "move", "robot": 1, "mode": "transit", "from": [1' + b"0" * 400
     + b', 0], "to": [0, 0], "until": 2.0}', "'from' and 'to' are not points"),
    (b'{"t": 3.0, "type": "move", "robot": 1, "mode": "transit", "from": [0, 0], '
     b'"to": [0, 0], "until": 2.0}', "'until' is not a time from its 't' on"),
    (b'{"t": 1.0, "type": "paused", "robot": 1, "until": 1' + b"0" * 400 + b'}',
     "'until' is not a time from its 't' on"),  # an integer no float holds
    (b'{"t": 1.0, "type": "slowed", "robot": 1, "factor": "x"}', "'factor' is not a number > 0"),
    (b'{"t": 1.0, "type": "slowed", "robot": 1, "factor": 0}', "'factor' is not a number > 0"),
    (b'{"t": 1.0, "type": "joined", "robot": 1, "at": [1' + b"0" * 400 + b', 0]}',
     "'at' is not a point [x, y]"),
    (b'{"t": 1.0, "type": "messages", "sent": 3, "dropped": {"loss": "x"}}',
     "'dropped' is not a map of counts"),
    (b'{"t": 1.0, "type": "partition", "robot": 1, "members": "x", "cells": {}}',
     "'members' must be distinct robots of the team"),
    (b'{"t": 1.0, "type": "partition", "robot": 1, "members": [1], "cells": {"1": [[99, 0]]}}',
     "'cells' must be free cells of the grid"),
    (b'{"t": 1.0, "type": "partition", "robot": 1, "members": [1], "cells": {"1": [[3, 3]]}}',
     "'cells' must be free cells of the grid"),  # (3, 3) is an obstacle
    (b'{"t": 1.0, "type": "lock", "robot": 1, "rid": [1, 2], "x": NaN}', "not JSON"),
    (b'{"t": 1.0, "type": "no_such_kind", "robot": 1}', "not one its algorithm declares"),
]


@pytest.mark.parametrize("line,why", BAD_LINES, ids=[w for _, w in BAD_LINES])
def test_a_trace_line_that_is_not_an_event_of_the_run_is_skipped_and_counted(tmp_path, line,
                                                                              why):
    """Skipping the line gives exactly the page and the mcap of the run without it."""
    folder = _copy(tmp_path)
    _insert_line(folder, 40, line)
    lines = len((folder / "trace.jsonl").read_bytes().splitlines())
    for name, command in (("report.html", "report"), ("run.mcap", "mcap")):
        code, err = run_cli([command, str(folder)])
        assert code == 0, err
        assert err.startswith(f"mdcpp: warning: {folder / 'trace.jsonl'}: skipped 1 of "
                              f"{lines} lines that are not events of this run (first line "
                              f"41: "), err
        assert why in err and len(err.splitlines()) == 1, err
        assert (folder / name).read_bytes() == (base_run_folder() / name).read_bytes()


@pytest.mark.parametrize("value", [10**400, "x", math.nan, math.inf, None],
                         ids=["huge integer", "text", "nan", "inf", "null"])
def test_a_team_event_s_line_leaves_out_a_field_no_float_holds(value):
    """What a viewer logs of a team event shows what it can of an edited one, never raises."""
    assert team_event_line({"type": "paused", "robot": 2, "until": value}, 1.0) == \
        "robot 2 paused at t=1.0 s"
    assert team_event_line({"type": "slowed", "robot": 2, "factor": value}, 1.0) == \
        "robot 2 slowed at t=1.0 s"
    assert team_event_line({"type": "joined", "robot": 2, "at": [value, 0]}, 1.0) == \
        "robot 2 joined at t=1.0 s"
    assert team_event_line({"type": "paused", "robot": 2, "until": 3}, 1.0) == \
        "robot 2 paused at t=1.0 s until t=3.0 s"


def test_a_leg_that_would_end_after_the_run_is_taken(tmp_path):
    """A robot so slow that its leg ends past any time the tools stamp (the run ends first, at
    its time limit): the kernel's move event is the run's own, not skipped."""
    folder = _copy(tmp_path)
    _insert_line(folder, 40, b'{"t": 39.0, "type": "move", "robot": 1, "mode": "interact", '
                             b'"from": [35.0, 40.0], "to": [35.0, 35.0], "speed": 7.9e-10, '
                             b'"until": 6329764177.4}')
    code, err = run_cli(["report", str(folder)])
    assert (code, err) == (0, "")


def test_a_line_over_the_cap_is_skipped_without_being_read_whole(tmp_path):
    folder = _copy(tmp_path)
    cap = 2**20 + 64 * 36  # the 6 x 6 grid's
    _insert_line(folder, 3, b'{"t": 1, "type": "lock", "pad": "' + b"a" * (3 * cap) + b'"}')
    _insert_line(folder, 5, b"b" * (cap + 1))  # no newline within the cap: still one line
    code, err = run_cli(["report", str(folder)])
    assert code == 0 and "skipped 2 of" in err and f"(first line 4: over {cap} bytes)" in err
    assert (folder / "report.html").read_bytes() == \
        (base_run_folder() / "report.html").read_bytes()


def test_every_line_bad_still_gives_a_page_and_an_mcap(tmp_path):
    folder = _copy(tmp_path)
    (folder / "trace.jsonl").write_bytes(b"\x00" * 1000 + b"\n" + b"nope\n" * 3)
    for command in ("report", "mcap"):
        code, err = run_cli([command, str(folder)])
        assert code == 0 and "skipped 4 of 4 lines" in err, err


def test_an_empty_trace_gives_a_page_of_the_result_alone(tmp_path):
    folder = _copy(tmp_path)
    (folder / "trace.jsonl").write_bytes(b"")
    for command in ("report", "mcap"):
        assert run_cli([command, str(folder)]) == (0, "")


def test_a_plugin_that_fails_on_an_event_leaves_it_unnamed(tmp_path, monkeypatch):
    """A plugin's ``label`` and ``log`` read an agent's fields, checked as plain JSON only: when
    one raises, the event is shown without its name (numbered instead) or log line."""
    from mdcpp_sim.output import replay

    spec = replay._installed("mdcpp")

    def fails(e):  # noqa: ANN001, ANN202
        raise KeyError("rid")

    kinds = {name: dataclasses.replace(k, label=k.label and fails, log=k.log and fails)
             for name, k in spec.events.items()}
    broken = dataclasses.replace(spec, events=kinds)
    monkeypatch.setattr(replay, "_installed", lambda name: broken)
    folder = _copy(tmp_path)
    for command in ("report", "mcap"):
        assert run_cli([command, str(folder)]) == (0, "")
    text = (folder / "report.html").read_text(encoding="utf-8")
    assert '"name":"re-partition 1"' in text and "round 3.1" not in text


# --- result.json: checked whole, the error names the field ---------------------------------------

RESULT_EDITS = [
    ("config.grid.nx", lambda r: r["config"]["grid"].update(nx="x"),
     "config.grid.nx: must be an integer from 1 to 10000"),
    ("config.grid.nx", lambda r: r["config"]["grid"].update(nx=[6]),
     "config.grid.nx: must be an integer from 1 to 10000"),
    ("config.grid.cell", lambda r: r["config"]["grid"].update(cell=-1),
     "config.grid.cell: must be a size in metres"),
    ("config.grid.blocked", lambda r: r["config"]["grid"].update(blocked=[[99, 99]]),
     "config.grid.blocked: must be cells and {from, to} ranges of the grid"),
    ("config.grid.blocked", lambda r: r["config"]["grid"].update(
        blocked=[{"from": [0, 0], "to": "x"}]),
     "config.grid.blocked: must be cells and {from, to} ranges of the grid"),
    ("config.robots.team", lambda r: r["config"]["robots"]["team"][0].update(start="x"),
     "config.robots.team[0].start: must be a point [x, y] or null"),
    ("config.robots.team", lambda r: r["config"]["robots"]["team"][0].update(id=True),
     "config.robots.team[0].id: must be a robot id from 1 to 999999999"),
    ("config", lambda r: r.update(config="x"), "config: must be a map"),
    ("robots[0].id", lambda r: r["robots"][0].update(id="x"),
     "robots[0].id: must be a robot of the team"),
    ("robots[0].id", lambda r: r["robots"][0].update(id=[1]),
     "robots[0].id: must be a robot of the team"),
    ("robots[0].id", lambda r: r["robots"][0].update(id=True),  # True == 1, robot 1's id
     "robots[0].id: must be a robot of the team"),
    ("robots", lambda r: r["robots"].pop(), "robots: must be the team's robots"),
    ("robots[1].busy_time_s", lambda r: r["robots"][1].update(busy_time_s=None),
     "robots[1].busy_time_s: must be a number"),
    ("coverage_time_s", lambda r: r.update(coverage_time_s="x"),
     "coverage_time_s: must be a time"),
    ("end_time_s", lambda r: r.update(end_time_s=-1.0), "end_time_s: must be a time"),
    ("end_time_s", lambda r: r.update(end_time_s=2.0**40), "end_time_s: must be a time"),
    ("end_time_s", lambda r: r.update(end_time_s=10**400), "end_time_s: must be a time"),
    ("total_distance_m", lambda r: r.update(total_distance_m=10**400),
     "total_distance_m: must be a number"),
    ("robots[0].distance_m", lambda r: r["robots"][0].update(distance_m=-10**400),
     "robots[0].distance_m: must be a number"),
    ("targets", lambda r: r.update(targets=[[99, 0]]),
     "targets: must be a list of cells of the grid"),
    ("targets", lambda r: r.update(targets="x"), "targets: must be a list of cells of the grid"),
    ("messages.dropped", lambda r: r["messages"].update(dropped={"loss": "y"}),
     "messages.dropped: must be a map of counts"),
    ("messages", lambda r: r.update(messages=[]), "messages: must be a map"),
    ("invariants", lambda r: r["invariants"].pop("ownership_violations"),
     "invariants.ownership_violations: missing"),
    ("algorithm.name", lambda r: r["algorithm"].update(name="sweeping"),
     "algorithm.name: must be the config's 'mdcpp'"),
    ("algorithm.robots", lambda r: r["algorithm"].update(robots={}),
     "algorithm.robots: must be a list"),
    ("completed", lambda r: r.update(completed="yes"), "completed: must be true or false"),
    ("schema_version", lambda r: r.update(schema_version=RESULT_SCHEMA + 1),
     "not a result.json mdcpp wrote"),
]


@pytest.mark.parametrize("field,change,expected", RESULT_EDITS,
                         ids=[f"{f}-{k}" for k, (f, _, _) in enumerate(RESULT_EDITS)])
def test_a_result_json_field_of_the_wrong_type_is_one_error_naming_it(tmp_path, field, change,
                                                                      expected):
    folder = _copy(tmp_path)
    _edit_result(folder, change)
    assert f"{folder / 'result.json'}: {expected}" in _both_fail(folder)
    assert not (folder / "report.html.part").exists() and not (folder / "run.mcap.part").exists()


def test_an_algorithm_s_robot_figures_without_an_id_are_not_shown(tmp_path):
    """The algorithm's own figures are shown as they are: an entry of its ``robots`` without
    an integer ``id`` belongs to no robot, and is left out."""
    folder = _copy(tmp_path)
    _edit_result(folder, lambda r: r["algorithm"]["robots"].extend(
        [{"id": "x", "swap_pairs": 1}, "x", {"id": None}]))
    for command in ("report", "mcap"):
        assert run_cli([command, str(folder)]) == (0, "")


@pytest.mark.parametrize("text,expected", [
    ('"end_time_s": NaN', "not strict JSON (NaN is not a number in strict JSON)"),
    ('"end_time_s": -Infinity', "not strict JSON (-Infinity is not a number in strict JSON)"),
    ('"end_time_s": 1e999', "not strict JSON (number 1e999 out of range)"),
    ('"end_time_s": ' + "9" * 5000, "not strict JSON (Exceeds the limit"),
])
def test_a_result_json_number_json_does_not_have_is_refused(tmp_path, text, expected):
    folder = _copy(tmp_path)
    path = folder / "result.json"
    data = json.loads(path.read_text(encoding="utf-8"))
    path.write_text(json.dumps(data, indent=2).replace(
        f'"end_time_s": {json.dumps(data["end_time_s"])}', text), encoding="utf-8")
    assert f"{path}: {expected}" in _both_fail(folder)


def test_a_truncated_or_binary_result_json_is_one_error(tmp_path):
    folder = _copy(tmp_path)
    path = folder / "result.json"
    text = path.read_bytes()
    path.write_bytes(text[:len(text) // 2])
    assert f"{path}: not JSON (line " in _both_fail(folder)
    path.write_bytes(b"\xef\xbb\xbf" + text)
    assert f"{path}: not JSON (line 1: Unexpected UTF-8 BOM" in _both_fail(folder)
    path.write_bytes(bytes(range(256)))
    assert f"{path}: not UTF-8 text (byte 128)" in _both_fail(folder)
    path.write_bytes(b"[" * 100_000)
    assert f"{path}: not JSON mdcpp wrote (nested too deep)" in _both_fail(folder)


def test_a_result_json_larger_than_any_run_writes_is_not_read(tmp_path):
    folder = _copy(tmp_path)
    with (folder / "result.json").open("r+b") as f:  # sparse: nothing is written to disk
        f.truncate(MAX_RESULT_BYTES + 1)
    assert (f"{folder / 'result.json'}: over {MAX_RESULT_BYTES // 2**20} MiB, larger than any "
            f"record mdcpp writes") in _both_fail(folder)


# --- files where records should be ---------------------------------------------------------------

@pytest.mark.parametrize("name", ["result.json", "trace.jsonl"])
@pytest.mark.parametrize("edit,expected", [
    ("folder", "a folder"), ("devnull", "not a regular file"),
    ("devzero", "not a regular file"), ("loop", "cannot read: Too many levels of symbolic links"),
])
def test_a_record_that_is_not_a_file_is_one_error(tmp_path, name, edit, expected):
    folder = _copy(tmp_path, [("file", name, edit, 0)])
    assert f"{folder / name}: {expected}" in _both_fail(folder)


def test_a_record_fifo_is_not_opened(tmp_path):
    """Opening a FIFO would wait for a writer forever."""
    folder = _copy(tmp_path)
    (folder / "trace.jsonl").unlink()
    os.mkfifo(folder / "trace.jsonl")
    assert f"{folder / 'trace.jsonl'}: not a regular file" in _both_fail(folder)


@pytest.mark.parametrize("name", ["result.json", "trace.jsonl"])
def test_a_missing_record_is_one_error(tmp_path, name):
    folder = _copy(tmp_path, [("file", name, "missing", 0)])
    assert (f"{folder}: no {name} (not a run folder, or a run that did not finish writing its "
            f"records)") in _both_fail(folder)


@pytest.mark.parametrize("name,command", [("report.html", "report"), ("run.mcap", "mcap")])
def test_a_folder_where_the_output_goes_is_one_error_and_leaves_nothing(tmp_path, name,
                                                                        command):
    folder = _copy(tmp_path, [("file", name, "folder", 0)])
    code, err = run_cli([command, str(folder)])
    assert (code, err) == (1, f"mdcpp: error: cannot write {folder / name}: Is a directory "
                              f"(EISDIR)\n")
    assert not (folder / f"{name}.part").exists()
    assert (folder / name / "x").is_file()  # what was there is left alone


_FULL_DISK = ("import resource, signal, sys; signal.signal(signal.SIGXFSZ, signal.SIG_IGN); "
              "resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096)); "
              "from mdcpp_sim.cli import main; sys.exit(main(sys.argv[1:]))")
"""``mdcpp ARGV`` where no file can grow past 4 KiB: a write fails as on a full disk."""


@pytest.mark.parametrize("keep", [False, True], ids=["none-before", "one-before"])
@pytest.mark.parametrize("name,command,why", [
    ("report.html", "report", "File too large (EFBIG)"),
    ("run.mcap", "mcap", "File too large (EFBIG)"),
])
def test_a_write_that_fails_midway_is_one_error_and_leaves_the_file_as_it_was(tmp_path, name,
                                                                            command, why,
                                                                            keep):
    folder = _copy(tmp_path)
    if not keep:
        (folder / name).unlink()
    proc = subprocess.run([sys.executable, "-c", _FULL_DISK, command, str(folder)],
                          capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr == f"mdcpp: error: cannot write {folder / name}: {why}\n"
    assert len(proc.stderr.splitlines()) == 1, proc.stderr
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        {"result.json", "trace.jsonl", "timing.json", "report.html", "run.mcap"}
        - ({name} if not keep else set()))  # no .part
    if keep:
        assert (folder / name).read_bytes() == (base_run_folder() / name).read_bytes()


@pytest.mark.parametrize("stale", ["symlink", "fifo", "file"])
@pytest.mark.parametrize("name,command", [("report.html", "report"), ("run.mcap", "mcap")])
def test_a_stale_temporary_file_is_replaced_never_written_through(tmp_path, name, command,
                                                                  stale):
    """A ``.part`` left in the folder (a symlink to a file elsewhere, a FIFO that would wait
    for a reader forever) is removed before the new file is written."""
    folder = _copy(tmp_path)
    (folder / name).unlink()
    part, elsewhere = folder / f"{name}.part", tmp_path / "elsewhere.txt"
    elsewhere.write_text("not yours", encoding="utf-8")
    if stale == "symlink":
        part.symlink_to(elsewhere)
    elif stale == "fifo":
        os.mkfifo(part)
    else:
        part.write_bytes(b"half a file")
    assert run_cli([command, str(folder)]) == (0, "")
    assert not part.exists() and not part.is_symlink()
    assert not (folder / name).is_symlink()
    assert (folder / name).read_bytes() == (base_run_folder() / name).read_bytes()
    assert elsewhere.read_text(encoding="utf-8") == "not yours"


# --- real runs the reader takes whole -----------------------------------------------------------

def _run(tmp_path: Path, data: dict, **kw) -> Path:  # noqa: ANN003
    out = tmp_path / "run"
    run(data, out=out, figures=False, report=True, mcap=True, say=lambda text: None, **kw)
    return out


@pytest.mark.parametrize("ids", [(1, 70_000), (1, 999_999_999)])
def test_robot_ids_up_to_the_scenario_s_limit_make_a_page_and_an_mcap(tmp_path, ids):
    """The page counts cells by robot, and ``/grid`` holds 16-bit ids: an id of 999999999 is
    neither an index of 10^9 counts nor a 16-bit number (65535 in ``/grid``)."""
    team = copy.deepcopy(TABLE1[:2])
    for spec, robot_id in zip(team, ids, strict=True):
        spec["id"] = robot_id
    folder = _run(tmp_path, scenario_dict(grid={"nx": 6, "ny": 6, "cell": 10.0},
                                          robots={"start": [0.0, 0.0], "team": team},
                                          algorithm={"name": "mdcpp"}))
    for command in ("report", "mcap"):
        assert run_cli([command, str(folder)]) == (0, "")
    text = (folder / "report.html").read_text(encoding="utf-8")
    assert f'"id":{ids[1]}' in text


def test_team_events_failures_and_obstacles_read_back_with_nothing_skipped(tmp_path):
    team = [*copy.deepcopy(TABLE1), {**TABLE1[0], "id": 5}]
    data = scenario_dict(
        grid={"nx": 8, "ny": 8, "cell": 10.0, "blocked": [{"from": [3, 3], "to": [4, 4]}]},
        targets={"cells": [[0, 0], [7, 7]]}, robots={"start": [0.0, 0.0], "team": team},
        algorithm={"name": "mdcpp", "failures": "reclaim"},
        events=[{"t": 20, "robot": 1, "do": "pause", "until": 60},
                {"t": 30, "robot": 2, "do": "slow", "factor": 0.5},
                {"t": 40, "robot": 5, "do": "join"}, {"t": 50, "robot": 3, "do": "fail"}])
    folder = _run(tmp_path, data)
    types = {json.loads(line)["type"] for line in (folder / "trace.jsonl").open()}
    assert {"paused", "slowed", "joined", "failed", "partition"} <= types
    for command in ("report", "mcap"):
        assert run_cli([command, str(folder)]) == (0, "")


@pytest.mark.slow
def test_a_folder_too_large_for_memory_is_one_error(tmp_path):
    """A ``result.json`` that claims a grid of 10^8 cells, read where memory is short."""
    folder = _copy(tmp_path)
    _edit_result(folder, lambda r: r["config"]["grid"].update(nx=10_000, ny=10_000))
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (2**31, 2**31)); "
            "from mdcpp_sim.cli import main; sys.exit(main(['report', sys.argv[1]]))")
    proc = subprocess.run([sys.executable, "-c", code, str(folder)], capture_output=True,
                          text=True, timeout=120, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == f"mdcpp: error: {folder}: too large for this machine's memory\n"


def test_blocked_mask_is_the_cells_and_ranges():
    items = [[0, 0], {"from": [1, 1], "to": [3, 2]}, [2, 2], {"from": [4, 0], "to": [4, 0]}]
    mask = blocked_mask(items, 5, 4)
    cells = {(0, 0), (4, 0)} | {(i, j) for i in range(1, 4) for j in range(1, 3)}
    assert {(i, j) for j, i in zip(*mask.nonzero(), strict=True)} == cells
    assert not blocked_mask([], 5, 4).any()


# --- the page --------------------------------------------------------------------------------

HOSTILE = "<img src=x onerror=window.HACKED=1>__DATA__</script><!--<script>"


def _hostile_folder(tmp_path: Path) -> Path:
    """The run with markup in every text of its records the page shows: the scenario's name,
    the reason it stopped, the algorithm's figures' names and a round's name (from an agent's
    fields); and some trace lines to skip."""
    folder = _copy(tmp_path, [("line", 30, "junk", b"\xff junk"),
                              ("line", 60, "nan", b""), ("line", 90, "deep", b"")])

    def change(r: dict) -> None:
        r["scenario"] = r["config"]["name"] = HOSTILE
        r["completed"], r["reason"] = False, HOSTILE
        r["algorithm"][HOSTILE] = 1
        r["algorithm"]["robots"][0][HOSTILE] = 2

    _edit_result(folder, change)
    lines = (folder / "trace.jsonl").read_bytes().splitlines()
    for k, line in enumerate(lines):
        e = json.loads(line) if line.startswith(b"{") else {}
        if e.get("type") == "partition" and not e.get("initial"):
            e["rid"] = [HOSTILE, 1]
            lines[k] = json.dumps(e).encode()
    (folder / "trace.jsonl").write_bytes(b"\n".join(lines) + b"\n")
    return folder


def test_the_page_embeds_the_records_text_as_data_only(tmp_path):
    folder = _hostile_folder(tmp_path)
    code, err = run_cli(["report", str(folder)])
    assert code == 0 and "skipped 3 of" in err, err
    text = (folder / "report.html").read_text(encoding="utf-8")
    script = text[text.index("<script>"):]
    assert script.count("</script>") == 1 and "<!--" not in script
    assert "<img" not in text.replace("&lt;img", "")  # the title is escaped, the data \u003c


def _page_errors(browser, path: Path) -> tuple[list[str], object]:  # noqa: ANN001
    errors: list[str] = []
    page = browser.new_page(viewport={"width": 1300, "height": 1000})
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(path.as_uri())
    page.wait_for_selector("#status[data-ready='1']", state="attached", timeout=20_000)
    page.locator("#slider").fill("1000")
    page.locator("#slider").fill("500")
    return errors, page


@pytest.mark.slow
def test_the_page_shows_markup_in_the_records_as_text(tmp_path):
    folder = _hostile_folder(tmp_path)
    assert run_cli(["report", str(folder)])[0] == 0
    with playwright_or_skip() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        errors, page = _page_errors(browser, folder / "report.html")
        assert page.evaluate("window.HACKED") is None
        assert page.locator("img").count() == 0
        assert HOSTILE in page.locator("#summary").inner_text()
        shown = " ".join(HOSTILE.replace("_", " ").split())  # a figure's name, as HTML shows it
        assert f"mdcpp: {shown}" in page.locator("#summary").inner_text()
        assert shown in page.locator("#robot-figures").inner_text()
        assert f"round {HOSTILE}.1" in page.locator("#partitions-table").inner_text()
        assert HOSTILE in page.title()
        browser.close()
    assert errors == []


@pytest.mark.slow
def test_the_page_of_any_folder_the_report_takes_opens_without_an_error(tmp_path_factory):
    """The run_folder target's folders that ``mdcpp report`` takes, each page opened in
    Chromium and moved to two times: no script error."""
    opened: list[str] = []
    with playwright_or_skip() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])

        @settings(CI, max_examples=25)
        @given(run_folder_edits())
        def open_page(edits):  # noqa: ANN001, ANN202
            folder = make_run_folder(edits, tmp_path_factory.mktemp("page") / "run")
            outcome = check_folder_commands(folder)
            if not outcome.startswith("report:ok"):
                return
            errors, page = _page_errors(browser, folder / "report.html")
            page.close()
            assert errors == [], edits
            opened.append(outcome)

        open_page()
        browser.close()
    assert len(opened) >= 10
