"""Range, latency, loss and blackouts through the production bus and the hosts' radios, over a
real zenoh session (loopback, scouting off)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from bus_harness import collector, open_kernel

from mdcpp_sim.api.random_streams import RandomStreams
from mdcpp_sim.comm.link_models import GilbertElliottLossModel


def test_range_is_decided_at_send_time_and_exact_range_is_delivered():
    """Robot 2 moves away from robot 1 at 1 m/s; robot 1 sends every second; range 10 m."""
    pos = {1: (0.0, 0.0), 2: (0.0, 0.0), 3: (6.0, 8.0 + 1e-9)}  # 3 sits just beyond range
    received = []
    with open_kernel({"range": 10.0}, pos) as k:
        env = k.env

        def mover():
            while True:
                yield env.timeout(1.0)
                pos[2] = (env.now, 0.0)

        def sender():
            radio = k.radio(1)
            for _ in range(16):
                radio.send(2, "u", None)
                radio.broadcast("b", None)
                yield env.timeout(1.0)

        env.process(mover())
        env.process(sender())
        env.process(collector(k, 2, received))
        env.process(collector(k, 3, received))
        k.run(until=30)
        stats = k.bus.stats()
    # the router reads positions when it routes what was sent at t, after everything else that
    # happens at t (the mover included), so a message sent at t sees robot 2 at x = t
    got = sorted({round(m.sent_at) for _, r, m in received if r == 2})
    assert got == list(range(11))
    assert not [m for _, r, m in received if r == 3]
    assert stats["dropped"]["range"] == 5 * 2 + 16
    assert stats["delivered"] == 22


def test_constant_latency_is_exact():
    received = []
    with open_kernel({"latency": {"model": "constant", "value": 0.125}}) as k:
        env = k.env

        def sender():
            radio = k.radio(1)
            for i in range(200):
                radio.send(2, "u", i)
                yield env.timeout(0.01 * (i % 7) + 0.003)

        env.process(sender())
        env.process(collector(k, 2, received))
        k.run()
    assert len(received) == 200
    assert all(t == m.sent_at + 0.125 for t, _, m in received)
    assert [m.body for _, _, m in received] == list(range(200))


def _latencies(latency: dict, n: int = 3000, seed: int = 5) -> list[tuple[float, float]]:
    received = []
    with open_kernel({"latency": latency}, seed=seed) as k:
        env = k.env

        def sender():
            radio = k.radio(1)
            for i in range(n):
                radio.send(2, "u", i)
                if i % 10 == 9:
                    yield env.timeout(0.5)

        env.process(sender())
        env.process(collector(k, 2, received))
        k.run()
    assert len(received) == n
    by_seq = sorted(received, key=lambda r: r[2].seq)
    return [(m.sent_at, t - m.sent_at) for t, _, m in by_seq]


def test_uniform_latency_within_bounds_and_reproduces_its_stream():
    lat = _latencies({"model": "uniform", "low": 0.05, "high": 0.25})
    x = np.array([d for _, d in lat])
    assert x.min() >= 0.05 and x.max() <= 0.25 + 1e-12
    assert abs(x.mean() - 0.15) < 4 * (0.2 / math.sqrt(12)) / math.sqrt(len(x))
    ref = RandomStreams(5).get("latency/1->2")
    expected = [s + float(ref.uniform(0.05, 0.25)) for s, _ in lat]
    assert [s + d for s, d in lat] == pytest.approx(expected, abs=1e-12)


def test_exponential_latency_within_bounds():
    lat = _latencies({"model": "exponential", "min": 0.02, "mean": 0.1})
    x = np.array([d for _, d in lat])
    assert x.min() >= 0.02 - 1e-12
    assert abs(x.mean() - 0.12) < 4 * 0.1 / math.sqrt(len(x))
    assert abs(np.median(x - 0.02) - 0.1 * math.log(2)) < 0.01


def _loss_pattern(loss: dict, n: int, seed: int = 3) -> tuple[list[bool], dict]:
    """Send ``n`` messages 1 -> 2 in bursts; which seqs were lost, and the stats."""
    received = []
    with open_kernel({"loss": loss}, ids=(1, 2), seed=seed) as k:
        env = k.env

        def sender():
            radio = k.radio(1)
            for i in range(n):
                radio.send(2, "u", None)
                if i % 100 == 99:
                    yield env.timeout(1.0)

        env.process(sender())
        env.process(collector(k, 2, received))
        k.run()
        stats = k.bus.stats()
    got = {m.seq for _, _, m in received}
    return [k not in got for k in range(n)], stats


def test_bernoulli_loss_rate_within_three_sigma_over_10000_messages():
    p, n = 0.2, 10_000
    lost, stats = _loss_pattern({"model": "bernoulli", "p": p}, n)
    k = sum(lost)
    assert abs(k - n * p) <= 3 * math.sqrt(n * p * (1 - p))
    assert stats["dropped"]["loss"] == k and stats["delivered"] == n - k


def test_gilbert_elliott_bursts_match_parameters():
    p_gb, p_bg, n = 0.1, 0.3, 10_000
    lost, stats = _loss_pattern(
        {"model": "gilbert_elliott", "p_gb": p_gb, "p_bg": p_bg, "loss_good": 0.0,
         "loss_bad": 1.0}, n)
    bursts, gaps, run, prev = [], [], 0, None
    for f in lost:
        if f == prev:
            run += 1
        else:
            if prev is not None:
                (bursts if prev else gaps).append(run)
            prev, run = f, 1
    for lengths, q in ((bursts, p_bg), (gaps, p_gb)):
        mean, sd = 1 / q, math.sqrt(1 - q) / q
        assert abs(np.mean(lengths) - mean) < 4 * sd / math.sqrt(len(lengths))
    # and it is exactly the model's own sequence on the link's streams
    model = GilbertElliottLossModel(p_gb, p_bg, 0.0, 1.0, RandomStreams(3))
    assert lost == [model.lost(1, 2) for _ in range(n)]
    assert stats["dropped"]["loss"] == sum(lost)


def test_blackouts_drop_exactly_the_messages_sent_inside_their_windows():
    comm = {
        "latency": {"model": "constant", "value": 0.7},
        "blackouts": [{"robot": 3, "from": 2.0, "to": 4.0}, {"link": [2, 1], "from": 5.0,
                                                            "to": 6.0}],
    }
    received = []
    with open_kernel(comm, ids=(1, 2, 3)) as k:
        env = k.env

        def sender(me):
            radio = k.radio(me)
            while env.now <= 8.0:
                for other in (1, 2, 3):
                    if other != me:
                        radio.send(other, "u", None)
                yield env.timeout(0.5)

        for r in (1, 2, 3):
            env.process(sender(r))
            env.process(collector(k, r, received))
        k.run()
        stats = k.bus.stats()

    def blacked(src, dst, t):
        return (3 in (src, dst) and 2.0 <= t <= 4.0) or ({src, dst} == {1, 2} and 5 <= t <= 6)

    sent = [(s, d, k * 0.5) for k in range(17) for s in (1, 2, 3) for d in (1, 2, 3) if s != d]
    expected = sorted((s, d, t) for s, d, t in sent if not blacked(s, d, t))
    got = sorted((m.src, r, m.sent_at) for _, r, m in received)
    assert got == expected
    assert stats["dropped"]["blackout"] == len(sent) - len(expected) == 5 * 4 + 3 * 2
    # a copy sent before a window and landing inside it is delivered
    assert (1, 3, 1.5) in got
