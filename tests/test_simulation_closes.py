"""A Simulation closes its zenoh session on every path: a run, a failed run, a failed
construction, and a simulation that is never run."""

from __future__ import annotations

import pytest
from conftest import scenario_dict

from mdcpp_sim.deploy.local_team import local_team
from mdcpp_sim.errors import RunError, TeamError
from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.scenario import validate_scenario


class Recorder:
    """A team factory that records the kernel's session, then builds the team ``make`` gives."""

    def __init__(self, make=local_team) -> None:  # noqa: ANN001
        self.make = make
        self.sessions: list = []

    def __call__(self, sim: Simulation):  # noqa: ANN204
        self.sessions.append(sim.bus.session)
        return self.make(sim)


class BrokenTeam:
    """Local agents whose stepping fails at once."""

    def __init__(self, sim: Simulation) -> None:
        self.inner = local_team(sim)

    def step(self, due):  # noqa: ANN001, ANN201
        raise RuntimeError("the team broke")

    def failures(self) -> list:
        return []

    def close(self) -> None:
        self.inner.close()


def no_team(sim: Simulation):  # noqa: ANN201
    raise TeamError("no agents today")


SC = validate_scenario(scenario_dict())


def test_a_run_in_a_with_block_closes_its_session():
    team = Recorder()
    with Simulation(SC, team=team) as sim:
        assert not team.sessions[0].is_closed()
        assert sim.run().result["completed"]
    assert team.sessions[0].is_closed()


def test_a_simulation_that_is_never_run_closes_its_session():
    team = Recorder()
    with Simulation(SC, team=team) as sim:
        assert len(sim.targets) == 2
    assert team.sessions[0].is_closed()


def test_a_failing_run_or_construction_closes_its_session():
    team = Recorder(BrokenTeam)
    with pytest.raises(RunError, match="RuntimeError: the team broke"):
        with Simulation(SC, team=team) as sim:
            sim.run()
    assert team.sessions[0].is_closed()
    sim.close()  # closing again is harmless
    team = Recorder(no_team)  # construction fails once the bus is open
    with pytest.raises(TeamError, match="no agents today"):
        with Simulation(SC, team=team):
            raise AssertionError("not reached")
    assert len(team.sessions) == 1 and team.sessions[0].is_closed()
