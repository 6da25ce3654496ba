"""MDCPP's knobs, read once from the task's ``algorithm`` parameters (``docs/scenario.md``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Settings:
    """What ``algorithm.*`` sets for an MDCPP robot; the defaults are the scenario schema's."""

    n0: int = 2  # start a round when fewer cells remain beyond the current leg's
    reserve: int = 1  # path cells kept out of a round besides the current leg's
    give_up_s: float = 120.0  # how long a leader repeats a verdict not yet confirmed
    prepare_tries: int = 6  # how often a leader repeats ``prepare`` before it aborts
    backoff_max_s: float = 10.0  # longest wait before retrying a round
    two_opt: bool = False  # ``tour: two_opt``: improve each path with 2-opt
    seek: bool = False  # ``idle: seek``: a robot with no cells moves towards other goals
    seek_hop_m: float = 20.0  # how far one seeking move goes
    rho_scale: float = 1.0  # Lloyd's power weights: rho_k = rho_scale * alpha_k
    control: str = "event"  # ``event`` or ``periodic``
    control_hz: float | None = None  # the rate of ``periodic`` control
    patience: int = 8  # timeouts a locked member waits for its offer before it leaves

    @classmethod
    def from_params(cls, p: dict[str, Any]) -> Settings:
        """The settings in a task's ``params`` (the resolved ``algorithm`` section)."""
        hz = p.get("control_hz")
        return cls(
            n0=int(p.get("n0", 2)),
            reserve=int(p.get("reserve", 1)),
            give_up_s=float(p.get("give_up_s", 120.0)),
            prepare_tries=int(p.get("prepare_tries", 6)),
            backoff_max_s=float(p.get("backoff_max_s", 10.0)),
            two_opt=p.get("tour", "nearest_neighbour") == "two_opt",
            seek=p.get("idle", "wait") == "seek",
            seek_hop_m=float(p.get("seek_hop_m", 20.0)),
            rho_scale=float(p.get("rho_scale", 1.0)),
            control=str(p.get("control", "event")),
            control_hz=None if hz is None else float(hz),
        )
