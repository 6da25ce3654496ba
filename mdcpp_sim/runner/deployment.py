"""Where a run's agents run and how its zenoh session is opened (``docs/agents.md``).

:class:`Deployment` is what ``mdcpp run --agents --listen --run --join-timeout --zenoh-config
--tls`` says; none of it is part of the run's meaning (``result.json`` is the same in every
deployment). :func:`deployed` applies it to a scenario's ``comm.zenoh``, :func:`check_zenoh`
checks that zenoh takes the configuration without opening a session, and :func:`team_factory`
makes the kernel's team: the agent hosts in this process, or agent processes it starts
(``spawn``) or waits for (``external``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from mdcpp_sim.errors import InputError
from mdcpp_sim.kernel.ros2_body import RealRobots
from mdcpp_sim.scenario import Scenario, ZenohConfig

Say = Callable[[str], None]
"""Where a run tells its user what it is doing (a line each: notes, warnings, waits)."""

AGENTS = ("inprocess", "spawn", "external")


@dataclass(frozen=True)
class Deployment:
    """Where the agents run, and the zenoh settings of this deployment (``docs/agents.md``);
    and which robots' bodies are ROS 2 robots (``docs/ros2.md``, "ROS 2 robots")."""

    agents: Literal["inprocess", "spawn", "external"] = "inprocess"
    listen: tuple[str, ...] = ()  # endpoints the kernel listens on (comm.zenoh.listen)
    run_id: str | None = None  # the run id that namespaces its keys (None: a fresh one)
    join_timeout_s: float = 60.0  # how long to wait for external agents to join
    zenoh_config: str | None = None  # a zenoh JSON5 file (comm.zenoh.config_file)
    tls: str | None = None  # secure LAN mode: a folder made by mdcpp certs (comm.zenoh.tls)
    insecure: bool = False  # agents in processes, in plain: the user's explicit choice
    real: RealRobots | None = None  # robots whose bodies are ROS 2 robots (--ros2-body)

    def __post_init__(self) -> None:
        if self.agents not in AGENTS:
            raise InputError(f"agents {self.agents!r}: give one of {', '.join(AGENTS)}")
        if self.insecure and self.tls:
            raise InputError("--insecure and --tls: give one (--tls runs the agents' links "
                             "over mutual TLS, --insecure in plain)")
        if self.insecure and self.agents == "inprocess":
            raise InputError("--insecure is for agents in processes of their own (--agents "
                             "spawn or external); in-process agents use no network")
        if self.agents == "external" and not self.tls and not self.insecure:
            raise InputError("--agents external needs --tls DIR (a folder made by mdcpp "
                             "certs: mutual TLS and access control per robot), or --insecure "
                             "to run the agents' links in plain, where anyone who reaches the "
                             "kernel can join or forge robots (docs/agents.md)")

    @property
    def throwaway_tls(self) -> bool:
        """Spawned agents with neither ``--tls`` nor ``--insecure``: the run makes its own CA
        and certificates, for this run only (:func:`mdcpp_sim.comm.certs.throwaway_certs`)."""
        return self.agents == "spawn" and not self.tls and not self.insecure


def deployed(sc: Scenario, d: Deployment) -> Scenario:
    """The scenario with the deployment's zenoh settings (not part of the run's meaning)."""
    z = sc.comm.zenoh
    update: dict = {}
    if d.listen:
        update["listen"] = list(d.listen)
    if d.zenoh_config:
        check_file("--zenoh-config", d.zenoh_config)
        update["config_file"] = d.zenoh_config
    if d.tls:
        update["tls"] = d.tls
    if not update:
        return sc
    return sc.model_copy(update={"comm": sc.comm.model_copy(
        update={"zenoh": z.model_copy(update=update)})})


def check_zenoh(z: ZenohConfig) -> None:
    """A zenoh configuration zenoh rejects is bad input, found before anything is written and
    without opening a session (``run`` and ``validate`` give the same message)."""
    from mdcpp_sim.comm.zenoh_session import make_config

    make_config(z)
    check_client(z)


def check_client(z: ZenohConfig) -> None:
    """A zenoh client with nothing to connect to cannot open (zenoh only says so then)."""
    if z.mode == "client" and not z.connect and not z.multicast_scouting:
        raise InputError("comm.zenoh.mode = 'client' needs a router to connect to: give "
                         "comm.zenoh.connect (--connect) or multicast_scouting: true")


def check_file(option: str, path: str) -> None:
    if not Path(path).is_file():
        raise InputError(f"{option} {path}: no such file")


def warn_if_insecure(d: Deployment, say: Say) -> None:
    """``--insecure``: say what it gives up."""
    if d.insecure:
        say("warning: --insecure: the agents' links are plain zenoh: a peer that reaches the "
            "kernel can join as a robot, or read and forge its messages "
            '(docs/agents.md, "What plain mode protects")')


def warn_if_exposed(z: ZenohConfig, say: Say) -> None:
    """Plain mode listening beyond loopback: anyone on the network can read and forge the run's
    messages; say so (secure LAN mode is ``--tls``)."""
    from mdcpp_sim.comm.security import exposed_endpoints

    exposed = exposed_endpoints(z.listen if z.mode == "peer" else z.connect)
    if z.tls is None and exposed:
        say(f"warning: listening on {', '.join(exposed)} without --tls: anyone who can reach "
            f"it can read this run's messages and join or forge robots; use secure LAN mode "
            f"(mdcpp certs, then --tls; docs/agents.md)")


def team_factory(d: Deployment, sc: Scenario, scenario_file: Callable[[], str], out: Path,
                 say: Say):  # noqa: ANN201 (a TeamFactory: deploy.local_team)
    """Where the agents run, as a factory for :class:`~mdcpp_sim.kernel.simulation.Simulation`.

    ``scenario_file`` gives a file of the scenario for spawned agents (they read its
    ``comm.zenoh``); ``out`` takes their logs."""
    from mdcpp_sim.deploy.local_team import local_team
    from mdcpp_sim.deploy.remote_team import RemoteTeam, spawn_agents

    if d.agents == "inprocess":
        return local_team
    ids = sorted(r.id for r in sc.robots.team)

    def remote(sim):  # noqa: ANN001, ANN202
        endpoints = sim.bus.endpoints()
        procs = []
        if d.agents == "spawn":
            procs = spawn_agents(scenario_file(), ids, endpoints, sim.run_id, out,
                                 d.zenoh_config, sc.comm.zenoh.tls)  # None: --insecure
            hint = f"see the agents' logs in {out}"
        else:
            tls = (f" --tls DIR (DIR holds ca.pem, robot-K.pem and robot-K.key from "
                   f"{sc.comm.zenoh.tls})" if sc.comm.zenoh.tls else " --insecure")
            hint = (f"start each with: mdcpp agent --scenario {scenario_file()} --id K "
                    f"--connect {endpoints[0]} --run {sim.run_id}{tls}")
            say(f"run {sim.run_id} waiting for agents {', '.join(map(str, ids))} on "
                f"{', '.join(endpoints)}; {hint}")
        return RemoteTeam(sim.bus.session, sim.run_id, sc.to_dict(), ids,
                          join_timeout=d.join_timeout_s, hint=hint, processes=procs,
                          ending=lambda: sim.ending)

    return remote
