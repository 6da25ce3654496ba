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
from pathlib import Path

import numpy as np
import pytest
from conftest import TABLE1, run_dict, scenario_dict

from mdcpp_sim.cli import main
from mdcpp_sim.output.progress import RunProgress
from mdcpp_sim.output.replay import read_trace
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
    # messages: running totals reach the result's
    dropped = sum(v for k, v in result["messages"]["dropped"].items() if k != "malformed")
    assert d["frames"]["sent"][-1] == result["messages"]["sent"] > 0
    assert d["frames"]["lost"][-1] == dropped
    assert d["frames"]["sent"] == sorted(d["frames"]["sent"])
    # per-robot totals are the result's
    assert [r["busy_s"] for r in d["robots"]] == [r["busy_time_s"] for r in result["robots"]]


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
                "total_distance_m": "1.0", "ratio_to_lower_bound": "1.5", "rounds": "3",
                "cells_moved": "4", "messages_sent": "5", "error": ""}

    rows = [row("mdcpp", 1), row("sweeping", 0), row("mdcpp", 0), row("sweeping", 1)]
    a = study_report_data({}, rows, tmp_path)
    b = study_report_data({}, rows[::-1], tmp_path)
    assert a == b
    assert [(r["arm"], r["trial"]) for r in a["runs"]] == [
        ("mdcpp", 0), ("mdcpp", 1), ("sweeping", 0), ("sweeping", 1)]
