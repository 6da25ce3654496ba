"""Bad input gets exit status 2 and one clear message naming the file and the field."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from conftest import scenario_dict

import mdcpp_sim
from mdcpp_sim.cli import main

ROOT = Path(__file__).resolve().parents[1]
FIG3 = ROOT / "scenarios" / "paper_fig3.yaml"


def write(tmp_path: Path, data: dict | str, name: str = "s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(data if isinstance(data, str) else yaml.safe_dump(data), encoding="utf-8")
    return p


def run_cli(args: list[str], capsys) -> tuple[int, str, str]:
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def without(data: dict, *path: str) -> dict:
    node = data
    for k in path[:-1]:
        node = node[k]
    del node[path[-1]]
    return data


BAD = {
    "missing required key": (
        without(scenario_dict(), "grid", "nx"), "grid.nx: required key is missing"),
    "missing section": (
        without(scenario_dict(), "algorithm"), "algorithm: required key is missing"),
    "unknown key": (
        scenario_dict(robots={"start": [0, 0], "jiter": 0.5, "team": [
            {"id": 1, "v_max": 1, "v_det": 1, "v_int": 1}]}),
        "robots.jiter: unknown key (did you mean 'jitter'?)",
    ),
    "negative speed": (
        scenario_dict(robots={"team": [{"id": 1, "v_max": 1, "v_det": 1, "v_int": 1},
                                       {"id": 2, "v_max": 1, "v_det": -0.5, "v_int": 1}]}),
        "robots.team[1].v_det: must be > 0",
    ),
    "zero speed": (
        scenario_dict(robots={"team": [{"id": 1, "v_max": 0, "v_det": 1, "v_int": 1}]}),
        "robots.team[0].v_max: must be > 0",
    ),
    "target outside grid": (
        scenario_dict(targets={"cells": [[0, 0], [4, 1]]}),
        "targets.cells[1]: cell [4, 1] is outside the 4 x 4 grid",
    ),
    "duplicate robot ids": (
        scenario_dict(robots={"team": [{"id": 3, "v_max": 1, "v_det": 1, "v_int": 1},
                                       {"id": 3, "v_max": 2, "v_det": 1, "v_int": 1}]}),
        "robots.team: duplicate robot id 3",
    ),
    "unknown algorithm": (
        scenario_dict(algorithm={"name": "swept"}),
        "algorithm.name: 'swept' is not an installed algorithm (did you mean 'sweeping'?); "
        "installed: mdcpp, static, sweeping",
    ),
    "unknown latency model": (
        scenario_dict(comm={"latency": {"model": "gaussian", "value": 1}}),
        "comm.latency: unknown model 'gaussian'",
    ),
    "bad latency value": (
        scenario_dict(comm={"latency": {"model": "constant", "value": 0}}),
        "comm.latency.value: must be > 0",
    ),
    "jitter 1": (
        scenario_dict(robots={"jitter": 1.0, "team": [{"id": 1, "v_max": 1, "v_det": 1,
                                                       "v_int": 1}]}),
        "robots.jitter: must be < 1",
    ),
    "both target sources": (
        scenario_dict(targets={"cells": [], "random": {"count": 3}}),
        "targets: give exactly one of 'cells' or 'random'",
    ),
    "too many random targets": (
        scenario_dict(targets={"random": {"count": 17}}),
        "targets.random.count: 17 > 16 cells in the grid",
    ),
    "bad range": (scenario_dict(comm={"range": -5}), "comm.range:"),
    # bounds every deployment can carry (msgpack, zenoh keys), so all modes agree
    "seed of 2^64": (scenario_dict(seed=2**64), "seed: must be <= 9223372036854775807"),
    "robot id of 2^64": (
        scenario_dict(robots={"team": [{"id": 1, "v_max": 1, "v_det": 1, "v_int": 1},
                                       {"id": 2**64, "v_max": 1, "v_det": 1, "v_int": 1}]}),
        "robots.team[1].id: must be <= 999999999",
    ),
    "huge cell": (scenario_dict(grid={"nx": 4, "ny": 4, "cell": 1.0e300}),
                  "grid.cell: must be <= 1000000.0"),
    "a section that is not a mapping": (scenario_dict(robots=3),
                                        "robots: must be a mapping (got 3)"),
    # a blackout is spelt from/to only (the field names start/end are not a second spelling)
    "blackout with start/end": (
        scenario_dict(comm={"blackouts": [{"robot": 1, "start": 5, "end": 2}]}),
        "comm.blackouts[0].start: unknown key",
    ),
    "blackout to before from": (
        scenario_dict(comm={"blackouts": [{"robot": 1, "from": 5, "to": 2}]}),
        "comm.blackouts[0]: 'to' must be >= 'from'",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenario_exits_2_naming_the_field(case, tmp_path, capsys):
    data, expected = BAD[case]
    path = write(tmp_path, data)
    for command in ("validate", "run"):
        code, out, err = run_cli([command, str(path), "--out", str(tmp_path / "o")]
                                 if command == "run" else [command, str(path)], capsys)
        assert code == 2, err
        assert f"{path}: {expected}" in err
        assert "Traceback" not in err and out == ""


def test_yaml_syntax_error(tmp_path, capsys):
    path = write(tmp_path, "name: x\ngrid: {nx: 4, ny: 4\nrobots: [\n")
    code, _, err = run_cli(["validate", str(path)], capsys)
    assert code == 2
    assert f"{path}: YAML syntax error (line" in err


def test_missing_file(tmp_path, capsys):
    code, _, err = run_cli(["run", str(tmp_path / "nope.yaml")], capsys)
    assert code == 2
    assert f"{tmp_path / 'nope.yaml'}: no such file" in err


def test_not_a_mapping(tmp_path, capsys):
    code, _, err = run_cli(["validate", str(write(tmp_path, "- 1\n- 2\n"))], capsys)
    assert code == 2 and "a scenario must be a YAML mapping" in err


@pytest.mark.parametrize(
    ("override", "expected"),
    [("robots.team[0].v_det=0", "robots.team[0].v_det: must be > 0"),
     ("comm.range=[1", "--set 'comm.range=[1': value is not valid YAML (line 1, column 3): "
                       "expected ',' or ']', but got '<stream end>'"),
     ("gridnx", "--set 'gridnx': expected KEY=VALUE"),
     ("robots.team[5].v_det=1", "--set robots.team[5].v_det: no element robots.team[5]"),
     ("algorithm.nam=mdcpp", "algorithm.nam: unknown key (did you mean 'name'?)")],
)
def test_bad_override(override, expected, tmp_path, capsys):
    path = write(tmp_path, scenario_dict())
    code, _, err = run_cli(["validate", str(path), "--set", override], capsys)
    assert code == 2
    assert expected in err
    assert err.count("\n") == 1  # one line: no caret drawing


def test_overrides_apply(tmp_path, capsys):
    path = write(tmp_path, scenario_dict())
    code, out, _ = run_cli(["validate", str(path), "--set", "grid.nx=6", "--seed", "9",
                            "--set", "robots.team.1.v_det=2"], capsys)
    assert code == 0
    assert "6 x 4 cells" in out and "seed 9" in out


@pytest.mark.processes
def test_console_script_prints_no_traceback(tmp_path):
    path = write(tmp_path, scenario_dict(algorithm={"name": "swept"}))
    proc = subprocess.run([sys.executable, "-m", "mdcpp_sim.cli", "run", str(path)],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2
    assert "algorithm.name" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "runs").exists()  # nothing written for a scenario that is not valid


def test_a_reader_that_leaves_stops_nothing(tmp_path):
    # `mdcpp run ... | head -0`: stdout's reader has gone before the run prints its summary.
    # The run still writes every record and its report, and exits as it would have.
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "mdcpp_sim.cli", "run", str(FIG3),
                             "--no-figures", "--out", str(out)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait() == 0, err
    assert err == ""  # no traceback, no "Exception ignored" at exit
    assert {p.name for p in out.iterdir()} >= {"result.json", "trace.jsonl", "report.html"}


def test_unknown_command_is_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        main(["fly"])
    assert e.value.code == 2


# --- no traceback and no partial files for a run that cannot start ---------------------------


def assert_clean_failure(code: int, err: str, expected_code: int, expected: str) -> None:
    assert code == expected_code, err
    assert expected in err
    assert "Traceback" not in err


@pytest.mark.parametrize("out_exists", [False, True])
def test_a_zenoh_config_zenoh_rejects_is_bad_input_and_leaves_nothing(out_exists, tmp_path,
                                                                      capsys):
    bad = tmp_path / "bad.json5"
    bad.write_text("{ this is: not [ json5\n", encoding="utf-8")
    out = tmp_path / "o"
    if out_exists:
        out.mkdir()
    code, _, err = run_cli(["run", str(write(tmp_path, scenario_dict())), "--zenoh-config",
                            str(bad), "--out", str(out)], capsys)
    assert_clean_failure(code, err, 2, f"{bad}: not a usable zenoh JSON5 config (--zenoh-config")
    assert out.exists() == out_exists  # a folder the command made is removed again
    assert not out.exists() or list(out.iterdir()) == []


def test_a_zenoh_setting_zenoh_rejects_names_the_setting(tmp_path, capsys):
    out = tmp_path / "o"
    code, _, err = run_cli(["run", str(write(tmp_path, scenario_dict())), "--listen", "nowhere",
                            "--out", str(out)], capsys)
    assert_clean_failure(code, err, 2, "comm.zenoh.listen (--listen) = ['nowhere']: Endpoints "
                                       "must be of the form")
    assert not out.exists()


def test_a_session_that_cannot_open_is_a_setup_error_and_writes_nothing(tmp_path, capsys):
    from mdcpp_sim.comm.zenoh_session import listen_endpoints, open_session
    from mdcpp_sim.scenario import ZenohConfig

    with open_session(ZenohConfig()) as holder:  # holds the port the run is asked to listen on
        taken = listen_endpoints(holder)[0]
        out = tmp_path / "deep" / "o"
        code, _, err = run_cli(["run", str(write(tmp_path, scenario_dict())), "--listen", taken,
                                "--out", str(out)], capsys)
    assert_clean_failure(code, err, 1, f"cannot open a zenoh session listening on {taken}")
    assert "Address already in use" in err
    assert not (tmp_path / "deep").exists()


def test_agents_that_do_not_join_leave_no_partial_trace(tmp_path, capsys):
    out = tmp_path / "o"
    code, _, err = run_cli(["run", str(write(tmp_path, scenario_dict())), "--agents", "external",
                            "--insecure", "--join-timeout", "0.2", "--out", str(out)], capsys)
    assert_clean_failure(code, err, 1, "agents for robots 1, 2 did not join within 0.2 s")
    assert not out.exists()  # it held only the trace of a run that never started


def test_no_folder_can_be_made_for_the_run(tmp_cwd, capsys):
    (tmp_cwd / "runs").write_text("a file where the default out folders go\n")
    code, _, err = run_cli(["run", str(write(tmp_cwd, scenario_dict()))], capsys)
    assert_clean_failure(code, err, 2, "cannot create a folder under runs: Not a directory; "
                                       "give one with --out")
    code, _, err = run_cli(["run", str(write(tmp_cwd, scenario_dict())), "--out", "runs"],
                           capsys)
    assert_clean_failure(code, err, 2, "--out runs: not a folder")


@pytest.mark.parametrize(("args", "expected"), [
    (["--zenoh-config", "BAD"], "bad.json5: not a usable zenoh JSON5 config"),
    (["--connect", "nowhere"], "comm.zenoh.connect (--connect) = ['nowhere']"),
])
def test_agent_bad_zenoh_input_is_exit_2(args, expected, tmp_path, capsys):
    bad = tmp_path / "bad.json5"
    bad.write_text("[1, 2\n", encoding="utf-8")
    args = [str(bad) if a == "BAD" else a for a in args]
    code, _, err = run_cli(["agent", "--id", "1", "--run", "r", "--join-timeout", "0.2",
                            "--insecure", *args], capsys)
    assert_clean_failure(code, err, 2, expected)
    assert err.startswith("mdcpp agent: error: ")


@pytest.mark.parametrize(("address", "expected"), [
    ("nonsense", "missing port number"),
    ("foo://host:8786", "unknown address scheme 'foo'"),
])
def test_a_malformed_scheduler_address_is_bad_input_and_writes_nothing(address, expected,
                                                                       tmp_path):
    pytest.importorskip("distributed")
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(scenario_dict()), encoding="utf-8")
    study = write(tmp_path, {"name": "t", "base": "base.yaml", "trials": 1,
                             "arms": [{"label": "S", "algorithm": "sweeping"}]}, "study.yaml")
    out = tmp_path / "o"
    # in a process of its own: a dask Client left half-made prints a traceback at exit
    proc = subprocess.run([sys.executable, "-m", "mdcpp_sim.cli", "study", str(study), "--out",
                           str(out), "--executor", "dask", "--scheduler", address],
                          capture_output=True, text=True, timeout=120)
    assert_clean_failure(proc.returncode, proc.stderr, 2,
                         f"--scheduler {address}: not a scheduler address")
    assert expected in proc.stderr
    assert not out.exists()


def test_validate_checks_the_scenarios_zenoh_config_file(tmp_path, capsys):
    bad = tmp_path / "bad.json5"
    bad.write_text("{ mode: \n", encoding="utf-8")
    path = write(tmp_path, scenario_dict(comm={"zenoh": {"config_file": str(bad)}}))
    code, out, err = run_cli(["validate", str(path)], capsys)
    assert_clean_failure(code, err, 2, f"{bad}: not a usable zenoh JSON5 config")
    assert out == ""


def test_an_out_folder_the_run_cannot_write_in(tmp_path, capsys):
    out = tmp_path / "o"
    (out / "trace.jsonl.part").mkdir(parents=True)  # in the way of the trace file
    code, _, err = run_cli(["run", str(write(tmp_path, scenario_dict())), "--out", str(out)],
                           capsys)
    assert_clean_failure(code, err, 2, f"--out {out}: folder is not empty")
    assert (out / "trace.jsonl.part").is_dir()  # refused: nothing of it was touched


def test_a_study_folder_whose_runs_csv_cannot_be_read(tmp_path, capsys):
    from mdcpp_sim.studies.spec import load_study
    from mdcpp_sim.studies.store import write_record

    (tmp_path / "base.yaml").write_text(yaml.safe_dump(scenario_dict()), encoding="utf-8")
    study = write(tmp_path, {"name": "t", "base": "base.yaml", "trials": 1,
                             "arms": [{"label": "S", "algorithm": "sweeping"}]}, "study.yaml")
    out = tmp_path / "o"
    write_record(out, load_study(study), 1)  # the folder of this very study ...
    (out / "runs.csv").mkdir()  # ... with something in the way of its runs.csv
    code, _, err = run_cli(["study", str(study), "--out", str(out)], capsys)
    assert_clean_failure(code, err, 2, f"{out / 'runs.csv'}: a folder, not a file this study "
                                       f"writes")


# --- command-line arguments checked before anything is written ------------------------------


def usage_error(args: list[str], capsys) -> str:
    """The last stderr line of a command argparse rejects (exit 2, no traceback)."""
    with pytest.raises(SystemExit) as e:
        main(args)
    err = capsys.readouterr().err
    assert e.value.code == 2, err
    assert "Traceback" not in err
    return err.splitlines()[-1]


RUN_IDS = {"a slash": "bad/id", "empty": "", "65 characters": "x" * 65, "a wildcard": "a*",
           "a trailing newline": "ab\n"}


@pytest.mark.parametrize("command", ["run", "agent"])
@pytest.mark.parametrize("case", sorted(RUN_IDS))
def test_a_bad_run_id_is_exit_2_naming_run(command, case, tmp_path, capsys):
    run_id = RUN_IDS[case]
    out = tmp_path / "o"
    args = (["run", str(write(tmp_path, scenario_dict())), "--out", str(out)]
            if command == "run" else ["agent", "--id", "1", "--join-timeout", "0.2"])
    err = usage_error([*args, "--run", run_id], capsys)
    assert err == (f"mdcpp: error: argument --run: run id {run_id!r} must be 1-64 characters "
                   "of letters, digits, '_', '-', '.'")
    assert not out.exists()


@pytest.mark.parametrize("command", ["run", "agent"])
@pytest.mark.parametrize("value", ["nan", "-1", "0", "inf", "soon"])
def test_a_join_timeout_must_be_positive_finite_seconds(command, value, tmp_path, capsys):
    out = tmp_path / "o"
    args = (["run", str(write(tmp_path, scenario_dict())), "--agents", "external", "--out",
             str(out)] if command == "run" else ["agent", "--id", "1", "--run", "r"])
    err = usage_error([*args, f"--join-timeout={value}"], capsys)
    assert err == (f"mdcpp: error: argument --join-timeout: {value!r}: give a positive number "
                   "of seconds")
    assert not out.exists()


@pytest.mark.parametrize("value", ["-5", "0", "1000000000", "one"])
def test_an_agent_id_is_a_robot_id(value, capsys):
    err = usage_error(["agent", f"--id={value}", "--run", "r", "--join-timeout", "0.2"], capsys)
    assert err == (f"mdcpp: error: argument --id: {value!r}: a robot id is a whole number from "
                   "1 to 999999999")


def test_agent_join_timeout_has_help(capsys):
    with pytest.raises(SystemExit) as e:
        main(["agent", "--help"])
    assert e.value.code == 0
    help_text = " ".join(capsys.readouterr().out.split())
    assert "--join-timeout S how long to keep asking the kernel to let this agent join" in help_text


def test_a_seed_no_deployment_can_send_is_exit_2_before_spawning(tmp_path, capsys):
    out = tmp_path / "o"
    code, _, err = run_cli(["run", str(write(tmp_path, scenario_dict())), "--agents", "spawn",
                            "--seed", str(10**23), "--out", str(out)], capsys)
    assert_clean_failure(code, err, 2, f"--seed {10**23}: seed: must be <= 9223372036854775807")
    assert not out.exists()


@pytest.mark.parametrize("command", ["run", "validate"])
def test_a_bad_seed_names_the_seed_option_not_the_file(tmp_path, capsys, command):
    path = write(tmp_path, scenario_dict())
    code, _, err = run_cli([command, str(path), "--seed", "-5", "--out", str(tmp_path / "o")]
                           if command == "run" else [command, str(path), "--seed", "-5"], capsys)
    assert_clean_failure(code, err, 2, "mdcpp: error: --seed -5: seed: must be >= 0 (got -5)")


def test_a_study_arm_is_spelt_set_only(tmp_path, capsys):
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(scenario_dict()), encoding="utf-8")
    study = write(tmp_path, {"name": "t", "base": "base.yaml", "trials": 1, "arms": [
        {"label": "S", "algorithm": "sweeping", "overrides": ["comm.range=50"]}]}, "study.yaml")
    out = tmp_path / "o"
    code, _, err = run_cli(["study", str(study), "--out", str(out)], capsys)
    assert_clean_failure(code, err, 2, f"{study}: arms[0].overrides: unknown key")
    assert not out.exists()


@pytest.mark.slow
def test_closing_a_remote_team_admits_no_latecomer():
    """A join that arrives while the team closes is not answered, so closing cannot raise a
    second error that hides the first (here: a welcome that cannot be packed)."""
    import threading

    from mdcpp_sim.comm.zenoh_session import listen_endpoints, open_session
    from mdcpp_sim.deploy.agent_process import agent_zenoh_config, serve_agent
    from mdcpp_sim.deploy.remote_team import RemoteTeam
    from mdcpp_sim.errors import RunError, TeamError
    from mdcpp_sim.scenario import ZenohConfig

    agent_failed: list[BaseException] = []

    def agent(endpoints: list[str]) -> None:
        try:
            serve_agent(1, "close-test", agent_zenoh_config(ZenohConfig(), endpoints),
                        join_timeout=4.0)
        except (TeamError, RunError) as e:  # nobody welcomes it: it gives up
            agent_failed.append(e)

    with open_session(ZenohConfig()) as session:
        thread = threading.Thread(target=agent, args=(listen_endpoints(session),))
        thread.start()
        with pytest.raises(OverflowError) as e:
            RemoteTeam(session, "close-test", {"seed": 2**64}, [1], join_timeout=30.0)
        thread.join()
    assert "close" not in [entry.name for entry in e.traceback]  # the first error, not one
    # raised again while closing
    # unwelcomed, it saw the kernel's presence token go (or, had its liveliness subscription
    # come after the token went, waited out its join timeout)
    assert [str(x) for x in agent_failed] in (
        ["robot 1: lost the kernel while joining run close-test"],
        ["robot 1: no kernel answered within 4 s"])


# --- SIGTERM is cleaned up like Ctrl-C ------------------------------------------------------


MDCPP_CATCHING_SIGINT = [
    sys.executable, "-c", "import runpy, signal; "
    "signal.signal(signal.SIGINT, signal.default_int_handler); "
    "runpy.run_module('mdcpp_sim.cli', run_name='__main__', alter_sys=True)"]
"""``python -m mdcpp_sim.cli`` with Ctrl-C raising KeyboardInterrupt even where this test runs
with SIGINT ignored (a shell's background job: Python keeps an ignored SIGINT ignored)."""


def start_run(tmp_path: Path, data: dict, *args: str) -> subprocess.Popen:
    return subprocess.Popen([*MDCPP_CATCHING_SIGINT, "run", str(write(tmp_path, data)),
                             "--no-figures", *args],
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path)


@pytest.mark.processes
def test_sigterm_while_waiting_for_agents_leaves_nothing(tmp_path):
    out = tmp_path / "o"
    proc = start_run(tmp_path, scenario_dict(), "--agents", "external", "--insecure", "--out",
                     str(out))
    assert "warning: --insecure" in proc.stderr.readline()
    assert "waiting for agents 1, 2" in proc.stderr.readline()  # the kernel waits for them
    proc.send_signal(signal.SIGTERM)
    code, err = proc.wait(timeout=60), proc.stderr.read()
    assert (code, err) == (143, "mdcpp: terminated\n")
    assert not out.exists()  # it held only the trace of a run that never started


@pytest.mark.processes
@pytest.mark.parametrize(("sig", "status", "word"), [(signal.SIGTERM, 143, "terminated"),
                                                     (signal.SIGINT, 130, "interrupted")])
def test_a_signal_mid_run_keeps_its_records_so_far(sig, status, word, tmp_path):
    out = tmp_path / "o"
    big = scenario_dict(grid={"nx": 200, "ny": 200, "cell": 10.0},
                        targets={"random": {"count": 40000}})  # minutes of work
    proc = start_run(tmp_path, big, "--out", str(out))
    part = out / "trace.jsonl.part"
    while not (part.exists() and b'"type":"covered"' in part.read_bytes()):  # a cell is done
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.05)
    proc.send_signal(sig)
    assert proc.wait(timeout=60) == status
    r = json.loads((out / "result.json").read_text())
    assert proc.stderr.read() == (
        f"mdcpp: interrupted at t={r['end_time_s']:.1f} s: partial result in "
        f"{out / 'result.json'}, trace in {out / 'trace.jsonl'}\nmdcpp: {word}\n")
    assert sorted(p.name for p in out.iterdir()) == ["result.json", "timing.json", "trace.jsonl"]
    assert (r["completed"], r["reason"], r["coverage_time_s"]) == (False, "interrupted", None)
    assert 0 < r["cells_covered"] < r["cells_total"] and r["end_time_s"] > 0
    events = [json.loads(line) for line in (out / "trace.jsonl").read_text().splitlines()]
    # the trace up to there (end_time_s is rounded to 9 decimals for the record)
    assert events and max(e["t"] for e in events) <= r["end_time_s"] + 1e-9


@pytest.mark.processes
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc to find agents")
def test_sigterm_mid_run_stops_spawned_agents_and_keeps_the_records(tmp_path):
    out = tmp_path / "o"
    big = scenario_dict(grid={"nx": 200, "ny": 200, "cell": 10.0},
                        targets={"random": {"count": 40000}})
    proc = start_run(tmp_path, big, "--agents", "spawn", "--out", str(out))
    part = out / "trace.jsonl.part"
    while not (part.exists() and part.stat().st_size > 0):  # the agents joined, the run steps
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.05)
    kids = Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()
    agents = [int(k) for k in kids if b"agent" in Path(f"/proc/{k}/cmdline").read_bytes()]
    assert len(agents) == 2
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 143
    for pid in agents:  # stopped and reaped by the kernel's process
        assert not Path(f"/proc/{pid}").exists(), f"agent {pid} was left running"
    r = json.loads((out / "result.json").read_text())
    assert (r["completed"], r["reason"]) == (False, "interrupted")
    assert (out / "trace.jsonl").stat().st_size > 0 and not part.exists()


def test_a_sigterm_inside_a_pydantic_serializer_is_still_a_clean_termination(
        tmp_path, monkeypatch, capsys):
    """SIGTERM raises in whatever Python code runs, and pydantic wraps an exception raised in
    a serializer in a PydanticSerializationError: the command still ends as terminated (143,
    one line)."""
    from pydantic import BaseModel, model_serializer

    import mdcpp_sim.runner.runs
    from mdcpp_sim import cli

    class Dumped(BaseModel):
        x: int = 0

        @model_serializer(mode="wrap")
        def _dump(self, handler):  # noqa: ANN001, ANN202
            raise cli.Terminated

    def load(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202 - it lands while one is dumped
        Dumped().model_dump()

    monkeypatch.setattr(mdcpp_sim.runner.runs, "load", load)
    assert main(["run", str(write(tmp_path, scenario_dict())), "--out",
                 str(tmp_path / "o")]) == 143
    assert capsys.readouterr().err == "mdcpp: terminated\n"


def test_a_sigterm_inside_a_nested_pydantic_serializer_is_still_a_clean_termination(
        tmp_path, monkeypatch, capsys):
    """A SIGTERM that lands in a serializer nested in another reaches the command as a
    PydanticSerializationError that only names it in its text, with no exception chained: the
    command still ends as terminated (143, one line)."""
    import os
    import signal
    import threading

    from pydantic import BaseModel, model_serializer

    import mdcpp_sim.runner.runs

    class Inner(BaseModel):
        x: int = 0

        @model_serializer(mode="wrap")
        def _dump(self, handler):  # noqa: ANN001, ANN202
            os.kill(os.getpid(), signal.SIGTERM)  # the handler runs at the next bytecode
            threading.Event().wait(5)  # (never waits: the signal interrupts it)
            return handler(self)

    class Outer(BaseModel):
        inner: Inner = Inner()

        @model_serializer(mode="wrap")
        def _dump(self, handler):  # noqa: ANN001, ANN202
            return handler(self)

    def load(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202 - it lands while one is dumped
        Outer().model_dump(mode="json")

    monkeypatch.setattr(mdcpp_sim.runner.runs, "load", load)
    assert main(["run", str(write(tmp_path, scenario_dict())), "--out",
                 str(tmp_path / "o")]) == 143
    assert capsys.readouterr().err == "mdcpp: terminated\n"


# --- the other kind of file, and the version ----------------------------------------------

FIG4 = ROOT / "scenarios" / "paper_fig4.yaml"


@pytest.mark.parametrize(("command", "path", "said"), [
    ("run", FIG4, "this is a study file (it has base and arms), not a scenario: mdcpp study "
                  "takes it"),
    ("validate", FIG4, "this is a study file (it has base and arms), not a scenario: mdcpp "
                       "study takes it"),
    ("study", FIG3, "this is a scenario file (it has grid and robots), not a study: mdcpp run "
                    "takes it"),
])
def test_a_file_of_the_other_kind_is_one_line_naming_the_command(command, path, said, tmp_path,
                                                                 capsys):
    out = tmp_path / "o"
    code, _, err = run_cli([command, str(path), *(["--out", str(out)] if command != "validate"
                                                   else [])], capsys)
    assert (code, err) == (2, f"mdcpp: error: {path}: {said}\n")
    assert not out.exists()


def test_a_scenario_with_a_stray_base_key_is_still_a_scenario(tmp_path, capsys):
    """Only a file with both of the other kind's keys and none of its own is taken for one."""
    data = scenario_dict()
    data["base"] = "x.yaml"
    code, _, err = run_cli(["validate", str(write(tmp_path, data))], capsys)
    assert code == 2 and err.endswith("s.yaml: base: unknown key\n"), err


def test_version_is_the_package_s(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out == f"mdcpp {mdcpp_sim.__version__}\n"


def test_a_value_no_form_of_a_field_takes_is_one_sentence(tmp_path, capsys):
    """comm.range is a number or 'unlimited': one sentence naming the field as written, not
    each form's complaint; algorithm.max_hops (a whole number or 'unlimited') likewise."""
    data = scenario_dict(comm={"range": "80m"})
    path = write(tmp_path, data)
    code, _, err = run_cli(["validate", str(path)], capsys)
    assert (code, err) == (2, f"mdcpp: error: {path}: comm.range: must be a positive number of "
                              f"metres or 'unlimited' (got '80m')\n")
    data["comm"]["range"] = 10**400  # beyond any float
    code, _, err = run_cli(["validate", str(write(tmp_path, data))], capsys)
    assert (code, err) == (2, f"mdcpp: error: {path}: comm.range: must be a positive number of "
                              f"metres or 'unlimited' (got {10**400})\n")
    data["comm"]["range"] = 80
    data["algorithm"] = {"name": "mdcpp", "max_hops": "two"}
    code, _, err = run_cli(["validate", str(write(tmp_path, data))], capsys)
    assert code == 2 and err.endswith(": algorithm.max_hops: must be a whole number of hops >= 1 "
                                      "or 'unlimited' (got 'two')\n"), err


@pytest.mark.parametrize(("override", "said"), [
    ("comm.range=80m", "comm.range: must be a positive number of metres or 'unlimited' (got "
                       "'80m')"),
    ("comm.rang=80", "comm.rang: unknown key (did you mean 'range'?)"),
    ("grid.nx=abc", "grid.nx: must be a whole number (got 'abc')"),
    ("comm.range=.nan", "comm.range: nan is not a finite number"),
    ("comm.loss={model: bernoulli}", "comm.loss.p: required key is missing"),
])
def test_a_bad_set_is_blamed_on_the_set_not_the_file(override, said, capsys):
    code, _, err = run_cli(["validate", str(FIG3), "--set", "grid.ny=20", "--set", override],
                           capsys)
    assert (code, err) == (2, f"mdcpp: error: --set {override}: {said}\n")


def test_a_problem_of_the_file_still_names_the_file_beside_a_set(tmp_path, capsys):
    data = scenario_dict()
    data["grid"]["nx"] = "wide"
    path = write(tmp_path, data)
    code, _, err = run_cli(["validate", str(path), "--set", "comm.range=-3"], capsys)
    assert code == 2
    assert err.splitlines() == [
        f"mdcpp: error: {path}: grid.nx: must be a whole number (got 'wide')",
        "--set comm.range=-3: comm.range: must be a positive number of metres or 'unlimited' "
        "(got -3)"]


def test_ros2_wait_needs_ros2_and_speed_max_is_for_ros2_alone(capsys):
    paper = str(ROOT / "scenarios" / "paper_fig3.yaml")
    assert main(["run", paper, "--ros2-wait", "5"]) == 2
    assert "--ros2-wait is an option of the ROS 2 topics: add --ros2" in capsys.readouterr().err
    assert main(["run", paper, "--live", "--speed", "max"]) == 2
    assert "--speed max: the live view needs a pace (max is for --ros2" in capsys.readouterr().err
    assert main(["run", paper, "--speed", "5"]) == 2
    assert "--speed is an option of the live views: add --live or --ros2" in (
        capsys.readouterr().err)
    with pytest.raises(SystemExit) as e:
        main(["run", paper, "--ros2", "--speed", "fast"])
    assert e.value.code == 2
    assert "give a positive number (simulated seconds per wall second), or max" in (
        capsys.readouterr().err)


def test_ros2_bodies_refused_before_the_run_saying_why(tmp_path, capsys):
    """What a ROS 2 body cannot be is one line, exit 2, nothing written (none of it needs a
    ROS 2 installation: the checks come first)."""
    paper = str(ROOT / "scenarios" / "paper_fig3.yaml")
    out = tmp_path / "o"
    cases = [
        (["--time-scale", "5"], "--time-scale is for ROS 2 robots: add --ros2-body"),
        (["--ros2-body", "9=/robot_9"], "--ros2-body 9=...: the team has no robot 9"),
        (["--ros2-body", "1=/a", "--ros2-body", "1=/b"], "each robot and each namespace once"),
        (["--ros2-body", "2=/r", "--set", "grid.blocked=[[19, 0]]"],
         "a ROS 2 robot drives straight, so its grid must have no blocked cells"),
        (["--ros2-body", "2=/r", "--set", "events=[{t: 5, robot: 2, do: pause, until: 9}]"],
         "--ros2-body 2=...: the kernel cannot pause a ROS 2 robot"),
        (["--ros2-tolerance", "0.1"], "--ros2-tolerance is for ROS 2 robots: add --ros2-body"),
        (["--ros2-body", "2=/r", "--ros2-tolerance", "5.1"],
         "--ros2-tolerance 5.1: give a positive number of metres, at most half a cell (5 m"),
        (["--ros2-body", "2=/r", "--ros2", "--speed", "5"],
         "--speed: with --ros2-body the run, and its views, go at --time-scale"),
    ]
    for args, why in cases:
        assert main(["run", paper, "--out", str(out), "--quiet", *args]) == 2, args
        assert why in capsys.readouterr().err, args
        assert not out.exists()
    with pytest.raises(SystemExit) as e:
        main(["run", paper, "--ros2-body", "robot_1"])
    assert e.value.code == 2 and "give K=NAMESPACE" in capsys.readouterr().err

