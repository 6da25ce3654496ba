"""MDCPP's options: the ``algorithm`` section of a scenario with ``name: mdcpp``.

Every option, its default, its bounds and what it means are written once, here: the scenario's
validation, ``mdcpp algorithms`` and the options table of ``docs/scenario.md`` all read this
model, and the robot reads its options from the validated instance
(:attr:`mdcpp_sim.api.robot.TaskInfo.params`). Combinations that make no sense are errors
naming both settings.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from mdcpp_sim.api.params import AlgorithmParams, FieldError, ScenarioFacts

INT_MAX = 2**63 - 1
"""The largest whole number of an option (a signed 64-bit integer, as every record can hold)."""

BACKOFF_MIN_S = 0.1
"""The smallest ``backoff_max_s`` (0.1 s): robots with nothing to do retry a round at most this
often, so a shorter one floods a run with retries (paper_fig3 at 0.01 s ran for minutes instead
of 2 s, at 1e-300 for ever)."""

PosFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Count = Annotated[int, Field(ge=0, le=INT_MAX)]

_CHOSEN = "mdcpp.auto"
"""The validation context's key under which :meth:`MdcppParams.resolve` says why it chose what
it chose for each option left to ``auto`` (for the errors of options that choice leaves idle)."""


class MdcppParams(AlgorithmParams):
    """MDCPP's options (``docs/protocol.md``, ``docs/algorithms.md``)."""

    name: Literal["mdcpp"]
    n0: Annotated[int, Field(ge=1, le=INT_MAX)] = Field(
        2, description="re-partition when fewer uncovered cells remain")
    control: Literal["event", "periodic"] = Field(
        "event", description="when a robot acts: at every event (a leg ends, a message "
        "arrives, a timer is due), or only at the ticks of a controller running at control_hz "
        "(docs/protocol.md, \"Control rate\")")
    control_hz: PosFloat | None = Field(
        None, validate_default=True, description="control: periodic: the controller's rate "
        "(10 unless given); an error with control: event")
    tour: Literal["nearest_neighbour", "two_opt"] = Field(
        "nearest_neighbour", description="the path planner over a robot's cells")
    reserve: Count = Field(
        1, description="path cells a robot keeps out of a round besides its current leg's (0 "
        "is the paper's rule, faster with a very slow robot, but it leaves cells in hand-over "
        "beyond the bound more often: docs/protocol.md, \"What a round may not move\")")
    give_up_s: PosFloat = Field(
        120.0, description="how long a round's leader keeps repeating its verdict to members "
        "that have not confirmed it, and how long a prepared member waits for it, before each "
        "goes looking for the other (docs/protocol.md, \"A late outcome\")")
    prepare_tries: Count = Field(
        6, description="how many times a round's leader repeats prepare to members not yet "
        "ready before it aborts the round")
    backoff_max_s: Annotated[float, Field(ge=BACKOFF_MIN_S, allow_inf_nan=False)] = Field(
        10.0, description="the longest randomised wait before retrying a round (idle robots "
        "retry about this often, so a shorter wait floods the run with retries)")
    idle: Literal["auto", "wait", "seek", "rendezvous"] = Field(
        "auto", description="what a robot with no cells and nobody in reach does: wait where "
        "it is (the paper's model), move towards the other robots' goals, or go to meet the "
        "teammate with the most work left where it expects it on its tour (robots then send "
        "alive beacons, with gossip; docs/protocol.md, \"Idle robots\"); auto: rendezvous "
        "when comm.range is limited, else wait (docs/protocol.md, \"Defaults that differ "
        "from the paper\")")
    seek_hop_m: PosFloat = Field(
        20.0, description="how far one move goes before the robot asks again, with idle: seek "
        "or rendezvous and when looking for a late outcome")
    rho_scale: NonNegFloat = Field(
        1.0, description="the weights of Lloyd's power diagram for the initial goals, rho_k = "
        "rho_scale x alpha_k (docs/algorithms.md)")
    max_hops: int | Literal["unlimited"] = Field(
        "unlimited", description="how many hops a round's discover travels from its trigger; "
        "robots relay round messages for each other, so a round spans the free robots of the "
        "trigger's component of the communication graph (docs/protocol.md, \"Multi-hop "
        "rounds\"); 1 is the one-hop protocol (no relaying)")
    relaying: Literal["pruned", "flood"] = Field(
        "pruned", description="with max_hops > 1, which free robots pass a discover on: "
        "pruned, only a robot that heard a teammate within neighbour_memory_s that the copy "
        "does not say was reached (so robots that all hear each other relay little); flood, "
        "every one, once (docs/protocol.md, \"Relaying that prunes\")")
    neighbour_memory_s: PosFloat = Field(
        60.0, description="relaying: pruned: how long a teammate whose broadcast a robot heard "
        "counts as in reach, both for its own relay decision and for the reached list its copy "
        "carries")
    dense_neighbours: Annotated[int, Field(ge=1, le=INT_MAX)] = Field(
        8, description="relaying: pruned: a robot that heard fewer teammates than this within "
        "neighbour_memory_s passes every discover on and routes along the discovery tree, as "
        "with flood (among few robots a flood costs little, and little traffic tells little)")
    protocol: Literal["pooled", "pairwise"] = Field(
        "pooled", description="how a round re-partitions: pooled (the smallest id of the "
        "round's members pools their cells, deals them and swaps every pair to a fixpoint) or "
        "pairwise (Algorithm 2 as the paper lists it: exchanges of two neighbours, the smaller "
        "id computing the pair's swap; max_hops does not apply)")
    failures: Literal["auto", "ignore", "reclaim"] = Field(
        "auto", description="a teammate that falls silent keeps its cells (ignore, the "
        "paper's model: a failure that leaves cells stops the run incomplete), or robots beacon "
        "alive, presume a silent teammate dead on evidence that they should hear it, and take "
        "its cells over in a round (reclaim; docs/protocol.md, \"Failures\"); auto: reclaim "
        "when a robot of the scenario fails (events; a pause that ends is no failure), else "
        "ignore")
    heartbeat_s: PosFloat = Field(
        10.0, description="with beacons (failures: reclaim, idle: rendezvous): how often a "
        "robot broadcasts its alive (also at once after every change of its cells)")
    presume_s: PosFloat = Field(
        60.0, description="failures: reclaim: how long a teammate that should be heard must be "
        "silent before it is presumed dead; at least two heartbeats")
    unreported_cells: int | Literal["unlimited"] = Field(
        1, description="failures: reclaim: how many cells a robot may cover that no teammate "
        "is known to have heard of before it stops and goes to be heard; unlimited: it covers "
        "on out of everybody's range (faster), and the cells it covered then are covered again "
        "if it fails")
    balance: Literal["count", "predicted"] = Field(
        "count", description="beyond the paper: a round's capacities in proportion to alpha "
        "(count, the paper's), or so that the members' predicted finish times come out as "
        "equal as whole cells allow (predicted; docs/algorithms.md, \"Balance by predicted "
        "finish time\"); predicted needs protocol: pooled")
    balance_margin: NonNegFloat = Field(
        2.0, description="balance: predicted: how many standard deviations of a member's "
        "finish time a round plans for (the spread of its cells' times, a target cell or not), "
        "so that the last cells go to members whose time is sure rather than to a slow "
        "interactor that may meet targets; 0 balances the expected finish times "
        "(docs/algorithms.md, \"Balance by predicted finish time\")")
    trigger: Literal["starve", "predicted"] = Field(
        "starve", description="beyond the paper: rounds start when a robot is short of cells "
        "(starve, the paper's n0 rule), or also when it predicts it will be done "
        "trigger_gap_s before a neighbour (predicted; docs/protocol.md, \"Predicted finish "
        "times\"); predicted needs protocol: pooled")
    trigger_gap_s: PosFloat = Field(
        120.0, description="trigger: predicted: the gap between predicted finishes that starts "
        "a round")
    trigger_rearm_s: PosFloat = Field(
        60.0, description="trigger: predicted: after a gap fired, fire again only once every "
        "gap heard has fallen below this (below trigger_gap_s)")
    trigger_interval_s: PosFloat = Field(
        120.0, description="trigger: predicted: the least time between two rounds a robot "
        "starts on a gap")
    eta_s: PosFloat = Field(
        30.0, description="trigger: predicted: how often a robot broadcasts its predicted "
        "finish (eta)")

    def resolve(self, facts: ScenarioFacts) -> MdcppParams:
        """These options with ``failures`` and ``idle`` left to ``auto`` chosen for the
        scenario (docs/protocol.md, "Defaults that differ from the paper"): ``reclaim`` when a
        robot fails (a pause that ends does not count: the robot comes back to its cells),
        else ``ignore``; ``rendezvous`` under a limited ``comm.range``, else ``wait``.
        Validated again, so that an option the choice leaves idle is refused, saying what auto
        chose and why."""
        chosen: dict[str, str] = {}
        why: dict[str, str] = {}
        if self.failures == "auto":
            chosen["failures"] = "reclaim" if facts.robot_fails else "ignore"
            why["failures"] = ("a robot fails in events" if facts.robot_fails
                               else "no robot fails in events")
        if self.idle == "auto":
            limited = math.isfinite(facts.comm_range_m)
            chosen["idle"] = "rendezvous" if limited else "wait"
            why["idle"] = ("comm.range is limited" if limited else "comm.range is unlimited")
        if not chosen:
            return self
        return type(self).model_validate({**self.model_dump(), **chosen},
                                         context={_CHOSEN: why})

    @model_validator(mode="after")
    def _options_that_apply(self, info: ValidationInfo) -> MdcppParams:
        """An option set away from its default where nothing reads it is an error naming the
        setting that makes it idle, not a silent no-op. Before :meth:`resolve`, an ``auto``
        may still choose the setting that reads it; after, the error says what auto chose."""
        chosen = (info.context or {}).get(_CHOSEN, {})

        def may_be(name: str, value: str) -> bool:
            return getattr(self, name) in (value, "auto")

        beacons = may_be("failures", "reclaim") or may_be("idle", "rendezvous")
        idle_unless = (
            ("max_hops", self.protocol == "pooled", (), "algorithm.protocol: pooled (a "
             "pairwise exchange is between two neighbours)"),
            ("relaying", self.protocol == "pooled" and self.max_hops != 1, (),
             "algorithm.max_hops > 1 and protocol: pooled (relays)"),
            *((name, self.protocol == "pooled" and self.max_hops != 1
               and self.relaying == "pruned", (),
               "algorithm.relaying: pruned, max_hops > 1 and protocol: pooled")
              for name in ("neighbour_memory_s", "dense_neighbours")),
            ("heartbeat_s", beacons, ("failures", "idle"),
             "beacons: algorithm.failures: reclaim or idle: rendezvous"),
            ("presume_s", may_be("failures", "reclaim"), ("failures",),
             "algorithm.failures: reclaim"),
            ("unreported_cells", may_be("failures", "reclaim"), ("failures",),
             "algorithm.failures: reclaim"),
            *((name, self.trigger == "predicted", (), "algorithm.trigger: predicted")
              for name in ("trigger_gap_s", "trigger_rearm_s", "trigger_interval_s", "eta_s")),
            ("balance_margin", self.balance == "predicted", (), "algorithm.balance: predicted"),
        )
        for name, applies, settings, needs in idle_unless:
            value = getattr(self, name)
            if not applies and value != type(self).model_fields[name].default:
                shown = f"{value:g}" if isinstance(value, float) else repr(value)
                auto = "; ".join(f"{o} left to auto is {getattr(self, o)}, as {chosen[o]}"
                                 for o in settings if o in chosen)
                raise FieldError(f"algorithm.{name}", f"{shown} is only used with {needs}"
                                 f"{f' ({auto})' if auto else ''}; set that too, or drop "
                                 f"{name}")
        return self

    @model_validator(mode="after")
    def _presume_after_heartbeats(self) -> MdcppParams:
        if self.presume_s < 2 * self.heartbeat_s:
            raise FieldError("algorithm.presume_s",
                             f"{self.presume_s:g} s is shorter than two heartbeats "
                             f"(algorithm.heartbeat_s = {self.heartbeat_s:g} s): one lost "
                             f"beacon would be taken for a failure")
        return self

    @model_validator(mode="after")
    def _predicted_knobs(self) -> MdcppParams:
        for name in ("balance", "trigger"):
            if getattr(self, name) == "predicted" and self.protocol == "pairwise":
                raise FieldError(f"algorithm.{name}",
                                 "'predicted' needs pooled rounds (algorithm.protocol: pooled):"
                                 " a pairwise exchange keeps a settled pair's cells as they are")
        if self.trigger_rearm_s >= self.trigger_gap_s:
            raise FieldError("algorithm.trigger_rearm_s",
                             f"{self.trigger_rearm_s:g} s must be below algorithm.trigger_gap_s "
                             f"({self.trigger_gap_s:g} s): the hysteresis re-arms below the gap")
        return self

    @field_validator("max_hops", "unreported_cells", mode="before")
    @classmethod
    def _whole_or_unlimited(cls, v: Any, info: ValidationInfo) -> Any:
        what = {"max_hops": "hops", "unreported_cells": "cells"}[info.field_name]
        if v != "unlimited" and not (type(v) is int and 1 <= v <= INT_MAX):
            raise ValueError(f"must be a whole number of {what} >= 1 or 'unlimited' (got {v!r})")
        return v

    @field_validator("control_hz")
    @classmethod
    def _rate_of_periodic_control(cls, hz: float | None, info: ValidationInfo) -> float | None:
        """``control_hz`` is the rate of ``control: periodic`` (10 unless given) and means
        nothing to event-driven control, so setting it there is an error, not a silent no-op."""
        if "control" not in info.data:
            return hz  # ``control`` itself is invalid: that is the error to report
        if info.data["control"] == "periodic":
            return 10.0 if hz is None else hz
        if hz is not None:
            raise ValueError("only used with algorithm.control: periodic (the default, event, "
                             "decides at every event); set control: periodic or drop control_hz")
        return None
