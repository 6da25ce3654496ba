"""Latency, loss and blackout models on their own (statistics, stream independence, windows)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mdcpp_sim.api.random_streams import RandomStreams
from mdcpp_sim.comm.link_models import (
    BernoulliLossModel,
    Blackouts,
    ConstantLatencyModel,
    ExponentialLatencyModel,
    GilbertElliottLossModel,
    NoLossModel,
    UniformLatencyModel,
    make_latency,
    make_loss,
)
from mdcpp_sim.scenario import Blackout, CommConfig


def comm(**kw) -> CommConfig:
    return CommConfig.model_validate(kw)


def runs(flags: list[bool], value: bool) -> list[int]:
    """Lengths of the maximal runs of ``value`` in ``flags``, excluding a run cut by the end."""
    out, n = [], 0
    for f in flags:
        if f == value:
            n += 1
        elif n:
            out.append(n)
            n = 0
    return out


def test_models_are_built_from_the_scenario():
    s = RandomStreams(0)
    assert isinstance(make_latency(comm().latency, s), ConstantLatencyModel)
    lat = make_latency(comm(latency={"model": "uniform", "low": 0.1, "high": 0.2}).latency, s)
    assert isinstance(lat, UniformLatencyModel) and lat.minimum == 0.1
    lat = make_latency(comm(latency={"model": "exponential", "min": 0.3, "mean": 1}).latency, s)
    assert isinstance(lat, ExponentialLatencyModel) and lat.minimum == 0.3
    assert isinstance(make_loss(comm().loss, s), NoLossModel)
    assert isinstance(make_loss(comm(loss={"model": "bernoulli", "p": 0.2}).loss, s),
                      BernoulliLossModel)
    # p = 0 loses nothing: no model to draw (and no streams to make) per copy
    assert isinstance(make_loss(comm(loss={"model": "bernoulli", "p": 0.0}).loss, s),
                      NoLossModel)
    ge = make_loss(comm(loss={"model": "gilbert_elliott", "p_gb": 0.1, "p_bg": 0.5}).loss, s)
    assert isinstance(ge, GilbertElliottLossModel) and (ge.loss_good, ge.loss_bad) == (0.0, 1.0)


def test_latency_must_be_positive():
    with pytest.raises(ValueError):
        ConstantLatencyModel(0.0)
    with pytest.raises(ValueError):
        UniformLatencyModel(0.0, 1.0, RandomStreams(0))
    with pytest.raises(ValueError):
        ExponentialLatencyModel(0.0, 1.0, RandomStreams(0))


def test_constant_latency_is_exact():
    m = ConstantLatencyModel(0.125)
    assert {m.draw(1, 2) for _ in range(100)} == {0.125}


def test_uniform_latency_statistics():
    m = UniformLatencyModel(0.02, 0.08, RandomStreams(3))
    x = np.array([m.draw(1, 2) for _ in range(20_000)])
    assert x.min() >= 0.02 and x.max() <= 0.08
    sd = 0.06 / math.sqrt(12)
    assert abs(x.mean() - 0.05) < 4 * sd / math.sqrt(len(x))
    assert abs(x.std() - sd) < 0.02 * sd


def test_exponential_latency_statistics():
    m = ExponentialLatencyModel(0.01, 0.04, RandomStreams(3))
    x = np.array([m.draw(2, 1) for _ in range(20_000)])
    assert x.min() >= 0.01
    assert abs(x.mean() - 0.05) < 4 * 0.04 / math.sqrt(len(x))
    # memoryless tail: P(X - min > mean) = 1/e
    assert abs(np.mean(x - 0.01 > 0.04) - math.exp(-1)) < 4 * math.sqrt(0.25 / len(x))


def test_each_directed_link_has_its_own_stream():
    """Traffic on one link never shifts the draws of another (nor of the reverse link)."""
    alone = UniformLatencyModel(0.01, 1.0, RandomStreams(9))
    busy = UniformLatencyModel(0.01, 1.0, RandomStreams(9))
    a = [alone.draw(1, 2) for _ in range(50)]
    b = []
    for _ in range(50):
        busy.draw(2, 1)
        busy.draw(3, 2)
        b.append(busy.draw(1, 2))
    assert a == b
    assert a != [busy.draw(2, 1) for _ in range(50)]


def test_stream_names_are_per_link():
    streams = RandomStreams(4)
    m = BernoulliLossModel(0.5, streams)
    m.lost(3, 1)
    assert "loss/3->1" in streams._streams
    ref = RandomStreams(4).get("loss/3->1")
    ref.random()
    assert m._rng.next(3, 1) == ref.random()


def test_bernoulli_loss_rate_within_three_sigma():
    p, n = 0.3, 10_000
    m = BernoulliLossModel(p, RandomStreams(11))
    lost = sum(m.lost(1, 2) for _ in range(n))
    assert abs(lost - p * n) <= 3 * math.sqrt(n * p * (1 - p))


def test_bernoulli_extremes():
    assert not any(BernoulliLossModel(0.0, RandomStreams(1)).lost(1, 2) for _ in range(1000))
    assert all(BernoulliLossModel(1.0, RandomStreams(1)).lost(1, 2) for _ in range(1000))


def test_gilbert_elliott_burst_and_gap_lengths():
    p_gb, p_bg, n = 0.05, 0.25, 100_000
    m = GilbertElliottLossModel(p_gb, p_bg, 0.0, 1.0, RandomStreams(2))
    flags = [m.lost(1, 2) for _ in range(n)]
    bursts, gaps = runs(flags, True), runs(flags, False)
    # sojourns are geometric: mean 1/p, standard deviation sqrt(1-p)/p
    for lengths, q in ((bursts, p_bg), (gaps, p_gb)):
        mean, sd = 1 / q, math.sqrt(1 - q) / q
        assert abs(np.mean(lengths) - mean) < 4 * sd / math.sqrt(len(lengths))
    rate = p_gb / (p_gb + p_bg)
    assert abs(np.mean(flags) - rate) < 0.02


def test_gilbert_elliott_state_per_directed_link():
    m = GilbertElliottLossModel(1.0, 1.0, 0.0, 1.0, RandomStreams(2))  # flips every copy
    assert [m.lost(1, 2) for _ in range(4)] == [True, False, True, False]
    assert m.lost(2, 1) is True  # the reverse link starts good, then steps to bad
    assert m.lost(1, 2) is True  # 1 -> 2 was good after its fourth copy: its own chain
    assert [m.lost(2, 1) for _ in range(3)] == [False, True, False]


def test_gilbert_elliott_loss_probabilities_within_states():
    m = GilbertElliottLossModel(0.0, 1.0, 0.2, 1.0, RandomStreams(8))  # never leaves good
    n = 10_000
    lost = sum(m.lost(1, 2) for _ in range(n))
    assert abs(lost - 0.2 * n) <= 3 * math.sqrt(n * 0.2 * 0.8)


def test_blackout_windows_are_closed_intervals():
    b = Blackouts([
        Blackout.model_validate({"robot": 2, "from": 10.0, "to": 20.0}),
        Blackout.model_validate({"link": (3, 1), "from": 5.0, "to": 6.0}),
    ])
    for src, dst in ((2, 1), (1, 2), (2, 3), (3, 2)):
        assert not b.covers(src, dst, 9.999)
        assert b.covers(src, dst, 10.0) and b.covers(src, dst, 15.0) and b.covers(src, dst, 20.0)
        assert not b.covers(src, dst, 20.001)
    assert not b.covers(1, 3, 15.0)
    for src, dst in ((1, 3), (3, 1)):
        assert b.covers(src, dst, 5.0) and b.covers(src, dst, 6.0)
        assert not b.covers(src, dst, 4.99) and not b.covers(src, dst, 6.01)
    assert not b.covers(1, 4, 5.5) and not b.covers(3, 4, 5.5)
    assert not Blackouts([])
