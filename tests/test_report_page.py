"""``report.html``: the data a run's page embeds (exact, from small runs), the pages in a real
browser (the system's Chromium driven by playwright), and ``mdcpp run``'s progress line."""

from __future__ import annotations

import json
import os
import pty
import re
import select
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import TABLE1, run_dict, scenario_dict

from mdcpp_sim.cli import main
from mdcpp_sim.output.progress import RunProgress
from mdcpp_sim.output.replay import Replay, read_trace
from mdcpp_sim.output.report import (
    MAX_FRAMES,
    MODE_BINS,
    _mode_bins,
    run_report_data,
    study_report_data,
    write_report,
)

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = "/usr/bin/chromium"


SMALL = scenario_dict(grid={"nx": 6, "ny": 6, "cell": 10.0},
                      targets={"cells": [[0, 0], [2, 3], [5, 5], [4, 1]]},
                      robots={"start": [0.0, 0.0], "jitter": 0.5, "team": TABLE1},
                      algorithm={"name": "mdcpp"})


def _small_mdcpp():
    """A 6 x 6 MDCPP run with four robots (rounds happen), its trace and its result."""
    trace: list = []
    outcome = run_dict(SMALL, trace)
    return outcome, trace, json.loads(json.dumps(outcome.result))


def test_mode_bins_take_the_mode_of_most_of_each_bin():
    parts = [(0.0, 1.0, "transit"), (1.0, 3.0, "detect"), (3.0, 3.4, "interact")]
    assert _mode_bins(parts, 4.0, 4) == "TDD-"  # the last bin is 0.4 s interacting, 0.6 idle
    assert _mode_bins([], 0.0, 3) == "---"


def test_embedded_data_is_the_run_exactly():
    outcome, trace, result = _small_mdcpp()
    world = outcome.world
    d = run_report_data(result, iter(trace))
    nx = d["grid"]["nx"]
    assert d["grid"] == {"nx": 6, "ny": 6, "cell": 10.0}
    assert d["end"] == round(result["coverage_time_s"], 3)
    assert max(d["cover_t"]) == d["end"]  # the slider's end shows the last cell covered
    # coverage: each cell's first covering time and robot
    for (i, j), t in world.covered_at.items():
        assert d["cover_t"][j * nx + i] == round(t, 3)
        assert d["cover_by"][j * nx + i] == world.covered_by[(i, j)]
    assert None not in d["cover_t"]
    assert sorted(d["targets"]) == sorted(j * nx + i for i, j in world.targets)
    # re-partitions: one per committed round, moving exactly the cells the ledger counted
    rounds = [s for s in world.partitions if not s.event.get("initial")]
    assert result["algorithm"]["rounds"] > 0
    assert len(d["partitions"]) == result["algorithm"]["rounds"]
    assert [r["moved"] for r in d["partitions"]] == [s.cells_moved for s in rounds]
    assert sum(r["moved"] for r in d["partitions"]) == result["algorithm"]["cells_moved"]
    assert (sum(1 for r in d["partitions"] if r["moved"])
            == result["algorithm"]["rounds_moving_cells"])
    for r in d["partitions"]:
        assert sum(n for _, _, n in r["flows"]) == r["moved"] == len(r["changes"])
    # the first partition gives every cell an owner
    assert 0 not in d["owner0"]
    # frames: bounded, from 0 to the end; positions exact at the ends
    t = d["frames"]["t"]
    assert 2 <= len(t) <= MAX_FRAMES and t[0] == 0 and t[-1] == round(d["end"], 3)
    for rid, body in outcome.bodies.items():
        assert d["frames"]["pos"][str(rid)][-1] == [round(v, 2) for v in body.waypoints[-1][1]]
        assert d["frames"]["left"][str(rid)][-1] == 0  # every cell covered at the end
        assert len(d["modes"][str(rid)]) == MODE_BINS
    # messages: running totals reach the result's: messages sent, copies dropped by cause
    dropped = {k: v for k, v in result["messages"]["dropped"].items() if k != "malformed"}
    assert d["frames"]["sent"][-1] == result["messages"]["sent"] > 0
    assert {k: v[-1] for k, v in d["frames"]["dropped"].items()} == dropped
    assert d["frames"]["sent"] == sorted(d["frames"]["sent"])
    assert d["summary"]["messages"] == {
        "sent": result["messages"]["sent"], "copies": result["messages"]["copies"],
        "delivered": result["messages"]["delivered"], "dropped": dropped, "malformed": 0}
    # per-robot totals are the result's, and busy time and distance so far reach them
    assert [r["busy_s"] for r in d["robots"]] == [r["busy_time_s"] for r in result["robots"]]
    for r in result["robots"]:
        assert d["frames"]["busy"][str(r["id"])][-1] == pytest.approx(r["busy_time_s"], abs=1e-3)
        assert d["frames"]["distance"][str(r["id"])][-1] == pytest.approx(r["distance_m"],
                                                                          abs=1e-3)
        assert d["frames"]["busy"][str(r["id"])] == sorted(d["frames"]["busy"][str(r["id"])])
    # each starts with its share of the first partition to cover; nobody failed or paused
    assert [r["to_cover"] for r in d["robots"]] == [
        d["owner0"].count(r["id"]) for r in d["robots"]]
    assert sum(r["to_cover"] for r in d["robots"]) == 36
    assert all(r["failed_t"] is None and r["paused"] == [] for r in d["robots"])
    # named as MDCPP names its rounds, by the trace's round id
    events = [e for e in trace if e["type"] == "partition" and not e.get("initial")]
    assert [r["name"] for r in d["partitions"]] == [
        f"round {e['rid'][0]}.{e['rid'][1]}, leader {e['leader']}" for e in events]


def test_cells_left_add_up_to_the_uncovered_cells_at_every_frame():
    outcome, trace, result = _small_mdcpp()
    d = run_report_data(result, iter(trace))
    cover = np.array(d["cover_t"], dtype=float)
    for k, t in enumerate(d["frames"]["t"]):
        left = sum(v[k] for v in d["frames"]["left"].values())
        assert left == int((cover > t).sum())


def test_messages_trace_events_do_not_change_the_result():
    """The ``messages`` events a run's trace now carries are only read: the run with a trace
    equals the run without one."""
    _, trace, result = _small_mdcpp()
    assert json.loads(json.dumps(run_dict(SMALL).result)) == result
    msgs = [e for e in trace if e["type"] == "messages"]
    assert msgs and msgs[-1]["sent"] == result["messages"]["sent"]


def test_report_command_rebuilds_the_page_and_names_bad_folders(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(ROOT / "scenarios/paper_fig3.yaml"), "--set", "grid.nx=6",
                 "--set", "grid.ny=6", "--set", "targets={cells: [[0, 0], [5, 5]]}", "--no-figures",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    page = out / "report.html"
    assert f"report: {page}" in printed
    first = page.read_text(encoding="utf-8")
    page.unlink()
    assert main(["report", str(out)]) == 0
    assert page.read_text(encoding="utf-8") == first  # the same page from the records alone
    assert "https://" not in first and "http://" not in first  # nothing fetched: offline
    assert main(["report", str(tmp_path)]) == 2
    assert "neither a run folder" in capsys.readouterr().err
    (out / "report.html").unlink()
    assert main(["run", str(ROOT / "scenarios/paper_fig3.yaml"), "--set", "grid.nx=6",
                 "--set", "grid.ny=6", "--set", "targets={cells: [[0, 0], [5, 5]]}", "--no-figures",
                 "--no-report", "--out", str(out), "--force"]) == 0
    assert not page.exists()


# --- in a real browser ----------------------------------------------------------------------

def playwright_or_skip():  # noqa: ANN201
    """Playwright's context manager, driving the system's Chromium (skipped without it, but in
    CI, which installs it)."""
    if not Path(CHROMIUM).exists():
        if os.environ.get("CI"):
            pytest.fail(f"{CHROMIUM} is missing (.ci/run installs it)")
        pytest.skip(f"{CHROMIUM} is missing (apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api")
    return sync_api.sync_playwright()


def _open(pw, path: Path, errors: list[str]):
    browser = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
    page = browser.new_page(viewport={"width": 1300, "height": 1000})
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(path.as_uri())
    page.wait_for_selector("#status[data-ready='1']", state="attached")
    return browser, page


def _pixel_spread(png: bytes) -> float:
    import io

    from PIL import Image

    return float(np.asarray(Image.open(io.BytesIO(png)).convert("L"), dtype=float).std())


@pytest.fixture(scope="module")
def fig3_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fig3") / "run"
    assert main(["run", str(ROOT / "scenarios/paper_fig3.yaml"), "--no-figures",
                 "--out", str(out)]) == 0
    return out


@pytest.mark.slow
def test_run_page_in_chromium(fig3_run, tmp_path):
    committed = sum(1 for e in read_trace(fig3_run / "trace.jsonl")
                    if e["type"] == "partition" and not e.get("initial"))
    result = json.loads((fig3_run / "result.json").read_text())
    errors: list[str] = []
    with playwright_or_skip() as pw:
        browser, page = _open(pw, fig3_run / "report.html", errors)
        status = page.locator("#status")
        assert status.get_attribute("data-covered") == "0"
        markers = page.locator(".partition-marker")
        assert markers.count() == committed == result["algorithm"]["rounds"]
        assert status.get_attribute("data-partitions") == str(committed)
        # each named as MDCPP names its rounds, by trigger and counter, with its leader
        assert re.match(r"round \d+\.\d+, leader \d+ at ", markers.first.get_attribute("title"))
        page.locator("#slider").fill("1000")  # the end of the run
        assert status.get_attribute("data-covered") == status.get_attribute("data-cells") \
            == str(result["cells_total"])
        assert status.get_attribute("data-partitions-passed") == str(committed)
        page.locator("#slider").fill("380")
        shot = page.screenshot(full_page=True, path=str(tmp_path / "run.png"))
        assert _pixel_spread(shot) > 20  # not blank
        page.locator(".partition-marker.moved").first.click()  # it jumps the clock to it
        first_moving = next(r for r in json.loads(_embedded(fig3_run))["partitions"]
                            if r["moved"])
        assert float(status.get_attribute("data-t")) == pytest.approx(first_moving["t"],
                                                                      abs=1e-6)
        page.locator("#play").click()
        page.wait_for_function("Number(document.getElementById('status').dataset.t) > "
                               f"{first_moving['t']}")
        browser.close()
    assert errors == []


FAILING = scenario_dict(grid={"nx": 8, "ny": 8, "cell": 10.0},
                        targets={"cells": [[0, 0], [2, 3], [5, 5], [4, 1], [7, 7]]},
                        robots={"start": [0.0, 0.0], "jitter": 0.5, "team": TABLE1},
                        algorithm={"name": "mdcpp", "failures": "reclaim"},
                        events=[{"t": 100, "robot": 3, "do": "fail"},
                                {"t": 150, "robot": 2, "do": "pause", "until": 300}])
"""8 x 8 cells, four robots: robot 3 fails at 100 s, robot 2 is paused from 150 to 300 s; with
``failures: reclaim`` robots are presumed dead, their cells reclaimed, and robot 2 hands back
what it still held of what it reclaimed before its pause."""


@pytest.fixture(scope="module")
def failing_run(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("failing")
    (folder / "s.yaml").write_text(yaml.safe_dump(FAILING), encoding="utf-8")
    assert main(["run", str(folder / "s.yaml"), "--no-figures", "--quiet",
                 "--out", str(folder / "run")]) == 0
    return folder / "run"


def _moved_by_partition(trace: list[dict], nx: int) -> list[list[int]]:
    """The cells (as j * nx + i) each re-partition gave another owner, as the trace's viewers
    fold it (:class:`Replay`), apart from the page's own reckoning."""
    replay, out = Replay(), []
    for e in trace:
        moved = replay.apply(e)
        if e["type"] == "partition" and not e.get("initial"):
            out.append(sorted(j * nx + i for (i, j), _, _ in
                              ((m.cell, m.before, m.after) for m in moved)))
    return out


@pytest.mark.slow
def test_failures_reclaims_and_the_cells_of_a_selected_partition_in_chromium(failing_run):
    trace = list(read_trace(failing_run / "trace.jsonl"))
    result = json.loads((failing_run / "result.json").read_text())
    end = round(result["coverage_time_s"], 3)
    kinds = Counter(e["type"] for e in trace)
    assert all(kinds[k] for k in ("failed", "paused", "presumed", "reclaimed", "hand_back"))
    # (not result.json's cells_moved here: the kernel's ledger also holds the claims of a
    # robot cut off from its team, which rounds of its own gave it; the trace's partitions
    # say only who was given each cell last)
    moved = _moved_by_partition(trace, 8)
    assert sum(map(len, moved)) > 0
    errors: list[str] = []
    with playwright_or_skip() as pw:
        browser, page = _open(pw, failing_run / "report.html", errors)
        status = page.locator("#status")

        def at(t: float, robot: int) -> str:
            page.locator("#slider").fill(str(round(t / end * 1000)))
            assert float(status.get_attribute("data-t")) == pytest.approx(t, abs=end / 1000)
            return page.locator(f"#robots tr[data-robot='{robot}'] td.now").inner_text()

        # robot 3 fails at 100 s: its row says so from then on, never before
        assert "failed" not in at(95.0, 3) and "failed" not in at(0.0, 3)
        assert at(105.0, 3).startswith("failed at 100.0 s") and "failed" in at(end, 3)
        assert at(200.0, 2).startswith("paused") and not at(320.0, 2).startswith("paused")
        # its idle time stops with its failure: at the end it is 100 s less its busy time
        at(end, 3)
        busy = next(r["busy_time_s"] for r in result["robots"] if r["id"] == 3)
        shown = page.locator("#robots tr[data-robot='3'] td").nth(4).inner_text().strip()
        assert shown == f"{busy:.0f} / {100.0 - busy:.0f}"
        # every failure, presumption, reclaim and hand-back is a mark on the timeline
        for kind in ("failed", "paused", "presumed", "reclaimed", "hand_back"):
            marks = page.locator(f".event-mark[data-kind='{kind}']")
            assert marks.count() == kinds[kind], kind
        reclaims = [e for e in trace if e["type"] == "reclaimed"]
        mark = page.locator(".event-mark[data-kind='reclaimed']").first
        assert re.match(r"round \d+\.\d+ reclaimed \d+ cells of robot \d",
                        mark.get_attribute("title"))
        mark.click()  # selects it: the clock jumps there, the map outlines its cells
        assert float(status.get_attribute("data-t")) == pytest.approx(reclaims[0]["t"], abs=1e-3)
        assert status.get_attribute("data-highlighted") == ",".join(
            str(j * 8 + i) for i, j in sorted({(i, j) for i, j in reclaims[0]["cells"]},
                                              key=lambda c: c[1] * 8 + c[0]))
        # selecting a re-partition (its mark, or its row) outlines exactly the cells it moved
        markers = page.locator(".partition-marker")
        assert markers.count() == len(moved) == result["algorithm"]["rounds"]
        for k, cells in enumerate(moved):
            markers.nth(k).click()
            assert status.get_attribute("data-selected") == f"partition:{k}"
            assert status.get_attribute("data-highlighted") == ",".join(map(str, cells))
        k = next(k for k, cells in enumerate(moved) if cells)
        page.locator(".event-mark").first.click()
        page.locator(f"#partitions-table tr[data-partition='{k}']").click()
        assert status.get_attribute("data-highlighted") == ",".join(map(str, moved[k]))
        assert _pixel_spread(page.screenshot(full_page=True)) > 20
        browser.close()
    assert errors == []


def _embedded(run: Path) -> str:
    text = (run / "report.html").read_text(encoding="utf-8")
    return re.search(r"const DATA = (\{.*?\});\n", text, re.S).group(1)


@pytest.mark.slow
@pytest.mark.processes
def test_study_page_in_chromium(tmp_path):
    out = tmp_path / "study"
    assert main(["study", str(ROOT / "scenarios/paper_fig4.yaml"), "--trials", "2",
                 "--workers", "1", "--out", str(out)]) == 0
    errors: list[str] = []
    with playwright_or_skip() as pw:
        browser, page = _open(pw, out / "report.html", errors)
        status = page.locator("#status")
        assert status.get_attribute("data-groups") == "7"  # sweeping, static, 5 MDCPP ranges
        assert status.get_attribute("data-runs") == "14"
        assert page.locator("#runs-table tr").count() == 15
        assert "keeps no run's records" in page.locator("#kept").inner_text()
        box = page.locator("#time").bounding_box()
        page.mouse.move(box["x"] + 60 + (box["width"] - 70) / 14, box["y"] + box["height"] - 75)
        assert "Sweeping" in page.locator("#tip").inner_text()  # hover values
        assert _pixel_spread(page.screenshot()) > 20
        browser.close()
    assert errors == []
    (out / "report.html").unlink()
    assert write_report(out) == out / "report.html"


# --- progress -------------------------------------------------------------------------------

def _run_in_pty(args: list[str], cwd: Path) -> tuple[int, str]:
    """Run ``mdcpp`` with stderr (and stdout) on a pseudo-terminal; returns status and output."""
    main_fd, other = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "mdcpp_sim.cli", *args], cwd=cwd,
                            stdin=subprocess.DEVNULL, stdout=other, stderr=other)
    os.close(other)
    chunks = []
    while True:
        ready, _, _ = select.select([main_fd], [], [], 120)
        if not ready:
            break
        try:
            data = os.read(main_fd, 65536)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    os.close(main_fd)
    return proc.wait(timeout=120), b"".join(chunks).decode(errors="replace")


@pytest.mark.slow
@pytest.mark.processes
def test_progress_on_a_terminal_only_and_never_changes_the_result(tmp_path):
    # spawned agents make this a run of several seconds (in-process it now takes about 1.3 s,
    # too close to the line's 2 s delay), so the line is surely due
    big = ["run", str(ROOT / "scenarios/paper_fig3.yaml"), "--set", "grid.nx=56",
           "--set", "grid.ny=56", "--no-figures", "--no-report", "--agents", "spawn"]
    status, text = _run_in_pty([*big, "--out", str(tmp_path / "tty")], tmp_path)
    assert status == 0
    timing = json.loads((tmp_path / "tty" / "timing.json").read_text())
    if timing["setup_s"] + timing["run_s"] < RunProgress.DELAY_S + 0.3:
        pytest.skip("this machine ran the run too fast for the progress line to be due")
    assert re.search(r"covered \d+/3136 cells .*t = \d+ s simulated, \d+ s wall", text), text
    status, quiet = _run_in_pty([*big, "--quiet", "--out", str(tmp_path / "quiet")], tmp_path)
    assert status == 0 and "simulated" not in quiet
    piped = subprocess.run([sys.executable, "-m", "mdcpp_sim.cli", *big, "--out",
                            str(tmp_path / "pipe")], cwd=tmp_path, capture_output=True,
                           text=True, timeout=300)
    assert piped.returncode == 0 and "simulated" not in piped.stderr
    results = {name: (tmp_path / name / "result.json").read_bytes()
               for name in ("tty", "quiet", "pipe")}
    assert results["tty"] == results["quiet"] == results["pipe"]


def test_the_study_page_does_not_depend_on_the_order_workers_finished_in(tmp_path):
    """runs.csv rows arrive in completion order; the page's rows are in (arm, sweep, trial)."""
    def row(arm: str, trial: int) -> dict[str, str]:
        return {"arm": arm, "sweep_value": "", "trial": str(trial), "seed": str(100 + trial),
                "completed": "true", "coverage_time_s": str(1000.0 + trial),
                "total_distance_m": "1.0", "ratio_to_fluid_bound": "1.5",
                "ratio_to_blind_bound": "1.2", "rounds": "3",
                "cells_moved": "4", "messages_sent": "5", "error": ""}

    rows = [row("mdcpp", 1), row("sweeping", 0), row("mdcpp", 0), row("sweeping", 1)]
    a = study_report_data({}, rows, tmp_path)
    b = study_report_data({}, rows[::-1], tmp_path)
    assert a == b
    assert [(r["arm"], r["trial"]) for r in a["runs"]] == [
        ("mdcpp", 0), ("mdcpp", 1), ("sweeping", 0), ("sweeping", 1)]


# --- the page's data from hand-made traces ---------------------------------------------------

def _hand_result(nx: int, ny: int, ids: list[int], algorithm: str = "sweeping",
                 end: float = 10.0) -> dict:
    """A ``result.json`` of a run that stopped at ``end``, with what the page reads of it."""
    return {"config": {"grid": {"nx": nx, "ny": ny, "cell": 10.0},
                       "robots": {"start": [0.0, 0.0], "team": [{"id": i} for i in ids]}},
            "robots": [{"id": i, "busy_time_s": 0.0, "idle_time_s": end, "distance_m": 0.0,
                        "cells_covered": 0} for i in ids],
            "algorithm": {"name": algorithm}, "scenario": "hand", "seed": 0,
            "completed": False, "reason": "interrupted", "coverage_time_s": None,
            "end_time_s": end, "cells_total": nx * ny, "cells_covered": 0, "target_cells": 0,
            "total_distance_m": 0.0, "fluid_bound_s": 1.0, "ratio_to_fluid_bound": None,
            "blind_bound_s": 2.0, "ratio_to_blind_bound": None,
            "messages": {}, "failures": [], "targets": [],
            "invariants": {"double_covered_cells": 0, "ownership_violations": 0}}


def _partition(t: float, cells: dict, **more) -> dict:
    return {"t": t, "type": "partition", "robot": 1, "members": [1, 2], "cells": cells, **more}


def test_each_re_partition_moves_exactly_the_cells_whose_owner_it_changed():
    """3 x 2 cells (index j * 3 + i): the first partition gives robot 1 cells 0, 1 and its goal
    3, robot 2 cells 4, 5 and its goal 2; each later one lists cells, and moves those of them
    it gives another owner than the last partition did."""
    trace = [
        _partition(0.0, {"1": [[0, 0], [1, 0]], "2": [[1, 1], [2, 1]]}, initial=True,
                   goals={"1": [0, 1], "2": [2, 0]}),
        {"t": 1.0, "type": "covered", "robot": 1, "cell": [0, 0], "targets": False},
        # (1, 0) stays robot 1's, (2, 1) robot 2's: cell 4 goes 2 -> 1, cell 3 goes 1 -> 2
        _partition(5.0, {"1": [[1, 0], [1, 1]], "2": [[2, 1], [0, 1]]}),
        _partition(7.0, {"1": [[1, 1]], "2": [[0, 1]]}),  # gives nobody anything new
        _partition(8.0, {"2": [[1, 1], [1, 0]]}),  # cells 4 and 1: 1 -> 2
    ]
    d = run_report_data(_hand_result(3, 2, [1, 2]), iter(trace))
    assert d["owner0"] == [1, 1, 2, 1, 2, 2]
    assert [r["to_cover"] for r in d["robots"]] == [3, 3]
    parts = d["partitions"]
    assert [p["changes"] for p in parts] == [[[4, 1], [3, 2]], [], [[4, 2], [1, 2]]]
    assert [p["moved"] for p in parts] == [2, 0, 2]
    assert parts[0]["flows"] == [[1, 2, 1], [2, 1, 1]] and parts[2]["flows"] == [[1, 2, 2]]
    # uncovered cells each member held before: robot 1 cells 1 and 3 (0 is covered), robot 2
    # cells 2, 4 and 5; then robot 1 holds 1 and 4, robot 2 holds 2, 3 and 5
    assert parts[0]["left"] == {"1": 2, "2": 3} and parts[1]["left"] == {"1": 2, "2": 3}
    # an algorithm without names for them: numbered, as /log and the figures number them
    assert [p["name"] for p in parts] == ["re-partition 1", "re-partition 2", "re-partition 3"]
    # the cells left per robot at each second replay the same changes: robot 1 covers cell 0
    # at 1 s, and from 8 s on robot 2 holds every uncovered cell (1 to 5)
    assert d["frames"]["t"] == [float(t) for t in range(11)]
    assert d["frames"]["left"] == {"1": [3] + [2] * 7 + [0] * 3, "2": [3] * 8 + [5] * 3}


def test_a_failed_robot_stops_where_its_part_was_cut_and_a_paused_one_is_not_busy():
    """Robot 1 drives at 1 m/s from (0, 0) towards (10, 0) and fails at t = 4 (the kernel cuts
    the part there: a move of length 0); robot 2 detects for 5 s, is paused from 5 to 8 s,
    then interacts."""
    trace = [
        {"t": 0.0, "type": "move", "robot": 1, "mode": "transit", "from": [0.0, 0.0],
         "to": [10.0, 0.0], "speed": 1.0, "until": 10.0},
        {"t": 0.0, "type": "move", "robot": 2, "mode": "detect", "from": [0.0, 0.0],
         "to": [0.0, 5.0], "speed": 1.0, "until": 5.0},
        {"t": 4.0, "type": "failed", "robot": 1, "reason": "gone"},
        {"t": 4.0, "type": "move", "robot": 1, "mode": "transit", "from": [4.0, 0.0],
         "to": [4.0, 0.0], "speed": 0.0, "until": 4.0},
        {"t": 5.0, "type": "paused", "robot": 2, "until": 8.0},
        {"t": 5.0, "type": "move", "robot": 2, "mode": "paused", "from": [0.0, 5.0],
         "to": [0.0, 5.0], "speed": 0.0, "until": 8.0},
        {"t": 8.0, "type": "move", "robot": 2, "mode": "interact", "from": [0.0, 5.0],
         "to": [0.0, 7.0], "speed": 1.0, "until": 10.0},
    ]
    d = run_report_data(_hand_result(2, 2, [1, 2]), iter(trace))
    f = d["frames"]
    assert f["t"] == [float(t) for t in range(11)]
    assert f["pos"]["1"] == [[float(min(t, 4)), 0.0] for t in range(11)]
    assert f["busy"]["1"] == f["distance"]["1"] == [float(min(t, 4)) for t in range(11)]
    assert f["busy"]["2"] == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 5.0, 5.0, 5.0, 6.0, 7.0]
    r1, r2 = d["robots"]
    assert (r1["failed_t"], r1["paused"]) == (4.0, [])
    assert (r2["failed_t"], r2["paused"]) == (None, [[5.0, 8.0]])
    # the timeline's bins: transit then failed; detect, paused, interact
    assert d["modes"]["1"] == "T" * 240 + "X" * 360
    assert d["modes"]["2"] == "D" * 300 + "P" * 180 + "I" * 120
    assert d["mode_names"] == {"T": "transit", "D": "detect", "I": "interact",
                               "P": "paused", "X": "failed", "-": "idle"}
    assert d["marks"] == [
        {"t": 4.0, "kind": "failed", "robot": 1, "text": "robot 1 failed at t=4.0 s: gone",
         "cells": [], "at": [4.0, 0.0]},
        {"t": 5.0, "kind": "paused", "robot": 2,
         "text": "robot 2 paused at t=5.0 s until t=8.0 s", "cells": [], "at": [0.0, 5.0]}]
    assert d["mark_kinds"] == [{"kind": "failed", "level": "error"},
                               {"kind": "paused", "level": "info"}]


def test_the_events_an_algorithm_logs_are_marks_with_their_log_line_and_cells():
    """MDCPP logs presumptions, reclaims and hand-backs: each is a mark, its text the /log
    line, its cells the grid cells its ``cells`` lists (none when that is not a list of cells
    of the grid); what it does not log (a lock) is no mark."""
    trace = [
        {"t": 2.0, "type": "lock", "robot": 2, "rid": [2, 1], "leader": 2},
        {"t": 3.0, "type": "presumed", "robot": 2, "dead": 1, "version": 1, "stage": 1,
         "cells": 2, "last_heard_t": 1.25, "pings": 3},
        {"t": 4.0, "type": "reclaimed", "robot": 2, "rid": [2, 1], "dead": 1, "version": 1,
         "start": 0, "cells": [[1, 1], [0, 0], [1, 1]]},
        {"t": 5.0, "type": "hand_back", "robot": 1, "version": 1, "start": 0,
         "cells": [[0, 0], [2, 0]]},  # (2, 0) is off the 2 x 2 grid
        _partition(4.0, {"2": [[0, 0]]}, rid=[2, 1], leader=2),
    ]
    d = run_report_data(_hand_result(2, 2, [1, 2], "mdcpp"), iter(trace))
    assert [(m["kind"], m["robot"], m["text"], m["cells"]) for m in d["marks"]] == [
        ("presumed", 2, "robot 2 presumed robot 1 dead (silent since t=1.2 s, 3 pings "
                        "unanswered)", []),
        ("reclaimed", 2, "round 2.1 reclaimed 3 cells of robot 1", [0, 3]),
        ("hand_back", 1, "robot 1 learnt it was presumed dead and handed back 2 cells", [])]
    assert [k["kind"] for k in d["mark_kinds"]] == ["presumed", "reclaimed", "hand_back"]
    assert d["partitions"][0]["name"] == "round 2.1, leader 2"
