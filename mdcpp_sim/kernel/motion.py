"""Legs and their parts: what moving to a cell and covering it costs.

Semantics: docs/model.md, "Motion and its cost".

A leg goes from the robot's position ``p`` to the centroid ``g`` of its next path cell, at
distance ``d``. It has a *transit* part of length ``max(0, d - c/2)`` at ``v_max``, then an
*in-cell* part of length ``c/2`` at ``v_int`` (the cell holds targets) or ``v_det`` (it does not).
If ``d < c/2`` the robot moves straight to ``g`` and finishes the sensing pass in place: the
in-cell part still lasts ``(c/2) / v``. Each part moves at ``f`` times its mode's mean speed,
``f`` drawn by the caller.

On a grid with blocked cells (docs/model.md, "Maps") the leg follows a shortest free path
(:func:`mdcpp_sim.api.paths.PathMap.path`) instead of a straight line: :func:`split_path` cuts
the path's last ``c/2`` off as the in-cell part, and each straight stretch of the transit before
it is a leg part of its own, all at the leg's one transit speed.

Pure functions: no SimPy here, so that the timing can be checked by hand.
"""

from __future__ import annotations

import math

from mdcpp_sim.api.grid import Point, distance
from mdcpp_sim.api.motion import LegPart

TRANSIT, DETECT, INTERACT = "transit", "detect", "interact"
PAUSED = "paused"  # a paused robot standing still (docs/model.md, "Team events")


def split_leg(start: Point, goal: Point, cell_size: float) -> tuple[Point | None, float]:
    """Where the in-cell part begins (None: the whole leg is in-cell) and the transit length."""
    d = distance(start, goal)
    half = cell_size / 2
    if d <= half:
        return None, 0.0
    s = (d - half) / d
    return (start[0] + s * (goal[0] - start[0]), start[1] + s * (goal[1] - start[1])), d - half


def split_path(path: list[Point], cell_size: float
               ) -> tuple[list[tuple[Point, Point]], Point | None]:
    """A leg along the corners ``path`` (start first, the goal's centroid last): the transit's
    straight stretches, and where the in-cell part begins (None: the whole leg is in-cell, the
    path being no longer than ``c/2``, so the robot goes straight to the goal as on an open
    grid). The in-cell part is the path's last ``c/2``, on its last stretch (a stretch between
    centroids is at least a cell long, and a path of one stretch is longer than ``c/2`` here)."""
    length = sum(distance(a, b) for a, b in zip(path, path[1:], strict=False))
    half = cell_size / 2
    if length <= half:
        return [], None
    a, b = path[-2], path[-1]
    last = distance(a, b)
    s = (last - half) / last
    boundary = (a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]))
    stretches = list(zip(path[:-2], path[1:-1], strict=True)) + [(a, boundary)]
    return [(p, q) for p, q in stretches if p != q], boundary


def transit_part(start: Point, end: Point, length: float, v_max: float, factor: float) -> LegPart:
    speed = v_max * factor
    return LegPart(TRANSIT, start, end, speed, length / speed)


def in_cell_part(
    start: Point,
    goal: Point,
    cell_size: float,
    targets: bool,
    v_det: float,
    v_int: float,
    factor: float,
) -> LegPart:
    speed = (v_int if targets else v_det) * factor
    length = cell_size / 2
    return LegPart(INTERACT if targets else DETECT, start, goal, speed, length / speed)


SERIES_BELOW = 1.0e-3
"""The jitter below which :func:`mean_inverse_factor` sums its series: there ``1 + j`` and
``1 - j`` lose the digits of ``j`` the closed form needs (at 1e-17 both are 1.0)."""


def mean_inverse_factor(jitter: float) -> float:
    """E[1/f] for f ~ U(1 - j, 1 + j): the mean stretch of a part's duration (ln 3 for j = 0.5).

    The closed form ``ln((1 + j) / (1 - j)) / 2j``; below :data:`SERIES_BELOW` its series
    ``1 + j^2/3 + j^4/5 + j^6/7 + ...``, exact in floating point there (the first term left
    out, ``j^8/9``, is below 1e-24), and 1 at j = 0."""
    if jitter < SERIES_BELOW:
        j2 = jitter * jitter
        return 1.0 + j2 * (1 / 3 + j2 * (1 / 5 + j2 / 7))
    return math.log((1 + jitter) / (1 - jitter)) / (2 * jitter)
