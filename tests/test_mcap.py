"""``run.mcap`` (``mdcpp run --mcap``, ``mdcpp mcap RUN_DIR``), read back with the ``mcap``
reader: channels and schemas, the messages of each trace event as documented, poses along each
leg part, simulated timestamps, and a last grid with every cell covered."""

from __future__ import annotations

import json
import sys
from collections import Counter
from pathlib import Path

import pytest
import yaml
from conftest import scenario_dict
from mcap.decoder import DecoderFactory as JsonDecoders
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from mdcpp_sim.cli import main
from mdcpp_sim.deploy.local_team import local_team
from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.output.replay import FAILED, IDLE
from mdcpp_sim.output.report import run_report_data
from mdcpp_sim.output.viz import POSE_STEP_S, McapRecorder, RunSetup, summary_text
from mdcpp_sim.scenario import validate_scenario

NS = 1e9


def mdcpp_scenario(**changes) -> dict:
    """6 x 6 cells, three target cells, two robots, MDCPP (``changes`` replace top-level keys)."""
    return scenario_dict(**{"grid": {"nx": 6, "ny": 6, "cell": 10.0},
                            "targets": {"cells": [[0, 0], [5, 5], [2, 3]]},
                            "algorithm": {"name": "mdcpp"}, **changes})


def run_with_mcap(tmp_path: Path, data: dict, *extra: str) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    out = tmp_path / "out"
    status = main(["run", str(path), "--out", str(out), "--no-figures", "--mcap", *extra])
    assert status in (0, 1)
    return out


class Json(JsonDecoders):
    """The ``mcap`` reader's decoder of JSON messages (``/coverage``)."""

    def decoder_for(self, message_encoding, schema):  # noqa: ANN001, ANN201
        return json.loads if message_encoding == "json" else None


def read_mcap(path: Path) -> tuple[dict, list[tuple[str, int, object]]]:
    """The channels (topic -> (schema name, encoding)) and every message as (topic, log time,
    decoded protobuf, or dict for JSON), in file order."""
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory(), Json()])
        summary = reader.get_summary()
        channels = {c.topic: (summary.schemas[c.schema_id].name, c.message_encoding)
                    for c in summary.channels.values()}
        messages = [(channel.topic, message.log_time, decoded)
                    for _, channel, message, decoded in reader.iter_decoded_messages(
                        log_time_order=False)]
    return channels, messages


def trace_of(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "trace.jsonl").read_text().splitlines()]


def stamp_ns(decoded) -> int:  # noqa: ANN001
    return decoded.timestamp.seconds * 1_000_000_000 + decoded.timestamp.nanos


def last_grid(messages: list) -> dict[tuple[int, int], tuple[int, int, int]]:
    """The last ``/grid`` as {cell: (owner, covered_by, covered)}."""
    grid = [m for topic, _, m in messages if topic == "/grid"][-1]
    fields = {f.name: f.offset for f in grid.fields}
    assert fields == {"owner": 0, "covered_by": 2, "covered": 4}
    data, cells = grid.data, {}
    rows = len(data) // grid.row_stride
    for j in range(rows):
        for i in range(grid.column_count):
            k = j * grid.row_stride + i * grid.cell_stride
            cells[(i, j)] = (int.from_bytes(data[k:k + 2], "little"),
                             int.from_bytes(data[k + 2:k + 4], "little"), data[k + 4])
    return cells


@pytest.mark.parametrize("algorithm", ["mdcpp", "sweeping"])
def test_run_mcap_has_the_trace_event_by_event(tmp_path, algorithm):
    out = run_with_mcap(tmp_path, mdcpp_scenario(algorithm={"name": algorithm}))
    result = json.loads((out / "result.json").read_text())
    assert result["completed"]
    trace = trace_of(out)
    channels, messages = read_mcap(out / "run.mcap")
    robots = [1, 2]
    assert channels == {
        "/cells": ("foxglove.SceneUpdate", "protobuf"),
        "/robots": ("foxglove.SceneUpdate", "protobuf"),
        "/grid": ("foxglove.Grid", "protobuf"),
        "/log": ("foxglove.Log", "protobuf"),
        "/coverage": ("mdcpp.Coverage", "json"),
        "/tf": ("foxglove.FrameTransform", "protobuf"),
        **{f"/robot/{k}/pose": ("foxglove.PoseInFrame", "protobuf") for k in robots}}
    count = Counter(topic for topic, _, _ in messages)
    kinds = Counter(e["type"] for e in trace)
    moves = {k: [e for e in trace if e["type"] == "move" and e["robot"] == k] for k in robots}
    # a pose at each leg part's start, where it starts (and more along it: below)
    for k in robots:
        poses = {t: m for topic, t, m in messages if topic == f"/robot/{k}/pose"}
        assert moves[k]
        for e in moves[k]:
            pose = poses[round(e["t"] * NS)]
            assert (pose.pose.position.x, pose.pose.position.y) == pytest.approx(e["from"])
    assert count["/robots"] == kinds["move"] + len(robots)  # + each robot at the start
    # the robots' modes are the trace's (a leg part's mode), idle before the first, or failed
    modes = {kv.value for topic, _, update in messages if topic == "/robots"
             for entity in update.entities for kv in entity.metadata if kv.key == "mode"}
    assert modes <= {e["mode"] for e in trace if e["type"] == "move"} | {IDLE, FAILED}
    assert {"transit", "detect"} <= modes
    # /coverage: 0 at the start, then one more cell at each cell's first cover
    coverage = [(t, m) for topic, t, m in messages if topic == "/coverage"]
    assert [m["covered"] for _, m in coverage] == list(range(37))
    assert all(m["total"] == 36 and m["fraction"] == m["covered"] / 36 for _, m in coverage)
    # one log line per round (and the first partition), team event and double cover, + start,
    # end
    team = sum(kinds[k] for k in ("failed", "paused", "slowed", "joined"))
    assert count["/log"] == kinds["partition"] + team + kinds["double_covered"] + 2
    assert (algorithm == "mdcpp") == (kinds["partition"] > 0)
    logs = [m for topic, _, m in messages if topic == "/log"]
    rounds = [e for e in trace if e["type"] == "partition"]
    assert [stamp_ns(m) for m in logs if m.name == "partition"] == [round(e["t"] * NS)
                                                                    for e in rounds]
    if algorithm == "mdcpp":  # named as the run page names them, with the page's counts
        page = run_report_data(result, iter(trace))
        texts = [m.message for m in logs if m.name == "partition"]
        shares = ", ".join(f"robot {r['id']} {r['to_cover']}" for r in page["robots"])
        assert texts[0] == f"first partition, members 1, 2: cells to cover: {shares}"
        assert sum(r["to_cover"] for r in page["robots"]) == 36
        assert [t.split(" at t=")[0] for t in texts[1:]] == [
            r["name"] for r in page["partitions"]]
    # every cell's entity is published when it is covered, naming who covered it
    covered = {tuple(e["cell"]): e for e in trace if e["type"] == "covered"}
    seen = {}
    for topic, t, update in messages:
        if topic == "/cells":
            for entity in update.entities:
                meta = {kv.key: kv.value for kv in entity.metadata}
                if meta["covered_by"] and entity.id not in seen:
                    seen[entity.id] = (t, int(meta["covered_by"]))
    assert seen == {f"cell/{i}/{j}": (round(e["t"] * NS), e["robot"])
                    for (i, j), e in covered.items()}
    # simulated time: from 0 to the end of the run, each stamp an event's time (poses: below)
    end = round(result["end_time_s"] * NS)
    times = {round(e["t"] * NS) for e in trace} | {0, end}
    assert all(t in times for topic, t, _ in messages if not topic.endswith("/pose"))
    assert min(t for _, t, _ in messages) == 0 and max(t for _, t, _ in messages) == end
    # a grid at the start, per covered cell (a small grid), per round, and at the end
    assert count["/grid"] == 2 + len(covered) + kinds["partition"]
    grid = last_grid(messages)
    assert len(grid) == 36
    assert {c: v[1:] for c, v in grid.items()} == {c: (e["robot"], 1) for c, e in covered.items()}
    if algorithm == "sweeping":  # it writes no partition: the owner is unknown
        assert {v[0] for v in grid.values()} == {0}
    else:
        assert {v[0] for v in grid.values()} <= set(robots) and min(v[0] for v in grid.values())


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_poses_follow_each_leg_part_at_most_a_second_apart(tmp_path, seed):
    """Each leg part of the trace (a ``move`` event: from, to, t, until) has poses from its
    start to its end (or to the next part of the robot, which starts there), at most
    POSE_STEP_S apart, each on the straight line between its ends where linear interpolation
    over the part's duration puts it; none outside a part."""
    out = run_with_mcap(tmp_path, mdcpp_scenario(seed=seed))
    trace = trace_of(out)
    _, messages = read_mcap(out / "run.mcap")
    step = round(POSE_STEP_S * NS)
    for k in (1, 2):
        poses = [(t, stamp_ns(m), m.pose) for topic, t, m in messages
                 if topic == f"/robot/{k}/pose"]
        times = [t for t, _, _ in poses]
        assert times == sorted(times) and len(set(times)) == len(times)
        parts = [e for e in trace if e["type"] == "move" and e["robot"] == k]
        on_a_part = 0
        for e, after in zip(parts, [*parts[1:], None], strict=True):
            t0, until = round(e["t"] * NS), round(e["until"] * NS)
            end = until if after is None else min(until, round(after["t"] * NS))
            along = [(t, pose) for t, stamp, pose in poses if t0 <= t <= end and t == stamp]
            if after is not None and round(after["t"] * NS) == end:
                along = [(t, pose) for t, pose in along if t < end]  # the next part's start
            assert along[0][0] == t0 and (after is not None or along[-1][0] == until)
            gaps = [b - a for (a, _), (b, _) in zip(along, along[1:], strict=False)]
            assert all(0 < g <= step for g in gaps), gaps
            (x0, y0), (x1, y1) = e["from"], e["to"]
            for t, pose in along:
                s = (t - t0) / (until - t0) if until > t0 else 1.0
                assert (pose.position.x, pose.position.y) == pytest.approx(
                    (x0 + s * (x1 - x0), y0 + s * (y1 - y0)), abs=1e-6)
            on_a_part += len(along)
        assert on_a_part == len(poses)  # every pose is on one of its parts


def test_mdcpp_mcap_makes_the_same_file_again(tmp_path, capsys):
    out = run_with_mcap(tmp_path, mdcpp_scenario())
    first = (out / "run.mcap").read_bytes()
    (out / "run.mcap").unlink()
    assert main(["mcap", str(out)]) == 0
    assert (out / "run.mcap").read_bytes() == first
    assert f"wrote {out / 'run.mcap'}" in capsys.readouterr().out
    assert not list(out.glob("*.part"))


def test_mdcpp_mcap_on_a_folder_that_is_not_a_run(tmp_path, capsys):
    assert main(["mcap", str(tmp_path / "missing")]) == 2
    assert "no such folder" in capsys.readouterr().err
    assert main(["mcap", str(tmp_path)]) == 2
    assert "no trace.jsonl" in capsys.readouterr().err
    (tmp_path / "trace.jsonl").write_text("{}\n")
    (tmp_path / "result.json").write_text("{}\n")
    assert main(["mcap", str(tmp_path)]) == 2
    assert "not a result.json mdcpp wrote" in capsys.readouterr().err
    assert not (tmp_path / "run.mcap").exists()


class LosingTeam:
    """Local hosts, but robot 2 is reported lost at its third step (as a remote agent that dies
    would be)."""

    def __init__(self, sim: Simulation) -> None:
        self.inner = local_team(sim)
        self.steps = 0

    def step(self, due):  # noqa: ANN001, ANN201
        self.steps += 2 in due
        return self.inner.step(due)

    def failures(self) -> list:
        return [(2, "agent process exited")] if self.steps == 3 else []

    def rejected(self) -> dict:
        return self.inner.rejected()

    def close(self) -> None:
        self.inner.close()


def test_a_failure_is_a_log_line_and_a_grey_robot(tmp_path):
    sc = validate_scenario(mdcpp_scenario())
    trace: list = []
    sinks = [trace.append]  # the recorder joins once the simulation knows its targets
    with Simulation(sc, trace=lambda e: [sink(e) for sink in sinks], team=LosingTeam) as sim:
        recorder = McapRecorder(tmp_path / "run.mcap", RunSetup.from_config(sc.meaning(),
                                                                            sim.targets))
        sinks.append(recorder)
        outcome = sim.run()
    recorder.finish(outcome.result["end_time_s"], summary_text(outcome.result))
    recorder.close()
    failed = [e for e in trace if e["type"] == "failed"]
    assert [(e["robot"], e["reason"]) for e in failed] == [(2, "agent process exited")]
    assert outcome.result["failures"] == [{"robot": 2, "t": round(failed[0]["t"], 9),
                                           "reason": "agent process exited"}]
    _, messages = read_mcap(tmp_path / "run.mcap")
    errors = [(t, m.message) for topic, t, m in messages if topic == "/log" and m.level == 4]
    assert errors == [(round(failed[0]["t"] * NS),
                       f"robot 2 failed at t={failed[0]['t']:.1f} s: agent process exited")]
    last = [m for topic, _, m in messages if topic == "/robots"
            and m.entities[0].id == "robot/2"][-1].entities[0]
    assert {kv.key: kv.value for kv in last.metadata} == {"mode": "failed"}
    logs = [m for topic, _, m in messages if topic == "/log"]
    assert logs[-1].message == summary_text(outcome.result)
    assert "stopped at" in logs[-1].message


def test_without_the_viz_extra_mcap_and_live_are_bad_input(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "foxglove", None)  # import foxglove fails
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(scenario_dict()), encoding="utf-8")
    for flag in ("--mcap", "--live"):
        out = tmp_path / f"out{flag}"
        assert main(["run", str(path), "--out", str(out), flag]) == 2
        err = capsys.readouterr().err
        assert f"{flag} needs the Foxglove SDK" in err and "viz extra" in err
        assert not out.exists()
    assert main(["mcap", str(tmp_path)]) == 2
    assert "viz extra" in capsys.readouterr().err


@pytest.mark.parametrize("args", [["--live-wait"], ["--live-port", "9000"],
                                  ["--live-host", "0.0.0.0"]])
def test_live_options_need_live(tmp_path, capsys, args):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(scenario_dict()), encoding="utf-8")
    assert main(["run", str(path), "--out", str(tmp_path / "o"), *args]) == 2
    assert f"{args[0]} is an option of the live view: add --live" in capsys.readouterr().err


@pytest.mark.parametrize("args", [["--speed", "0"], ["--speed", "inf"], ["--live-port", "x"]])
def test_bad_live_values_are_refused(tmp_path, capsys, args):
    with pytest.raises(SystemExit) as e:
        main(["run", "s.yaml", "--live", *args])
    assert e.value.code == 2
    assert args[0] in capsys.readouterr().err


def test_replay_folds_rounds_moves_and_failures():
    from mdcpp_sim.output.replay import Moved, Replay

    r = Replay()
    first = r.apply({"t": 0, "type": "partition", "initial": True, "members": [1, 2],
                     "cells": {"1": [[0, 0]], "2": [[1, 0]]}, "goals": {"1": [0, 1]}})
    assert first == [Moved((0, 0), None, 1), Moved((1, 0), None, 2), Moved((0, 1), None, 1)]
    r.apply({"t": 2.0, "type": "move", "robot": 1, "mode": "detect", "from": [0.0, 0.0],
             "to": [10.0, 0.0], "speed": 1.0, "until": 12.0})
    assert r.position(1, 7.0, (0.0, 0.0)) == (5.0, 0.0) and r.mode(1, 7.0) == "detect"
    assert r.position(1, 20.0, (0.0, 0.0)) == (10.0, 0.0) and r.mode(1, 20.0) == "idle"
    assert r.position(2, 5.0, (3.0, 4.0)) == (3.0, 4.0) and r.mode(2, 5.0) == "idle"
    # an agent's event cannot carry the clock back, nor ahead of the kernel's
    assert r.time_of({"t": 1.0, "type": "lock"}) == 2.0
    r.apply({"t": 1e12, "type": "lock", "robot": 1})
    assert r.t == 2.0
    # a round moves only the cells whose owner changes; a cell covered twice counts once
    assert r.apply({"t": 3.0, "type": "partition", "cells": {"1": [[0, 0], [1, 0]],
                                                              "2": []}}) == [
        Moved((1, 0), 2, 1)]
    r.apply({"t": 12.0, "type": "covered", "robot": 1, "cell": [1, 0], "targets": False})
    r.apply({"t": 13.0, "type": "covered", "robot": 2, "cell": [1, 0], "targets": False})
    assert r.covered_by == {(1, 0): 1} and r.covered_at == {(1, 0): 12.0}
    r.apply({"t": 14.0, "type": "failed", "robot": 2, "reason": "gone"})
    assert r.mode(2, 15.0) == "failed" and r.failed == {2: 14.0} and r.t == 14.0


@pytest.mark.slow
def test_presumptions_reclaims_and_hand_backs_are_log_lines(tmp_path):
    """``failures: reclaim``: robot 2 paused past the presumption time is presumed dead, its
    cells reclaimed, and it hands them back when it is heard again: one log line each."""
    paper = Path(__file__).parent.parent / "scenarios" / "paper_fig3.yaml"
    data = yaml.safe_load(paper.read_text())
    data["algorithm"]["failures"] = "reclaim"
    data["events"] = [{"t": 400, "robot": 2, "do": "pause", "until": 600}]
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(data))
    assert main(["run", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "o"), "--quiet",
                 "--no-figures", "--no-report", "--mcap"]) == 0
    trace = [json.loads(line) for line in (tmp_path / "o" / "trace.jsonl").open()]
    _, messages = read_mcap(tmp_path / "o" / "run.mcap")
    logs = [(t, m.message) for topic, t, m in messages
            if topic == "/log" and m.name in ("presumed", "reclaimed", "hand_back")]
    news = [e for e in trace if e["type"] in ("presumed", "reclaimed", "hand_back")]
    assert {e["type"] for e in news} == {"presumed", "reclaimed", "hand_back"}
    assert [t for t, _ in logs] == [round(e["t"] * NS) for e in news]
    p = next(e for e in news if e["type"] == "presumed")
    assert logs[0][1] == (f"robot {p['robot']} presumed robot 2 dead (silent since "
                          f"t={p['last_heard_t']:.1f} s, 3 pings unanswered)")
    h = next(e for e in news if e["type"] == "hand_back")
    assert (f"robot 2 learnt it was presumed dead and handed back {len(h['cells'])} cells"
            in [m for _, m in logs])


def layout_topics(layout: dict) -> dict[str, set[str]]:
    """The topics each panel type of a Foxglove layout reads: a 3D panel's topics, a Log
    panel's topic, a Plot's and a Raw Messages panel's message paths (the topic is the path up
    to its first '.')."""
    seen: dict[str, set[str]] = {}
    for panel_id, config in layout["configById"].items():
        kind = panel_id.split("!")[0]
        topics = set(config.get("topics", {}))
        if "topicToRender" in config:
            topics.add(config["topicToRender"])
        for path in [p["value"] for p in config.get("paths", [])] + (
                [config["topicPath"]] if "topicPath" in config else []):
            topics.add(path.split(".")[0])
        seen.setdefault(kind, set()).update(topics)
    return seen


def test_the_shipped_layout_shows_exactly_the_published_topics():
    """The layout (valid JSON, Foxglove's import format) has a 3D panel on the scene, a Log
    panel on /log, a Plot of /coverage's fraction and a Raw Messages panel, on exactly the
    topics every run publishes besides the poses; each panel it places is configured."""
    from mdcpp_sim.output.viz import CELLS, COVERAGE, COVERAGE_SCHEMA, GRID, LAYOUT, LOG, ROBOTS

    layout = json.loads(LAYOUT.read_text(encoding="utf-8"))
    topics = layout_topics(layout)
    assert set(topics) == {"3D", "Plot", "RosOut", "RawMessages"}
    assert topics["RosOut"] == {LOG} and topics["Plot"] == {COVERAGE}
    assert set().union(*topics.values()) == {CELLS, ROBOTS, GRID, LOG, COVERAGE}
    plotted = [p["value"] for p in layout["configById"]["Plot!mdcpp-coverage"]["paths"]]
    assert [p.split(".", 1)[1] for p in plotted] == ["fraction"]
    assert "fraction" in COVERAGE_SCHEMA["properties"]

    def placed(node: object) -> list[str]:
        return [node] if isinstance(node, str) else placed(node["first"]) + placed(
            node["second"])

    assert sorted(placed(layout["layout"])) == sorted(layout["configById"])


def test_tf_places_the_grid_in_the_map_frame(tmp_path):
    """One transform, map -> world, at t = 0: the grid's corner at grid.origin."""
    data = mdcpp_scenario()
    data["grid"] = {**data["grid"], "origin": [-12.5, 40.0]}
    out = run_with_mcap(tmp_path, data)
    _, messages = read_mcap(out / "run.mcap")
    [(t, tf)] = [(t, m) for topic, t, m in messages if topic == "/tf"]
    assert t == 0 and (tf.parent_frame_id, tf.child_frame_id) == ("map", "world")
    assert (tf.translation.x, tf.translation.y, tf.translation.z) == (-12.5, 40.0, 0.0)
    assert tf.rotation.w == 1.0
