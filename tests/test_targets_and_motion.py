"""Target generators and leg geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mdcpp_sim.api.grid import Grid, is_point
from mdcpp_sim.kernel.motion import in_cell_part, split_leg
from mdcpp_sim.kernel.targets import random_targets
from mdcpp_sim.scenario import RandomTargets


@pytest.mark.parametrize("layout", ["uniform", "clustered"])
@pytest.mark.parametrize("count", [0, 1, 57, 100, 400])
def test_generators_give_exactly_count_distinct_cells(layout, count):
    grid = Grid(20, 20, 10.0)
    for seed in range(5):
        cells = random_targets(RandomTargets(count=count, layout=layout), grid,
                               np.random.default_rng(seed))
        assert len(cells) == count
        assert all(grid.contains(c) for c in cells)


def test_tight_clusters_still_reach_the_count():
    spec = RandomTargets(count=300, layout="clustered", clusters=1, spread=0.1)
    assert len(random_targets(spec, Grid(20, 20, 10.0), np.random.default_rng(0))) == 300


def test_clusters_are_clustered():
    grid = Grid(40, 40, 1.0)
    spec = RandomTargets(count=100, layout="clustered", clusters=2, spread=1.5)
    cells = np.array(sorted(random_targets(spec, grid, np.random.default_rng(3))), dtype=float)
    uni = np.array(sorted(random_targets(RandomTargets(count=100), grid,
                                         np.random.default_rng(3))), dtype=float)

    def mean_nn(a):
        d = np.hypot(*(a[:, None, :] - a[None, :, :]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        return d.min(axis=1).mean()

    assert mean_nn(cells) < 0.5 * mean_nn(uni)


def test_leg_split():
    boundary, transit = split_leg((0.0, 0.0), (30.0, 40.0), 10.0)  # d = 50
    assert transit == pytest.approx(45.0)
    assert boundary == pytest.approx((27.0, 36.0))
    assert split_leg((5.0, 5.0), (7.0, 5.0), 10.0) == (None, 0.0)  # d = 2 < c/2
    part = in_cell_part((5.0, 5.0), (7.0, 5.0), 10.0, targets=False, v_det=2.0, v_int=0.5,
                        factor=0.5)
    assert part.duration == pytest.approx(5.0)  # c/2 = 5 m at 2 * 0.5 m/s, however short
    assert part.travelled == pytest.approx(2.0)
    assert part.position(2.5) == pytest.approx((6.0, 5.0))
    assert math.isclose(part.duration * part.speed, 5.0)  # the nominal length, c/2


@pytest.mark.parametrize(("p", "ok"), [
    ([1.0, -2], True), ((0, 0.5), True), ([1e308, -1e308], True),
    ([math.nan, 0.0], False), ([math.inf, 0.0], False), ([10**400, 0], False),
    ([True, 0.0], False), ([0.0], False), ([0.0, 1.0, 2.0], False), ("xy", False), (None, False),
])
def test_a_point_read_from_outside_is_two_finite_numbers(p, ok):
    """One check for every reader (the scenario's map frame, the wire, a run folder): it never
    raises, not even on an integer no float holds."""
    assert is_point(p) is ok
    assert is_point([2e12, 0.0], 1e12) is False and is_point([1e12, 0.0], 1e12) is True
