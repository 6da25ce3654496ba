"""The blind lower bound (docs/model.md, "The blind bound"): its terms by hand, against every
policy of tiny cases, and against the mean of every shipped arm over 100 seeds."""

from __future__ import annotations

import itertools
import math
from functools import cache
from pathlib import Path

import pytest

from mdcpp_sim.api.grid import Grid
from mdcpp_sim.api.robot import RobotSpec
from mdcpp_sim.kernel.lower_bound import blind_lower_bound, fluid_lower_bound, urn_drift

ROOT = Path(__file__).resolve().parent.parent


def robot(i: int, v_max: float, v_det: float, v_int: float,
          start: tuple[float, float] = (0.0, 0.0)) -> RobotSpec:
    return RobotSpec(id=i, alpha=1.0, v_max=v_max, v_det=v_det, v_int=v_int, start=start)


# --- the formula by hand ---------------------------------------------------------------------

def test_two_robots_by_hand():
    # 2 x 2 cells of 10 m, one target, jitter 0, both robots from (0, 0): transit 5 m per cell
    # at 5 m/s (1 s), detect 5 m at 0.6 m/s (25/3 s), interact 5 m at 0.08 m/s (62.5 s), so
    # e = 1 + 25/3 + (62.5 - 25/3) / 4 = 22.875 s a cell, N / S = 4 * 22.875 / 2. The first leg
    # is sqrt(50) - 5 m: each robot saves 1 - (sqrt(50) - 5) / 5 s of it, at weight 1/2. Alike
    # robots: no urn term.
    team = [robot(1, 5, 0.6, 0.08), robot(2, 5, 0.6, 0.08)]
    saved = 1 - (math.sqrt(50) - 5) / 5
    assert blind_lower_bound(team, Grid(2, 2, 10.0), 1, 0.0) == pytest.approx(45.75 - saved)


def test_unlike_robots_pay_for_the_urn_and_failures_for_a_draw():
    # robot 1 detects fast and interacts slowly, robot 2 the reverse; 8 x 8 cells, 16 targets,
    # jitter 0.5 stretching every part by ln 3; both start on a centroid, so no first-leg saving
    mu = math.log(3)
    team = [robot(1, 5, 1.0, 0.05, (5.0, 5.0)), robot(2, 5, 0.2, 1.0, (5.0, 5.0))]
    grid, n, k = Grid(8, 8, 10.0), 64, 16
    tau = [5 * mu / 5] * 2
    a, b = [5 * mu / 1.0, 5 * mu / 0.2], [5 * mu / 0.05, 5 * mu / 1.0]
    e = [tau[i] + a[i] + k / n * (b[i] - a[i]) for i in range(2)]
    s = 1 / e[0] + 1 / e[1]
    w = [1 / (e[i] * s) for i in range(2)]
    gamma = [w[i] * (b[i] - a[i]) for i in range(2)]
    main = n / s - tau[0] * (w[0] + w[1])  # a start on a centroid: its first leg is free
    drift = (max(gamma) - min(gamma)) / 2 * urn_drift(n, k)
    assert blind_lower_bound(team, grid, k, 0.5) == pytest.approx(main - drift, rel=1e-12)
    cut = max(w[i] * (tau[i] + max(a[i], b[i])) for i in range(2))
    assert blind_lower_bound(team, grid, k, 0.5, failures=2) == pytest.approx(
        main - drift - 2 * cut, rel=1e-12)


def test_the_urn_term_is_the_mean_drift():
    # sum over m of E|p_m - q|, p_m the share of targets left after m of k in n were drawn,
    # from the hypergeometric's law term by term; below the sum of standard deviations; 0
    # without uncertainty
    def exact(n: int, k: int) -> float:
        q, total = k / n, 0.0
        for m in range(n):
            for h in range(max(0, m - (n - k)), min(k, m) + 1):
                p = math.comb(k, h) * math.comb(n - k, m - h) / math.comb(n, m)
                total += p * abs((k - h) / (n - m) - q)
        return total

    for n, k in [(4, 1), (4, 2), (16, 3), (40, 10), (100, 30), (400, 100)]:
        assert urn_drift(n, k) == pytest.approx(exact(n, k), rel=1e-9)
        q = k / n
        sd = sum(math.sqrt(q * (1 - q) * m / ((n - 1) * (n - m))) for m in range(n))
        assert urn_drift(n, k) < sd
    assert urn_drift(10, 0) == urn_drift(10, 10) == urn_drift(1, 1) == 0.0
    # 1 of 2: the second draw is known, 1/2 away from q = 1/2
    assert urn_drift(2, 1) == pytest.approx(0.5)


def test_a_far_start_saves_nothing_and_no_cells_take_no_time():
    team = [robot(1, 5, 0.6, 0.08, (0.0, 0.0))]
    far = [robot(1, 5, 0.6, 0.08, (40.0, 40.0))]  # the corner of 4 x 4 cells: 7.07 m as well
    near = [robot(1, 5, 0.6, 0.08, (15.0, 15.0))]  # on a centroid: its first leg costs nothing
    g = Grid(4, 4, 10.0)
    assert blind_lower_bound(team, g, 2, 0.0) == pytest.approx(blind_lower_bound(far, g, 2, 0.0))
    assert blind_lower_bound(near, g, 2, 0.0) == pytest.approx(
        blind_lower_bound(team, g, 2, 0.0) - (math.sqrt(50) - 5) / 5)
    assert blind_lower_bound(team, Grid(2, 2, 10.0, frozenset({(0, 0), (1, 0), (0, 1), (1, 1)})),
                             0, 0.5) == 0.0


def test_blocked_cells_are_not_work_and_the_nearest_free_cell_is_the_first():
    # a 3 x 1 strip with its first cell blocked: two cells, detect 5 s each, transit 1 s (5 m at
    # 5 m/s); from (0, 5) the first free centroid is 15 m away, a first transit of 2 s that the
    # bound does not credit (a robot need not cover any cell), from (10, 5) 5 m: no transit
    g = Grid(3, 1, 10.0, frozenset({(0, 0)}))
    assert blind_lower_bound([robot(1, 5, 1.0, 1.0, (0.0, 5.0))], g, 0, 0.0) == pytest.approx(12)
    assert blind_lower_bound([robot(1, 5, 1.0, 1.0, (10.0, 5.0))], g, 0, 0.0) == pytest.approx(11)


# --- every policy of tiny cases ---------------------------------------------------------------

Robot = tuple[tuple[float, float], float, float, float]  # start, v_max, v_det, v_int


def best_policy(grid: Grid, robots: list[Robot], k: int, clairvoyant: bool = False) -> float:
    """The least expected coverage time over every policy, at jitter 0, averaged over every
    layout of ``k`` target cells. A robot that is free picks an uncovered cell nobody is on, or
    waits for the next event; a cell's content is learnt when a robot's in-cell part on it
    starts (``clairvoyant``: the layout is known from the start)."""
    cells = [grid.centroid(c) for c in grid.cells()]
    n, half = len(cells), grid.cell / 2
    layouts = [frozenset(c) for c in itertools.combinations(range(n), k)]

    @cache
    def decide(t: float, state: tuple, covered: frozenset, belief: frozenset) -> float:
        # state: per robot ("free", position) or ("busy", cell, in-cell start, end or None)
        free = [i for i, s in enumerate(state) if s[0] == "free"]
        busy = len(free) < len(state)
        taken = {s[1] for s in state if s[0] == "busy"}
        open_cells = [c for c in range(n) if c not in covered and c not in taken]
        if not (free and open_cells):
            return advance(state, covered, belief)
        best = math.inf
        for pick in itertools.product(*[[*open_cells, None]] * len(free)):
            chosen = [c for c in pick if c is not None]
            if len(set(chosen)) < len(chosen) or not (chosen or busy):
                continue
            new = list(state)
            for i, c in zip(free, pick, strict=True):
                if c is not None:
                    d = math.dist(state[i][1], cells[c])
                    new[i] = ("busy", c, t + max(0.0, d - half) / robots[i][1], None)
            best = min(best, advance(tuple(new), covered, belief))
        return best

    def advance(state: tuple, covered: frozenset, belief: frozenset) -> float:
        at, ends, i = min((s[2], 0, i) if s[3] is None else (s[3], 1, i)
                          for i, s in enumerate(state) if s[0] == "busy")
        _, c, start, _ = state[i]
        new = list(state)
        if not ends:  # the in-cell part starts: its content is learnt
            total = 0.0
            for has in (True, False):
                left = frozenset(L for L in belief if (c in L) == has)
                if left:
                    new[i] = ("busy", c, start, start + half / robots[i][3 if has else 2])
                    total += len(left) / len(belief) * decide(at, tuple(new), covered, left)
            return total
        new[i] = ("free", cells[c])
        now = covered | {c}
        return at if len(now) == n else decide(at, tuple(new), now, belief)

    start = tuple(("free", r[0]) for r in robots)
    beliefs = [frozenset([L]) for L in layouts] if clairvoyant else [frozenset(layouts)]
    return sum(decide(0.0, start, frozenset(), b) for b in beliefs) / len(beliefs)


def bounds(grid: Grid, robots: list[Robot], k: int) -> tuple[float, float]:
    team = [robot(i + 1, r[1], r[2], r[3], r[0]) for i, r in enumerate(robots)]
    return (fluid_lower_bound(team, grid.cell, grid.n_cells - k, k, 0.0),
            blind_lower_bound(team, grid, k, 0.0))


SPECIALISTS = [((0.0, 0.0), 5.0, 1.0, 0.05), ((0.0, 0.0), 5.0, 0.2, 1.0)]
TINY = [
    (Grid(2, 2, 10.0), [((0.0, 0.0), 5.0, 0.6, 0.08)] * 2, 1),  # Table 1's robot 3, twice
    (Grid(2, 2, 10.0), SPECIALISTS, 2),
    (Grid(2, 2, 10.0), [SPECIALISTS[0], ((20.0, 20.0), 5.0, 0.2, 1.0)], 2),  # apart
    (Grid(2, 2, 10.0), [((0.0, 0.0), 1.0, 1.0, 0.1), ((0.0, 0.0), 2.0, 0.5, 0.5)], 1),
    (Grid(2, 2, 10.0), [((5.0, 5.0), 1.0, 1.0, 0.1), ((15.0, 15.0), 2.0, 0.5, 0.5)], 3),
    (Grid(3, 1, 10.0), SPECIALISTS, 1),
    (Grid(2, 2, 10.0, frozenset({(1, 1)})), SPECIALISTS, 1),  # a blocked cell
]


@pytest.mark.parametrize("grid,robots,k", TINY)
def test_no_policy_beats_the_bounds(grid, robots, k):
    fluid, blind = bounds(grid, robots, k)
    assert fluid <= best_policy(grid, robots, k, clairvoyant=True) + 1e-9
    assert blind <= best_policy(grid, robots, k) + 1e-9


def test_knowing_the_layout_beats_the_blind_bound_and_only_then():
    # the detect specialist and the interact specialist on 2 x 2 cells with two targets: knowing
    # where they are, each takes its kind; blind, they cannot, and the bound says by how much
    grid = Grid(2, 2, 10.0)
    fluid, blind = bounds(grid, SPECIALISTS, 2)
    clairvoyant = best_policy(grid, SPECIALISTS, 2, clairvoyant=True)
    blind_best = best_policy(grid, SPECIALISTS, 2)
    assert fluid == pytest.approx(10.0)
    assert (clairvoyant, blind, blind_best) == pytest.approx((13.44, 33.15, 48.16), abs=0.01)
    # with nothing to learn (no targets, or every cell one), knowing the layout is no help
    for k in (0, 4):
        assert bounds(grid, SPECIALISTS, k)[1] <= best_policy(grid, SPECIALISTS, k,
                                                              clairvoyant=True) + 1e-9


# --- the shipped arms over 100 seeds ------------------------------------------------------------

ARMS = [  # the arms nearest the bound (the bound study's table has every arm's ratio)
    ("paper_fig4_base.yaml", None, []),
    ("paper_fig4_base.yaml", "sweeping", []),
    ("beyond_hetero_base.yaml", None, ["algorithm.balance=predicted"]),
    ("maps_field.yaml", None, []),
]


@pytest.mark.slow
@pytest.mark.parametrize("scenario,algorithm,overrides", ARMS)
def test_no_shipped_arm_beats_the_blind_bound_over_100_seeds(scenario, algorithm, overrides):
    from mdcpp_sim.runner import run

    ratios = []
    for seed in range(100):
        r = run(str(ROOT / "scenarios" / scenario), seed=seed, algorithm=algorithm,
                overrides=overrides, keep_trace=False, say=lambda text: None).result
        assert r["completed"], (seed, r["reason"])
        assert r["blind_bound_s"] > r["fluid_bound_s"]
        ratios.append(r["ratio_to_blind_bound"])
    assert sum(ratios) / len(ratios) > 1.0
