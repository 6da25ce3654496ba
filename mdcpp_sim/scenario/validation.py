"""Validating files against pydantic models, with messages a user can act on.

Shared by scenario files (:mod:`mdcpp_sim.scenario.loading`) and study files
(:mod:`mdcpp_sim.studies.spec`): every model is a :class:`StrictModel` (unknown keys are errors,
values are frozen), a cross-field check raises :class:`FieldError` naming its field path, and
:func:`validate` turns whatever pydantic reports into a :class:`~mdcpp_sim.errors.ScenarioError`
with one line per problem: ``<file>: <field path>: <what is wrong>``.
"""

from __future__ import annotations

import difflib
from collections.abc import Sequence
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from mdcpp_sim.errors import ScenarioError


class StrictModel(BaseModel):
    """A model of a file's section: unknown keys are errors, and validated values are frozen.

    A field with an alias (``from``, ``set``) is read by its alias only: a file has one spelling
    of each key, and errors name the spelling the user wrote."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class FieldError(ValueError):
    """A cross-field problem that belongs to one field path (e.g. ``targets.cells[3]``)."""

    def __init__(self, path: str, msg: str) -> None:
        super().__init__(msg)
        self.path = path
        self.msg = msg


M = TypeVar("M", bound=BaseModel)


def validate(model: type[M], data: Any, source: str) -> M:
    """``data`` validated as ``model``; any problem is a :class:`ScenarioError` naming
    ``source`` and the field path of each problem."""
    try:
        return model.model_validate(data)
    except ValidationError as e:
        raise ScenarioError(format_errors(e, data, source, model)) from None
    except FieldError as e:  # raised directly when pydantic does not wrap it
        raise ScenarioError(f"{source}: {e.path}: {e.msg}") from None


def format_errors(e: ValidationError, data: Any, source: str, model: type[BaseModel]) -> str:
    """One line per distinct problem: ``<source>: <field path>: <message>``."""
    lines = []
    for err in e.errors():
        path = _clean_loc(tuple(err["loc"]), data)
        exc = (err.get("ctx") or {}).get("error")
        if isinstance(exc, FieldError):
            lines.append(f"{source}: {exc.path}: {exc.msg}")
        else:
            lines.append(f"{source}: {fmt_path(path)}: {_message(err, path, model)}")
    return "\n".join(dict.fromkeys(lines))


def yaml_problem(e: yaml.YAMLError) -> tuple[str, str]:
    """PyYAML's complaint as one line, without its caret drawing: the problem, and where it
    is as `` (line L, column C)`` (empty when PyYAML does not say)."""
    problem = getattr(e, "problem", None) or str(e).splitlines()[0]
    mark = getattr(e, "problem_mark", None)
    where = "" if mark is None else f" (line {mark.line + 1}, column {mark.column + 1})"
    return problem, where


def fmt_path(path: Sequence[Any]) -> str:
    """A field path as a user writes it: ``robots.team[2].v_det``."""
    out = ""
    for p in path:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += ("." if out else "") + str(p)
    return out or "(top level)"


_TAG_KEYS = ("model",)


def _clean_loc(loc: tuple[Any, ...], data: Any) -> list[str | int]:
    """Drop the discriminator tags and type names pydantic puts into union error locations."""
    out: list[str | int] = []
    node = data
    for part in loc:
        if isinstance(node, dict) and isinstance(part, str) and part not in node:
            tagged = any(node.get(k) == part for k in _TAG_KEYS)
            if tagged or _looks_like_type_name(part):
                continue
        out.append(part)
        if isinstance(node, dict):
            node = node.get(part)
        elif isinstance(node, list) and isinstance(part, int) and part < len(node):
            node = node[part]
        else:
            node = None
    return out


def _looks_like_type_name(part: str) -> bool:
    return part in {
        "float",
        "int",
        "str",
        "literal['unlimited']",
        "tuple[int, int]",
    } or part.startswith(("literal[", "tuple[", "list[", "function-"))


def _keys_at(model: type[BaseModel], path: Sequence[str | int]) -> list[str]:
    """The keys a file may use in the model that sits at ``path`` (for "did you mean")."""
    current: Any = model
    for part in path:
        if isinstance(part, int):
            continue
        fields = getattr(current, "model_fields", {})
        field = next((f for n, f in fields.items() if part in (n, f.alias)), None)
        if field is None:
            return []
        current = _model_in(field.annotation)
        if current is None:
            return []
    return [f.alias or n for n, f in getattr(current, "model_fields", {}).items()]


def _model_in(ann: Any) -> Any:
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    for arg in getattr(ann, "__args__", ()) or ():
        m = _model_in(arg)
        if m is not None:
            return m
    return None


_KINDS = {"model_type": "a mapping", "dict_type": "a mapping",
          "model_attributes_type": "a mapping"}
"""Plain words for the pydantic error kinds whose messages name a class."""

_BOUNDS = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<",
           "less_than_equal": "<="}


def _message(err: dict[str, Any], path: list[str | int], model: type[BaseModel]) -> str:
    kind = err["type"]
    ctx = err.get("ctx") or {}
    if kind == "missing":
        return "required key is missing"
    if kind == "extra_forbidden":
        hint = difflib.get_close_matches(str(path[-1]), _keys_at(model, path[:-1]), n=1)
        suggestion = f" (did you mean '{hint[0]}'?)" if hint else ""
        return f"unknown key{suggestion}"
    if kind in _BOUNDS:
        bound = next(iter(ctx.values()), "")
        return f"must be {_BOUNDS[kind]} {bound} (got {err.get('input')!r})"
    if kind == "literal_error":
        return f"must be one of {ctx.get('expected', '')} (got {err.get('input')!r})"
    if kind == "union_tag_invalid":
        return f"unknown model {ctx.get('tag')!r}; expected one of {ctx.get('expected_tags')}"
    if kind == "union_tag_not_found":
        return f"missing '{ctx.get('discriminator', 'model').strip(chr(39))}' key"
    if kind == "value_error":
        return str(ctx.get("error", err["msg"]))
    if kind in _KINDS:
        return f"must be {_KINDS[kind]} (got {err.get('input')!r})"
    return err["msg"][0].lower() + err["msg"][1:]
