"""``mdcpp run --live``: a Foxglove WebSocket client connects, reads the advertised channels,
subscribes and receives the run's messages from t = 0; pacing never changes ``result.json``."""

from __future__ import annotations

import base64
import json
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import scenario_dict
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from test_cli_errors import MDCPP_CATCHING_SIGINT
from websockets.sync.client import connect

from mdcpp_sim.cli import main
from mdcpp_sim.output.viz import summary_text

TOPICS = {"/cells": "foxglove.SceneUpdate", "/robots": "foxglove.SceneUpdate",
          "/grid": "foxglove.Grid", "/log": "foxglove.Log", "/coverage": "mdcpp.Coverage",
          "/tf": "foxglove.FrameTransform", "/robot/1/pose": "foxglove.PoseInFrame",
          "/robot/2/pose": "foxglove.PoseInFrame"}
HANG_GUARD_S = 120  # only against a hang: the test waits for messages, not for time


def scenario(tmp_path: Path) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(scenario_dict(
        grid={"nx": 6, "ny": 6, "cell": 10.0}, targets={"cells": [[0, 0], [5, 5], [2, 3]]},
        algorithm={"name": "mdcpp"})), encoding="utf-8")
    return path


def decoder(channel: dict):  # noqa: ANN201
    """What decodes an advertised channel's messages: ``json.loads`` for a JSON one, else the
    protobuf class of its schema (a FileDescriptorSet), whose ``FromString`` decodes."""
    if channel["encoding"] == "json":
        assert channel["schemaEncoding"] == "jsonschema"
        return type("Json", (), {"FromString": staticmethod(json.loads)})
    assert channel["encoding"] == "protobuf" and channel["schemaEncoding"] == "protobuf"
    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for f in files.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


def unpaced(tmp_path: Path, path: Path) -> bytes:
    out = tmp_path / "unpaced"
    assert main(["run", str(path), "--out", str(out), "--no-figures"]) == 0
    return (out / "result.json").read_bytes()


@pytest.mark.processes
@pytest.mark.slow
def test_a_client_subscribes_and_watches_the_run(tmp_path):
    path = scenario(tmp_path)
    out = tmp_path / "live"
    proc = subprocess.Popen(
        [sys.executable, "-m", "mdcpp_sim.cli", "run", str(path), "--out", str(out),
         "--no-figures", "--live", "--live-port", "0", "--live-wait", "--speed", "200"],
        stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        url = None
        for line in proc.stderr:
            found = re.search(r"live view on (ws://127\.0\.0\.1:\d+) at 200 x real time", line)
            if found:
                url = found.group(1)
                break
        assert url, "no live view line"
        channels: dict[str, dict] = {}
        received: dict[str, list[tuple[int, object]]] = {t: [] for t in TOPICS}
        times = []
        # as the Foxglove app offers them; foxglove-sdk 0.30 serves the first only
        offered = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
        with connect(url, subprotocols=offered, open_timeout=HANG_GUARD_S) as ws:
            assert ws.subprotocol == "foxglove.sdk.v1"
            info = json.loads(ws.recv(timeout=HANG_GUARD_S))
            assert info["op"] == "serverInfo" and "time" in info["capabilities"]
            while set(channels) != set(TOPICS):  # advertisements may come in several messages
                msg = json.loads(ws.recv(timeout=HANG_GUARD_S))
                if msg["op"] == "advertise":
                    channels.update({c["topic"]: c for c in msg["channels"]})
            assert {t: c["schemaName"] for t, c in channels.items()} == TOPICS
            by_sub = {k: topic for k, topic in enumerate(sorted(channels))}
            kinds = {topic: decoder(channels[topic]) for topic in channels}
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": k, "channelId": channels[topic]["id"]} for k, topic in by_sub.items()]}))
            while True:  # until the run's last log line, which ends every run's /log
                data = ws.recv(timeout=HANG_GUARD_S)
                if isinstance(data, str):
                    continue
                if data[0] == 2:  # time
                    times.append(int.from_bytes(data[1:9], "little"))
                    continue
                assert data[0] == 1  # message data: subscription, log time, payload
                topic = by_sub[int.from_bytes(data[1:5], "little")]
                message = kinds[topic].FromString(data[13:])
                received[topic].append((int.from_bytes(data[5:13], "little"), message))
                if topic == "/log" and message.message.startswith("covered "):
                    break
        assert proc.wait(timeout=HANG_GUARD_S) == 0
    finally:
        proc.kill()
        proc.wait()
        proc.stdout.close()
        proc.stderr.close()
    result = json.loads((out / "result.json").read_text())
    end = round(result["end_time_s"] * 1e9)
    assert all(received[t] for t in TOPICS), {t: len(v) for t, v in received.items()}
    assert received["/log"][-1][1].message == summary_text(result)
    assert received["/log"][-1][0] == end
    assert times == sorted(times) and times[-1] == end  # the clock of the view, simulated
    for topic, messages in received.items():  # in simulated time, never ahead of the clock
        assert all(0 <= t <= end for t, _ in messages), topic
    grid = received["/grid"][-1][1]
    assert grid.data[4::grid.cell_stride] == bytes([1]) * 36  # every cell covered at the end
    # every /log line from t = 0 (the run's start and its first partition, sent before the
    # client had subscribed to /log), once each, in order; every cell's cover on /coverage
    trace = [json.loads(line) for line in (out / "trace.jsonl").read_text().splitlines()]
    logs = [(t, m.name, m.message) for t, m in received["/log"]]
    rounds = [round(e["t"] * 1e9) for e in trace if e["type"] == "partition"]
    assert logs[0][:2] == (0, "run") and "36 cells, 3 with targets, robots 1, 2" in logs[0][2]
    assert logs[1][:2] == (0, "partition") and logs[1][2].startswith("first partition")
    assert [t for t, name, _ in logs if name == "partition"] == rounds
    assert len(logs) == len(rounds) + 2 and [t for t, _, _ in logs] == sorted(t for t, _, _ in logs)
    covered = [m["covered"] for _, m in received["/coverage"]]
    assert covered[0] == 0 and covered[-1] == 36 and set(range(37)) <= set(covered)
    assert (out / "result.json").read_bytes() == unpaced(tmp_path, path)


def test_pacing_does_not_change_the_result(tmp_path, capsys):
    """Paced at 1000 x real time (a quarter of a second for this run), with nobody
    watching: the same result.json, byte for byte, and the sim-per-wall figure shows the
    pace."""
    path = scenario(tmp_path)
    out = tmp_path / "live"
    assert main(["run", str(path), "--out", str(out), "--no-figures", "--live", "--live-port",
                 "0", "--speed", "1000"]) == 0
    assert "live view on ws://127.0.0.1:" in capsys.readouterr().err
    assert (out / "result.json").read_bytes() == unpaced(tmp_path, path)
    timing = json.loads((out / "timing.json").read_text())
    assert timing["sim_per_wall"] <= 1000 * 1.001


def test_live_wait_without_a_client_starts_the_run_after_its_timeout(tmp_path, capsys):
    """--live-wait 0.2 with nobody connecting: the run starts after it, says so, and gives the
    unpaced result."""
    path = scenario(tmp_path)
    out = tmp_path / "live"
    assert main(["run", str(path), "--out", str(out), "--no-figures", "--live", "--live-port",
                 "0", "--speed", "1000", "--live-wait", "0.2"]) == 0
    err = capsys.readouterr().err
    assert "the clock starts when a client subscribes (or in 0.2 s)" in err
    assert "warning: no Foxglove client subscribed within 0.2 s (--live-wait): the run " \
           "starts" in err
    assert (out / "result.json").read_bytes() == unpaced(tmp_path, path)


@pytest.mark.parametrize("value", ["0", "-1", "nan", "s.yaml"])
def test_live_wait_takes_a_positive_number_of_seconds(value, capsys):
    with pytest.raises(SystemExit) as e:
        main(["run", "s.yaml", "--live", "--live-wait", value])
    assert e.value.code == 2
    assert "--live-wait" in capsys.readouterr().err


def test_a_port_in_use_is_a_setup_error(tmp_path, capsys):
    import socket

    path = scenario(tmp_path)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        out = tmp_path / "o"
        assert main(["run", str(path), "--out", str(out), "--live", "--live-port",
                     str(port)]) == 1
    err = capsys.readouterr().err
    assert f"--live-port {port}: cannot serve the live view on 127.0.0.1" in err
    assert not out.exists()


@pytest.mark.processes
@pytest.mark.slow
def test_agents_in_other_processes_watched_live_give_the_same_records(tmp_path):
    """Agents in their own processes (as on a LAN), paced and served live, with run.mcap: the
    result is the unpaced in-process run's, and so is run.mcap, byte for byte."""
    path = scenario(tmp_path)
    plain = tmp_path / "plain"
    assert main(["run", str(path), "--out", str(plain), "--no-figures", "--mcap"]) == 0
    live = tmp_path / "live"
    done = subprocess.run(
        [sys.executable, "-m", "mdcpp_sim.cli", "run", str(path), "--out", str(live),
         "--no-figures", "--mcap", "--live", "--live-port", "0", "--speed", "500",
         "--agents", "spawn"], capture_output=True, text=True, timeout=HANG_GUARD_S)
    assert done.returncode == 0, done.stderr
    for name in ("result.json", "run.mcap"):
        assert (live / name).read_bytes() == (plain / name).read_bytes(), name


def test_one_ctrl_c_ends_a_run_watched_at_a_slow_pace_at_once(tmp_path):
    """At a thousandth of real time the first event after t = 0 is hours away: once the view's
    clock moves towards it, one Ctrl-C stops the run there, and the view ends without waiting
    for the time reached."""
    out = tmp_path / "slow"
    proc = subprocess.Popen(
        [*MDCPP_CATCHING_SIGINT, "run", str(scenario(tmp_path)), "--out", str(out),
         "--no-figures", "--live", "--live-port", "0", "--live-wait", "--speed", "0.001"],
        stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        url = re.search(r"live view on (ws://127\.0\.0\.1:\d+)", proc.stderr.readline()).group(1)
        with connect(url, subprotocols=["foxglove.sdk.v1"], open_timeout=HANG_GUARD_S) as ws:
            json.loads(ws.recv(timeout=HANG_GUARD_S))  # serverInfo
            msg = json.loads(ws.recv(timeout=HANG_GUARD_S))
            while msg["op"] != "advertise":
                msg = json.loads(ws.recv(timeout=HANG_GUARD_S))
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": 0, "channelId": msg["channels"][0]["id"]}]}))
            while True:  # the view's clock, past t = 0: it waits for the next event
                data = ws.recv(timeout=HANG_GUARD_S)
                if isinstance(data, bytes) and data[0] == 2 and int.from_bytes(data[1:9],
                                                                               "little") > 0:
                    break
            proc.send_signal(signal.SIGINT)
            assert proc.wait(timeout=HANG_GUARD_S) == 130, proc.stderr.read()
    finally:
        proc.kill()
        proc.wait()
        proc.stdout.close()
    assert proc.stderr.read().endswith("mdcpp: interrupted\n")
    proc.stderr.close()
    assert json.loads((out / "result.json").read_text())["reason"] == "interrupted"
