"""The plan of a study: every run, trial by trial, with common random numbers.

Trial k's run seed depends on the study seed and k only, never on the arm, so every arm of
trial k draws the same target cells and the same jitter factors (the kernel derives both from
named streams of the run seed). Each trial runs every arm at each of its sweep values.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mdcpp_sim.studies.layout import sweep_label
from mdcpp_sim.studies.spec import Study, arm_values, study_scenario


@dataclass(frozen=True)
class RunTask:
    """One run to do: its key in ``runs.csv`` and the scenario data to run (seed included)."""

    arm: str
    sweep_value: str  # sweep_label of the value, "" for a run outside the sweep
    trial: int
    seed: int
    algorithm: str
    scenario: dict[str, Any]

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.arm, self.sweep_value, self.trial)


def trial_seed(study_seed: int, trial: int) -> int:
    """Trial ``trial``'s run seed: a 32-bit hash of (study seed, trial), the same in every arm."""
    return int(np.random.SeedSequence([study_seed, trial]).generate_state(1)[0])


def make_plan(study: Study, trials: int) -> list[RunTask]:
    """Every run of the study, trial by trial (so an interrupted study has whole trials first)."""
    spec = study.spec
    scen = {(a.label, sweep_label(v)): study_scenario(study, a, v, seed=0)
            for a in spec.arms for v in arm_values(spec, a)}
    plan = []
    for k in range(trials):
        seed = trial_seed(spec.seed, k)
        for arm in spec.arms:
            for v in arm_values(spec, arm):
                data = {**scen[(arm.label, sweep_label(v))], "seed": seed}
                plan.append(RunTask(arm.label, sweep_label(v), k, seed, arm.algorithm, data))
    return plan
