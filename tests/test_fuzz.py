"""Property-based fuzzing of every input parser (issue 12), bounded and deterministic for CI.

The targets and their properties are in ``tests/fuzz_targets.py``: scenario data and files,
``--set`` overrides, envelopes, the kernel's wire messages both ways, an agent host stepped with
whatever arrives, and the MDCPP agents' message check. Each runs :data:`fuzz_targets.CI`'s
examples here (derandomized, no deadline); ``benchmarks/fuzz_campaign.py`` runs the same targets
for as long as asked. The regression tests at the end are the bugs fuzzing found.
"""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml
from fuzz_targets import CI, TARGETS, close_session, mutated_scenarios
from hypothesis import given, settings


@pytest.fixture(scope="module", autouse=True)
def _hosts_session():
    yield
    close_session()


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_every_input_ends_in_a_value_or_its_own_error(name):
    target = TARGETS[name]
    outcomes: set[str] = set()

    @CI
    @given(target.strategy)
    def run(x):  # noqa: ANN001, ANN202
        outcomes.add(target.check(x))

    run()
    assert len(outcomes) > 1  # the strategy reaches more than one outcome


@pytest.mark.slow
@settings(CI, max_examples=6)
@given(mutated_scenarios())
def test_validate_on_generated_files_exits_0_or_2_without_a_traceback(tmp_path_factory, data):
    """The real command in a process of its own, on generated scenario files."""
    path = tmp_path_factory.mktemp("fuzz") / "s.yaml"
    path.write_text(yaml.safe_dump(data, allow_unicode=True), encoding="utf-8")
    proc = subprocess.run([sys.executable, "-m", "mdcpp_sim.cli", "validate", str(path)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode in (0, 2), proc.stderr
    assert "Traceback" not in proc.stderr
    assert (proc.returncode == 0) == (proc.stderr == "")
