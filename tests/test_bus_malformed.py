"""Garbage on robot keys is counted as malformed and dropped; the run goes on unharmed.

An intruder (a second zenoh session connected to the kernel's) publishes random bytes,
wrong-schema msgpack, forged and misaddressed envelopes on radio, inbox and report keys while
three robots exchange messages. The run's delivery and receive logs must equal a clean run's,
and every injected publication must be counted in ``messages.dropped.malformed``.
"""

from __future__ import annotations

import random
import time

import msgpack
import pytest
from bus_harness import collector, open_bus, run_kernel

from mdcpp_sim.comm.bus import pack_delivery_tag, pack_report
from mdcpp_sim.comm.envelope import pack
from mdcpp_sim.comm.zenoh_session import open_session
from mdcpp_sim.scenario import ZenohConfig

COMM = {"latency": {"model": "uniform", "low": 0.05, "high": 0.3},
        "loss": {"model": "bernoulli", "p": 0.1}}


def injections(run: str) -> list[tuple[str, bytes | None, bytes | None]]:
    """(key, payload or None for a delete, attachment) of every intruding publication."""
    rng = random.Random(1)
    p = f"mdcpp/{run}"
    junk = [bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40))) for _ in range(20)]
    good_shape = {"v": 1, "src": 1, "dst": 2, "seq": 0, "sent_at": 0.0, "kind": "k", "body": 1}
    out: list[tuple[str, bytes | None, bytes | None]] = []
    out += [(f"{p}/radio/1/2", j, None) for j in junk[:10]]
    out += [(f"{p}/robot/2/inbox", j, pack_delivery_tag(1.0, 0, 1)) for j in junk[10:15]]
    out += [(f"{p}/kernel/party/3/report", j, None) for j in junk[15:]]
    out += [
        # wrong schema
        (f"{p}/radio/2/all", msgpack.packb({"src": 2, "dst": None}), None),
        (f"{p}/radio/1/3", msgpack.packb({**good_shape, "v": 2, "dst": 3}), None),
        (f"{p}/radio/3/1", msgpack.packb([1, 3, 1, 0, 0.0, "k", None]), None),
        (f"{p}/radio/1/2", msgpack.packb({**good_shape, "seq": -4}), None),
        (f"{p}/radio/1/2", b"", None),
        (f"{p}/radio/1/2", None, None),  # a zenoh delete
        # well-formed envelopes that must still not pass
        (f"{p}/radio/1/all", pack(2, None, 0, 0.0, "k", 1), None),  # src differs from key
        (f"{p}/radio/1/3", pack(1, 2, 0, 0.0, "k", 1), None),  # dst differs from key
        (f"{p}/radio/1/2", pack(1, 2, 0, 0.0, "ping", "forged"), None),  # not what 1 sent
        (f"{p}/radio/9/all", pack(9, None, 0, 0.0, "k", 1), None),  # no robot 9
        (f"{p}/radio/x/1", pack(1, 2, 0, 0.0, "k", 1), None),  # bad key shapes
        (f"{p}/radio/1/2/3", pack(1, 2, 0, 0.0, "k", 1), None),
        (f"{p}/radio/1", pack(1, 2, 0, 0.0, "k", 1), None),
        (f"{p}/robot/3/inbox", pack(1, 3, 0, 0.0, "ping", 1), None),  # no tag, not delivered
        (f"{p}/robot/3/inbox", pack(1, 3, 0, 0.0, "ping", 1), pack_delivery_tag(0.1, 0, 1)),
        (f"{p}/robot/9/inbox", pack(1, 9, 0, 0.0, "ping", 1), pack_delivery_tag(0.1, 0, 1)),
        (f"{p}/kernel/party/2/report", pack_report(1.0, 1, 1), None),  # 2 is not remote
        (f"{p}/kernel/party/2/report", msgpack.packb({"t": 1.0}), None),
    ]
    return out


def exchange(intake: str, intruder_key: bool):
    received = []
    with open_bus(COMM, ids=(1, 2, 3), seed=4, intake=intake) as (env, bus):
        intruder = None
        if intruder_key:
            endpoint = bus.endpoints()[0]
            intruder = open_session(ZenohConfig(connect=[endpoint]))
        try:

            def talker(me):
                radio = bus.radio(me)
                for k in range(30):
                    radio.send(me % 3 + 1, "ping", k)
                    radio.broadcast("hello", [me, k])
                    yield env.timeout(0.1)

            def intrude():
                todo = injections(bus.keys.run_id)
                while todo:
                    yield env.timeout(0.17)
                    for key, payload, att in todo[:5]:
                        if payload is None:
                            intruder.delete(key)
                        else:
                            intruder.put(key, payload, attachment=att)
                    del todo[:5]

            for r in (1, 2, 3):
                env.process(talker(r))
                env.process(collector(env, bus, r, received))
            if intruder is not None:
                _wait_for_kernel(intruder, bus)
                env.process(intrude())
            run_kernel(env, bus)
            expected = len(injections(bus.keys.run_id)) if intruder is not None else 0
            deadline = time.monotonic() + 10.0
            while bus.stats()["dropped"]["malformed"] < expected and time.monotonic() < deadline:
                bus.poll()
                time.sleep(0.005)
            return list(bus.delivery_log), received, bus.stats()
        finally:
            if intruder is not None:
                intruder.close()


def _wait_for_kernel(session, bus, timeout=5.0):
    """Until the intruder knows the kernel's subscribers (else its puts go nowhere)."""
    pubs = [session.declare_publisher(k) for k in (bus.keys.radio(1, None), bus.keys.inbox(1),
                                                   bus.keys.report(1))]
    deadline = time.monotonic() + timeout
    while not all(p.matching_status.matching for p in pubs):
        assert time.monotonic() < deadline, "intruder never saw the kernel's subscribers"
        time.sleep(0.002)
    for p in pubs:
        p.undeclare()


@pytest.mark.parametrize("intake", ["channel", "callback"])
def test_garbage_is_counted_as_malformed_and_the_run_is_unharmed(intake):
    clean_log, clean_received, clean_stats = exchange(intake, intruder_key=False)
    log, received, stats = exchange(intake, intruder_key=True)
    assert log == clean_log and received == clean_received
    assert stats["dropped"]["malformed"] == len(injections("x"))
    assert clean_stats["dropped"]["malformed"] == 0
    stats["dropped"]["malformed"] = 0
    assert stats == clean_stats
    assert len(log) > 100

