"""Garbage on radio keys is counted as malformed and dropped; the run goes on unharmed.

An intruder (a second zenoh session connected to the kernel's) publishes random bytes,
wrong-schema msgpack, forged, replayed and misaddressed envelopes on radio keys, and junk on
inbox keys, while three hosts exchange messages over the production bus. The run's delivery and
receive logs must equal a clean run's, and every publication on a radio key must be counted in
``messages.dropped.malformed`` (inbox keys are the hosts' own: they ignore what is not an
envelope the router sent, and the kernel does not listen there).
"""

from __future__ import annotations

import itertools
import random
import time

import msgpack
from bus_harness import collector, open_kernel, wait_matching

from mdcpp_sim.comm.envelope import pack
from mdcpp_sim.comm.zenoh_session import open_session
from mdcpp_sim.scenario import ZenohConfig

COMM = {"latency": {"model": "uniform", "low": 0.05, "high": 0.3},
        "loss": {"model": "bernoulli", "p": 0.1}}


def injections(run: str) -> tuple[list[tuple[str, bytes | None]], int]:
    """(key, payload or None for a delete) of every intruding publication, and how many of them
    are on radio keys (so must be counted as malformed)."""
    rng = random.Random(1)
    p = f"mdcpp/{run}"
    junk = [bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40))) for _ in range(20)]
    good_shape = {"v": 1, "src": 1, "dst": 2, "seq": 0, "sent_at": 0.0, "kind": "k", "body": 1}
    radio: list[tuple[str, bytes | None]] = [(f"{p}/radio/1/2", j) for j in junk[:10]]
    radio += [
        # wrong schema
        (f"{p}/radio/2/all", msgpack.packb({"src": 2, "dst": None})),
        (f"{p}/radio/1/3", msgpack.packb({**good_shape, "v": 2, "dst": 3})),
        (f"{p}/radio/3/1", msgpack.packb([1, 3, 1, 0, 0.0, "k", None])),
        (f"{p}/radio/1/2", msgpack.packb({**good_shape, "seq": -4})),
        (f"{p}/radio/1/2", b""),
        (f"{p}/radio/1/2", None),  # a zenoh delete
        # well-formed envelopes that must still not pass
        (f"{p}/radio/1/all", pack(2, None, 0, 0.0, "k", 1)),  # src differs from key
        (f"{p}/radio/1/3", pack(1, 2, 0, 0.0, "k", 1)),  # dst differs from key
        (f"{p}/radio/1/2", pack(1, 2, 0, 0.0, "ping", 0)),  # a replay of what 1 sent first
        (f"{p}/radio/1/2", pack(1, 2, 0, 0.0, "ping", "forged")),  # 1's seq 0 again
        (f"{p}/radio/2/3", pack(2, 3, 10_000, 0.0, "k", 1)),  # a fresh seq, but not sent now
        (f"{p}/radio/9/all", pack(9, None, 0, 0.0, "k", 1)),  # no robot 9
        (f"{p}/radio/3/3", pack(3, 3, 0, 0.0, "k", 1)),  # to itself
        (f"{p}/radio/x/1", pack(1, 2, 0, 0.0, "k", 1)),  # bad key shapes
        (f"{p}/radio/1/2/3", pack(1, 2, 0, 0.0, "k", 1)),
        (f"{p}/radio/1", pack(1, 2, 0, 0.0, "k", 1)),
    ]
    inbox = [(f"{p}/robot/2/inbox", j) for j in junk[10:]]
    inbox += [(f"{p}/robot/3/inbox", pack(1, 3, 0, 0.0, "ping", 1)),  # (1, 0) never goes to 3
              (f"{p}/robot/9/inbox", pack(1, 9, 0, 0.0, "ping", 1))]
    mixed = [x for pair in itertools.zip_longest(radio, inbox) for x in pair if x is not None]
    return mixed, len(radio)


def exchange(intruder_key: bool):
    received = []
    with open_kernel(COMM, ids=(1, 2, 3), seed=4) as k:
        env, bus = k.env, k.bus
        intruder = None
        if intruder_key:
            intruder = open_session(ZenohConfig(connect=[bus.endpoints()[0]]))
        try:

            def talker(me):
                radio = k.radio(me)
                for n in range(30):
                    radio.send(me % 3 + 1, "ping", n)
                    radio.broadcast("hello", [me, n])
                    yield env.timeout(0.1)

            todo, expected = injections(bus.keys.run_id)

            def intrude():
                while todo:
                    yield env.timeout(0.17)
                    for key, payload in todo[:5]:
                        if payload is None:
                            intruder.delete(key)
                        else:
                            intruder.put(key, payload)
                    del todo[:5]

            for r in (1, 2, 3):
                env.process(talker(r))
                env.process(collector(k, r, received))
            if intruder is not None:
                _wait_for_kernel(intruder, bus)
                env.process(intrude())
            k.run()
            if intruder is None:
                expected = 0
            deadline = time.monotonic() + 10.0
            while bus.stats()["dropped"]["malformed"] < expected:  # the last may be on the way
                assert time.monotonic() < deadline, bus.stats()["dropped"]
                bus.settle()  # drains the radio subscriber
                time.sleep(0.005)
            return list(k.log), received, bus.stats()
        finally:
            if intruder is not None:
                intruder.close()


def _wait_for_kernel(session, bus, timeout=5.0):
    """Until the intruder knows the kernel's subscribers (else its puts go nowhere)."""
    wait_matching([session.declare_publisher(bus.keys.radio(1, None))], timeout,
                  "intruder never saw the kernel's subscribers")


def test_garbage_is_counted_as_malformed_and_the_run_is_unharmed():
    clean_log, clean_received, clean_stats = exchange(intruder_key=False)
    log, received, stats = exchange(intruder_key=True)
    assert log == clean_log and received == clean_received
    assert stats["dropped"]["malformed"] == injections("x")[1] == 26
    assert clean_stats["dropped"]["malformed"] == 0
    stats["dropped"]["malformed"] = 0
    assert stats == clean_stats
    assert len(log) > 100
