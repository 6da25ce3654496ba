"""Online capability estimates and predicted finish times (``docs/algorithms.md``, "Balance by
predicted finish time"; used by ``algorithm.balance: predicted`` and ``trigger: predicted``).

A robot sees, of its own motion, only what :mod:`mdcpp_sim.api` gives it: where its body is
when it starts a leg, the cell the leg covers, the time the leg ends (``CoverResult.t``) and
whether the cell held targets; for a repositioning move, where it starts, where it ends and
when it arrives. A leg's duration is the sum of its transit part and its in-cell part, never
observed apart, so the robot estimates its three *paces* (seconds per metre: ``E[1 / (f v)]``
per mode, the quantity a predicted time needs; docs/model.md, "Motion and its cost") jointly, by
Bayesian linear regression, with a conjugate normal prior centred on the paces of its mean
speeds as the scenario gives them (``RobotSpec``):

- unknowns ``z = (z_T, z_D, z_I)``, each mode's pace over its prior pace ``1 / v``;
- a leg of transit length ``l_T`` and in-cell length ``c/2`` (detecting, or interacting when the
  cell held targets) has nominal part times ``u = (l_T / v_max, [c/2] / v_det, [c/2] / v_int)``
  (zero for the mode it does not use) and duration ``y = u . z + e``, ``e`` of variance
  ``s**2 |u|**2`` (each part's time is its nominal time over an independent speed factor);
- prior ``z ~ N(1, s**2 L0^-1)``, ``L0 = w_c P + w_d (I - P)``, ``P = 1 1^T / 3``: what moves a
  robot's paces in this model (jitter's ``E[1/f]``, a ``slow`` event's factor) moves all three
  alike, so the prior is weak along ``1`` (``w_c`` legs' worth: the common factor is learned
  from every leg) and strong across it (``w_d``: modes drift apart only on firm evidence).

The posterior is ``N(A^-1 b, s**2 A^-1)`` with ``A = L0 + sum u u^T / |u|**2`` and
``b = L0 1 + sum u y / |u|**2``; ``s**2`` is estimated from the residuals (:attr:`Estimates.sd`).
With jitter 0 every ``y`` is exact and the error of the posterior mean is exactly
``A^-1 L0 (1 - z*)`` (``z*`` the true ratios); for a robot whose true paces are its prior ones
times ``k`` that is ``w_c (1 - k) A^-1 1``, which shrinks as legs accumulate.

The share of covered cells that held targets is a Beta-Bernoulli estimate with Jeffreys' prior
``Beta(1/2, 1/2)``: ``(k + 1/2) / (n + 1)`` after ``k`` target cells among ``n`` covered.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from mdcpp_sim.api.grid import Cell, Grid, Point
from mdcpp_sim.api.paths import paths_of
from mdcpp_sim.api.robot import RobotSpec

MODES = 3  # transit, detecting, interacting

COMMON_LEGS = 0.5
"""``w_c``: the prior on the common factor of the three paces weighs as this many legs."""

SPREAD_LEGS = 20.0
"""``w_d``: the prior against the paces moving apart weighs as this many legs."""


def prior_precision(w_c: float = COMMON_LEGS, w_d: float = SPREAD_LEGS) -> np.ndarray:
    """``L0 = w_c P + w_d (I - P)``, ``P`` the projection on ``(1, 1, 1)``."""
    p = np.full((MODES, MODES), 1 / MODES)
    return w_c * p + w_d * (np.eye(MODES) - p)

TARGETS_PRIOR = (0.5, 0.5)
"""Jeffreys' ``Beta(1/2, 1/2)`` prior on the share of cells that hold targets."""

CLIP = 10.0
"""A leg that took more than this many times its prior nominal time (a ``pause`` in it, which
the robot cannot see) is counted as taking that long, so one stop cannot swamp the estimate."""

SD_PRIOR, SD_PRIOR_WEIGHT = 0.35, 1.0
"""Prior guess of ``s`` (the relative spread of one part's time: about 0.36 at jitter 0.5) and
its weight in legs, for the residual estimate of ``s``."""


@dataclass
class Estimates:
    """One robot's running estimates: its paces per mode and the share of its cells with
    targets (plain data; :meth:`leg` and :meth:`move` add observations)."""

    prior: tuple[float, float, float]  # pace of the mean speeds: 1/v_max, 1/v_det, 1/v_int
    half_cell: float  # c / 2, the in-cell part's nominal length
    a: np.ndarray = field(default_factory=prior_precision)  # A
    b: np.ndarray = field(default_factory=lambda: prior_precision() @ np.ones(MODES))
    yy: float = MODES * COMMON_LEGS  # sum y**2 / |u|**2 plus the prior's 1^T L0 1
    legs: int = 0  # observations taken
    cells: int = 0  # cells covered
    targets: int = 0  # of which held targets

    @classmethod
    def of(cls, spec: RobotSpec, grid: Grid) -> Estimates:
        """Estimates for a robot of ``spec`` on ``grid``, before it has moved."""
        return cls((1 / spec.v_max, 1 / spec.v_det, 1 / spec.v_int), grid.cell / 2)

    def observe(self, lengths: tuple[float, float, float], duration: float) -> None:
        """One leg (or move): metres in each mode and how long it took."""
        u = np.array([ln * p for ln, p in zip(lengths, self.prior, strict=True)])
        v = float(u @ u)
        if v <= 0 or not math.isfinite(duration):
            return
        y = min(max(duration, 0.0), CLIP * float(u.sum()))
        self.a += np.outer(u, u) / v
        self.b += u * y / v
        self.yy += y * y / v
        self.legs += 1

    def leg(self, transit_m: float, targets: bool, duration: float) -> None:
        """A covered cell: its leg's transit length, whether it held targets, its duration."""
        h = self.half_cell
        self.observe((transit_m, 0.0 if targets else h, h if targets else 0.0), duration)
        self.cells += 1
        self.targets += bool(targets)

    def move(self, metres: float, duration: float) -> None:
        """A repositioning move: all transit."""
        self.observe((metres, 0.0, 0.0), duration)

    @property
    def ratios(self) -> np.ndarray:
        """The posterior mean of ``z``: each pace over its prior."""
        return np.linalg.solve(self.a, self.b)

    @property
    def paces(self) -> tuple[float, float, float]:
        """Estimated seconds per metre in transit, detecting, interacting."""
        z = self.ratios
        return (float(z[0] * self.prior[0]), float(z[1] * self.prior[1]),
                float(z[2] * self.prior[2]))

    @property
    def target_share(self) -> float:
        """Posterior mean share of cells holding targets."""
        a0, b0 = TARGETS_PRIOR
        return (self.targets + a0) / (self.cells + a0 + b0)

    @property
    def sd(self) -> tuple[float, float, float]:
        """Posterior standard deviation of each pace (s/m): ``s`` estimated from the residuals
        (``yy - b . A^-1 b`` over the legs, with the prior guess ``SD_PRIOR``), times the
        diagonal of ``A^-1``, in pace units."""
        z = self.ratios
        rss = max(0.0, self.yy - float(self.b @ z))
        s2 = (SD_PRIOR ** 2 * SD_PRIOR_WEIGHT + rss) / (SD_PRIOR_WEIGHT + self.legs)
        diag = np.diag(np.linalg.inv(self.a))
        return tuple(float(math.sqrt(s2 * d) * p) for d, p in zip(diag, self.prior,
                                                                    strict=True))

    def cell_s(self, transit_m: float, share: float | None = None) -> float:
        """Expected time of a leg with ``transit_m`` of transit into a cell that holds targets
        with probability ``share`` (default: this robot's estimate)."""
        t, d, i = self.paces
        p = self.target_share if share is None else share
        return transit_m * t + self.half_cell * ((1 - p) * d + p * i)

    def per_cell_s(self, share: float | None = None) -> float:
        """Expected time per cell of a compact share: a side-neighbour leg (``c/2`` of transit,
        then the in-cell part)."""
        return self.cell_s(self.half_cell, share)

    def wire(self, kept_s: float, finish_s: float) -> dict:
        """The ``estimate`` a ``locked`` or ``eta`` carries (``docs/protocol.md``, "Predicted
        finish times"): predicted finish of the cells it keeps and of all its cells (absolute
        simulated times), its paces and its target share."""
        return {"kept": kept_s, "finish": finish_s, "paces": list(self.paces),
                "targets": self.target_share}


@dataclass(frozen=True)
class Estimate:
    """A teammate's estimate as a message carries it (checked:
    :mod:`agents.mdcpp.protocol.messages`)."""

    kept: float  # predicted time its reserved cells (current leg and reserve) are done
    finish: float  # predicted time all its cells are done
    paces: tuple[float, float, float]
    targets: float

    def per_cell_s(self, half_cell: float, share: float) -> float:
        """Expected time per cell of a compact share at target share ``share``."""
        t, d, i = self.paces
        return half_cell * (t + (1 - share) * d + share * i)


def transit_m(grid: Grid, start: Point, cell: Cell) -> float:
    """The transit length of a leg from ``start`` to ``cell``: ``d - c/2`` when ``d > c/2``,
    else 0; on a map ``d`` is the free path's length (docs/model.md, "Motion and its cost")."""
    g = grid.centroid(cell)
    d = paths_of(grid).dist(start, g) if grid.blocked else math.dist(start, g)
    return max(0.0, d - grid.cell / 2)


def path_s(est: Estimates, grid: Grid, start: Point, cells: Iterable[Cell]) -> float:
    """Predicted time to cover ``cells`` in that order from ``start``."""
    total, here = 0.0, start
    for c in cells:
        total += est.cell_s(transit_m(grid, here, c))
        here = grid.centroid(c)
    return total
