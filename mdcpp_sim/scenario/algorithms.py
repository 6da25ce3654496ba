"""The algorithms a scenario may name, and where each one's agent class lives.

The one registry of algorithm names: the schema (``algorithm.name``, a study arm's
``algorithm``), the command line's ``--algorithm`` choices and the agent hosts
(:func:`mdcpp_sim.deploy.agent_host.agent_class`, which imports the class only when a host
starts) all read it. Adding an algorithm is one line here and its package under ``agents/``.
"""

from __future__ import annotations

from typing import Literal

AGENT_CLASSES: dict[str, str] = {
    "sweeping": "agents.sweeping:SweepingAgent",
    "mdcpp": "agents.mdcpp.agent:MdcppAgent",
}
"""Algorithm name -> ``"module:Class"`` of its agent."""

ALGORITHMS: tuple[str, ...] = tuple(AGENT_CLASSES)

AlgorithmName = Literal[ALGORITHMS]  # type: ignore[valid-type]
"""The type of a field that names an algorithm (its error lists the registered names)."""
