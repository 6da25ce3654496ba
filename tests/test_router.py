"""The router on its own, in pure SimPy: canonical order, drop causes, delivery order, stats."""

from __future__ import annotations

import math
import random

import simpy

from mdcpp_sim.api.random_streams import RandomStreams
from mdcpp_sim.api.robot import Message
from mdcpp_sim.comm.envelope import pack
from mdcpp_sim.comm.router import Delivery, Router
from mdcpp_sim.scenario import CommConfig


def make(comm: dict | None = None, positions: dict | None = None, ids=(1, 2, 3, 4), seed=1):
    env = simpy.Environment()
    pos = positions or {r: (0.0, 0.0) for r in ids}
    delivered: list[list[Delivery]] = []
    queued: list[list[Delivery]] = []
    router = Router(env, CommConfig.model_validate(comm or {}), RandomStreams(seed),
                    pos.__getitem__, list(ids), delivered.append, queued.append)
    return env, router, delivered, queued


def log_of(delivered: list[list[Delivery]]) -> list[tuple[float, int, int, int]]:
    """The delivery log: every delivered copy as ``(t, src, dst, seq)``, in delivery order."""
    return [(d.t, d.src, d.dst, d.seq) for batch in delivered for d in batch]


def item(src, dst, seq, t=0.0, kind="k", body=None):
    msg = Message(src, dst, seq, t, kind, body)
    return msg, pack(src, dst, seq, t, kind, body)


def test_range_is_inclusive_at_the_exact_distance():
    pos = {1: (0.0, 0.0), 2: (30.0, 40.0), 3: (30.0, 40.0 + 1e-9), 4: (0.0, 50.0)}
    env, r, delivered, _ = make({"range": 50.0}, pos)
    r.route([item(1, None, 0)])
    env.run()
    assert [(d.src, d.dst) for d in delivered[0]] == [(1, 2), (1, 4)]
    assert r.stats()["dropped"]["range"] == 1


def test_batch_order_does_not_matter():
    """Draws are taken in canonical order, so shuffling a batch changes nothing."""
    comm = {"latency": {"model": "uniform", "low": 0.01, "high": 1.0},
            "loss": {"model": "bernoulli", "p": 0.3}}
    batch = [item(s, d, q) for s in (1, 2, 3) for q in range(20) for d in (None, 4)
             if d != s][::2]
    batch = [item(m.src, m.dst, i) for i, (m, _) in enumerate(batch)]  # unique (src, seq)
    logs = []
    for shuffle_seed in range(5):
        env, r, delivered, _ = make(comm)
        b = list(batch)
        random.Random(shuffle_seed).shuffle(b)
        r.route(b)
        env.run()
        logs.append(log_of(delivered))
    assert all(log == logs[0] for log in logs)
    assert len(logs[0]) > 0


def test_equal_delivery_times_go_in_src_seq_dst_order():
    env, r, delivered, _ = make({"latency": {"model": "constant", "value": 0.5}})
    r.route([item(3, 1, 0), item(2, None, 5), item(1, 2, 9)])
    env.run()
    assert log_of(delivered) == [
        (0.5, 1, 2, 9), (0.5, 2, 1, 5), (0.5, 2, 3, 5), (0.5, 2, 4, 5), (0.5, 3, 1, 0)
    ]
    assert len(delivered) == 1  # one delivery callback for the one delivery time


def test_copies_routed_in_separate_batches_still_deliver_canonically():
    """A later batch's earlier-keyed copy due at the same time goes first."""
    env, r, delivered, _ = make({"latency": {"model": "constant", "value": 1.0}})
    r.route([item(2, 1, 0)])
    r.route([item(1, 2, 0)])
    env.run()
    assert log_of(delivered) == [(1.0, 1, 2, 0), (1.0, 2, 1, 0)]


def test_constant_latency_delivers_at_exact_time():
    env, r, delivered, _ = make({"latency": {"model": "constant", "value": 0.1}})
    sent = []

    def sender():
        for k in range(50):
            sent.append(env.now)
            r.route([item(1, 2, k, t=env.now)])
            yield env.timeout(0.37)

    env.process(sender())
    env.run()
    assert [t for t, *_ in log_of(delivered)] == [t + 0.1 for t in sent]


def test_malformed_routing_requests_are_counted():
    env, r, delivered, _ = make()
    r.route([item(1, 1, 0), item(1, 9, 1), item(9, 1, 0), item(2, 1, 0, t=1.0)])
    env.run()
    s = r.stats()
    assert s["dropped"]["malformed"] == 4 and s["sent"] == 0 and s["delivered"] == 0


def test_stats_add_up_and_are_broken_down_by_kind():
    comm = {"range": 10.0, "loss": {"model": "bernoulli", "p": 0.5},
            "blackouts": [{"robot": 4, "from": 0.0, "to": 0.0}]}
    pos = {1: (0.0, 0.0), 2: (5.0, 0.0), 3: (50.0, 0.0), 4: (1.0, 0.0)}
    env, r, delivered, _ = make(comm, pos)
    r.route([item(1, None, k, kind="b") for k in range(200)]
            + [item(2, 1, k, kind="u") for k in range(100)])
    s = r.stats()
    assert s["sent"] == 300 and s["broadcast"] == 200 and s["copies"] == 700
    assert s["dropped"]["range"] == 200 and s["dropped"]["blackout"] == 200
    assert s["delivered"] == 0 and s["in_flight"] == 300 - s["dropped"]["loss"]
    env.run()
    s = r.stats()
    d = s["dropped"]
    assert s["in_flight"] == 0
    assert s["delivered"] + d["range"] + d["loss"] + d["blackout"] == s["copies"]
    b, u = s["by_kind"]["b"], s["by_kind"]["u"]
    assert (b["sent"], b["copies"], u["sent"], u["copies"]) == (200, 600, 100, 100)
    assert b["delivered"] + u["delivered"] == s["delivered"]
    assert b["dropped"]["range"] == 200 and u["dropped"]["range"] == 0
    assert 0 < b["dropped"]["loss"] < 200 and 0 < u["dropped"]["loss"] < 100
    assert list(s["by_kind"]) == ["b", "u"]


def test_drops_take_no_later_draws():
    """A copy dropped for range or blackout consumes no loss or latency draw."""
    comm = {"range": 10.0, "latency": {"model": "uniform", "low": 0.1, "high": 0.9},
            "loss": {"model": "bernoulli", "p": 0.5}}
    near = {1: (0.0, 0.0), 2: (1.0, 0.0), 3: (2.0, 0.0), 4: (3.0, 0.0)}
    far = {**near, 3: (100.0, 0.0)}
    logs = []
    for pos in (near, far):
        env, r, delivered, _ = make(comm, pos)
        r.route([item(1, 3, k) for k in range(30)] + [item(1, 2, 100 + k) for k in range(30)])
        env.run()
        logs.append([e for e in log_of(delivered) if e[2] == 2])
    assert logs[0] == logs[1] and logs[0]


def test_each_copy_of_a_broadcast_draws_on_its_own_link():
    comm = {"latency": {"model": "exponential", "min": 0.01, "mean": 1.0}}
    env, r, delivered, _ = make(comm)
    r.route([item(1, None, 0)])
    env.run()
    times = {dst: t for t, _, dst, _ in log_of(delivered)}
    assert len(set(times.values())) == 3
    ref = RandomStreams(1)
    for dst, t in times.items():
        assert t == 0.01 + float(ref.get(f"latency/1->{dst}").exponential(1.0))


def test_queued_callback_sees_every_copy_at_once_with_the_senders_bytes():
    env, r, delivered, queued = make()
    batch = [item(1, None, 0), item(2, 3, 0)]
    r.route(batch)
    copies = queued[0]
    assert [(c.src, c.dst) for c in copies] == [(1, 2), (1, 3), (1, 4), (2, 3)]
    assert [c.payload for c in copies] == [batch[0][1]] * 3 + [batch[1][1]]
    assert delivered == []
    env.run()
    assert [(c.src, c.dst) for c in delivered[0]] == [(1, 2), (1, 3), (1, 4), (2, 3)]


def test_latency_below_clock_resolution_still_moves_time_forward():
    env = simpy.Environment(initial_time=1e9)
    delivered: list[list[Delivery]] = []
    r = Router(env, CommConfig.model_validate({"latency": {"model": "constant", "value": 1e-9}}),
               RandomStreams(0), lambda _: (0.0, 0.0), [1, 2], delivered.append, lambda q: None)
    r.route([item(1, 2, 0, t=1e9)])
    env.run()
    assert log_of(delivered)[0][0] == math.nextafter(1e9, math.inf)
