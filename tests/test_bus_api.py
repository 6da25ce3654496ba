"""The bus's API as the kernel and the agent hosts use it: radios, receive events, stats."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
import simpy
from bus_harness import open_kernel
from conftest import scenario_dict

from mdcpp_sim.api.random_streams import RandomStreams
from mdcpp_sim.comm.bus import Bus, BusError
from mdcpp_sim.comm.keys import KeySpace
from mdcpp_sim.comm.zenoh_session import make_config
from mdcpp_sim.errors import InputError
from mdcpp_sim.scenario import CommConfig, ZenohConfig


def test_a_host_radio_refuses_bad_sends():
    with open_kernel(ids=(1, 2)) as k:
        radio = k.radio(1)
        with pytest.raises(ValueError):
            radio.send(1, "self", None)
        with pytest.raises(ValueError):
            radio.send(7, "nobody", None)
        with pytest.raises(ValueError):  # EnvelopeError: not msgpack-able
            radio.send(2, "k", object())
        assert radio.sent == 0
        k.run()
        assert k.bus.stats()["sent"] == 0
    with pytest.raises(BusError):
        k.bus.settle()  # closed


def test_a_pending_receive_is_reused_so_timeouts_lose_no_message():
    got = []
    with open_kernel(ids=(1, 2)) as k:
        env = k.env

        def impatient():
            radio = k.radio(2)
            while len(got) < 3:
                ev = radio.receive()
                assert radio.receive() is ev
                res = yield env.any_of([ev, env.timeout(0.01)])
                if ev in res:
                    got.append(res[ev].body)

        def sender():
            for n in range(3):
                yield env.timeout(0.5)
                k.radio(1).send(2, "k", n)

        env.process(impatient())
        env.process(sender())
        k.run()
    assert got == [0, 1, 2]


def test_stats_count_what_hosts_reported_sent_but_was_not_routed_yet():
    with open_kernel(ids=(1, 2)) as k:
        bus = k.bus
        k.radio(1).send(2, "k", None)
        k.radio(2).broadcast("k", None)
        k.report_sent()
        s = bus.stats()
        assert (s["sent"], s["unrouted"]) == (0, 2)
        bus.settle()
        s = bus.stats()
        assert (s["sent"], s["copies"], s["in_flight"], s["unrouted"]) == (2, 2, 2, 0)
        k.run()
        s = bus.stats()
        assert (s["delivered"], s["in_flight"]) == (2, 0)
        assert set(s) == {"sent", "broadcast", "copies", "delivered", "in_flight", "dropped",
                          "by_kind", "unrouted"}
        assert set(s["dropped"]) == {"range", "loss", "blackout", "malformed"}


def test_copies_reach_the_host_only_when_due():
    got = []
    with open_kernel({"latency": {"model": "constant", "value": 0.25}}, ids=(1, 2)) as k:
        k.radio(1).send(2, "k", "x")
        k.report_sent()
        k.bus.settle()  # routed: the copy is on its way to 2's inbox, due at 0.25
        assert k.radio(2).receive().triggered is False
        k.env.process(iter_receive(k, 2, got))
        k.run(until=0.2)
        assert got == []
        k.run()
    assert got == [(0.25, "x")]


def iter_receive(k, robot_id, got):
    msg = yield k.radio(robot_id).receive()
    got.append((k.env.now, msg.body))


@pytest.mark.parametrize("hand_over", [False, True])
def test_hosts_in_the_kernel_process_take_decoded_envelopes_but_never_share_a_body(hand_over):
    # Bus.hand_over: the receiver of a message's first copy takes the bus's decoded envelope;
    # every receiver gets the message as sent, and no two of them the same body object
    got: dict[int, list] = {2: [], 3: [], 4: []}
    with open_kernel(ids=(1, 2, 3, 4), hand_over=hand_over) as k:
        k.radio(1).broadcast("k", {"cells": [[1, 2]], "n": 0})
        k.radio(1).send(3, "u", {"cells": [[3, 4]]})
        for r in got:
            k.env.process(receive_all(k, r, got[r]))
        k.run()
        left = [len(k.bus.hand_over(r)) for r in (1, 2, 3, 4)]
    assert [[(m.kind, m.body) for m in got[r]] for r in (2, 3, 4)] == [
        [("k", {"cells": [[1, 2]], "n": 0})],
        [("k", {"cells": [[1, 2]], "n": 0}), ("u", {"cells": [[3, 4]]})],
        [("k", {"cells": [[1, 2]], "n": 0})]]
    bodies = [m.body for r in (2, 3, 4) for m in got[r] if m.kind == "k"]
    assert len({id(b) for b in bodies}) == 3 and len({id(b["cells"]) for b in bodies}) == 3
    assert left == [0, 0, 0, 0]  # all taken (without hand-over: none was ever left)


def receive_all(k, robot_id, got):
    while True:
        got.append((yield k.radio(robot_id).receive()))


def test_close_is_idempotent_and_the_bus_refuses_work_after_it():
    with open_kernel(ids=(1, 2)) as k:
        pass
    k.bus.close()
    with pytest.raises(BusError, match="closed"):
        k.bus.settle()


def test_bad_configuration_is_refused():
    env = simpy.Environment()
    comm = CommConfig()

    def on_due(robot, copies):
        raise AssertionError("nothing is due")

    with pytest.raises(ValueError):
        Bus(env, comm, RandomStreams(0), "run/with/slash", lambda r: (0.0, 0.0), [1, 2], on_due)
    with pytest.raises(ValueError, match="duplicate"):
        Bus(env, comm, RandomStreams(0), "run", lambda r: (0.0, 0.0), [1, 2, 2], on_due)


def test_a_process_that_closes_its_bus_exits_promptly():
    """Open a bus with traffic in flight and close it: the interpreter must exit (no hang)."""
    code = (
        "import simpy\n"
        "from mdcpp_sim.comm.bus import Bus\n"
        "from mdcpp_sim.deploy.agent_host import HostRadio\n"
        "from mdcpp_sim.api.random_streams import RandomStreams\n"
        "from mdcpp_sim.scenario import CommConfig\n"
        "env = simpy.Environment()\n"
        "bus = Bus(env, CommConfig(), RandomStreams(0), 'exit', lambda r: (0.0, 0.0), [1, 2],\n"
        "          lambda r, c: None)\n"
        "radio = HostRadio(env, bus.session, bus.keys, 1, [1, 2])\n"
        "for k in range(1000):\n"
        "    radio.broadcast('k', k)\n"
        "bus.expect_sent(1, radio.sent)\n"
        "bus.settle()\n"
        "radio.close()\n"
        "bus.close()\n"
        "print('closed', bus.stats()['copies'])\n"
    )
    assert python_prints(code) == "closed 1000"


def test_zenoh_config_is_loopback_and_quiet_by_default_and_takes_a_file(tmp_path):
    conf = make_config(ZenohConfig())
    assert json.loads(conf.get_json("listen/endpoints")) == ["tcp/127.0.0.1:0"]
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    assert json.loads(conf.get_json("scouting/gossip/enabled")) is False
    f = tmp_path / "z.json5"
    f.write_text('{ transport: { link: { tx: { lease: 2000 } } }, mode: "client" }')
    conf = make_config(ZenohConfig(config_file=str(f)))
    assert json.loads(conf.get_json("transport/link/tx/lease")) == 2000
    assert json.loads(conf.get_json("mode")) == "peer"  # the scenario's keys win
    with pytest.raises(InputError, match="config_file"):
        make_config(ZenohConfig(config_file=str(tmp_path / "missing.json5")))


def test_keys_are_namespaced_by_run_and_parsed_strictly():
    k = KeySpace("r1")
    assert k.radio(3, None) == "mdcpp/r1/radio/3/all"
    assert k.radio(3, 4) == "mdcpp/r1/radio/3/4"
    assert k.inbox(2) == "mdcpp/r1/robot/2/inbox"
    assert k.kernel("host", 2, "up") == "mdcpp/r1/kernel/host/2/up"
    assert k.parse_radio("mdcpp/r1/radio/3/all") == (3, None)
    assert k.parse_radio("mdcpp/r1/radio/3/12") == (3, 12)
    for bad in ("mdcpp/r2/radio/3/4", "mdcpp/r1/radio/3", "mdcpp/r1/radio/3/4/5",
                "mdcpp/r1/radio/x/4", "mdcpp/r1/radio/03/4", "mdcpp/r1/radio/-1/4",
                "mdcpp/r1/radio/3/ALL", "mdcpp/r1/radio/\u00b2/4"):
        with pytest.raises(ValueError):
            k.parse_radio(bad)
    for bad_run in ("", "a/b", "a*", "$x", "a" * 65):
        with pytest.raises(ValueError):
            KeySpace(bad_run)


def test_the_agent_side_loads_neither_the_bus_nor_the_router():
    """An ``mdcpp agent`` process needs the envelope and the keys, not the kernel's bus."""
    code = (
        "import sys\n"
        "import mdcpp_sim.deploy.agent_process, mdcpp_sim.deploy.agent_host\n"
        "print(sorted(m for m in sys.modules if m.startswith('mdcpp_sim.comm.')))\n"
    )
    assert python_prints(code) == str(["mdcpp_sim.comm.envelope", "mdcpp_sim.comm.keys",
                                      "mdcpp_sim.comm.probe", "mdcpp_sim.comm.security",
                                      "mdcpp_sim.comm.zenoh_session"])


def test_kernel_plane_keys_of_agent_processes_parse_back():
    k = KeySpace("r1")
    assert k.host_up(3) == "mdcpp/r1/kernel/host/3/up"
    assert k.host_down(3) == "mdcpp/r1/kernel/host/3/down"
    assert k.alive("*") == "mdcpp/r1/kernel/alive/*/*"
    assert k.alive(7) == "mdcpp/r1/kernel/alive/7/*"
    assert k.parse_host_up(k.host_up(12)) == 12
    assert k.parse_alive(k.alive(7, "a1b2")) == (7, "a1b2")
    for bad in (k.host_down(3), "mdcpp/r2/kernel/host/3/up", "mdcpp/r1/kernel/host/x/up",
                "mdcpp/r1/kernel/host/03/up", "mdcpp/r1/kernel/alive/3",
                "mdcpp/r1/kernel/alive/3/x/y", "mdcpp/r1/radio/3/4"):
        assert k.parse_host_up(bad) is None and k.parse_alive(bad) is None


def python_prints(code: str) -> str:
    """What ``code`` prints, run by a fresh interpreter (which must exit 0)."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_runs_in_one_process_leave_no_zenoh_descriptor_open():
    """Shared memory is off (make_config): with it on, each run's sessions left a
    /dev/shm/*.zenoh descriptor open after they closed, and a process that runs hundreds (a
    study worker, the test suite) ran out of descriptors."""
    from mdcpp_sim.kernel.simulation import Simulation
    from mdcpp_sim.scenario import validate_scenario

    def zenoh_fds() -> int:
        n = 0
        for fd in os.listdir("/proc/self/fd"):
            try:
                n += os.readlink(f"/proc/self/fd/{fd}").startswith("/dev/shm/")
            except OSError:
                pass  # closed meanwhile (the listing's own descriptor)
        return n

    before = zenoh_fds()
    for seed in range(3):
        data = scenario_dict(seed=seed)
        with Simulation(validate_scenario(data, "<test>")) as sim:
            assert sim.run().result["completed"]
    assert zenoh_fds() == before
