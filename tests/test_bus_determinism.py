"""A busy many-robot exchange over real zenoh gives the same delivery log on every run.

Eight robots move on circles (range-limited links come and go), broadcast pings at times that
often coincide, answer pings with pongs and forward some pongs; latency, loss and blackouts all
act. The run is repeated 20 times with random sleeps injected into the zenoh callback threads,
and with the channel intake; every delivery log, receive log and stats dict must be identical.
"""

from __future__ import annotations

import math
import random
import time

import numpy as np
import pytest
from bus_harness import open_bus, run_kernel

IDS = tuple(range(1, 9))
COMM = {
    "range": 60.0,
    "latency": {"model": "constant", "value": 0.05},
    "loss": {"model": "bernoulli", "p": 0.1},
    "blackouts": [{"robot": 3, "from": 2.0, "to": 3.0}, {"link": [1, 2], "from": 4.0, "to": 5.0}],
}


def busy_exchange(comm=COMM, seed=7, until=8.0, **bus_kw):
    pos = {r: (0.0, 0.0) for r in IDS}
    receive_log = []
    with open_bus(comm, pos, ids=IDS, seed=seed, **bus_kw) as (env, bus):

        def mover():
            while env.now < until + 1.0:
                for r in IDS:
                    a = env.now * (0.2 + 0.05 * r) + r
                    pos[r] = (30.0 * (r % 3) + 40 * math.cos(a), 30.0 * (r // 3) + 40 * math.sin(a))
                yield env.timeout(0.25)

        def chatter(r, rng):
            radio = bus.radio(r)
            n = 0
            while env.now < until:
                yield env.timeout(0.05 * int(rng.integers(1, 6)))
                radio.broadcast("ping", {"n": n, "from": r})
                n += 1

        def responder(r, rng):
            radio = bus.radio(r)
            while True:
                msg = yield radio.receive()
                receive_log.append((env.now, r, msg.src, msg.seq, msg.kind, msg.body))
                if msg.kind == "ping":
                    radio.send(msg.src, "pong", {"n": msg.body["n"], "hops": 0})
                elif msg.kind in ("pong", "fwd") and msg.body["hops"] < 2:
                    other = int(rng.choice([o for o in IDS if o != r]))
                    radio.send(other, "fwd", {"n": msg.body["n"], "hops": msg.body["hops"] + 1})

        env.process(mover())
        for r in IDS:
            env.process(chatter(r, np.random.default_rng([seed, r, 0])))
            env.process(responder(r, np.random.default_rng([seed, r, 1])))
        run_kernel(env, bus)
        return list(bus.delivery_log), receive_log, bus.stats()


@pytest.fixture(scope="module")
def reference():
    return busy_exchange(intake="channel")


def test_the_exchange_is_busy(reference):
    log, received, stats = reference
    assert len(log) > 2000 and len(received) == len(log)
    assert all(stats["dropped"][c] > 0 for c in ("range", "loss", "blackout"))
    assert set(stats["by_kind"]) == {"ping", "pong", "fwd"}
    # many deliveries share a time: the (time, src, seq, dst) order is really exercised
    times = [t for t, *_ in log]
    assert len(set(times)) < len(times) / 3
    assert log == sorted(log, key=lambda e: (e[0], e[1], e[3], e[2]))


def test_identical_over_20_runs_with_perturbed_callback_threads(reference):
    for i in range(20):
        rnd = random.Random(i)

        def hook(plane, rnd=rnd):
            if rnd.random() < 0.3:
                time.sleep(rnd.random() * 2e-4)

        assert busy_exchange(intake="callback", callback_hook=hook) == reference, f"run {i}"


def test_identical_with_the_channel_intake_and_a_perturbed_drain(reference):
    for i in range(3):
        rnd = random.Random(100 + i)
        assert busy_exchange(intake="channel",
                             callback_hook=lambda _, rnd=rnd: time.sleep(rnd.random() * 1e-5)
                             ) == reference


def test_random_latency_is_repeatable_too():
    comm = {**COMM, "latency": {"model": "uniform", "low": 0.01, "high": 0.2}}
    first = busy_exchange(comm, seed=3, until=4.0, intake="callback")
    rnd = random.Random(0)
    again = busy_exchange(comm, seed=3, until=4.0, intake="callback",
                          callback_hook=lambda _: time.sleep(rnd.random() * 1e-4))
    assert first == again
    assert busy_exchange(comm, seed=4, until=4.0)[0] != first[0]  # the seed matters
