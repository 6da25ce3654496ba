"""Hosts on other zenoh sessions and in other OS processes give the in-process delivery log.

First, robots 1-3 ping and shout at robot 4, an echo robot; robot 3 drifts out of range for a
while. Robot 4's host radio is either on the kernel's session or on a second session connected
to the kernel's listen endpoint, so its traffic crosses TCP both ways. Then real runs: the same
scenario with every agent in the kernel's process, and with every agent in an ``mdcpp agent``
process of its own (``--agents spawn``). Each pair must give the same delivery log and stats.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from bus_harness import collector, logging_team, open_kernel
from conftest import TABLE1, scenario_dict

from mdcpp_sim.api.robot import Message
from mdcpp_sim.comm import bus
from mdcpp_sim.comm.bus import BusError
from mdcpp_sim.deploy.remote_team import RemoteTeam, spawn_agents
from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.scenario import validate_scenario

IDS = (1, 2, 3, 4)
CONSTANT = {
    "range": 50.0,
    "latency": {"model": "constant", "value": 0.1},
    "loss": {"model": "bernoulli", "p": 0.15},
}
EXPONENTIAL = {**CONSTANT, "latency": {"model": "exponential", "min": 0.02, "mean": 0.1}}


def replies(me: int, msg: Message) -> list[tuple[int | None, str, Any]]:
    """What the echo robot sends when ``msg`` is delivered to it: ``(dst or None, kind, body)``."""
    if msg.kind == "ping":
        return [(msg.src, "echo", {"n": msg.body["n"], "by": me})]
    if msg.kind == "shout":  # a broadcast answered by a broadcast and a unicast
        return [(None, "echo-all", {"n": msg.body["n"]}), (msg.src, "ack", msg.body["n"])]
    return []


def echo_exchange(comm, away=()):
    pos = {1: (0.0, 5.0), 2: (5.0, 0.0), 3: (10.0, 0.0), 4: (0.0, 0.0)}
    received = []
    handled = [0]
    with open_kernel(comm, pos.__getitem__, ids=IDS, seed=11, away=away) as k:
        env = k.env

        def mover():
            for n in range(60):
                pos[3] = (10.0 + abs(30 - n) * 2.0, 0.0)  # out of range of 4 (at 0, 0) mid-run
                yield env.timeout(0.1)

        def pinger(me):
            radio = k.radio(me)
            for n in range(40):
                radio.send(4, "ping", {"n": n})
                if n % 5 == me:
                    radio.broadcast("shout", {"n": n})
                yield env.timeout(0.1 if me != 2 else 0.2)  # pings often reach 4 at equal times

        def echo(me):
            radio = k.radio(me)
            while True:
                msg = yield radio.receive()
                handled[0] += 1
                for dst, kind, body in replies(me, msg):
                    if dst is None:
                        radio.broadcast(kind, body)
                    else:
                        radio.send(dst, kind, body)

        env.process(mover())
        for me in (1, 2, 3):
            env.process(pinger(me))
            env.process(collector(k, me, received))
        env.process(echo(4))
        k.run()
        return list(k.log), received, k.bus.stats(), handled[0], k.radio(4).sent


@pytest.mark.parametrize("comm", [CONSTANT, EXPONENTIAL], ids=["constant", "exponential"])
def test_an_echo_host_on_another_session_gives_the_same_delivery_log(comm):
    reference = echo_exchange(comm)
    log, received, stats, handled, sent = echo_exchange(comm, away=(4,))
    assert (log, received, stats) == reference[:3]
    # messages really crossed the session boundary, both ways, and broadcasts too
    to_4 = [e for e in log if e[2] == 4]
    from_4 = [e for e in log if e[1] == 4]
    assert len(to_4) > 50 and len(from_4) > 50
    assert stats["by_kind"]["echo-all"]["delivered"] > 0
    assert handled == len(to_4)
    assert sent == sum(stats["by_kind"][k]["sent"] for k in ("echo", "echo-all", "ack"))


def test_constant_latency_really_batches_copies_for_the_echo():
    log = echo_exchange(CONSTANT)[0]
    times = [t for t, _, dst, _ in log if dst == 4]
    assert len(set(times)) < len(times)  # several copies reach robot 4 at one time


def test_a_host_whose_reported_envelopes_never_arrive_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(bus, "SETTLE_TIMEOUT_S", 0.3)
    with open_kernel(CONSTANT, ids=IDS) as k:
        k.radio(1).send(4, "ping", {"n": 0})
        k.bus.expect_sent(1, 1)
        k.bus.expect_sent(2, 1)  # robot 2's host claims an envelope it never published
        with pytest.raises(BusError, match=r"timed out after 0.3 s .*robot 2 reported 1 "
                                           r"envelopes sent, only seqs < 0"):
            k.bus.settle()


def test_agents_in_other_processes_give_the_in_process_delivery_log(tmp_path):
    """Real ``mdcpp agent`` processes (an AgentHost each, on its own zenoh session)."""
    data = scenario_dict(
        seed=5, grid={"nx": 12, "ny": 12, "cell": 10.0}, targets={"cells": [[1, 1], [6, 6]]},
        robots={"start": [0.0, 0.0], "jitter": 0.3, "team": TABLE1},
        algorithm={"name": "mdcpp"},
        comm={"range": 50.0, "loss": {"model": "bernoulli", "p": 0.2},
              "latency": {"model": "exponential", "min": 0.01, "mean": 0.2}})
    sc = validate_scenario(data)
    scenario_file = tmp_path / "scenario.json"  # the agents read only its zenoh settings
    scenario_file.write_text(json.dumps(data))

    def spawned(sim: Simulation) -> RemoteTeam:  # what `mdcpp run --agents spawn` does
        ids = [r.id for r in sc.robots.team]
        procs = spawn_agents(str(scenario_file), ids, sim.bus.endpoints(), sim.run_id, tmp_path,
                             None)
        return RemoteTeam(sim.bus.session, sim.run_id, sc.to_dict(), ids, join_timeout=60,
                          processes=procs)

    local_log: list = []
    local_result = Simulation(sc, team=logging_team(local_log)).run().result
    remote_log: list = []
    remote_result = Simulation(sc, team=logging_team(remote_log, spawned)).run().result
    assert remote_log == local_log
    assert remote_result == local_result
    assert local_result["completed"] and len(local_log) > 100
    assert local_result["messages"]["dropped"]["loss"] > 0
    assert local_result["messages"]["dropped"]["range"] > 0
    logs = sorted(Path(tmp_path).glob("agent-*.log"))
    assert [p.name for p in logs] == [f"agent-{k}.log" for k in (1, 2, 3, 4)]
