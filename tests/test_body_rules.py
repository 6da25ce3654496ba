"""The rules of ``cover`` and ``move_to`` (one leg at a time, inside the grid / E0): the agent's
host and the kernel's body apply the same check with the same messages, and the kernel keeps
checking, because the commands of a host in another process are not trusted."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import simpy
from conftest import scenario_dict

from mdcpp_sim.api.grid import Grid
from mdcpp_sim.api.robot import RobotSpec
from mdcpp_sim.deploy.agent_host import HostBody
from mdcpp_sim.deploy.local_team import local_team
from mdcpp_sim.deploy.records import Cover
from mdcpp_sim.kernel.body import KernelBody
from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.kernel.world import World
from mdcpp_sim.scenario import validate_scenario

GRID = Grid(4, 3, 10.0)  # E0 = [0, 40] x [0, 30]
SPEC = RobotSpec(id=7, alpha=1.0, v_max=2.0, v_det=1.0, v_int=0.5)


def kernel_body() -> tuple[KernelBody, simpy.Environment]:
    env = simpy.Environment()
    world = World(GRID, frozenset(), handover_bound=1.0, trace=None)
    rng = np.random.default_rng(0)
    return KernelBody(env, SPEC, world, (0.0, 0.0), 0.0, rng, rng, rng), env


def host_body() -> tuple[HostBody, simpy.Environment]:
    host = SimpleNamespace(env=simpy.Environment(), commands=[])
    return HostBody(host, SPEC, GRID, (0.0, 0.0)), host.env  # type: ignore[arg-type]


@pytest.mark.parametrize("make", [kernel_body, host_body], ids=["kernel", "host"])
def test_both_sides_refuse_the_same_commands_with_the_same_messages(make):
    body, env = make()
    with pytest.raises(ValueError, match=r"^robot 7: cell \(4, 0\) is outside the grid$"):
        body.cover((4, 0))
    with pytest.raises(ValueError, match=r"^robot 7: cell \(0, -1\) is outside the grid$"):
        body.cover((0, -1))
    with pytest.raises(ValueError, match=r"^robot 7: point \(40.5, 0.0\) is outside E0$"):
        body.move_to((40.5, 0.0))
    with pytest.raises(ValueError, match=r"^robot 7: point \(0.0, -0.1\) is outside E0$"):
        body.move_to((0.0, -0.1))
    body.move_to((40.0, 30.0))  # the boundary is in E0
    env.run(until=1.0)  # the move is under way (50 m at 2 m/s)
    with pytest.raises(RuntimeError, match=r"^robot 7: cover\(\(0, 0\)\) while a leg is in "
                                           r"progress$"):
        body.cover((0, 0))
    with pytest.raises(RuntimeError, match=r"^robot 7: move_to\(\(1.0, 1.0\)\) while a leg is "
                                           r"in progress$"):
        body.move_to((1.0, 1.0))


class LyingTeam:
    """Local hosts, but robot 1's first report also asks for a cell outside the grid (as a host
    in another process could)."""

    def __init__(self, sim: Simulation) -> None:
        self.inner = local_team(sim)
        self.lied = False

    def step(self, due):  # noqa: ANN001, ANN201
        reports = self.inner.step(due)
        if 1 in reports and not self.lied:
            reports[1].commands = [*reports[1].commands, Cover((99, 0))]
            self.lied = True
        return reports

    def failures(self) -> list:
        return []

    def rejected(self) -> dict[str, int]:
        return self.inner.rejected()

    def close(self) -> None:
        self.inner.close()


def test_the_kernel_checks_a_hosts_commands_again():
    """The command is refused and counted; the run goes on as without it."""
    sc = validate_scenario(scenario_dict())
    with Simulation(sc) as sim:
        plain = sim.run().result
    with Simulation(sc, team=LyingTeam) as sim:
        lied = sim.run().result
    assert sim.refusals == ["robot 1: its cover command at t=0: robot 1: cover((99, 0)) while a "
                            "leg is in progress"]
    assert lied["kernel"]["rejected"]["malformed"] == 1
    lied["kernel"]["rejected"]["malformed"] = 0
    assert lied == plain
