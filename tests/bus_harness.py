"""What the bus tests share: opening a bus on a real zenoh session, and a minimal kernel loop.

The loop is the one of ``docs/architecture.md``: settle before the clock advances, then step.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import Any

import simpy

from mdcpp_sim.api.grid import Point
from mdcpp_sim.api.random_streams import RandomStreams
from mdcpp_sim.api.robot import Message
from mdcpp_sim.comm.bus import Bus
from mdcpp_sim.comm.keys import new_run_id
from mdcpp_sim.scenario import CommConfig

Positions = Mapping[int, Point] | Callable[[int], Point]


@contextmanager
def open_bus(
    comm: dict[str, Any] | None = None,
    positions: Positions | None = None,
    ids: Sequence[int] = (1, 2, 3),
    seed: int = 1,
    **kw: Any,
) -> Iterator[tuple[simpy.Environment, Bus]]:
    """A fresh SimPy environment and a Bus on its own loopback zenoh session, closed after."""
    env = simpy.Environment()
    if positions is None:
        positions = {r: (0.0, 0.0) for r in ids}
    pos = positions if callable(positions) else positions.__getitem__
    bus = Bus(env, CommConfig.model_validate(comm or {}), RandomStreams(seed), new_run_id(),
              pos, list(ids), **kw)
    try:
        yield env, bus
    finally:
        bus.close()


def run_kernel(env: simpy.Environment, bus: Bus, until: float = math.inf) -> None:
    """Step ``env`` like the kernel does, settling the bus before the clock advances."""
    while True:
        if env.peek() > env.now:
            bus.settle()
        nxt = env.peek()
        if nxt == math.inf or nxt > until:
            return
        env.step()


def collector(env: simpy.Environment, bus: Bus, robot_id: int,
              log: list[tuple[float, int, Message]]):
    """A SimPy process that records every message robot ``robot_id`` receives."""
    radio = bus.radio(robot_id)
    while True:
        msg = yield radio.receive()
        log.append((env.now, robot_id, msg))
