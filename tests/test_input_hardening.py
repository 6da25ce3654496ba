"""Inputs a parser could coerce, crash, hang or blow up on are exit 2 naming the field.

Each case goes through the real command line (:func:`mdcpp_sim.cli.main`) with ``validate``;
a case that is refused there is refused by ``run`` too, before anything is written.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from conftest import scenario_dict

from mdcpp_sim.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _scenario(tmp_path: Path, text: str | None = None) -> Path:
    p = tmp_path / "s.yaml"
    data = scenario_dict(algorithm={"name": "mdcpp"})  # every option of both sections
    p.write_text(text if text is not None else yaml.safe_dump(data), encoding="utf-8")
    return p


def _validate(args: list[str], capsys) -> tuple[int, str]:
    code = main(["validate", *args])
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return code, err


REFUSED = {
    # silent coercions: booleans are not numbers
    "range true": ("comm.range=true", "comm.range: must be a number, not a boolean (got true)"),
    "id true": ("robots.team[0].id=true", "robots.team[0].id: must be a number, not a boolean"),
    "backoff true": ("algorithm.backoff_max_s=true",
                     "algorithm.backoff_max_s: must be a number, not a boolean"),
    "start element": ("robots.start=[true, 0]", "robots.start[0]: must be a number, not a bool"),
    "target cell element": ("targets.cells=[[0, false]]",
                            "targets.cells[0][1]: must be a number, not a boolean (got false)"),
    "latency value": ("comm.latency={model: constant, value: true}",
                      "comm.latency.value: must be a number, not a boolean"),
    # the name never reaches a path unchecked
    "name climbs out": ("name=../../../tmp/x", "name: '../../../tmp/x': use 1-80 letters"),
    "name with NUL": ('name="a\\0b"', "name: 'a\\x00b': use 1-80 letters"),
    "name with slash": ("name=a/b", "name: 'a/b': use"),
    "name too long": ("name=" + "a" * 81, "name: 'aaaa"),
    # hangs and blow-ups
    "backoff tiny": ("algorithm.backoff_max_s=1.0e-300",
                     "algorithm.backoff_max_s: must be >= 0.1"),
    "clusters huge": ("targets={random: {count: 3, layout: clustered, clusters: 1000000000}}",
                      "targets.random.clusters: 1000000000 > 16 cells in the grid"),
    "range huge integer": ("comm.range=1" + "0" * 400, "comm.range: must be a positive number "
                           "of metres or 'unlimited' (got 1000"),
    "speed huge": ("robots.team[0].v_max=1.0e300", "robots.team[0].v_max: must be <= 10000.0"),
    "cell tiny": ("grid.cell=1.0e-300", "grid.cell: must be >= 0.001"),
    # --set list indices
    "negative index": ("robots.team[-1].v_max=2",
                       "--set robots.team[-1].v_max: list index '[-1]' must be a whole number "
                       "from 0 (negative indices are not supported)"),
    "dotted negative index": ("robots.team.-1.v_max=2", "list index '-1' must be a whole number"),
    "index out of range": ("robots.team[5].v_max=2",
                           "no element robots.team[5] (out of range: robots.team has 2 elements)"),
    "duplicate key in a value": ("comm.latency={model: constant, model: uniform}",
                                 "duplicate key 'model'"),
}


@pytest.mark.parametrize("override,expected", REFUSED.values(), ids=REFUSED.keys())
def test_refused_with_the_field_named(tmp_path, capsys, override, expected):
    code, err = _validate([str(_scenario(tmp_path)), "--set", override], capsys)
    assert code == 2, err
    assert expected in err


ACCEPTED = ["comm.zenoh.multicast_scouting=false", "comm.range=80", "comm.range=unlimited",
            "name=paper-fig3.v2_b", "grid.cell=0.001", "robots.team[1].v_det=10000",
            "targets={random: {count: 3, layout: clustered, clusters: 16}}"]


@pytest.mark.parametrize("override", ACCEPTED)
def test_the_bounds_keep_what_is_meant(tmp_path, capsys, override):
    code, err = _validate([str(_scenario(tmp_path)), "--set", override], capsys)
    assert code == 0, err


@pytest.mark.slow
def test_a_run_at_the_smallest_backoff_finishes(tmp_path, capsys):
    """The bound is enough: the Fig. 3 scenario at backoff_max_s 0.1 covers every cell quickly
    (at 0.01 it ran for minutes, at 1e-300 for ever)."""
    fig3 = Path(__file__).resolve().parents[1] / "scenarios" / "paper_fig3.yaml"
    code, err = _run([str(fig3), "--set", "algorithm.backoff_max_s=0.1", "--no-figures",
                      "--out", str(tmp_path / "o")], capsys)
    assert code == 0, err


def test_a_duplicate_key_names_the_key_and_both_lines(tmp_path, capsys):
    text = yaml.safe_dump(scenario_dict(), sort_keys=False).replace("seed: 1\n",
                                                                    "seed: 1\nseed: 2\n")
    code, err = _validate([str(_scenario(tmp_path, text))], capsys)
    assert code == 2
    assert "s.yaml: YAML syntax error (line 3, column 1): duplicate key 'seed' (first at line 2)" \
        in err


def test_a_merge_key_is_not_a_duplicate(tmp_path, capsys):
    text = yaml.safe_dump(scenario_dict(), sort_keys=False) + (
        "limits: {<<: {max_time_s: 5.0, handover_bound_s: 3.0}, max_time_s: 7.0}\n")
    code, err = _validate([str(_scenario(tmp_path, text))], capsys)
    assert code == 0, err


def test_a_study_file_with_a_duplicate_key_is_refused(tmp_path, capsys):
    _scenario(tmp_path)
    study = tmp_path / "study.yaml"
    study.write_text("name: st\nbase: s.yaml\ntrials: 1\ntrials: 2\n"
                     "arms: [{label: A, algorithm: sweeping}]\n", encoding="utf-8")
    code = main(["study", str(study), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert "duplicate key 'trials' (first at line 3)" in err
    assert not (tmp_path / "out").exists()


def test_deep_nesting_is_an_error_not_a_recursion_error(tmp_path, capsys):
    body = yaml.safe_dump(scenario_dict(), sort_keys=False).replace("name: test\n", "")
    text = "name: " + "[" * 5000 + "]" * 5000 + "\n" + body
    code, err = _validate([str(_scenario(tmp_path, text))], capsys)
    assert code == 2
    assert "s.yaml: YAML syntax error (line 1, column 70): nested more than 64 levels deep" in err


def test_run_refuses_a_name_outside_runs_before_writing(tmp_cwd, capsys):
    p = _scenario(tmp_cwd)
    code = main(["run", str(p), "--set", "name=../escaped", "--no-figures"])
    err = capsys.readouterr().err
    assert code == 2
    assert "name: '../escaped'" in err
    assert not (tmp_cwd / "runs").exists()
    assert not list(tmp_cwd.glob("escaped*"))


# --- --out never destroys or mixes earlier results ------------------------------------------


def _run(args: list[str], capsys) -> tuple[int, str]:
    code = main(["run", *args])
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return code, err


def test_a_second_run_into_the_same_folder_is_refused_and_keeps_the_first(tmp_path, capsys):
    p, out = _scenario(tmp_path), tmp_path / "o"
    assert _run([str(p), "--out", str(out), "--no-figures"], capsys)[0] == 0
    first = (out / "result.json").read_bytes()
    code, err = _run([str(p), "--out", str(out), "--no-figures", "--seed", "5"], capsys)
    assert code == 2
    assert f"--out {out}: folder is not empty" in err and "--force" in err
    assert (out / "result.json").read_bytes() == first


def test_force_replaces_the_earlier_records_and_keeps_other_files(tmp_path, capsys):
    p, out = _scenario(tmp_path), tmp_path / "o"
    assert _run([str(p), "--out", str(out)], capsys)[0] == 0
    (out / "partitions").mkdir(exist_ok=True)
    (out / "partitions" / "partition_999.png").write_bytes(b"old")
    (out / "error.txt").write_text("an earlier failure\n", encoding="utf-8")
    (out / "notes.md").write_text("mine\n", encoding="utf-8")
    assert _run([str(p), "--out", str(out), "--force", "--no-figures"], capsys)[0] == 0
    assert sorted(f.name for f in out.iterdir()) == [
        "notes.md", "report.html", "result.json", "timing.json", "trace.jsonl"]


def test_force_clears_a_folder_named_like_a_record(tmp_path, capsys):
    p, out = _scenario(tmp_path), tmp_path / "o"
    (out / "result.json").mkdir(parents=True)
    code, err = _run([str(p), "--out", str(out), "--no-figures"], capsys)
    assert code == 2 and "folder is not empty" in err
    assert _run([str(p), "--out", str(out), "--no-figures", "--force"], capsys)[0] == 0
    assert (out / "result.json").is_file()


def test_an_empty_out_is_an_error_not_the_current_folder(tmp_cwd, capsys):
    p = _scenario(tmp_cwd)
    with pytest.raises(SystemExit) as stop:
        main(["run", str(p), "--out", "", "--no-figures"])
    assert stop.value.code == 2
    assert "argument --out: give a folder name" in capsys.readouterr().err
    assert not (tmp_cwd / "result.json").exists()


# --- zenoh settings: validate builds the zenoh configuration (without opening it), as run does

ZENOH_REFUSED = {
    "listen garbage": ("comm.zenoh.listen=[garbage]",
                       "comm.zenoh.listen (--listen) = ['garbage']: Endpoints must be of the form"),
    "connect garbage": ("comm.zenoh.connect=[garbage]",
                        "comm.zenoh.connect (--connect) = ['garbage']: Endpoints must be of"),
    "listen port too big": ("comm.zenoh.listen=[tcp/127.0.0.1:99999]",
                            "comm.zenoh.listen[0]: 'tcp/127.0.0.1:99999': the port '99999' is "
                            "not a whole number from 0 to 65535"),
    "connect without a port": ("comm.zenoh.connect=[tcp/192.0.2.10]",
                               "comm.zenoh.connect[0]: 'tcp/192.0.2.10': give "
                               "tcp/HOST:PORT (a port from 0 to 65535)"),
    "client without connect": ("comm.zenoh.mode=client",
                               "comm.zenoh.mode = 'client' needs a router to connect to: give "
                               "comm.zenoh.connect (--connect) or multicast_scouting: true"),
    "config file missing": ("comm.zenoh.config_file=/nonexistent/z.json5",
                            "/nonexistent/z.json5: not a usable zenoh JSON5 config "
                            "(--zenoh-config, comm.zenoh.config_file): No such file"),
}


@pytest.mark.parametrize("override,expected", ZENOH_REFUSED.values(), ids=ZENOH_REFUSED.keys())
def test_validate_refuses_zenoh_settings_that_run_refuses(tmp_path, capsys, override, expected):
    """The same exit 2 and message from validate and from run (which writes nothing)."""
    p, out = _scenario(tmp_path), tmp_path / "o"
    code, err = _validate([str(p), "--set", override], capsys)
    assert code == 2 and expected in err, err
    code, run_err = _run([str(p), "--set", override, "--out", str(out)], capsys)
    assert code == 2 and run_err == err
    assert not out.exists()


def test_validate_accepts_a_client_with_a_router_to_connect_to(tmp_path, capsys):
    code, err = _validate([str(_scenario(tmp_path)), "--set", "comm.zenoh.mode=client",
                           "--set", "comm.zenoh.connect=[tcp/127.0.0.1:7447]"], capsys)
    assert code == 0, err


def test_an_agent_in_client_mode_needs_a_connect(tmp_path, capsys):
    """``mdcpp agent`` with a client-mode scenario and no --connect: exit 2 before it opens
    anything (zenoh's own refusal came at open, as exit 1)."""
    client = _scenario(tmp_path, yaml.safe_dump(scenario_dict(comm={"zenoh": {"mode": "client"}})))
    code = main(["agent", "--scenario", str(client), "--id", "1", "--run", "r",
                 "--join-timeout", "0.2", "--insecure"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "mdcpp agent: error: comm.zenoh.mode = 'client' needs a router" in err


YAML_SNIPPETS = [
    "a: 1\nb: [1, 2.5, -3e2, .inf, ~, true, 'x', \"y\\u00e9\\n\"]\n",
    "a: &x {b: 1}\nc: *x\nd: {<<: *x, e: 2}\n",
    "s: >\n  folded\n  text\nl: |\n  literal\n   kept\n",
    "- [0, 0]\n- {from: [1, 2], to: [3, 4]}\n- 0x1f\n- 0o17\n- 1_000\n- 2024-01-02\n",
    "k: yes\nn: No\nz: 012\nq: '012'\n",
    "# only a comment\n",
    "",
]


@pytest.mark.parametrize("text", YAML_SNIPPETS + sorted(
    p.read_text(encoding="utf-8") for p in (ROOT / "scenarios").rglob("*.yaml")))
def test_the_libyaml_loader_reads_what_the_python_loader_reads(text):
    """load_yaml parses with libyaml when PyYAML has it: the same data as PyYAML's own parser,
    for every shipped scenario, study and map file and the YAML forms a scenario may use."""
    from mdcpp_sim.scenario import validation

    expected = yaml.load(text, Loader=validation._Loader)  # noqa: S506
    assert validation.load_yaml(text) == expected
    assert yaml.load(text, Loader=validation._FastLoader) == expected  # noqa: S506
    assert yaml.__with_libyaml__ is False or validation._FastLoader is not validation._Loader


def test_a_syntax_error_reads_as_pythons_parser_words_it(tmp_path, capsys):
    """libyaml words syntax errors differently: the message is PyYAML's, as before."""
    text = yaml.safe_dump(scenario_dict(), sort_keys=False) + "extra: [1, 2\n"
    code, err = _validate([str(_scenario(tmp_path, text))], capsys)
    assert code == 2
    try:
        yaml.load(text, Loader=yaml.SafeLoader)  # noqa: S506
    except yaml.YAMLError as e:
        mark = e.problem_mark
        assert (f"s.yaml: YAML syntax error (line {mark.line + 1}, column {mark.column + 1}): "
                f"{e.problem}") in err
    else:
        raise AssertionError("the text is valid YAML")
