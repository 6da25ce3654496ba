"""What the bus tests share: the production bus, the agent hosts' own radios, a minimal kernel.

The bus is built as :class:`~mdcpp_sim.kernel.simulation.Simulation` builds it (every robot an
agent host, ``on_due`` from the kernel). Each robot's radio is a real
:class:`~mdcpp_sim.deploy.agent_host.HostRadio`: it publishes envelopes on its radio keys from a
zenoh session (the kernel's, or a second session connected to it, as a host in another process
would) and takes the router's copies from its inbox key. The loop is the kernel's
(``docs/architecture.md``): after each step every host reports how many envelopes it has sent
(:meth:`Bus.expect_sent`), the bus settles before the clock advances, and the copies the bus
says are due are handed to their host at once. Test processes share one SimPy environment,
which stands for the hosts' clocks (the kernel keeps them in step with its own).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import Any

import simpy
import zenoh

from mdcpp_sim.api.grid import Point
from mdcpp_sim.api.random_streams import RandomStreams
from mdcpp_sim.api.robot import Message
from mdcpp_sim.comm.bus import Bus
from mdcpp_sim.comm.keys import new_run_id
from mdcpp_sim.comm.zenoh_session import open_session
from mdcpp_sim.deploy.agent_host import HostRadio
from mdcpp_sim.deploy.local_team import TeamFactory, local_team
from mdcpp_sim.deploy.records import Deliver, Input
from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.scenario import CommConfig, ZenohConfig

Positions = Mapping[int, Point] | Callable[[int], Point]


class Kernel:
    """The production bus, one :class:`HostRadio` per robot, and the kernel's loop."""

    def __init__(self, comm: dict[str, Any] | None, positions: Positions | None,
                 ids: Sequence[int], seed: int, away: Sequence[int] = (),
                 hand_over: bool = False) -> None:
        self.env = simpy.Environment()
        if positions is None:
            positions = {r: (0.0, 0.0) for r in ids}
        pos = positions if callable(positions) else positions.__getitem__
        self.bus = Bus(self.env, CommConfig.model_validate(comm or {}), RandomStreams(seed),
                       new_run_id(), pos, list(ids), self._on_due)
        self.log: list[tuple[float, int, int, int]] = []  # (t, src, dst, seq) per due copy
        self.away: zenoh.Session | None = None
        self.radios: dict[int, HostRadio] = {}
        self.away_ids = tuple(away)
        try:
            if away:  # hosts on a second session: their traffic really crosses the network
                endpoint = next(e for e in self.bus.endpoints() if e.startswith("tcp/127.0.0.1:"))
                self.away = open_session(ZenohConfig(connect=[endpoint]))
            for r in ids:
                session = self.away if r in away else self.bus.session
                assert session is not None
                # hand_over: radios in the kernel's process take what the bus decoded, as a
                # LocalTeam's hosts do
                self.radios[r] = HostRadio(
                    self.env, session, self.bus.keys, r, ids,
                    decoded=self.bus.hand_over(r) if hand_over and r not in away else None)
            if self.away is not None:
                self.wait_until_connected()
        except BaseException:
            self.close()
            raise

    def radio(self, robot_id: int) -> HostRadio:
        return self.radios[robot_id]

    def _on_due(self, robot_id: int, copies: list[tuple[int, int]]) -> None:
        self.log.extend((self.env.now, src, robot_id, seq) for src, seq in copies)
        self.radios[robot_id].deliver_due([list(c) for c in copies])  # what step() does

    def report_sent(self) -> None:
        """What every host's step report tells the kernel: how many envelopes it has sent."""
        for r, radio in self.radios.items():
            self.bus.expect_sent(r, radio.sent)

    def run(self, until: float = math.inf) -> None:
        """Step ``env`` like the kernel does, settling the bus before the clock advances."""
        env, bus = self.env, self.bus
        while True:
            self.report_sent()
            if env.peek() > env.now:
                bus.settle()
            nxt = env.peek()
            if nxt == math.inf or nxt > until:
                return
            env.step()

    def wait_until_connected(self, timeout: float = 10.0) -> None:
        """Until the second session sees the kernel's radio subscriber and the kernel sees the
        second session's inbox subscribers (else early puts would go nowhere)."""
        assert self.away is not None
        probes = [self.away.declare_publisher(self.bus.keys.radio(0, None))] + [
            self.bus.session.declare_publisher(self.bus.keys.inbox(r))
            for r in self.away_ids]
        wait_matching(probes, timeout, "the two sessions never saw each other")

    def close(self) -> None:
        for radio in self.radios.values():
            radio.close()
        if self.away is not None:
            self.away.close()
        self.bus.close()


def wait_matching(publishers: list[zenoh.Publisher], timeout: float, failure: str) -> None:
    """Until every publisher has a matching subscriber (zenoh's own event), then undeclare."""
    deadline = time.monotonic() + timeout
    while not all(p.matching_status.matching for p in publishers):
        assert time.monotonic() < deadline, failure
        time.sleep(0.002)
    for p in publishers:
        p.undeclare()


def logging_team(log: list[tuple[float, int, int, int]],
                 factory: TeamFactory = local_team) -> TeamFactory:
    """``factory``'s team, recording every copy the kernel hands to a host (its ``deliver``
    inputs) as ``(t, src, dst, seq)``: a run's delivery log, seen through the Team interface."""

    def make(sim: Simulation) -> Any:
        team = factory(sim)
        step = team.step

        def logged_step(due: Mapping[int, tuple[float, list[Input]]]) -> Any:
            for dst, (t, inputs) in sorted(due.items()):
                for item in inputs:
                    if isinstance(item, Deliver):
                        log.extend((t, src, dst, seq) for src, seq in item.copies)
            return step(due)

        team.step = logged_step  # type: ignore[method-assign]
        return team

    return make


@contextmanager
def open_kernel(
    comm: dict[str, Any] | None = None,
    positions: Positions | None = None,
    ids: Sequence[int] = (1, 2, 3),
    seed: int = 1,
    **kw: Any,
) -> Iterator[Kernel]:
    """A fresh :class:`Kernel` on its own loopback zenoh session, closed after."""
    kernel = Kernel(comm, positions, ids, seed, **kw)
    try:
        yield kernel
    finally:
        kernel.close()


def collector(kernel: Kernel, robot_id: int, log: list[tuple[float, int, Message]]):
    """A SimPy process that records every message robot ``robot_id`` receives."""
    radio, env = kernel.radio(robot_id), kernel.env
    while True:
        msg = yield radio.receive()
        log.append((env.now, robot_id, msg))
