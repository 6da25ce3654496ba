"""What the kernel takes of an agent's trace events (``docs/agents.md``, "What the kernel
checks").

An agent's trace event goes into ``trace.jsonl``, to the algorithm's reporter and to every
viewer, so the kernel checks it before anything reads it, whether the agent runs in this
process or sends it over the network: its kind is one its algorithm declares
(:attr:`~mdcpp_sim.api.algorithm.AlgorithmSpec.events`) or a standard one
(:data:`~mdcpp_sim.api.algorithm.STANDARD_EVENTS`); its fields are plain JSON (strings, finite
numbers, booleans, null, lists and maps with string keys) of bounded depth and size; and a
``partition`` names members of the team and free cells of the grid, a ``plan`` free cells and
a point. An event that fails is refused: the kernel drops it and counts it
(``kernel.rejected.malformed``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

from mdcpp_sim.api.algorithm import PARTITION, PLAN, STANDARD_EVENTS
from mdcpp_sim.api.grid import Grid

MAX_DEPTH = 8
"""How deeply an event's fields may nest (lists and maps)."""
MAX_STRING = 4096
"""The longest string an event may carry (characters)."""
MAX_INT = 2**63 - 1
"""The largest integer magnitude an event may carry (what msgpack carries)."""
BASE_ITEMS = 4096
ITEMS_PER_CELL = 8
"""An event may carry ``BASE_ITEMS + ITEMS_PER_CELL x`` (the grid's cells) values in all: a
partition of every cell takes 3 per cell."""


class Refused(ValueError):
    """An agent's trace event the kernel does not take (the text says why)."""


class EventCheck:
    """The check of one run's agent events: the algorithm's kinds, the grid, the team."""

    def __init__(self, kinds: Iterable[str], grid: Grid, team: Iterable[int]) -> None:
        self.kinds = frozenset(kinds) | frozenset(STANDARD_EVENTS)
        self.grid = grid
        self.team = frozenset(team)
        self.max_items = BASE_ITEMS + ITEMS_PER_CELL * grid.nx * grid.ny

    def check(self, kind: object, fields: object) -> None:
        """Raise :class:`Refused` unless ``kind`` and ``fields`` make an event the kernel
        takes."""
        if not isinstance(kind, str) or kind not in self.kinds:
            raise Refused(f"kind {str(kind)[:40]!r} is not one its algorithm declares")
        self.check_fields(kind, fields)

    def check_fields(self, kind: str, fields: object) -> None:
        """Raise :class:`Refused` unless ``fields`` are what an event of ``kind`` may carry,
        whatever kinds the algorithm declares (a reader of a run whose algorithm is not
        installed knows none)."""
        if not isinstance(fields, Mapping):
            raise Refused("its fields are not a map")
        _plain(fields, 0, [self.max_items], "fields")
        if kind == PARTITION:
            self._partition(fields)
        elif kind == PLAN:
            self._plan(fields)

    def _partition(self, e: Mapping[str, Any]) -> None:
        members = e.get("members")
        if not (isinstance(members, list) and members and all(_int(m) for m in members)
                and len(set(members)) == len(members) and set(members) <= self.team):
            raise Refused("a partition's 'members' must be distinct robots of the team")
        ids = {str(m) for m in members}
        cells = e.get("cells", {})
        if not isinstance(cells, Mapping) or not set(cells) <= ids:
            raise Refused("a partition's 'cells' must map its members' ids to cells")
        for owned in cells.values():
            if not isinstance(owned, list) or not all(self._cell(c) for c in owned):
                raise Refused("a partition's 'cells' must be free cells of the grid")
        if "initial" in e and not isinstance(e["initial"], bool):
            raise Refused("a partition's 'initial' must be true or false")
        goals = e.get("goals", {})
        if not (isinstance(goals, Mapping) and set(goals) <= ids
                and all(self._cell(c) for c in goals.values())):
            raise Refused("a partition's 'goals' must map its members' ids to free cells")
        positions = e.get("positions", {})
        if not (isinstance(positions, Mapping) and set(positions) <= ids
                and all(_point(p) for p in positions.values())):
            raise Refused("a partition's 'positions' must map its members' ids to [x, y]")

    def _plan(self, e: Mapping[str, Any]) -> None:
        cells = e.get("cells")
        if not (isinstance(cells, list) and all(self._cell(c) for c in cells)):
            raise Refused("a plan's 'cells' must be free cells of the grid")
        if not _point(e.get("start")):
            raise Refused("a plan's 'start' must be [x, y]")

    def _cell(self, c: object) -> bool:
        return (isinstance(c, list) and len(c) == 2 and _int(c[0]) and _int(c[1])
                and self.grid.contains((c[0], c[1])) and self.grid.is_free((c[0], c[1])))


def _int(x: object) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _point(p: object) -> bool:
    return (isinstance(p, list) and len(p) == 2
            and all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                    for v in p))


def _plain(value: object, depth: int, budget: list[int], where: str) -> None:
    """Raise :class:`Refused` unless ``value`` is plain JSON within the limits (``budget``:
    the values still allowed, spent as they are met)."""
    budget[0] -= 1
    if budget[0] < 0:
        raise Refused("it carries too many values")
    if value is None or isinstance(value, bool):
        return
    if isinstance(value, int):
        if abs(value) > MAX_INT:
            raise Refused(f"{where}: an integer beyond 64 bits")
        return
    if isinstance(value, float):
        if not math.isfinite(value):
            raise Refused(f"{where}: {value} is not a finite number")
        return
    if isinstance(value, str):
        if len(value) > MAX_STRING:
            raise Refused(f"{where}: a string of over {MAX_STRING} characters")
        return
    if depth >= MAX_DEPTH and isinstance(value, list | tuple | Mapping):
        raise Refused(f"{where}: nested over {MAX_DEPTH} deep")
    if isinstance(value, list | tuple):
        for item in value:
            _plain(item, depth + 1, budget, where)
        return
    if isinstance(value, Mapping):
        for key, item in value.items():
            if not isinstance(key, str) or len(key) > MAX_STRING:
                raise Refused(f"{where}: a key that is not a string")
            _plain(item, depth + 1, budget, f"{where}.{key}" if depth == 0 else where)
        return
    raise Refused(f"{where}: a {type(value).__name__} is not plain JSON")
