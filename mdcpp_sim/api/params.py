"""The base of every model a file is validated against, and of an algorithm's options.

A scenario's sections (:mod:`mdcpp_sim.scenario.schema`), a study file and each algorithm's
``algorithm`` section (its plugin's :class:`AlgorithmParams`) are :class:`StrictModel`\\ s:
unknown keys are errors, values are frozen, a boolean is never read as a number. A check that
involves several fields raises :class:`FieldError` naming the field path the user should look
at; the scenario's loader turns both into one line per problem naming the file
(:mod:`mdcpp_sim.scenario.validation`).

It lives in the api because an algorithm's package (``agents``) declares its options here,
and may import nothing of ``mdcpp_sim`` but the api.
"""

from __future__ import annotations

import types
from dataclasses import dataclass
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from pydantic import BaseModel, ConfigDict, model_validator


class StrictModel(BaseModel):
    """A model of a file's section: unknown keys are errors, and validated values are frozen.

    A field with an alias (``from``, ``set``) is read by its alias only: a file has one spelling
    of each key, and errors name the spelling the user wrote."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    @model_validator(mode="before")
    @classmethod
    def _no_bool_as_number(cls, data: Any) -> Any:
        """A boolean is not a number: pydantic would read ``true`` as 1 (``comm.range: true``
        became a 1 m range), so a boolean where a field does not take one is an error."""
        if isinstance(data, dict):
            for name, field in cls.model_fields.items():
                key = field.alias or name
                if key in data:
                    where = _misplaced_bool(data[key], field.annotation)
                    if where is not None:
                        raise KeyPathError([key, *where[0]],
                                           f"must be a number, not a boolean (got {where[1]})")
        return data


class FieldError(ValueError):
    """A cross-field problem that belongs to one field path (e.g. ``targets.cells[3]``)."""

    def __init__(self, path: str, msg: str) -> None:
        super().__init__(msg)
        self.path = path
        self.msg = msg


class KeyPathError(ValueError):
    """A problem at a key path relative to the model that raised it."""

    def __init__(self, rel: list[str | int], msg: str) -> None:
        super().__init__(msg)
        self.rel = rel
        self.msg = msg


class AlgorithmParams(StrictModel):
    """The options of one algorithm: a scenario's ``algorithm`` section.

    Each algorithm's plugin subclasses it with ``name: Literal["<its name>"]`` and its own
    options, each with its default and bounds written once, there; combinations that make no
    sense are a :class:`FieldError` naming both settings (``algorithm.<option>``). The kernel
    reads nothing of it but ``name``: the options reach the agents as
    :attr:`mdcpp_sim.api.robot.TaskInfo.params`.

    A default that depends on the scenario (an option left to ``auto``) is resolved by
    :meth:`resolve` once the whole scenario is valid: agents receive, and ``result.json``
    records, the options it returns."""

    name: str

    def resolve(self, facts: ScenarioFacts) -> AlgorithmParams:
        """These options with every scenario-dependent default chosen for a scenario with
        ``facts``: a validated instance of the same model that :meth:`resolve` leaves as it is
        (resolving twice changes nothing). The base has no such default: itself. A plugin
        that overrides it re-validates what it chose (``model_validate``), so that the
        combinations its validators refuse are refused after the choice too."""
        return self


@dataclass(frozen=True)
class ScenarioFacts:
    """What a scenario says that an algorithm's defaults may depend on
    (:meth:`AlgorithmParams.resolve`). Only the scenario's meaning, never how the run is
    deployed (agents in this process or others, the zenoh configuration): one scenario and
    seed give one ``result.json`` wherever the agents run."""

    comm_range_m: float
    """``comm.range`` in metres; ``math.inf`` when unlimited."""
    robot_fails: bool
    """Some robot stops for good within the run: a ``fail`` team event, or a ``pause`` that
    lasts to the end of the run (until ``limits.max_time_s`` or later), before that end."""
    robot_pauses: bool
    """Some robot pauses and resumes within the run (a ``pause`` team event): it falls silent
    for a while, keeping its cells."""


def _misplaced_bool(value: Any, ann: Any) -> tuple[list[str | int], str] | None:
    """Where in ``value`` a boolean sits that type ``ann`` does not take (a path of list
    indices, and the value), or None. Nested models check their own fields."""
    origin = get_origin(ann)
    if origin is Annotated:
        return _misplaced_bool(value, get_args(ann)[0])
    if origin in (Union, types.UnionType):
        arms = [a for a in get_args(ann) if isinstance(value, bool)
                or get_origin(_bare(a)) in (list, tuple)]  # the arms a value could go to
        found = [_misplaced_bool(value, a) for a in arms]
        return None if not found or None in found else found[0]
    if ann is Any or ann is bool or (isinstance(ann, type) and issubclass(ann, BaseModel)):
        return None
    if isinstance(value, bool):
        if origin is Literal and value in get_args(ann):
            return None
        return [], repr(value).lower()
    if isinstance(value, list | tuple) and origin in (list, tuple):
        args = get_args(ann)
        for k, item in enumerate(value):
            if origin is list or (len(args) == 2 and args[1] is Ellipsis):
                item_ann = args[0] if args else Any
            else:
                item_ann = args[k] if k < len(args) else Any
            inner = _misplaced_bool(item, item_ann)
            if inner is not None:
                return [k, *inner[0]], inner[1]
    return None


def _bare(ann: Any) -> Any:
    """``ann`` without ``Annotated`` metadata."""
    return get_args(ann)[0] if get_origin(ann) is Annotated else ann
