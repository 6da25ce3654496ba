"""The installed algorithms: the plugins registered under the ``mdcpp_sim.algorithms`` entry
points (:mod:`mdcpp_sim.api.algorithm`, ``docs/plugins.md``).

The one registry of algorithm names: the schema (``algorithm.name``, a study arm's
``algorithm``), the command line (``--algorithm``, ``mdcpp algorithms``), the agent hosts and the
records all read it. Names are known without loading any plugin; a plugin is loaded the first
time its name is used (its options model, its reporter: the agent's class only where an agent
runs), so a broken plugin breaks only the runs that name it, with a message naming its package.
"""

from __future__ import annotations

import difflib
import types
from dataclasses import dataclass
from functools import cache
from importlib.metadata import EntryPoint, entry_points
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from mdcpp_sim.api.algorithm import ENTRY_POINTS, AlgorithmSpec
from mdcpp_sim.api.params import AlgorithmParams


class AlgorithmUnavailable(ValueError):
    """An algorithm name that no installed plugin provides, or whose plugin does not load."""


@cache
def _entry_points() -> dict[str, tuple[EntryPoint, ...]]:
    """Each registered name and the entry points that register it (normally one)."""
    found: dict[str, list[EntryPoint]] = {}
    for ep in entry_points(group=ENTRY_POINTS):
        found.setdefault(ep.name, []).append(ep)
    return {name: tuple(eps) for name, eps in sorted(found.items())}


def installed() -> tuple[str, ...]:
    """The names of the installed algorithms, sorted."""
    return tuple(_entry_points())


def origin(name: str) -> str:
    """Where the algorithm ``name`` comes from: its entry point and package."""
    return " and ".join(_origin(ep) for ep in _entry_points().get(name, ()))


def _origin(ep: EntryPoint) -> str:
    dist = ep.dist
    where = f" of {dist.name} {dist.version}" if dist is not None else ""
    return f"{ep.value}{where}"


@cache
def algorithm_spec(name: str) -> AlgorithmSpec:
    """The spec of the algorithm called ``name``; :class:`AlgorithmUnavailable` (its text says
    what is installed, or why the plugin does not load) if there is none to use."""
    eps = _entry_points().get(name)
    if not eps:
        names = installed()
        hint = difflib.get_close_matches(name, names, n=1)
        more = f" (did you mean {hint[0]!r}?)" if hint else ""
        raise AlgorithmUnavailable(
            f"{name!r} is not an installed algorithm{more}; installed: {', '.join(names)} "
            f"(mdcpp algorithms lists them)")
    if len(eps) > 1:
        raise AlgorithmUnavailable(f"{name!r} is registered twice: by "
                                   f"{' and by '.join(_origin(ep) for ep in eps)}")
    ep = eps[0]
    try:
        found = ep.load()
    except Exception as e:  # noqa: BLE001 - a third party's import can fail in any way
        raise AlgorithmUnavailable(f"algorithm {name!r} ({_origin(ep)}) does not load: "
                                   f"{type(e).__name__}: {e}") from None
    if not isinstance(found, AlgorithmSpec) or found.name != name:
        raise AlgorithmUnavailable(f"algorithm {name!r} ({_origin(ep)}) is not the "
                                   f"AlgorithmSpec of {name!r}")
    return found


@dataclass(frozen=True)
class Option:
    """One option of an algorithm, as ``mdcpp algorithms`` lists it."""

    name: str
    kind: str  # what it takes, e.g. "int >= 1", or "a | b" for one of two values
    default: str
    doc: str


def options(model: type[AlgorithmParams]) -> list[Option]:
    """The options of an algorithm's model (all but ``name``), in its order."""
    out = []
    for name, f in model.model_fields.items():
        if name == "name":
            continue
        kind = _kind(f.annotation, f.metadata)
        default = "-" if f.default is None else _text(f.default)
        out.append(Option(name, kind, default, f.description or ""))
    return out


_BOUND_TEXT = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}
_HUGE = 2**53  # an upper bound this large is the records' integer limit, not worth a word


def _kind(ann: Any, metadata: list[Any] = ()) -> str:
    origin = get_origin(ann)
    if origin is Annotated:
        inner, *meta = get_args(ann)
        return _kind(inner, [m for x in meta for m in getattr(x, "metadata", [x])])
    if origin is Literal:
        return " | ".join(_text(v) for v in get_args(ann))
    if origin in (Union, types.UnionType):
        return " | ".join(_kind(a) for a in get_args(ann) if a is not type(None))
    text = getattr(ann, "__name__", str(ann))
    for m in metadata:
        for key, sign in _BOUND_TEXT.items():
            bound = getattr(m, key, None)
            if bound is not None and not (key in ("le", "lt") and abs(bound) >= _HUGE):
                text += f" {sign} {_text(bound)}"
    return text


def _text(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)
