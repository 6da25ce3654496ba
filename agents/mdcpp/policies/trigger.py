"""When a robot wants a round besides running short of cells: ``algorithm.trigger``.

``starve`` (:class:`Starve`, the paper's): only the shortage (fewer than ``n0`` cells beyond
the current leg). ``predicted`` (:class:`PredictedGap`, ``docs/protocol.md``, "Predicted
finish times"): robots also broadcast their predicted finish (``eta``) every ``eta_s``, and one
that predicts it will be done ``trigger_gap_s`` before a neighbour wants a round (again only
once every gap fell below ``trigger_rearm_s``, and ``trigger_interval_s`` after its last).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

from agents.mdcpp.protocol.messages import ETA, RoundMessage

if TYPE_CHECKING:
    from agents.mdcpp.parts import Parts


class Starve:
    """``trigger: starve``: a round only for a robot short of cells."""

    due = False  # has a predicted gap asked for a round?

    def start(self) -> None:
        """The robot starts its mission."""

    def on_eta(self, msg: RoundMessage) -> None:
        """A neighbour's ``eta``: not listened to."""

    def round_started(self) -> None:
        """The robot started a round."""


class PredictedGap(Starve):
    """``trigger: predicted``: a round also on a predicted gap to a neighbour's finish."""

    def __init__(self, parts: Parts, estimate: Callable[[], dict]) -> None:
        """``estimate`` gives this robot's predictions as ``eta`` carries them."""
        self.parts, self.estimate = parts, estimate
        # neighbours' predicted finishes (robot -> (heard at, finish)), whether a gap may fire,
        # whether one has, when it last did, etas sent
        self.finishes: dict[int, tuple[float, float]] = {}
        self.armed, self.due, self.fired_at, self.etas = True, False, -math.inf, 0

    def start(self) -> None:
        """Broadcast the first ``eta`` now, then every ``eta_s``."""
        self._eta()

    def _eta(self) -> None:
        est = self.estimate()
        self.etas += 1
        self.parts.outbox.broadcast(ETA, (self.parts.id, self.etas), estimate=est)
        self._gap(est["finish"])
        self.parts.timers.after(self.parts.settings.eta_s, self._eta)

    def on_eta(self, msg: RoundMessage) -> None:
        """A neighbour's predicted finish (a malformed estimate reads as none)."""
        if msg.estimate is None:
            return
        self.finishes[msg.src] = (self.parts.ctx.clock.now, msg.estimate.finish)
        self._gap(self.estimate()["finish"])

    def _gap(self, mine: float) -> None:
        """Fire (or re-arm) on the widest gap between this robot's predicted finish ``mine``
        and a neighbour's heard within two ``eta_s``."""
        s, now = self.parts.settings, self.parts.ctx.clock.now
        fresh = [f for at, f in self.finishes.values() if now - at <= 2 * s.eta_s]
        if not fresh:
            return
        ahead = max(fresh) - mine  # how much sooner than the latest neighbour it is done
        if max(abs(f - mine) for f in fresh) < s.trigger_rearm_s:
            self.armed = True
        if self.armed and ahead > s.trigger_gap_s and now >= self.fired_at + s.trigger_interval_s:
            self.armed, self.due, self.fired_at = False, True, now
            self.parts.ctx.telemetry.trace("gap", ahead=round(ahead, 3))

    def round_started(self) -> None:
        self.due = False
