"""Latency, loss and blackout models of the radio links (docs/bus.md, "The router").

Built from the scenario's ``comm`` models. Every random draw comes from a stream of
:class:`~mdcpp_sim.api.random_streams.RandomStreams` named after its purpose *and its directed
link*, so that traffic on one link never shifts the draws of another:

- ``latency/<src>-><dst>``: one draw per delivered copy (uniform and exponential models);
- ``loss/<src>-><dst>``: one uniform per copy that reaches the loss stage (Bernoulli and
  Gilbert-Elliott);
- ``loss/<src>-><dst>/state``: one uniform per such copy, the Gilbert-Elliott state transition.

The router calls these in canonical order (sent_at, src, seq, dst), never in arrival order;
since a sender's ``seq`` grows with time, the draws of each stream are taken in the link's
message order whatever the batching. See ``docs/bus.md``."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Protocol

import numpy as np

from mdcpp_sim.api.random_streams import RandomStreams
from mdcpp_sim.scenario import (
    BernoulliLoss,
    Blackout,
    ConstantLatency,
    ExponentialLatency,
    GilbertElliottLoss,
    NoLoss,
    UniformLatency,
)

Link = tuple[int, int]


class _LinkDraws:
    """Successive draws of one distribution from one named stream per directed link.

    Draws are taken from the Generator in blocks (numpy gives exactly the values that as many
    one-at-a-time calls would), which is several times cheaper per draw. Each stream belongs to
    this object alone, so drawing ahead never shifts anything else.
    """

    DRAWS_PER_REFILL = 64  # values taken from a link's stream at a time

    def __init__(
        self,
        streams: RandomStreams,
        fmt: str,
        block: Callable[[np.random.Generator, int], np.ndarray],
    ) -> None:
        self._streams = streams
        self._fmt = fmt
        self._block = block
        self._gens: dict[Link, np.random.Generator] = {}
        self._bufs: dict[Link, list[float]] = {}

    def stream(self, src: int, dst: int) -> np.random.Generator:
        """The Generator of link ``src -> dst`` (named ``fmt`` with src and dst filled in)."""
        gen = self._gens.get((src, dst))
        if gen is None:
            gen = self._gens[(src, dst)] = self._streams.get(self._fmt.format(src=src, dst=dst))
        return gen

    def next(self, src: int, dst: int) -> float:
        """The link's next value."""
        buf = self._bufs.get((src, dst))
        if not buf:
            buf = self._block(self.stream(src, dst), self.DRAWS_PER_REFILL).tolist()
            buf.reverse()
            self._bufs[(src, dst)] = buf
        return buf.pop()


def _uniform01(gen: np.random.Generator, n: int) -> np.ndarray:
    return gen.random(n)


# --- latency ---------------------------------------------------------------------------------


class LatencyModel(Protocol):
    """How long a copy of a message takes on the link ``src -> dst``."""

    @property
    def minimum(self) -> float:
        """The smallest latency the model can give: the lookahead, always > 0."""

    def draw(self, src: int, dst: int) -> float:
        """The latency, in simulated seconds, of the next delivered copy on ``src -> dst``."""


class ConstantLatencyModel:
    """Every copy takes exactly ``value`` seconds; no random draw."""

    def __init__(self, value: float) -> None:
        _positive(value, "latency value")
        self.value = float(value)

    @property
    def minimum(self) -> float:
        return self.value

    def draw(self, src: int, dst: int) -> float:
        return self.value


class UniformLatencyModel:
    """Latency ~ U(low, high), drawn from ``latency/<src>-><dst>``."""

    def __init__(self, low: float, high: float, streams: RandomStreams) -> None:
        _positive(low, "latency low")
        if high < low:
            raise ValueError("latency high must be >= low")
        self.low, self.high = float(low), float(high)
        self._rng = _LinkDraws(
            streams, "latency/{src}->{dst}", lambda g, n: g.uniform(self.low, self.high, n)
        )

    @property
    def minimum(self) -> float:
        return self.low

    def draw(self, src: int, dst: int) -> float:
        return self._rng.next(src, dst)


class ExponentialLatencyModel:
    """Latency = ``min`` + Exp(mean ``mean``), drawn from ``latency/<src>-><dst>``."""

    def __init__(self, minimum: float, mean: float, streams: RandomStreams) -> None:
        _positive(minimum, "latency min")
        _positive(mean, "latency mean")
        self.min, self.mean = float(minimum), float(mean)
        self._rng = _LinkDraws(
            streams, "latency/{src}->{dst}", lambda g, n: g.exponential(self.mean, n)
        )

    @property
    def minimum(self) -> float:
        return self.min

    def draw(self, src: int, dst: int) -> float:
        return self.min + self._rng.next(src, dst)


def make_latency(
    model: ConstantLatency | UniformLatency | ExponentialLatency, streams: RandomStreams
) -> LatencyModel:
    """The latency model described by the scenario's ``comm.latency``."""
    if isinstance(model, ConstantLatency):
        return ConstantLatencyModel(model.value)
    if isinstance(model, UniformLatency):
        return UniformLatencyModel(model.low, model.high, streams)
    if isinstance(model, ExponentialLatency):
        return ExponentialLatencyModel(model.min, model.mean, streams)
    raise TypeError(f"unknown latency model {model!r}")


# --- loss ------------------------------------------------------------------------------------


class LossModel(Protocol):
    """Whether the next copy on ``src -> dst`` is lost."""

    def lost(self, src: int, dst: int) -> bool:
        """Decide the fate of one copy; called once per copy, in canonical order."""


class NoLossModel:
    """Nothing is ever lost; no random draw."""

    def lost(self, src: int, dst: int) -> bool:
        return False


class BernoulliLossModel:
    """Each copy is lost independently with probability ``p`` (one draw per copy)."""

    def __init__(self, p: float, streams: RandomStreams) -> None:
        _probability(p, "loss p")
        self.p = float(p)
        self._rng = _LinkDraws(streams, "loss/{src}->{dst}", _uniform01)

    def lost(self, src: int, dst: int) -> bool:
        return self._rng.next(src, dst) < self.p


class GilbertElliottLossModel:
    """Two-state bursty loss, one Markov chain per directed link, starting in the good state.

    For each copy on a link the chain first takes one step (good -> bad with probability
    ``p_gb``, bad -> good with ``p_bg``), then the copy is lost with probability ``loss_good``
    or ``loss_bad`` of the state it is now in. With ``loss_good = 0`` and ``loss_bad = 1``
    losses come in bursts of geometric length with mean ``1 / p_bg``, separated by geometric
    runs of deliveries with mean ``1 / p_gb``; the long-run loss rate is
    ``p_gb / (p_gb + p_bg)``.
    """

    def __init__(
        self,
        p_gb: float,
        p_bg: float,
        loss_good: float,
        loss_bad: float,
        streams: RandomStreams,
    ) -> None:
        for v, name in ((p_gb, "p_gb"), (p_bg, "p_bg"), (loss_good, "loss_good"),
                        (loss_bad, "loss_bad")):
            _probability(v, name)
        if p_bg <= 0:
            raise ValueError("p_bg must be > 0 (else a link stays bad for ever)")
        self.p_gb, self.p_bg = float(p_gb), float(p_bg)
        self.loss_good, self.loss_bad = float(loss_good), float(loss_bad)
        self._loss_rng = _LinkDraws(streams, "loss/{src}->{dst}", _uniform01)
        self._state_rng = _LinkDraws(streams, "loss/{src}->{dst}/state", _uniform01)
        self._bad: dict[Link, bool] = {}

    def lost(self, src: int, dst: int) -> bool:
        bad = self._bad.get((src, dst), False)
        u = self._state_rng.next(src, dst)
        bad = (u >= self.p_bg) if bad else (u < self.p_gb)
        self._bad[(src, dst)] = bad
        p = self.loss_bad if bad else self.loss_good
        return self._loss_rng.next(src, dst) < p


def make_loss(
    model: NoLoss | BernoulliLoss | GilbertElliottLoss, streams: RandomStreams
) -> LossModel:
    """The loss model described by the scenario's ``comm.loss``."""
    if isinstance(model, NoLoss):
        return NoLossModel()
    if isinstance(model, BernoulliLoss):
        if model.p == 0:  # u < 0 never holds: no copy is lost, and the draws (from streams of
            return NoLossModel()  # this model's own) would change nothing else
        return BernoulliLossModel(model.p, streams)
    if isinstance(model, GilbertElliottLoss):
        return GilbertElliottLossModel(
            model.p_gb, model.p_bg, model.loss_good, model.loss_bad, streams
        )
    raise TypeError(f"unknown loss model {model!r}")


# --- blackouts -------------------------------------------------------------------------------


class Blackouts:
    """Scheduled silences: no random draw, decided by the copy's send time alone.

    A robot blackout over ``[from, to]`` drops every copy the robot sends or would receive whose
    ``sent_at`` lies in the closed interval; a link blackout ``(a, b)`` does the same for copies
    between ``a`` and ``b`` in either direction. Delivery times do not matter: a copy sent just
    before a window opens is delivered even if it lands inside it.
    """

    def __init__(self, blackouts: Iterable[Blackout]) -> None:
        self._robot: dict[int, list[tuple[float, float]]] = {}
        self._link: dict[Link, list[tuple[float, float]]] = {}
        for b in blackouts:
            window = (float(b.start), float(b.end))
            if b.robot is not None:
                self._robot.setdefault(b.robot, []).append(window)
            elif b.link is not None:
                a, c = b.link
                self._link.setdefault((min(a, c), max(a, c)), []).append(window)

    def silence(self, robot: int, start: float, end: float) -> None:
        """Add a robot blackout over ``[start, end]`` while the run goes on: a robot that fails
        (``end`` inf), pauses or has not joined yet is silent (docs/model.md, "Team events")."""
        self._robot.setdefault(robot, []).append((start, end))

    def __bool__(self) -> bool:
        return bool(self._robot or self._link)

    def covers(self, src: int, dst: int, sent_at: float) -> bool:
        """Whether a copy from ``src`` to ``dst`` sent at ``sent_at`` is blacked out."""
        for windows in (
            self._robot.get(src),
            self._robot.get(dst),
            self._link.get((min(src, dst), max(src, dst))),
        ):
            if windows:
                for start, end in windows:
                    if start <= sent_at <= end:
                        return True
        return False


def _positive(v: float, name: str) -> None:
    if not (v > 0 and v < float("inf")):
        raise ValueError(f"{name} must be a finite number > 0 (latency is the lookahead), got {v}")


def _probability(v: float, name: str) -> None:
    if not 0 <= v <= 1:
        raise ValueError(f"{name} must be in [0, 1], got {v}")
