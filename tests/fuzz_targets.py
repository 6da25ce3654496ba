"""What is fuzzed, and the property each input must keep (docs/testing.md, "Fuzzing").

Each :class:`Target` is a hypothesis strategy of inputs and a check that puts one input through
the production code path and returns a label for the outcome (``ok``, or the kind of refusal);
a check raises (an ``AssertionError``, or whatever the code under test raised) only when the
property is broken. ``tests/test_fuzz.py`` runs every target a bounded number of times in CI;
``benchmarks/fuzz_campaign.py`` runs the same targets for as long as asked. docs/testing.md,
"Fuzzing", has the figures of the last long campaign.

The properties: every scenario document, ``--set`` override, envelope, kernel wire message and
MDCPP message body ends in a parsed value or the module's own error with a message (a
:class:`~mdcpp_sim.errors.InputError`, :class:`EnvelopeError`, :class:`ReportError`,
:class:`DownError`, :class:`Malformed`), never another exception; a parsed value survives its own
round trip (a loaded scenario validates again to itself, a decoded envelope re-packs to itself).
A run folder, however damaged, ends ``mdcpp report`` and ``mdcpp mcap`` in the file written or
in one error line (``check_folder_commands``).
"""

from __future__ import annotations

import contextlib
import copy
import gc
import io
import json
import math
import re
import shutil
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgpack
import yaml
from conftest import TABLE1, scenario_dict
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from agents.mdcpp.protocol import messages as mdcpp_messages
from mdcpp_sim.api.grid import Grid
from mdcpp_sim.api.robot import Message
from mdcpp_sim.comm.envelope import EnvelopeError, decode, pack
from mdcpp_sim.deploy.stepping import DownError, Report, ReportError, read_down
from mdcpp_sim.errors import InputError
from mdcpp_sim.scenario import load_scenario, validate_scenario

CI = settings(max_examples=120, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck), print_blob=True)
"""The CI profile: a bounded, deterministic number of examples per target."""


@dataclass(frozen=True)
class Target:
    """One fuzzed input and its property: ``check(x)`` returns the outcome's label."""

    name: str
    strategy: st.SearchStrategy[Any]
    check: Callable[[Any], str]


# --- values of every type --------------------------------------------------------------------

HUGE_INTS = st.sampled_from([0, 1, -1, 2**31, 2**53 + 1, 2**63 - 1, 2**63, 2**64, -2**63 - 1,
                             10**30, 10**400])
FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.sampled_from([0.0, -0.0, 1e-300, 5e-324, 1e300, 1.7976931348623157e308,
                                    0.001, 0.1, 1e6, 1e4, 10000.000000001]))
TEXT = st.one_of(st.text(max_size=20), st.sampled_from(
    ["", "unlimited", "sweeping", "mdcpp", "constant", "none", "peer", "client", "\x00",
     "../x", "a" * 81, "é漢字🙂", "true", "1e3", "null", "~", "tcp/127.0.0.1:0", "\u2028"]))
EDGES = {int: st.one_of(HUGE_INTS, st.integers(-3, 3)), float: FLOATS, bool: st.booleans(),
         str: TEXT}
"""Values of each type at its edges: what a careless user writes in a field of that type."""
SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), HUGE_INTS, FLOATS,
                    TEXT)


def values(max_leaves: int = 12) -> st.SearchStrategy[Any]:
    """Any YAML-able plain value: scalars, lists and string-keyed maps, nested."""
    return st.recursive(SCALARS, lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(TEXT, inner, max_size=4)),
        max_leaves=max_leaves)


MSGPACK_SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-2**63, 2**64 - 1),
                            st.floats(allow_nan=True), st.text(max_size=12),
                            st.binary(max_size=12))


def msgpack_values(max_leaves: int = 16) -> st.SearchStrategy[Any]:
    """Any value msgpack can pack (maps with str or int keys)."""
    return st.recursive(MSGPACK_SCALARS, lambda inner: st.one_of(
        st.lists(inner, max_size=5),
        st.dictionaries(st.one_of(st.text(max_size=8), st.integers(-5, 5)), inner, max_size=5)),
        max_leaves=max_leaves)


def _label(e: BaseException) -> str:
    """A short label for a refusal: its class and the field (or the first words) it names."""
    text = str(e)
    assert text.strip(), f"{type(e).__name__} without a message"
    head = text.split(": ")[1] if text.count(": ") >= 2 else text.split(":")[0]
    return f"{type(e).__name__}:{re.sub(r'[0-9]+', 'N', head)[:60]}"


# --- scenarios: mutations around the real schema ---------------------------------------------

BASE = scenario_dict(
    comm={"range": 80.0, "latency": {"model": "uniform", "low": 0.01, "high": 0.2},
          "loss": {"model": "gilbert_elliott", "p_gb": 0.1, "p_bg": 0.5},
          "blackouts": [{"robot": 1, "from": 1.0, "to": 2.0}, {"link": [1, 2], "from": 0, "to": 1}],
          "zenoh": {"mode": "peer", "listen": ["tcp/127.0.0.1:0"], "connect": [],
                    "multicast_scouting": False, "lease_ms": 1000}},
    algorithm={"name": "mdcpp", "n0": 2, "control": "periodic", "control_hz": 5.0,
               "tour": "two_opt", "reserve": 1, "give_up_s": 120.0, "prepare_tries": 6,
               "backoff_max_s": 10.0, "idle": "seek", "seek_hop_m": 20.0, "rho_scale": 1.0},
    limits={"max_time_s": 1000.0, "handover_bound_s": 30.0})
"""A valid scenario that sets nearly every field, to mutate."""
BASE_RANDOM = scenario_dict(targets={"random": {"count": 3, "layout": "clustered", "clusters": 2,
                                                "spread": 1.5}}, algorithm={"name": "mdcpp"})
"""The other source of targets."""


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix]
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for k, v in enumerate(node):
            out += _paths(v, (*prefix, k))
    return out


def _at(node: Any, path: tuple) -> Any:
    for k in path:
        node = node[k]
    return node


PATHS = [p for p in _paths(BASE) if p]
SCHEMA_KEYS = sorted({str(p[-1]) for p in PATHS if isinstance(p[-1], str)} | {
    "random", "count", "layout", "clusters", "spread", "zenoh", "listen", "connect", "mode",
    "multicast_scouting", "config_file", "lease_ms", "link", "tour", "reserve", "idle",
    "seek_hop_m", "rho_scale", "backoff_max_s", "give_up_s", "prepare_tries", "handover_bound_s",
    "value", "mean", "min", "p"})


@st.composite
def mutated_scenarios(draw: st.DrawFn) -> Any:
    """The base scenario with a few random edits: a value replaced by any value, a key deleted,
    a schema key (or junk) added somewhere, a list element duplicated; or, rarely, anything."""
    if draw(st.integers(0, 19)) == 0:
        return draw(values())
    data = copy.deepcopy(draw(st.sampled_from([BASE, BASE, BASE_RANDOM])))
    if draw(st.integers(0, 2)) == 0:  # one leaf at an edge of its type, the rest valid
        leaves = [p for p in _paths(data) if p and not isinstance(_at(data, p), (dict, list))]
        path = draw(st.sampled_from(leaves))
        parent = _at(data, path[:-1])
        parent[path[-1]] = draw(EDGES.get(type(parent[path[-1]]), SCALARS))
        return data
    for _ in range(draw(st.integers(1, 4))):
        paths = [p for p in _paths(data) if p]
        path = draw(st.sampled_from(paths)) if paths else ()
        if not path:
            break
        parent = data
        for k in path[:-1]:
            parent = parent[k]
        key = path[-1]
        action = draw(st.sampled_from(["edge", "edge", "replace", "replace", "delete", "add",
                                       "dup"]))
        if action == "edge":  # a value of the field's own type, at an edge
            parent[key] = draw(EDGES.get(type(parent[key]), SCALARS))
        elif action == "replace":
            parent[key] = draw(st.one_of(values(), SCALARS))
        elif action == "delete":
            del parent[key]
        elif action == "add" and isinstance(parent, dict):
            parent[draw(st.one_of(st.sampled_from(SCHEMA_KEYS), TEXT))] = draw(values(6))
        elif action == "dup" and isinstance(parent, list):
            parent.append(copy.deepcopy(parent[key]))
    return data


def check_scenario_data(data: Any) -> str:
    """Validation of plain data: a Scenario that validates again to itself, or an InputError."""
    try:
        sc = validate_scenario(data, "<fuzz>")
    except InputError as e:
        return _label(e)
    _check_loaded(sc)
    return "ok"


def _check_loaded(sc: Any) -> None:
    """A loaded scenario validates again to itself, and every deployment can send it (the
    kernel welcomes remote agents with it in msgpack)."""
    assert validate_scenario(sc.to_dict(), "<again>").to_dict() == sc.to_dict()
    msgpack.packb(sc.to_dict())


_DIR = Path(tempfile.mkdtemp(prefix="mdcpp-fuzz-"))


def _load_text(text: str, overrides: list[str] | None = None) -> str:
    path = _DIR / "s.yaml"
    path.write_text(text, encoding="utf-8")
    try:
        sc = load_scenario(path, overrides)
    except InputError as e:
        assert str(e).startswith(("--set", str(path))), str(e)
        return _label(e)
    _check_loaded(sc)
    return "ok"


@st.composite
def yaml_documents(draw: st.DrawFn) -> str:
    """A scenario file's text: a dumped mutated scenario, then perhaps edited as text (a line
    dropped or repeated, which makes duplicate keys, a character inserted, tabs, anchors)."""
    text = yaml.safe_dump(draw(mutated_scenarios()), allow_unicode=draw(st.booleans()),
                          default_flow_style=draw(st.sampled_from([None, False, True])))
    lines = text.splitlines()
    for _ in range(draw(st.integers(0, 3))):
        if not lines:
            break
        k = draw(st.integers(0, len(lines) - 1))
        edit = draw(st.sampled_from(["drop", "repeat", "insert", "tab", "anchor", "junk"]))
        if edit == "drop":
            del lines[k]
        elif edit == "repeat":
            lines.insert(k, lines[k])
        elif edit == "insert":
            pos = draw(st.integers(0, len(lines[k])))
            ch = draw(st.sampled_from(list(":-[]{}&*!|>'\"%@`#,?\t ") + ["\x00", "\ufeff"]))
            lines[k] = lines[k][:pos] + ch + lines[k][pos:]
        elif edit == "tab":
            lines[k] = "\t" + lines[k]
        elif edit == "anchor":
            lines.insert(k, draw(st.sampled_from(["x: &a [1, 2]", "y: *a", "<<: {seed: 1}",
                                                  "seed: !!python/object:os.system x",
                                                  "--- ", "...", "%YAML 1.1"])))
        else:
            lines[k] = draw(st.text(max_size=30))
    return "\n".join(lines) + "\n"


def check_yaml_document(text: str) -> str:
    """A file through the production loader: a Scenario or an InputError naming the file."""
    return _load_text(text)


BASE_TEXT = yaml.safe_dump(BASE)
OVERRIDE_KEYS = st.one_of(
    st.sampled_from([".".join(map(str, p)) for p in PATHS]),
    st.builds(lambda p, i: ".".join(map(str, p)) + f"[{i}]", st.sampled_from(PATHS),
              st.sampled_from(["0", "1", "99", "-1", "x", "", "1.5", "00"])),
    st.builds(lambda p, k: ".".join(map(str, p)) + "." + k, st.sampled_from(PATHS),
              st.one_of(st.sampled_from(SCHEMA_KEYS), TEXT)),
    TEXT)


@st.composite
def overrides(draw: st.DrawFn) -> list[str]:
    """One to three ``--set`` texts: a real or junk key path, ``=``, a YAML value (the text of
    any value, or junk)."""
    out = []
    for _ in range(draw(st.integers(1, 3))):
        key = draw(OVERRIDE_KEYS)
        how = draw(st.integers(0, 3))
        if how == 3:  # an edge value of any type
            raw = yaml.safe_dump(draw(st.one_of(*EDGES.values())), default_flow_style=True)
            raw = raw.strip().removesuffix("\n...").strip()
        elif how:
            raw = yaml.safe_dump(draw(values(6)), default_flow_style=True).strip()
            raw = raw.removesuffix("\n...").strip()
        else:
            raw = draw(st.text(max_size=20))
        out.append(key + ("=" if draw(st.integers(0, 9)) else "") + raw)
    return out


def check_overrides(texts: list[str]) -> str:
    """``--set`` through the production override path (load_scenario)."""
    return _load_text(BASE_TEXT, texts)


# --- envelopes -------------------------------------------------------------------------------

VALID_ENVELOPE = {"v": 1, "src": 1, "dst": 2, "seq": 0, "sent_at": 0.5, "kind": "lock",
                  "body": {"rid": [1, 0], "members": [1, 2]}}


@st.composite
def envelope_bytes(draw: st.DrawFn) -> bytes:
    """Arbitrary bytes; a valid envelope with fields replaced, removed or added; or a valid
    envelope's bytes with some flipped, cut or extended."""
    how = draw(st.sampled_from(["bytes", "fields", "flip"]))
    if how == "bytes":
        return draw(st.binary(max_size=64))
    env = dict(VALID_ENVELOPE)
    if how == "fields":
        for _ in range(draw(st.integers(1, 3))):
            key = draw(st.sampled_from([*env, "extra"]))
            if draw(st.integers(0, 4)) == 0:
                env.pop(key, None)
            else:
                env[key] = draw(msgpack_values(6))
        return msgpack.packb(env)
    data = bytearray(msgpack.packb(env))
    for _ in range(draw(st.integers(1, 3))):
        k = draw(st.integers(0, len(data) - 1))
        data[k] = draw(st.integers(0, 255))
    cut = draw(st.integers(0, len(data)))
    return bytes(data[:cut]) + draw(st.binary(max_size=4))


def check_envelope(data: bytes) -> str:
    """decode: an EnvelopeError, or a Message that packs back to itself."""
    try:
        msg = decode(data)
    except EnvelopeError as e:
        return _label(e)
    try:
        again = decode(pack(msg.src, msg.dst, msg.seq, msg.sent_at, msg.kind, msg.body))
    except EnvelopeError as e:  # a body msgpack can read but not write back (none known)
        raise AssertionError(f"a decoded envelope does not pack again: {e}") from None
    assert again == msg or _nan_in(msg.body)
    return "ok"


def _nan_in(x: Any) -> bool:
    if isinstance(x, float):
        return math.isnan(x)
    if isinstance(x, list):
        return any(map(_nan_in, x))
    if isinstance(x, dict):
        return any(map(_nan_in, x.values()))
    return False


# --- kernel wire messages --------------------------------------------------------------------

VALID_REPORT = [[["cover", 1, 2], ["move", 3.5, 4.0], ["owned", [[1, 2], [0, 0]], []],
                 ["trace", "round", {"rid": [1, 0]}]], 3, 12.5, None]


def _mutate(draw: st.DrawFn, node: Any, depth: int = 0) -> Any:
    """``node`` with one element somewhere replaced by any msgpack value (or unchanged)."""
    if isinstance(node, (list, dict)) and node and depth < 4 and draw(st.integers(0, 2)):
        keys = list(range(len(node))) if isinstance(node, list) else list(node)
        k = draw(st.sampled_from(keys))
        node = copy.copy(node)
        node[k] = _mutate(draw, node[k], depth + 1)
        return node
    return draw(msgpack_values(6))


@st.composite
def report_inputs(draw: st.DrawFn) -> Any:
    """What ``Report.unpack`` may be given: any object, the packing of any msgpack value, or a
    valid report's fields with one element replaced."""
    how = draw(st.sampled_from(["object", "packed", "mutated"]))
    if how == "object":
        return draw(msgpack_values(4))
    if how == "packed":
        return msgpack.packb(draw(msgpack_values()))
    return msgpack.packb(_mutate(draw, VALID_REPORT))


def check_report(data: Any) -> str:
    """Report.unpack: a ReportError, or a Report that packs back to the same report."""
    try:
        report = Report.unpack(data)
    except ReportError as e:
        return _label(e)
    assert Report.unpack(report.pack()) == report
    return "ok"


VALID_STEP = {"kind": "step", "t": 12.5, "nonce": 7, "key": "k", "inputs": [
    ["part", "detect", [0.0, 0.0], [5.0, 5.0], 1.0, 7.0, 5.5], ["covered", 1, 2, True, 12.5],
    ["moved", 12.5], ["deliver", [[2, 0], [3, 7]]]]}
VALID_WELCOME = {"kind": "welcome", "scenario": scenario_dict(), "token": "h:1:2", "key": "k"}


@st.composite
def down_messages(draw: st.DrawFn) -> bytes:
    """What may arrive on an agent's down key: any bytes, the packing of any msgpack value, or
    a valid step, welcome, refuse or stop with one element replaced."""
    how = draw(st.sampled_from(["bytes", "packed", "mutated", "mutated"]))
    if how == "bytes":
        return draw(st.binary(max_size=48))
    if how == "packed":
        return msgpack.packb(draw(msgpack_values()))
    base = draw(st.sampled_from([VALID_STEP, VALID_WELCOME, {"kind": "stop"},
                                 {"kind": "refuse", "why": "no", "token": "t"}]))
    return msgpack.packb(_mutate(draw, base))


def check_down(data: bytes) -> str:
    """read_down: a DownError with a reason, or a message of a kind the kernel sends."""
    try:
        msg = read_down(data)
    except DownError as e:
        assert e.reason in ("malformed", "unexpected")
        return _label(e)
    assert msg.kind in ("welcome", "refuse", "step", "stop")
    return f"ok:{msg.kind}"


# --- the MDCPP agents' message check ---------------------------------------------------------

GRID = Grid(4, 4, 10.0)
TEAM = frozenset(r["id"] for r in TABLE1)
KINDS = sorted(mdcpp_messages.KINDS)


@st.composite
def mdcpp_bodies(draw: st.DrawFn) -> Message:
    """A delivered message of any kind (the protocol's, mostly) from any sender, its body any
    msgpack value or a plausible body with one field replaced."""
    kind = draw(st.one_of(st.sampled_from(KINDS), st.text(max_size=8)))
    src = draw(st.one_of(st.sampled_from(sorted(TEAM)), st.integers(-3, 10**10)))
    if draw(st.booleans()):
        body = draw(msgpack_values())
    else:
        body = {"rid": [1, 0], "members": [1, 2], "position": [1.0, 2.0], "alpha": 1.0,
                "cells": [[0, 0], [1, 1]], "verdict": "commit", "empty": True}
        body = _mutate(draw, body)
    return Message(src, 2, 0, 0.0, kind, body)


def check_mdcpp_message(msg: Message) -> str:
    """messages.read: a RoundMessage, or Malformed (robot 2 of the Table 1 team reading)."""
    try:
        got = mdcpp_messages.read(msg, GRID, TEAM, 2)
    except mdcpp_messages.Malformed as e:
        return _label(e)
    assert got.kind == msg.kind and got.src == msg.src
    return f"ok:{got.kind}"


TARGETS: dict[str, Target] = {t.name: t for t in [
    Target("scenario_data", mutated_scenarios(), check_scenario_data),
    Target("scenario_yaml", yaml_documents(), check_yaml_document),
    Target("set_overrides", overrides(), check_overrides),
    Target("envelope", envelope_bytes(), check_envelope),
    Target("report", report_inputs(), check_report),
    Target("down", down_messages(), check_down),
    Target("mdcpp_message", mdcpp_bodies(), check_mdcpp_message),
]}


# --- a host stepped with what arrives on its down key ----------------------------------------

_HOST: dict[str, Any] = {}


def _session() -> Any:
    """One zenoh session for every host this process fuzzes (closed at exit by the caller's
    fixture or script; see close_session)."""
    if "session" not in _HOST:
        from mdcpp_sim.comm.zenoh_session import open_session
        from mdcpp_sim.scenario import ZenohConfig

        _HOST["session"] = open_session(ZenohConfig())
    return _HOST["session"]


def close_session() -> None:
    """Close the fuzzing hosts' session, if one was opened."""
    session = _HOST.pop("session", None)
    if session is not None:
        session.close()


STEP_INPUTS = st.one_of(
    st.builds(lambda t0, d: ["part", "detect", [5.0, 5.0], [15.0, 5.0], 1.0, d, t0],
              st.sampled_from([0.0, 1.0, 7.0]), st.sampled_from([0.0, 5.0, 7.0])),
    st.builds(lambda i, j, t: ["covered", i, j, False, t], st.integers(-1, 4), st.integers(-1, 4),
              st.sampled_from([0.0, 5.0, 7.0, 12.0])),
    st.builds(lambda t: ["moved", t], st.sampled_from([0.0, 5.0, 7.0])),
    st.builds(lambda src, seq: ["deliver", [[src, seq]]], st.integers(0, 3), st.integers(0, 2)))
STEPS = st.lists(st.one_of(
    st.builds(lambda t, n, inputs: msgpack.packb({"kind": "step", "t": t, "nonce": n,
                                                  "inputs": inputs}),
              st.sampled_from([0.0, 0, 5.0, 7.0, 12.0, 1e9]), st.integers(0, 3),
              st.lists(STEP_INPUTS, max_size=3)),
    down_messages()), min_size=1, max_size=6)


def check_host_steps(steps: list[bytes]) -> str:
    """A fresh host of robot 1 (the small test scenario, sweeping) given each message in turn
    as ``mdcpp agent`` does: read_down, then ``AgentHost.step``. Each is a DownError, a
    StepRefused, or a report; the host's clock never goes back."""
    from mdcpp_sim.deploy import agent_host

    wait, agent_host.WAIT_TIMEOUT_S = agent_host.WAIT_TIMEOUT_S, 0.0
    host = agent_host.AgentHost(validate_scenario(scenario_dict(), "<fuzz>"), 1, _session(),
                                "fuzz")
    outcomes = []
    try:
        for data in steps:
            try:
                msg = read_down(data)
            except DownError as e:
                outcomes.append(e.reason)
                continue
            if msg.kind != "step":
                outcomes.append(msg.kind)
                continue
            before = host.env.now
            try:
                report = host.step(msg.t, msg.inputs)
            except agent_host.StepRefused as e:
                outcomes.append(e.reason)
                assert host.env.now == before
                continue
            assert host.env.now == msg.t >= before and report.error is None, report.error
            outcomes.append("ok")
    finally:
        host.close()
        agent_host.WAIT_TIMEOUT_S = wait
    return ",".join(outcomes[-2:])


TARGETS["host_steps"] = Target("host_steps", STEPS, check_host_steps)


# --- run folders, as mdcpp report and mdcpp mcap read them -----------------------------------

RUN_FOLDER_SCENARIO = scenario_dict(
    grid={"nx": 6, "ny": 6, "cell": 10.0, "blocked": [[3, 3], {"from": [0, 5], "to": [1, 5]}]},
    targets={"cells": [[0, 0], [2, 3], [5, 5]]}, robots={"start": [0.0, 0.0], "team": TABLE1},
    algorithm={"name": "mdcpp"})
"""A small MDCPP run with rounds and obstacles: the folder every run_folder example mutates."""
RECORDS = ("result.json", "trace.jsonl", "timing.json", "report.html", "run.mcap")
_RUN: dict[str, Path] = {}


def base_run_folder() -> Path:
    """The real run folder of :data:`RUN_FOLDER_SCENARIO` (made once a process, with its
    report.html and run.mcap)."""
    if "dir" not in _RUN:
        from mdcpp_sim.runner import run

        out = _DIR / "base-run"
        run(RUN_FOLDER_SCENARIO, out=out, figures=False, report=True, mcap=True,
            say=lambda text: None)
        _RUN["dir"] = out
    return _RUN["dir"]


CELL_EDGES = st.sampled_from([[6, 0], [0, 6], [-1, 0], [3, 3], [0.5, 1], [True, 0], [1], [],
                              [0, 0, 0], "x", [2**64, 0], [10**400, 1]])
FIELD_VALUES = st.one_of(
    values(8), CELL_EDGES, HUGE_INTS, FLOATS,
    st.sampled_from(["x", -1, -1e-9, 2.0**32, 1e308, 5e-324, [], {}, [0.0, math.nan],
                     {"1": "x"}, {"1": [[0, 0]], "9": [[1, 1]]}, [1, 1], [99], "members",
                     list(range(3000)), [[[[[[[[[[[]]]]]]]]]]]]))
"""Values to put in a record's field: any value, and values at the edges of the fields the
tools read (cells outside the grid, times out of range, wrong types, huge and deep arrays)."""
LINE_EDITS = ("drop", "dup", "swap", "truncate", "junk", "blank", "nan", "deep", "bigint",
              "huge", "crlf", "kind")
FILE_EDITS = ("folder", "devnull", "devzero", "empty", "missing", "loop", "junk", "truncate",
              "bom")


@st.composite
def run_folder_edits(draw: st.DrawFn) -> list[tuple]:
    """One to four edits of a real run folder: a trace line dropped, repeated, moved, cut,
    replaced by junk bytes, NaN, deep nesting, a 5,000-digit integer or a line over the cap; a
    trace event's field replaced, removed or its kind changed; a field of result.json replaced
    or removed, or result.json any value; a record replaced by a folder, a symlink to /dev/null
    or /dev/zero or to itself, an empty file, binary junk, cut short, or removed."""
    edits = []
    for _ in range(draw(st.integers(1, 4))):
        what = draw(st.sampled_from(["line"] * 3 + ["event"] * 3 + ["result"] * 3
                                    + ["file"] * 2 + ["whole"]))
        at = draw(st.integers(0, 2**16))
        if what == "line":
            edits.append(("line", at, draw(st.sampled_from(LINE_EDITS)),
                          draw(st.binary(min_size=1, max_size=24))))
        elif what in ("event", "result"):
            edits.append((what, at, draw(st.integers(0, 2**16)),
                          draw(st.one_of(st.just(_DELETE), FIELD_VALUES))))
        elif what == "whole":
            edits.append(("whole", draw(st.one_of(values(6), st.sampled_from(
                [[], None, "x", 2, {"schema_version": 1}, {"schema_version": 3}])))))
        else:
            edits.append(("file", draw(st.sampled_from(RECORDS)), draw(st.sampled_from(
                FILE_EDITS)), at))
    return edits


_DELETE = "<delete>"


def _edit_lines(lines: list[bytes], at: int, edit: str, junk: bytes, cap: int) -> None:
    k = at % len(lines) if lines else 0
    if edit == "drop" and lines:
        del lines[k]
    elif edit == "dup" and lines:
        lines.insert(k, lines[k])
    elif edit == "swap" and len(lines) > 1:
        lines[k], lines[k - 1] = lines[k - 1], lines[k]
    elif edit == "truncate" and lines:
        lines[k] = lines[k][:at % max(1, len(lines[k]))]
    elif edit == "junk":
        lines.insert(k, junk)
    elif edit == "blank":
        lines.insert(k, b"   \t")
    elif edit == "nan":
        lines.insert(k, b'{"t": NaN, "type": "covered", "robot": 1, "cell": [0, 0]}')
    elif edit == "deep":
        lines.insert(k, b"[" * 200_000 + b"]" * 200_000)
    elif edit == "bigint":
        lines.insert(k, b'{"t": 1, "type": "messages", "sent": 1' + b"0" * 5000 + b"}")
    elif edit == "huge":
        lines.insert(k, b'{"t": 1, "type": "x", "pad": "' + b"a" * (cap + 10) + b'"}')
    elif edit == "crlf" and lines:
        lines[k] = lines[k] + b"\r"
    elif edit == "kind" and lines:
        e = _json_or_none(lines[k])
        if isinstance(e, dict):
            e["type"] = ["move", "covered", "partition", "messages", "failed", "search_start",
                         "lock", "presumed", "nope"][at % 9]
            lines[k] = json.dumps(e).encode()


def _json_or_none(line: bytes) -> Any:
    try:
        return json.loads(line)
    except (ValueError, RecursionError):  # junk, or nested too deep
        return None


def _replace_at(data: Any, pick: int, value: Any) -> Any:
    """``data`` with the field (or element) number ``pick`` of its paths replaced by ``value``,
    or removed (:data:`_DELETE`)."""
    paths = [p for p in _paths(data) if p]
    if not paths:
        return data
    path = paths[pick % len(paths)]
    parent = _at(data, path[:-1])
    if value == _DELETE:
        del parent[path[-1]]
    else:
        parent[path[-1]] = copy.deepcopy(value)
    return data


def _apply_file_edit(path: Path, edit: str, at: int) -> None:
    if path.is_symlink() or path.is_file():
        path.unlink()
    elif path.is_dir():
        shutil.rmtree(path)
    original = base_run_folder() / path.name
    if edit == "folder":
        path.mkdir()
        (path / "x").write_text("inside", encoding="utf-8")
    elif edit in ("devnull", "devzero"):
        path.symlink_to(f"/dev/{edit[3:]}")
    elif edit == "loop":
        path.symlink_to(path.name)
    elif edit == "empty":
        path.write_bytes(b"")
    elif edit == "junk":
        path.write_bytes(bytes(range(256)) * (1 + at % 4))
    elif edit == "truncate" and original.is_file():
        data = original.read_bytes()
        path.write_bytes(data[:at % max(1, len(data))])
    elif edit == "bom" and original.is_file():
        path.write_bytes(b"\xef\xbb\xbf" + original.read_bytes())


def make_run_folder(edits: list[tuple], where: Path) -> Path:
    """A copy of the base run folder at ``where`` with ``edits`` applied (run_folder_edits)."""
    base = base_run_folder()
    shutil.copytree(base, where, symlinks=True)
    cap = 2**20 + 64 * 36
    for edit in edits:
        kind = edit[0]
        trace, result = where / "trace.jsonl", where / "result.json"
        if kind in ("line", "event"):
            if not trace.is_file() or trace.is_symlink():
                continue
            lines = trace.read_bytes().splitlines()
            if kind == "line":
                _edit_lines(lines, edit[1], edit[2], edit[3], cap)
            elif lines:
                k = edit[1] % len(lines)
                e = _json_or_none(lines[k])
                if e is not None:
                    lines[k] = json.dumps(_replace_at(e, edit[2], edit[3])).encode()
            trace.write_bytes(b"\n".join(lines) + b"\n")
        elif kind in ("result", "whole"):
            if not result.is_file() or result.is_symlink():
                continue
            data = _json_or_none(result.read_bytes())
            data = edit[1] if kind == "whole" else _replace_at(data, edit[1], edit[3])
            result.write_text(json.dumps(data, indent=2), encoding="utf-8")
        else:
            _apply_file_edit(where / edit[1], edit[2], edit[3])
    return where


def run_cli(argv: list[str]) -> tuple[int, str]:
    """``mdcpp ARGV`` in this process, as the command line runs it: its exit status and what it
    printed on stderr."""
    from mdcpp_sim.cli import main

    err, out = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            code = main(argv)
    finally:
        gc.unfreeze()  # main freezes what is alive: let the examples' garbage go
    return code, err.getvalue()


def _trace_line_count(folder: Path) -> int:
    """How many lines ``folder``'s trace holds, if it is a regular file (else none may be
    read)."""
    trace = folder / "trace.jsonl"
    try:
        if not trace.is_file() or not trace.stat().st_size:
            return 0
        data = trace.read_bytes()
    except OSError:
        return 0
    return data.count(b"\n") + (not data.endswith(b"\n"))


@contextlib.contextmanager
def counted_trace_reads(budget: int) -> Iterator[list[int]]:
    """Count the trace lines the tools read (one count per reading of the trace), and fail
    (an AssertionError) at the first line past ``budget``: the work is bounded by the input,
    checked by counting, not by the clock, and a reader that would not end fails at once."""
    from mdcpp_sim.output import run_folder

    real, reads = run_folder.trace_lines, []

    def counted(path: Path, cap: int) -> Iterator[tuple[int, bytes | str]]:
        reads.append(0)
        for item in real(path, cap):
            reads[-1] += 1
            assert reads[-1] <= budget, f"read over {budget} lines of {path}"
            yield item

    run_folder.trace_lines = counted
    try:
        yield reads
    finally:
        run_folder.trace_lines = real


def check_folder_commands(folder: Path) -> str:
    """``mdcpp report`` and ``mdcpp mcap`` on ``folder``: each exits 0, with at most a one-line
    warning and the file written, 2 with one line naming a file of the folder, or 1 with one
    line saying its output (a file of the folder) cannot be written; never anything else (any
    other exception fails the check). Each reads the trace at most once, and no more lines
    than it holds (counted_trace_reads)."""
    outcomes = []
    budget = _trace_line_count(folder)
    for command, made in (("report", "report.html"), ("mcap", "run.mcap")):
        with counted_trace_reads(budget) as reads:
            code, err = run_cli([command, str(folder)])
        assert len(reads) <= 1, (command, reads)
        assert "Traceback" not in err, (command, err)
        lines = err.splitlines()
        assert code in (0, 1, 2), (command, code, err)
        assert len(lines) <= 1, (command, err)
        if code == 1:
            assert lines and lines[0].startswith(f"mdcpp: error: cannot write {folder / made}: "
                                                 ), (command, err)
            outcomes.append(f"{command}:cannot write")
        elif code == 2:
            assert lines and lines[0].startswith(f"mdcpp: error: {folder}"), (command, err)
            what = lines[0].removeprefix(f"mdcpp: error: {folder}").lstrip("/")
            outcomes.append(f"{command}:" + re.sub(r"[0-9]+", "N", what)[:70])
        else:
            assert (folder / made).is_file(), command
            assert not lines or lines[0].startswith("mdcpp: warning: "), (command, err)
            outcomes.append(f"{command}:ok" + ("+skipped" if lines else ""))
    return ",".join(outcomes)


def check_run_folder(edits: list[tuple]) -> str:
    """An edited real run folder through ``mdcpp report`` and ``mdcpp mcap``
    (check_folder_commands)."""
    where = Path(tempfile.mkdtemp(prefix="run-", dir=_DIR)) / "run"
    try:
        return check_folder_commands(make_run_folder(edits, where))
    finally:
        shutil.rmtree(where.parent)


TARGETS["run_folder"] = Target("run_folder", run_folder_edits(), check_run_folder)
