"""The process-level fuzz campaign at a bounded size: a few generated hostile cases of every
family (``hostile_runs.py``), each run as a whole ``mdcpp`` process, must each end as a run, a
one-line refusal or a one-line failure: never a traceback, never past the wall-clock limit,
never over 2 GiB. ``benchmarks/fuzz_campaign.py --processes N`` runs many more."""

from __future__ import annotations

import pytest
from hostile_runs import FAMILIES, MEMORY_LIMIT, classify, generate, run_case

pytestmark = pytest.mark.slow

CASES = 2
"""Cases of each family in the test suite."""


@pytest.mark.parametrize("seed", range(CASES))
@pytest.mark.parametrize("family", FAMILIES)
def test_a_hostile_case_ends_cleanly(family, seed, tmp_path):
    case = generate(family, seed)
    got = run_case(case, tmp_path)
    assert got.outcome in ("ran", "refused", "failed"), (case.what, got.outcome, got.stderr)


def test_cases_are_the_same_for_the_same_family_and_seed():
    assert generate("map", 3) == generate("map", 3)
    assert generate("map", 3) != generate("map", 4)


@pytest.mark.parametrize(("code", "stderr", "past", "rss", "expect"), [
    (1, "", False, 10, "traceback"),  # exit 1 saying nothing
    (0, "", False, 10, "ran"),
    (2, "mdcpp: warning: x\nmdcpp: error: scenario.yaml: grid.nx: bad\n", False, 10, "refused"),
    (2, "mdcpp: error: s.yaml: grid.nx: bad\ns.yaml: grid.ny: bad\n", False, 10, "refused"),
    (1, "mdcpp: run failed: an agent crashed\n", False, 10, "failed"),
    (1, "Traceback (most recent call last):\n  ...\nValueError: x\n", False, 10, "traceback"),
    (2, "mdcpp: error: x\nTraceback (most recent call last):\n", False, 10, "traceback"),
    (1, "some library's complaint\n", False, 10, "traceback"),
    (2, "mdcpp: warning: only a warning\n", False, 10, "traceback"),
    (-9, "", False, 10, "traceback"),
    (2, "/x/numpy/core/fromnumeric.py:88: RuntimeWarning: overflow encountered in reduce\n"
        "  return ufunc.reduce(obj, axis, dtype, out, **passkwargs)\n"
        "mdcpp: error: s.yaml: grid.cell: bad\n", False, 10, "warning"),
    (0, "/x/PIL/Image.py:3368: DecompressionBombWarning: Image size exceeds limit\n", False, 10,
     "warning"),
    (3, "mdcpp-campaign: a refused resume changed the study folder\n", False, 10, "traceback"),
    (-9, "", True, 10, "past_limit"),
    (0, "", False, MEMORY_LIMIT + 1, "over_memory"),
])
def test_outcomes_are_classified(code, stderr, past, rss, expect):
    assert classify(code, stderr, past, rss) == expect


def test_a_run_that_ends_incomplete_is_a_failure_not_a_bug():
    assert classify(1, "", False, 10, "| paper | INCOMPLETE: 3/400 cells |\n") == "failed"
    assert classify(1, "Traceback (most recent call last):\n", False, 10, "INCOMPLETE") \
        == "traceback"
