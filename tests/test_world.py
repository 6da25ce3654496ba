"""The ownership ledger and coverage records (docs/model.md, "Ownership")."""

from __future__ import annotations

from mdcpp_sim.api.grid import Grid
from mdcpp_sim.kernel.world import OwnershipLedger, World

CELLS = [(0, 0), (1, 0), (2, 0)]


def test_hand_over_within_bound_is_fine():
    led = OwnershipLedger(CELLS, bound=2.0)
    led.declare(1, CELLS, 0.0, set())
    led.declare(1, CELLS[:2], 1.0, set())  # (2, 0) in flight from 1 ...
    led.declare(2, [(2, 0)], 2.9, set())  # ... to 2, 1.9 s later
    led.finish(10.0, set())
    assert led.violations == 0


def test_hand_over_past_bound_is_a_violation():
    led = OwnershipLedger(CELLS, bound=2.0)
    led.declare(1, CELLS, 0.0, set())
    led.declare(1, CELLS[:2], 1.0, set())
    led.declare(2, [(2, 0)], 3.5, set())
    assert led.violations == 1


def test_two_owners_too_long_and_unowned_at_end():
    led = OwnershipLedger(CELLS, bound=2.0)
    led.declare(1, CELLS, 0.0, set())
    led.declare(2, [(0, 0)], 1.0, set())  # now (0, 0) has two owners
    led.declare(1, CELLS[1:], 4.0, set())  # resolved after 3 s: one violation
    assert led.violations == 1
    led.declare(2, [], 5.0, set())  # (0, 0) unowned from t = 5 to the end
    led.finish(8.0, set())
    assert led.violations == 2


def test_initial_claims_at_time_zero_and_covering_an_unowned_cell():
    w = World(Grid(3, 1, 10.0), frozenset({(1, 0)}), handover_bound=1.0, trace=None)
    w.change_owned(1, CELLS[:2], [], 0.0)
    w.change_owned(2, CELLS[2:], [], 0.0)
    assert w.cover(1, (1, 0), 5.0) is True
    assert w.ledger.violations == 0
    w.cover(1, (2, 0), 6.0)  # robot 2's cell
    assert w.ledger.violations == 1
    w.cover(2, (2, 0), 7.0)  # covered twice
    assert w.double_covered == 1
    assert w.ledger.claims[2] == set()
