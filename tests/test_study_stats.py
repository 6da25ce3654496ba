"""summary.json against a hand-made runs.csv, every expected number worked out by hand."""

from __future__ import annotations

import math

import pytest

from mdcpp_sim.studies.layout import Layout
from mdcpp_sim.studies.stats import markdown_table, summarise
from mdcpp_sim.studies.store import RUNS_SCHEMA, RunStore, study_columns

COLUMNS = study_columns(["mdcpp"])  # with MDCPP's figures: rounds, cells_moved, ...
FIGURES = ("rounds", "rounds_moving_cells", "cells_moved", "swap_pairs")

T_975_DF3 = 3.182446305284263  # Student's t, 97.5 % quantile, 3 degrees of freedom (tables)


def row(arm: str, trial: int, time: float | None, dist: float = 100.0, lb: float = 50.0,
        error: str = "", value: str = "", blind: float = 70.0) -> dict[str, str]:
    r = dict.fromkeys(COLUMNS, "0")
    r.update(schema_version=str(RUNS_SCHEMA), arm=arm, sweep_value=value, trial=str(trial),
             seed=str(trial), error=error,
             algorithm="x", reason="" if time is not None else "time limit",
             completed="true" if time is not None else "false",
             coverage_time_s="" if time is None else repr(time), total_distance_m=repr(dist),
             fluid_bound_s=repr(lb), blind_bound_s=repr(blind), targets_sha="t",
             ratio_to_fluid_bound="", ratio_to_blind_bound="", wall_s="0.1")
    return r


@pytest.fixture
def rows(tmp_path):
    """Baseline B: 100, 120, 110, 130, 140 s; arm A: 70, 84, 88, 91 s, trial 4 incomplete, and
    one failed run of A (trial 5) that has no baseline partner either. Written to a runs.csv
    and read back as ``mdcpp study`` reads it."""
    made = [row("B", 0, 100.0, 200.0), row("B", 1, 120.0, 210.0), row("B", 2, 110.0, 220.0),
            row("B", 3, 130.0, 230.0), row("B", 4, 140.0, 240.0),
            row("A", 0, 70.0, 300.0), row("A", 1, 84.0, 310.0), row("A", 2, 88.0, 320.0),
            row("A", 3, 91.0, 330.0), row("A", 4, None), row("A", 5, None, error="Boom: x")]
    made[9].update(ownership_violations="3", rounds="8", cells_moved="5")  # the incomplete run
    made[5].update(ownership_violations="1", rounds="4", cells_moved="2")
    store, start = RunStore.read(tmp_path / "runs.csv", COLUMNS)
    start()
    for r in made:
        assert store.append(r)
    assert not store.append(made[0])  # a key already in is never written twice
    return list(RunStore.read(tmp_path / "runs.csv", COLUMNS)[0].rows.values())


def test_summary_matches_hand_computation(rows):
    s = summarise(rows, Layout(arms=("B", "A"), figures=FIGURES, baseline="B"), "hand", 6)
    b, a = s["groups"]
    assert (b["arm"], a["arm"]) == ("B", "A")
    assert (a["n"], a["completed"], a["failed"]) == (6, 4, 1)
    assert (b["n"], b["completed"], b["failed"]) == (5, 5, 0)
    ct = a["coverage_time_s"]
    # A's times 70, 84, 88, 91: mean 83.25; deviations -13.25, .75, 4.75, 7.75, squares summing
    # to 258.75, / 3 = 86.25; median (84 + 88) / 2; quartiles by linear interpolation at
    # positions 0.75 and 2.25: 70 + .75 * 14 and 88 + .25 * 3
    assert ct["mean"] == pytest.approx(83.25)
    assert ct["std"] == pytest.approx(math.sqrt(86.25))
    assert (ct["median"], ct["q1"], ct["q3"]) == pytest.approx((86.0, 80.5, 88.75))
    assert (ct["min"], ct["max"], ct["n"]) == (70.0, 91.0, 4)
    half = T_975_DF3 * math.sqrt(86.25) / 2
    assert ct["ci95"] == pytest.approx([83.25 - half, 83.25 + half])
    assert a["total_distance_m"]["mean"] == pytest.approx(315.0)
    assert b["coverage_time_s"]["mean"] == pytest.approx(120.0)  # all 5 baseline runs
    # ratios 70/50, 84/50, 88/50, 91/50 = 1.4, 1.68, 1.76, 1.82: mean 1.665, and its interval
    # is the times' over 50 (the bound is the same in every run)
    fluid = a["ratio_to_fluid_bound"]
    assert fluid["mean"] == pytest.approx(1.665)
    assert fluid["ci95"] == pytest.approx([(83.25 - half) / 50, (83.25 + half) / 50])
    # over the blind bound, 70 s: 1, 1.2, 1.257..., 1.3
    assert a["ratio_to_blind_bound"]["mean"] == pytest.approx(83.25 / 70)
    # counts are over the 5 runs of A with a result (the incomplete one too, not the failed)
    assert a["totals"]["ownership_violations"] == 4
    assert a["means"]["rounds"] == pytest.approx((4 + 0 + 0 + 0 + 8) / 5)
    assert a["means"]["cells_moved"] == pytest.approx((2 + 0 + 0 + 0 + 5) / 5)
    assert b["totals"] == {"ownership_violations": 0, "double_covered_cells": 0}


def test_reduction_is_paired_by_trial(rows):
    s = summarise(rows, Layout(arms=("B", "A"), figures=FIGURES, baseline="B"), "hand", 6)
    b, a = s["groups"]
    assert b["reduction_vs_baseline"] is None
    red = a["reduction_vs_baseline"]
    # pairs: trials 0-3 only (A's trial 4 did not complete, trial 5 failed): differences
    # 30, 36, 22, 39, mean 31.75, sd sqrt(168.75 / 3) = 7.5; baseline mean over those trials
    # 115 (not 120); half-width t * 7.5 / 2 = 11.934
    assert red["pairs"] == 4 and red["baseline"] == "B"
    assert red["baseline_mean_s"] == pytest.approx(115.0)
    assert red["mean_difference_s"] == pytest.approx(31.75)
    assert red["reduction"] == pytest.approx(31.75 / 115)
    half = T_975_DF3 * 7.5 / 2
    assert red["difference_ci95_s"] == pytest.approx([31.75 - half, 31.75 + half])
    assert red["ci95"] == pytest.approx([(31.75 - half) / 115, (31.75 + half) / 115])
    assert red["ci95"] == pytest.approx([0.17231, 0.37986], abs=1e-5)
    table = markdown_table(s)
    assert "| A | 4/6 | 83 +- 9 | -27.6 % [-38.0, -17.2] | 315 |" in table  # 27.6 % less
    assert "| B | 5/5 | 120 +- 16 | (baseline) |" in table


def test_sweep_groups_pair_with_an_unswept_baseline(rows):
    swept = [dict(r, sweep_value="0.5") for r in rows if r["arm"] == "A"]
    base = [r for r in rows if r["arm"] == "B"]
    lay = Layout(arms=("B", "A"), swept=frozenset({"A"}), sweep_key="comm.loss.p",
                 sweep_values=(0.1, 0.5), baseline="B")
    s = summarise(base + swept, lay, "hand", 6)
    assert [(g["arm"], g["sweep_value"]) for g in s["groups"]] == [
        ("B", None), ("A", 0.1), ("A", 0.5)]
    _, empty, half = s["groups"]
    assert empty["n"] == 0 and empty["coverage_time_s"] is None
    assert empty["reduction_vs_baseline"] is None
    assert half["reduction_vs_baseline"]["reduction"] == pytest.approx(31.75 / 115)
    assert s["sweep"] == {"key": "comm.loss.p", "values": [0.1, 0.5], "arms": ["A"]}


def test_single_pair_has_no_interval(rows):
    few = [r for r in rows if r["trial"] == "0"]
    s = summarise(few, Layout(arms=("B", "A"), figures=FIGURES, baseline="B"), "hand", 1)
    red = s["groups"][1]["reduction_vs_baseline"]
    assert red["pairs"] == 1 and red["reduction"] == pytest.approx(0.3)
    assert red["ci95"] is None
    assert s["groups"][1]["coverage_time_s"]["std"] is None
