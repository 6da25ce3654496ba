"""The study file: its schema, loading it, and the scenario of each of its runs.

A study file (``docs/studies.md``) names a base scenario, arms (a label, an algorithm and
``--set``-style overrides), a trial count, a study seed and optionally a sweep (one override key
over a list of values, crossed with the arms that do not opt out). Problems are
:class:`~mdcpp_sim.errors.ScenarioError` naming the file and the field path, as for scenarios.
"""

from __future__ import annotations

import contextlib
import copy
import difflib
import hashlib
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

from pydantic import Field, field_validator, model_validator

from mdcpp_sim.errors import ScenarioError
from mdcpp_sim.scenario import (
    AlgorithmUnavailable,
    FieldError,
    StrictModel,
    algorithm_spec,
    apply_overrides,
    read_yaml,
    validate,
    validate_scenario,
)
from mdcpp_sim.scenario.budget import DEFAULT_BUDGET, Budget
from mdcpp_sim.scenario.loading import refuse_other_kind
from mdcpp_sim.scenario.overrides import (
    blame_overrides,
    parse_override,
    switch_algorithm,
    within,
)
from mdcpp_sim.scenario.validation import fmt_path
from mdcpp_sim.studies.layout import Layout, sweep_label

NAME = re.compile(r"^[A-Za-z0-9_.\-]{1,80}$")
"""What a study's name may be: it names files and folders."""


class ArmSpec(StrictModel):
    """One arm: a label, the robots' algorithm and overrides of the base scenario."""

    label: Annotated[str, Field(min_length=1, max_length=80)]
    algorithm: str  # an installed algorithm: the base's section if it names it, else defaults
    overrides: list[str] = Field(default_factory=list, alias="set")
    sweep: bool = True  # false: run once per trial, outside the sweep (e.g. a baseline floor)

    @field_validator("algorithm")
    @classmethod
    def _installed(cls, name: str) -> str:
        try:
            algorithm_spec(name)
        except AlgorithmUnavailable as e:
            raise ValueError(str(e)) from None
        return name


class SweepSpec(StrictModel):
    """One override key over a list of values, crossed with the swept arms."""

    key: Annotated[str, Field(min_length=1)]
    values: Annotated[list[Any], Field(min_length=1)]
    label: str | None = None  # axis label of the study's figure (default: the key)

    @model_validator(mode="after")
    def _distinct(self) -> SweepSpec:
        labels = [sweep_label(v) for v in self.values]
        for k, lab in enumerate(labels):
            if lab in labels[:k]:
                raise FieldError(f"sweep.values[{k}]", f"{lab} is listed twice")
        return self


class StudySpec(StrictModel):
    """A study file, validated."""

    name: Annotated[str, Field(min_length=1)]
    base: Annotated[str, Field(min_length=1)]  # the base scenario, relative to the study file
    seed: Annotated[int, Field(ge=0)] = 0
    trials: Annotated[int, Field(ge=1, le=1_000_000)]
    baseline: str | None = None  # the arm the others are compared with
    overrides: list[str] = Field(default_factory=list, alias="set")  # applied to every arm first
    arms: Annotated[list[ArmSpec], Field(min_length=1)]
    sweep: SweepSpec | None = None

    @model_validator(mode="after")
    def _cross_checks(self) -> StudySpec:
        if not NAME.match(self.name):
            raise FieldError("name", "use letters, digits, '.', '_' and '-' only (it names the "
                                     "out folder)")
        labels = [a.label for a in self.arms]
        for k, lab in enumerate(labels):
            if lab in labels[:k]:
                raise FieldError(f"arms[{k}].label", f"{lab!r} is used by another arm")
        if self.baseline is not None and self.baseline not in labels:
            hint = difflib.get_close_matches(self.baseline, labels, n=1)
            more = f" (did you mean {hint[0]!r}?)" if hint else f"; arms are {labels}"
            raise FieldError("baseline", f"no arm labelled {self.baseline!r}{more}")
        if self.sweep is not None and not any(a.sweep for a in self.arms):
            raise FieldError("arms", "every arm opts out of the sweep (sweep: false)")
        return self

    def definition(self) -> dict[str, Any]:
        """The definition as plain data, without ``trials`` (which may change on a resume)."""
        d = self.model_dump(mode="json", by_alias=True)
        d.pop("trials")
        return d


@dataclass(frozen=True)
class Study:
    """A loaded study: its validated spec, where it came from, and its base scenario's data."""

    spec: StudySpec
    path: Path
    base_path: Path
    base_data: dict[str, Any]
    budget: Budget | None = DEFAULT_BUDGET  # every run's scenario is checked against it
    overrides: tuple[str, ...] = ()  # the command line's --set, applied after the file's set

    @property
    def name(self) -> str:
        return self.spec.name

    def layout(self) -> Layout:
        """What the statistics and figures need to know about the study's shape."""
        s = self.spec
        figures = dict.fromkeys(c.name for a in s.arms for c in algorithm_spec(a.algorithm).columns)
        return Layout(
            arms=tuple(a.label for a in s.arms),
            figures=tuple(figures),
            swept=frozenset(a.label for a in s.arms if s.sweep is not None and a.sweep),
            sweep_key=s.sweep.key if s.sweep else None,
            sweep_values=tuple(s.sweep.values) if s.sweep else (),
            sweep_axis=(s.sweep.label or s.sweep.key) if s.sweep else None,
            baseline=s.baseline,
        )

    def fingerprint(self) -> str:
        """A hash of the definition (its seed the command line's ``--seed``, if given), of the
        base scenario's content and of the command line's ``--set`` (not of ``trials``)."""
        whole = {"study": self.spec.definition(), "base_scenario": self.base_data}
        if self.overrides:  # a study without them keeps the fingerprint it always had
            whole["overrides"] = list(self.overrides)
        blob = json.dumps(whole, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()


def load_study(path: str | Path, budget: Budget | None = DEFAULT_BUDGET,
               overrides: Sequence[str] = (), seed: int | None = None) -> Study:
    """Read and validate a study file and its base scenario, each run's scenario within
    ``budget`` (None: no budget); errors are :class:`ScenarioError` naming the file and the
    field path. ``overrides`` (``--set``) change every run's scenario after the file's
    ``set``; one of a field an arm or the sweep sets too is refused (:func:`check_overrides`).
    ``seed`` (``--seed``) replaces the file's study seed."""
    data = read_yaml(path)
    refuse_other_kind(data, path, "study")
    spec = validate(StudySpec, data, str(path))
    if seed is not None:  # validated as the file's seed is
        spec = validate(StudySpec, {**spec.model_dump(by_alias=True), "seed": seed},
                        f"--seed {seed}")
    base_path = Path(path).parent / spec.base
    if not base_path.is_file():
        raise ScenarioError(f"{path}: base: no scenario file {base_path}")
    base_data = read_yaml(base_path)
    check_overrides(spec, overrides, str(path))
    study = Study(spec=spec, path=Path(path), base_path=base_path, base_data=base_data,
                  budget=budget, overrides=tuple(overrides))
    for arm in spec.arms:  # every arm and sweep value must make a valid scenario before any run
        for value in arm_values(spec, arm):
            study_scenario(study, arm, value, seed=0)
    return study


def check_overrides(spec: StudySpec, overrides: Sequence[str], source: str) -> None:
    """Refuse a ``--set`` of a field that an arm's ``set``, an arm's ``algorithm``
    (``algorithm.name``) or the sweep sets too, or that holds or is inside one: what the arms
    and the sweep vary is the study, and one of the two would be silently lost; and one of
    ``seed``, which every run takes from its trial (``--seed`` sets the study seed). The
    file's own ``set`` is overridden (it is applied before)."""
    varied: list[tuple[str, str]] = [("algorithm.name", "every arm's algorithm sets")]
    texts = [(t, f"arms[{k}] ({arm.label}) sets") for k, arm in enumerate(spec.arms)
             for t in arm.overrides]
    if spec.sweep is not None:
        texts.append((f"{spec.sweep.key}=0", "the sweep varies"))
    for text, who in texts:
        with contextlib.suppress(ScenarioError):  # a malformed one: the arm's check says so
            varied.append((fmt_path(parse_override(text)[0]), who))
    for text in overrides:
        path = parse_override(text)[0]
        key = fmt_path(path)
        if path[0] == "seed":
            raise ScenarioError(f"--set {text}: a study's run seeds derive from the study seed "
                                f"(each trial's): give --seed N to change it")
        for field, who in varied:
            if within(key, field) or within(field, key):  # one is, or holds, the other
                raise ScenarioError(
                    f"--set {text}: {source}: {who} {field}; a --set may not change "
                    f"what the arms or the sweep vary (edit the study file, or a copy of it)")


def arm_values(spec: StudySpec, arm: ArmSpec) -> list[Any]:
    """The sweep values an arm runs at ([None]: once per trial, outside any sweep)."""
    return list(spec.sweep.values) if spec.sweep is not None and arm.sweep else [None]


def study_scenario(study: Study, arm: ArmSpec, value: Any, seed: int) -> dict[str, Any]:
    """The validated scenario data of one run: the base, the study's overrides, the arm's
    algorithm (:func:`~mdcpp_sim.scenario.overrides.switch_algorithm`), the command line's
    overrides (after the switch, so that a ``--set algorithm.<option>`` reaches every arm's
    algorithm), the arm's overrides, the sweep value (None: no sweep) and the run seed."""
    spec = study.spec
    k = spec.arms.index(arm)
    data = copy.deepcopy(study.base_data)
    texts = list(arm.overrides)
    if value is not None:
        assert spec.sweep is not None
        texts.append(f"{spec.sweep.key}={json.dumps(value)}")
    where = f"{study.path}: arms[{k}] ({arm.label})"
    if value is not None:
        where += f" at sweep value {sweep_label(value)}"
    try:
        apply_overrides(data, spec.overrides)
        switch_algorithm(data, arm.algorithm)
        ours = apply_overrides(data, study.overrides)
        apply_overrides(data, texts)
        data["seed"] = seed
        try:
            sc = validate_scenario(data, str(study.base_path), study.budget)
        except ScenarioError as e:
            raise blame_overrides(e, ours) from None
    except ScenarioError as e:
        raise ScenarioError(f"{where}: {e}") from None
    return sc.to_dict()
