"""Validating files against pydantic models, with messages a user can act on.

Shared by scenario files (:mod:`mdcpp_sim.scenario.loading`) and study files
(:mod:`mdcpp_sim.studies.spec`): every model is a :class:`StrictModel` (unknown keys are errors,
values are frozen), a cross-field check raises :class:`FieldError` naming its field path, and
:func:`validate` turns whatever pydantic reports into a :class:`~mdcpp_sim.errors.ScenarioError`
with one line per problem: ``<file>: <field path>: <what is wrong>``.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Sequence
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from mdcpp_sim.api.params import AlgorithmParams, FieldError, KeyPathError
from mdcpp_sim.errors import Problem, ScenarioError
from mdcpp_sim.scenario.algorithms import AlgorithmUnavailable, algorithm_spec

M = TypeVar("M", bound=BaseModel)


def validate(model: type[M], data: Any, source: str, context: Any = None) -> M:
    """``data`` validated as ``model``; any problem is a :class:`ScenarioError` naming
    ``source`` and the field path of each problem. Numbers no field takes
    (:func:`check_numbers`) are refused first, alone. ``context`` reaches the model's
    validators (pydantic's validation context)."""
    check_numbers(data, source)
    try:
        return model.model_validate(data, context=context)
    except ValidationError as e:
        raise ScenarioError.of(problems(e, data, source, model)) from None
    except FieldError as e:  # raised directly when pydantic does not wrap it
        raise ScenarioError.of([Problem(source, e.path, e.msg)]) from None


def problems(e: ValidationError, data: Any, source: str, model: type[BaseModel]
             ) -> list[Problem]:
    """The distinct problems pydantic reports, one per field path (what each branch of a
    union says of its value, on one line)."""
    said: dict[str, list[str]] = {}  # field path -> what is wrong there (a union: each branch)
    for err in e.errors():
        path = _clean_loc(tuple(err["loc"]), data)
        exc = (err.get("ctx") or {}).get("error")
        if isinstance(exc, FieldError):
            where, what = exc.path, exc.msg
        elif isinstance(exc, KeyPathError):
            where, what = fmt_path([*path, *exc.rel]), exc.msg
        else:
            where, what = fmt_path(path), _message(err, path, model, data)
        said.setdefault(where, [])
        if what not in said[where]:
            said[where].append(what)
    return [Problem(source, where, "; or ".join(whats)) for where, whats in said.items()]


INT_DIGITS_MAX = 4300
"""The most digits of an integer in any file (Python's own limit on reading and writing one,
``sys.get_int_max_str_digits``): no field takes more than 19 (2^63 - 1)."""
_INT_BITS_MAX = int(INT_DIGITS_MAX * math.log2(10))


class HugeInt:
    """An integer written with more than :data:`INT_DIGITS_MAX` digits, as the YAML loader
    reads it (Python refuses to make it an ``int``): refused with its field by
    :func:`check_numbers`."""

    def __init__(self, digits: int) -> None:
        self.digits = digits

    def __repr__(self) -> str:
        return f"<an integer of {self.digits} digits>"


def number_problem(value: Any) -> str | None:
    """Why ``value`` is a number no field takes (a non-finite float, an integer of more than
    :data:`INT_DIGITS_MAX` digits), or None."""
    if isinstance(value, float) and not math.isfinite(value):
        return f"{value} is not a finite number"
    if isinstance(value, HugeInt) or (type(value) is int and value.bit_length() > _INT_BITS_MAX):
        return (f"an integer of more than {INT_DIGITS_MAX} digits: no field takes one (at "
                f"most {2**63 - 1})")
    return None


def check_numbers(data: Any, source: str) -> None:
    """Refuse, naming its field, the first number in ``data`` that no field takes
    (:func:`number_problem`): NaN and infinities, and integers too long to print in a
    message. Walked without recursion, so that any depth of plain data is fine."""
    stack: list[tuple[tuple[Any, ...], Any]] = [((), data)]
    while stack:
        path, node = stack.pop()
        if isinstance(node, dict):
            for k, v in reversed(list(node.items())):
                why = number_problem(k)
                if why is not None:
                    raise ScenarioError.of([Problem(source, fmt_path(path), f"a key: {why}")])
                stack.append(((*path, k), v))
        elif isinstance(node, list | tuple):
            stack.extend(((*path, k), v) for k, v in reversed(list(enumerate(node))))
        else:
            why = number_problem(node)
            if why is not None:
                raise ScenarioError.of([Problem(source, fmt_path(path), why)])


YAML_DEPTH_MAX = 64
"""How deeply a YAML document may nest (a scenario needs 5 levels): deeper is an error, not a
:class:`RecursionError` in the parser."""


class _Checks:
    """Duplicate keys and deep nesting as errors with a line, for both loaders below."""

    _depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth += 1
        try:
            if self._depth > YAML_DEPTH_MAX:
                raise yaml.composer.ComposerError(
                    None, None, f"nested more than {YAML_DEPTH_MAX} levels deep",
                    self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, Any] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue  # '<<' merges: explicit keys override merged ones, as YAML says
            key = self.construct_object(key_node, deep=True)
            try:
                first = seen.setdefault(key, key_node.start_mark)
            except TypeError:
                continue  # an unhashable key: the constructor reports it
            if first is not key_node.start_mark:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r} (first at line {first.line + 1})",
                    key_node.start_mark)
        return super().construct_mapping(node, deep=deep)


def _construct_int(loader: yaml.constructor.SafeConstructor, node: yaml.ScalarNode) -> Any:
    """YAML's integer, or a :class:`HugeInt` when it has more digits than Python reads."""
    try:
        return yaml.constructor.SafeConstructor.construct_yaml_int(loader, node)
    except ValueError:  # only the digits limit: the resolver matched the integer's form
        return HugeInt(sum(ch.isdigit() for ch in str(node.value)))


class _Loader(_Checks, yaml.SafeLoader):
    """PyYAML's safe loader (pure Python), with :class:`_Checks`: the reference, and what
    words every error (its messages and positions are the ones users have seen)."""


if getattr(yaml, "__with_libyaml__", False):

    class _FastLoader(_Checks, yaml.composer.Composer, yaml.constructor.SafeConstructor,
                      yaml.resolver.Resolver, yaml.cyaml.CParser):
        """The same safe loading with scanning and parsing, most of PyYAML's time, in libyaml
        (C): the paper's scenario file (100 target cells) reads in about 1.5 ms instead of
        12 ms. The composer comes before libyaml's in the order of classes, so that its
        Python ``compose_node``, with the depth check, is the one that runs; the constructor
        and the resolver (what a scalar means) are PyYAML's Python classes, as in
        :class:`_Loader`."""

        def __init__(self, stream: str) -> None:
            yaml.cyaml.CParser.__init__(self, stream)
            yaml.composer.Composer.__init__(self)
            yaml.constructor.SafeConstructor.__init__(self)
            yaml.resolver.Resolver.__init__(self)
else:  # a PyYAML built without libyaml
    _FastLoader = _Loader


for _loader in {_Loader, _FastLoader}:
    _loader.add_constructor("tag:yaml.org,2002:int", _construct_int)


def load_yaml(text: str) -> Any:
    """``text`` parsed as YAML, safely; a duplicate key or nesting deeper than
    :data:`YAML_DEPTH_MAX` is a :class:`yaml.YAMLError` with its line, like a syntax error.

    Read with :class:`_FastLoader`; text it refuses is read again with :class:`_Loader`,
    whose error is the one raised (libyaml words syntax errors differently, and places some
    elsewhere)."""
    try:
        return yaml.load(text, Loader=_FastLoader)  # noqa: S506 (the safe constructor)
    except yaml.YAMLError:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 (a SafeLoader subclass)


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
        elif (not isinstance(node, dict | list) and isinstance(part, str)
              and _looks_like_type_name(part)):
            continue  # a union's branch below a plain value (comm.range: float | "unlimited")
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


def _keys_at(model: type[BaseModel], path: Sequence[str | int], data: Any) -> list[str]:
    """The keys a file may use in the model that sits at ``path`` (for "did you mean"); an
    algorithm's section is its plugin's model, by the ``name`` the data gives it."""
    current: Any = model
    node = data
    for part in path:
        node = node.get(part) if isinstance(node, dict) else None
        if isinstance(part, int):
            continue
        fields = getattr(current, "model_fields", {})
        field = next((f for n, f in fields.items() if part in (n, f.alias)), None)
        if field is None:
            return []
        current = _model_in(field.annotation)
        if current is AlgorithmParams and isinstance(node, dict):
            try:
                current = algorithm_spec(str(node.get("name"))).params
            except AlgorithmUnavailable:
                return []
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

_TYPES = {"int_parsing": "a whole number", "int_type": "a whole number",
          "int_from_float": "a whole number", "float_parsing": "a number",
          "float_type": "a number", "bool_parsing": "true or false", "bool_type": "true or false",
          "string_type": "text", "list_type": "a list", "tuple_type": "a list"}
"""Plain words for the pydantic error kinds of a value of the wrong type."""

_BOUNDS = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<",
           "less_than_equal": "<="}


def _message(err: dict[str, Any], path: list[str | int], model: type[BaseModel],
             data: Any) -> str:
    kind = err["type"]
    ctx = err.get("ctx") or {}
    if kind == "missing":
        return "required key is missing"
    if kind == "extra_forbidden":
        hint = difflib.get_close_matches(str(path[-1]), _keys_at(model, path[:-1], data), n=1)
        if hint:
            return f"unknown key (did you mean '{hint[0]}'?)"
        section = data.get("algorithm") if isinstance(data, dict) else None
        if path[:1] == ["algorithm"] and len(path) == 2 and isinstance(section, dict):
            name = section.get("name")  # an option of another algorithm, most likely
            return (f"unknown key: not an option of {name} (mdcpp algorithms {name} lists its "
                    f"options; --algorithm {name} runs it with its defaults)")
        return "unknown key"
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
    if kind in _TYPES:
        return f"must be {_TYPES[kind]} (got {err.get('input')!r})"
    return err["msg"][0].lower() + err["msg"][1:]
