"""A robot in a second OS process, on its own zenoh session, gives the in-process delivery log.

Robots 1-3 (in-process) ping and shout at robot 4, an echo agent; robot 3 drifts out of range
for a while. Robot 4 runs either as a SimPy process on the kernel's radio, or as
``tests/echo_agent.py`` in a subprocess that connects to the kernel session's listen endpoint.
Both runs must give the same delivery log, the same receive logs and the same stats.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
from bus_harness import collector, open_bus, run_kernel
from echo_agent import replies

from mdcpp_sim.comm.bus import BusError, pack_report
from mdcpp_sim.comm.zenoh_session import open_session
from mdcpp_sim.scenario import ZenohConfig

ECHO = Path(__file__).with_name("echo_agent.py")
IDS = (1, 2, 3, 4)
CONSTANT = {
    "range": 50.0,
    "latency": {"model": "constant", "value": 0.1},
    "loss": {"model": "bernoulli", "p": 0.15},
}
EXPONENTIAL = {**CONSTANT, "latency": {"model": "exponential", "min": 0.02, "mean": 0.1}}


def workload(env, bus, pos, received):
    def mover():
        for k in range(60):
            pos[3] = (10.0 + abs(30 - k) * 2.0, 0.0)  # out of range of 4 (at 0, 0) mid-run
            yield env.timeout(0.1)

    def pinger(me):
        radio = bus.radio(me)
        for k in range(40):
            radio.send(4, "ping", {"n": k})
            if k % 5 == me:
                radio.broadcast("shout", {"n": k})
            yield env.timeout(0.1 if me != 2 else 0.2)  # pings often reach 4 at equal times

    env.process(mover())
    for me in (1, 2, 3):
        env.process(pinger(me))
        env.process(collector(env, bus, me, received))


def local_echo(env, bus, me):
    radio = bus.radio(me)
    while True:
        msg = yield radio.receive()
        for dst, kind, body in replies(me, msg):
            if dst is None:
                radio.broadcast(kind, body)
            else:
                radio.send(dst, kind, body)


def run_in_process(comm):
    pos = {1: (0.0, 5.0), 2: (5.0, 0.0), 3: (10.0, 0.0), 4: (0.0, 0.0)}
    received = []
    with open_bus(comm, pos.__getitem__, ids=IDS, seed=11) as (env, bus):
        workload(env, bus, pos, received)
        env.process(local_echo(env, bus, 4))
        run_kernel(env, bus)
        return list(bus.delivery_log), received, bus.stats()


def run_with_remote_echo(comm):
    pos = {1: (0.0, 5.0), 2: (5.0, 0.0), 3: (10.0, 0.0), 4: (0.0, 0.0)}
    received = []
    proc = None
    try:
        with open_bus(comm, pos.__getitem__, ids=IDS, seed=11, remote_ids=[4],
                      settle_timeout=30.0) as (env, bus):
            endpoint = next(e for e in bus.endpoints() if e.startswith("tcp/127.0.0.1:"))
            proc = subprocess.Popen(
                [sys.executable, str(ECHO), "--connect", endpoint, "--run", bus.keys.run_id,
                 "--id", "4"],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            )
            with pytest.raises(ValueError):
                bus.radio(4)  # no local radio for a remote robot
            workload(env, bus, pos, received)
            run_kernel(env, bus)
            result = list(bus.delivery_log), received, bus.stats()
        out, err = proc.communicate(timeout=20)  # the bus said stop when it closed
        assert proc.returncode == 0, err
        return result, out
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.parametrize("comm", [CONSTANT, EXPONENTIAL], ids=["constant", "exponential"])
def test_echo_in_another_process_gives_the_in_process_delivery_log(comm):
    reference = run_in_process(comm)
    (remote, out) = run_with_remote_echo(comm)
    log, received, stats = remote
    assert log == reference[0]
    assert received == reference[1]
    assert stats == reference[2]
    # messages really crossed the process boundary, both ways, and broadcasts too
    to_4 = [e for e in log if e[2] == 4]
    from_4 = [e for e in log if e[1] == 4]
    assert len(to_4) > 50 and len(from_4) > 50
    assert stats["by_kind"]["echo-all"]["delivered"] > 0
    handled = int(out.split("handled=")[1].split()[0])
    sent = int(out.split("sent=")[1].split()[0])
    assert handled == len(to_4)
    assert sent == stats["by_kind"]["echo"]["sent"] + stats["by_kind"]["echo-all"]["sent"] + \
        stats["by_kind"]["ack"]["sent"]


def test_constant_latency_really_batches_copies_for_the_remote():
    log = run_in_process(CONSTANT)[0]
    times = [t for t, _, dst, _ in log if dst == 4]
    assert len(set(times)) < len(times)  # several copies reach robot 4 at one time


def test_a_remote_party_that_never_connects_is_a_clear_error():
    with open_bus(CONSTANT, ids=IDS, remote_ids=[4], settle_timeout=0.3) as (env, bus):
        bus.radio(1).send(4, "ping", {"n": 0})
        with pytest.raises(BusError, match="remote party 4 never said hello"):
            bus.settle()


def test_a_remote_party_whose_reported_messages_never_arrive_is_a_clear_error():
    with open_bus(CONSTANT, ids=IDS, remote_ids=[4], settle_timeout=0.5) as (env, bus):
        fake = open_session(ZenohConfig(connect=[bus.endpoints()[0]]))
        try:
            report = fake.declare_publisher(bus.keys.report(4))
            inbox = fake.declare_subscriber(bus.keys.inbox(4), lambda s: None)
            while not report.matching_status.matching:
                time.sleep(0.002)
            report.put(pack_report(None, 0, 1))  # hello, claiming one envelope already sent
            with pytest.raises(BusError, match="reported 1 envelopes sent"):
                bus.settle()
            report.put(pack_report(None, 0, 1, bye=True))  # so that close() need not wait
            inbox.undeclare()
        finally:
            fake.close()
