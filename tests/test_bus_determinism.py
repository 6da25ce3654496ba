"""A busy many-robot exchange over real zenoh gives the same delivery log on every run.

Eight hosts move on circles (range-limited links come and go), broadcast pings at times that
often coincide, answer pings with pongs and forward some pongs; latency, loss and blackouts all
act. The reference run has every host on the kernel's zenoh session. Each perturbed run puts
half of the hosts on a second session (their envelopes reach the kernel over TCP, whenever
zenoh's threads get to them, and the copies for them come back the same way), makes the
zenoh callback thread that hands each inbox copy to its host sleep at random first, and makes
the kernel's radio subscriber give up its samples a random few at a time, in random order.
Every delivery log, receive log and stats dict must be identical to the reference.
"""

from __future__ import annotations

import math
import random
import time

import numpy as np
import pytest
from bus_harness import open_kernel

import mdcpp_sim.deploy.agent_host
from mdcpp_sim.comm import bus as bus_module

IDS = tuple(range(1, 9))
COMM = {
    "range": 60.0,
    "latency": {"model": "constant", "value": 0.05},
    "loss": {"model": "bernoulli", "p": 0.1},
    "blackouts": [{"robot": 3, "from": 2.0, "to": 3.0}, {"link": [1, 2], "from": 4.0, "to": 5.0}],
}


def busy_exchange(comm=COMM, seed=7, until=8.0, away=()):
    pos = {r: (0.0, 0.0) for r in IDS}
    receive_log = []
    with open_kernel(comm, pos, ids=IDS, seed=seed, away=away) as k:
        env = k.env

        def mover():
            while env.now < until + 1.0:
                for r in IDS:
                    a = env.now * (0.2 + 0.05 * r) + r
                    pos[r] = (30.0 * (r % 3) + 40 * math.cos(a), 30.0 * (r // 3) + 40 * math.sin(a))
                yield env.timeout(0.25)

        def chatter(r, rng):
            radio = k.radio(r)
            n = 0
            while env.now < until:
                yield env.timeout(0.05 * int(rng.integers(1, 6)))
                radio.broadcast("ping", {"n": n, "from": r})
                n += 1

        def responder(r, rng):
            radio = k.radio(r)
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
        k.run()
        return list(k.log), receive_log, k.bus.stats()


class Perturbation:
    """Random sleeps and "not here yet" where hosts take inbox copies from their channels, and
    a kernel radio subscriber that gives up a random nonempty part of what has arrived,
    shuffled."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.rnd = random.Random(0)
        self.puts = self.drains = self.held_back = 0
        perturbation = self

        radio = mdcpp_sim.deploy.agent_host.HostRadio
        real_take = radio._next_arrived

        def take(host_radio):  # noqa: ANN001, ANN202
            perturbation.puts += 1
            if perturbation.rnd.random() < 0.3:
                if perturbation.rnd.random() < 0.5:
                    return None  # not here yet: the host polls again
                time.sleep(perturbation.rnd.random() * 2e-4)
            return real_take(host_radio)

        monkeypatch.setattr(radio, "_next_arrived", take)
        real_drain = bus_module._ChannelIntake.drain
        held: dict[int, list] = {}  # by intake

        def drain(intake):  # noqa: ANN001, ANN202
            items = held.pop(id(intake), []) + real_drain(intake)
            if not items:
                return items
            perturbation.rnd.shuffle(items)
            n = perturbation.rnd.randint(1, len(items))
            held[id(intake)] = items[n:]
            perturbation.drains += 1
            perturbation.held_back += len(items) - n
            return items[:n]

        monkeypatch.setattr(bus_module._ChannelIntake, "drain", drain)

    def reseed(self, seed: int) -> None:
        self.rnd.seed(seed)


@pytest.fixture(scope="module")
def reference():
    return busy_exchange()


def test_the_exchange_is_busy(reference):
    log, received, stats = reference
    assert len(log) > 2000 and len(received) == len(log)
    assert all(stats["dropped"][c] > 0 for c in ("range", "loss", "blackout"))
    assert set(stats["by_kind"]) == {"ping", "pong", "fwd"}
    # many deliveries share a time: the (time, src, seq, dst) order is really exercised
    times = [t for t, *_ in log]
    assert len(set(times)) < len(times) / 3
    assert times == sorted(times)
    by_time_and_dst: dict = {}
    for t, src, dst, seq in log:
        by_time_and_dst.setdefault((t, dst), []).append((src, seq))
    assert all(c == sorted(c) for c in by_time_and_dst.values())  # canonical order per host
    assert max(len(c) for c in by_time_and_dst.values()) > 1


def test_identical_over_20_perturbed_runs_with_hosts_on_two_sessions(reference, monkeypatch):
    shake = Perturbation(monkeypatch)
    for i in range(20):
        shake.reseed(i)
        away = tuple(r for r in IDS if (r + i) % 2)
        assert busy_exchange(away=away) == reference, f"run {i}"
    # the perturbation really acted: every copy went through a slowed take, and the kernel
    # often took arrivals out of order and late
    assert shake.puts >= 20 * len(reference[0])
    assert shake.held_back > 20 * 1000


def test_random_latency_is_repeatable_too(monkeypatch):
    comm = {**COMM, "latency": {"model": "uniform", "low": 0.01, "high": 0.2}}
    first = busy_exchange(comm, seed=3, until=4.0)
    shake = Perturbation(monkeypatch)
    again = busy_exchange(comm, seed=3, until=4.0, away=(1, 2, 3, 4))
    assert shake.held_back > 0
    assert first == again
    assert busy_exchange(comm, seed=4, until=4.0)[0] != first[0]  # the seed matters
