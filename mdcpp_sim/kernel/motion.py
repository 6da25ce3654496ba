"""Legs and their parts: what moving to a cell and covering it costs.

Semantics: docs/model.md, "Motion and its cost".

A leg goes from the robot's position ``p`` to the centroid ``g`` of its next path cell, at
distance ``d``. It has a *transit* part of length ``max(0, d - c/2)`` at ``v_max``, then an
*in-cell* part of length ``c/2`` at ``v_int`` (the cell holds targets) or ``v_det`` (it does not).
If ``d < c/2`` the robot moves straight to ``g`` and finishes the sensing pass in place: the
in-cell part still lasts ``(c/2) / v``. Each part moves at ``f`` times its mode's mean speed,
``f`` drawn by the caller.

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


def mean_inverse_factor(jitter: float) -> float:
    """E[1/f] for f ~ U(1 - j, 1 + j): the mean stretch of a part's duration (ln 3 for j = 0.5)."""
    if jitter == 0:
        return 1.0
    return math.log((1 + jitter) / (1 - jitter)) / (2 * jitter)
