"""Property-based fuzzing of every input parser, bounded and deterministic for CI.

The targets and their properties are in ``tests/fuzz_targets.py``: scenario data and files,
``--set`` overrides, envelopes, the kernel's wire messages both ways, an agent host stepped with
whatever arrives, the MDCPP agents' message check, and run folders through ``mdcpp report`` and
``mdcpp mcap``. Each runs :data:`fuzz_targets.CI`'s
examples here (derandomized, no deadline; in the full suite, not the inner loop);
``benchmarks/fuzz_campaign.py`` runs the same targets for as long as asked. The regression
tests at the end are the bugs fuzzing found.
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


@pytest.mark.slow  # about 18 s for all targets: the full suite (CI) runs them, not the inner loop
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


# --- what fuzzing found ----------------------------------------------------------------------

UNBOUNDED = ["algorithm.n0", "algorithm.reserve", "algorithm.prepare_tries", "comm.zenoh.lease_ms",
             "targets.random.clusters"]


@pytest.mark.parametrize("field", UNBOUNDED)
def test_an_integer_no_deployment_can_send_is_refused(field, tmp_path, capsys):
    """These fields had no upper bound: ``algorithm.n0: 18446744073709551616`` validated and ran
    in-process, but ``--agents spawn`` or ``external`` died with a msgpack OverflowError
    traceback when the kernel welcomed the agents (found by the scenario_data target). Every
    integer is now at most 2^63 - 1, and a scenario at the bound can be sent."""
    from fuzz_targets import BASE_RANDOM, _check_loaded

    from mdcpp_sim.cli import main
    from mdcpp_sim.scenario import load_scenario

    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(BASE_RANDOM), encoding="utf-8")
    code = main(["validate", str(path), "--set", f"{field}={2**64}"])
    err = capsys.readouterr().err
    assert code == 2 and f"{field}: must be <= 9223372036854775807" in err, err
    if field != "targets.random.clusters":  # clusters is bounded by the cells, far below
        _check_loaded(load_scenario(path, [f"{field}={2**63 - 1}"]))


def test_a_set_key_with_a_digit_int_cannot_read_is_an_input_error(tmp_path, capsys):
    """``--set grid.²=3``: '²'.isdigit() is true but int('²') raises, so the override parser
    died with a ValueError traceback (found by the set_overrides target)."""
    from fuzz_targets import BASE_TEXT

    from mdcpp_sim.cli import main

    path = tmp_path / "s.yaml"
    path.write_text(BASE_TEXT, encoding="utf-8")
    for key, expected in [("grid.²", "grid.²: unknown key"),
                          ("robots.team.²", "--set robots.team.²: parent is not a mapping"),
                          ("robots.team[²]", "list index '[²]' must be a whole number")]:
        code = main(["validate", str(path), "--set", f"{key}=3"])
        err = capsys.readouterr().err
        assert code == 2 and expected in err, err


def test_a_report_whose_next_event_is_before_time_zero_is_rejected():
    """A report with ``next = -inf`` (or any negative time) was taken: the kernel would then
    step that robot at t = -inf (found by the report target: it did not survive its own round
    trip, -inf packs as null, i.e. +inf)."""
    import math

    import msgpack

    from mdcpp_sim.deploy.stepping import Report, ReportError

    for nxt in (-math.inf, -1.0, -5e-324, math.nan):
        with pytest.raises(ReportError, match="next is not a time >= 0"):
            Report.unpack(msgpack.packb([[], 0, nxt, None]))
    assert Report.unpack(msgpack.packb([[], 0, 0.0, None])).next == 0.0
    assert Report.unpack(msgpack.packb([[], 0, math.inf, None])).next == math.inf


def test_an_integer_no_float_holds_in_a_record_is_refused_not_raised():
    """``mdcpp report`` and ``mdcpp mcap`` died with an OverflowError traceback on a trace
    event or a result.json field holding 10^400 (``math.isfinite`` of an int that no float
    holds raises; found by the run_folder target): the event is now skipped, the field an
    input error."""
    from fuzz_targets import check_run_folder

    assert check_run_folder([("event", 0, 0, 10**400)]) == "report:ok+skipped,mcap:ok+skipped"


def test_a_result_json_robot_id_of_any_type_is_refused_not_raised(tmp_path):
    """A ``result.json`` robot entry with ``id: []`` ended both tools with a TypeError
    traceback (a list looked up among the team's ids; found by the run_folder campaign)."""
    import json

    from fuzz_targets import check_folder_commands, make_run_folder

    folder = make_run_folder([], tmp_path / "run")
    data = json.loads((folder / "result.json").read_text(encoding="utf-8"))
    data["robots"][0]["id"] = []
    (folder / "result.json").write_text(json.dumps(data), encoding="utf-8")
    refused = "result.json: robots[N].id: must be a robot of the team"
    assert check_folder_commands(folder) == f"report:{refused},mcap:{refused}"
