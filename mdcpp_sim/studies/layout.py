"""The shape of a study: its arms, its sweep, its baseline, and how a sweep value is written.

The study file (:mod:`.spec`) builds the :class:`Layout`; the plan, the statistics and the figures
read it. ``runs.csv`` keys each run by arm and :func:`sweep_label`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any


def sweep_label(value: Any) -> str:
    """The text of a sweep value in ``runs.csv`` (compact JSON; "" for no sweep value)."""
    if value is None:
        return ""
    return json.dumps(value, separators=(",", ":"), sort_keys=True)


def figure_name(study: str) -> str:
    """The file name of the study's figure: the study's name (``paper-fig4.png``)."""
    return f"{study}.png"


@dataclass(frozen=True)
class Layout:
    """The shape of a study, as the statistics and figures need it."""

    arms: tuple[str, ...]
    figures: tuple[str, ...] = ()  # the arms' algorithms' own columns of runs.csv
    swept: frozenset[str] = frozenset()  # arms crossed with the sweep
    sweep_key: str | None = None
    sweep_values: tuple[Any, ...] = ()
    sweep_axis: str | None = None  # axis label of the study's figure, with a sweep
    baseline: str | None = None

    def groups(self) -> list[tuple[str, str]]:
        """(arm, sweep label) of every group, in the study's order."""
        out = []
        for arm in self.arms:
            if arm in self.swept:
                out.extend((arm, sweep_label(v)) for v in self.sweep_values)
            else:
                out.append((arm, ""))
        return out

    def value_of(self, label: str) -> Any:
        """The sweep value whose label is ``label`` (None for "")."""
        for v in self.sweep_values:
            if sweep_label(v) == label:
                return v
        return None

    def baseline_of(self, arm: str, label: str) -> tuple[str, str] | None:
        """The baseline group an (arm, sweep label) group is compared with, if any."""
        b = self.baseline
        if b is None or b == arm:
            return None
        if b not in self.swept:
            return (b, "")
        return (b, label) if label else None
