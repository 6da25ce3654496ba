"""Shared helpers: small scenarios built in code, and running them in-process."""

from __future__ import annotations

import copy
from typing import Any

import pytest

from mdcpp_sim.kernel.simulation import RunOutcome, Simulation
from mdcpp_sim.scenario import validate_scenario

TABLE1 = [
    {"id": 1, "alpha": 1.0, "v_max": 3.0, "v_det": 1.0, "v_int": 0.10},
    {"id": 2, "alpha": 1.0, "v_max": 2.0, "v_det": 0.8, "v_int": 0.12},
    {"id": 3, "alpha": 1.0, "v_max": 5.0, "v_det": 0.6, "v_int": 0.08},
    {"id": 4, "alpha": 1.0, "v_max": 4.0, "v_det": 0.12, "v_int": 0.06},
]


def scenario_dict(**changes: Any) -> dict[str, Any]:
    """A small valid scenario (4 x 4 cells, two Table 1 robots, sweeping) with top-level changes."""
    base: dict[str, Any] = {
        "name": "test",
        "seed": 1,
        "grid": {"nx": 4, "ny": 4, "cell": 10.0},
        "targets": {"cells": [[0, 0], [3, 3]]},
        "robots": {"start": [0.0, 0.0], "jitter": 0.0, "team": copy.deepcopy(TABLE1[:2])},
        "algorithm": {"name": "sweeping"},
    }
    base.update(copy.deepcopy(changes))
    return base


def run_dict(data: dict[str, Any], trace: list | None = None) -> RunOutcome:
    """Validate and run a scenario given as plain data; trace events go into ``trace``."""
    sc = validate_scenario(data, "<test>")
    with Simulation(sc, trace=trace.append if trace is not None else None) as sim:
        return sim.run()


@pytest.fixture
def tmp_cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


# --- markers: `pytest -m "not slow"` is the inner loop; plain `pytest` runs everything --------

# Heavy tests, and tests that start agent processes, in files that other work owns: marked
# here rather than in those files (names as prefixes).
SLOW_TESTS = (
    "test_mdcpp_protocol.py::test_mdcpp_beats_sweeping_on_the_same_seed",
    "test_bus_determinism.py::test_identical_over_20",
    "test_bus_remote.py::test_echo_in_another_process",
    "test_bus_remote.py::test_agents_in_other_processes",
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark slow: a property checked over many seeds beyond its first seed (the inner loop
    checks it once, the full suite on every seed), tests that start processes, and SLOW_TESTS."""
    seen: set[tuple[str, str]] = set()
    for item in items:
        callspec = getattr(item, "callspec", None)
        if callspec is not None and "seed" in callspec.params:
            key = (item.path.name, getattr(item, "originalname", item.name))
            if key in seen:
                item.add_marker(pytest.mark.slow)
            seen.add(key)
        if (item.get_closest_marker("processes")
                or f"{item.path.name}::{item.name}".startswith(SLOW_TESTS)):
            item.add_marker(pytest.mark.slow)
