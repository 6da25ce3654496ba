"""``--set KEY=VALUE`` overrides: parsing them and applying them to a file's plain data.

Keys are dotted paths; list elements are addressed as ``robots.team[2].v_det`` or
``robots.team.2.v_det``; values are YAML. Problems are :class:`~mdcpp_sim.errors.ScenarioError`
naming the override; so is a problem validation finds in a field an override set
(:func:`blame_overrides`).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import yaml

from mdcpp_sim.errors import Problem, ScenarioError
from mdcpp_sim.scenario.validation import fmt_path, load_yaml, yaml_problem

_INDEX = re.compile(r"^(.*)\[([0-9]+)\]$")  # ASCII digits: int() refuses some str.isdigit()
_BAD_INDEX = re.compile(r"\[([^\]]*)\]")


def parse_override(text: str) -> tuple[list[str | int], Any]:
    """Parse ``dotted.key=value`` (value in YAML) into a key path and a value.

    List elements are addressed as ``robots.team[2].v_det`` or ``robots.team.2.v_det``.
    """
    if "=" not in text:
        raise ScenarioError(f"--set {text!r}: expected KEY=VALUE, e.g. comm.range=80")
    key, raw = text.split("=", 1)
    path: list[str | int] = []
    for part in key.strip().split("."):
        indices: list[int] = []
        while (m := _INDEX.match(part)) is not None:
            part, idx = m.group(1), int(m.group(2))
            indices.insert(0, idx)
        bad = _BAD_INDEX.search(part) or re.fullmatch(r"-[0-9]+", part)
        if bad:
            raise ScenarioError(f"--set {key.strip()}: list index {bad.group(0)!r} must be a whole "
                                f"number from 0 (negative indices are not supported)")
        if part:
            path.append(int(part) if re.fullmatch(r"[0-9]+", part) else part)
        path.extend(indices)
    if not path:
        raise ScenarioError(f"--set {text!r}: empty key")
    try:
        value = load_yaml(raw) if raw.strip() else ""
    except yaml.YAMLError as e:
        problem, where = yaml_problem(e)
        raise ScenarioError(f"--set {text!r}: value is not valid YAML{where}: {problem}") from None
    return path, value


def apply_override(data: dict[str, Any], path: list[str | int], value: Any
                   ) -> tuple[str | int, ...]:
    """Set ``data[path] = value`` in place, creating mappings on the way; returns the path
    of the outermost mapping it created (empty: none)."""
    node: Any = data
    made: tuple[str | int, ...] = ()
    for depth, key in enumerate(path[:-1]):
        nxt = path[depth + 1]
        if isinstance(key, int):
            if not isinstance(node, list) or key >= len(node):
                raise ScenarioError(
                    f"--set {fmt_path(path)}: no element {fmt_path(path[: depth + 1])}"
                    f"{_size(node, fmt_path(path[:depth]))}")
            node = node[key]
        else:
            if not isinstance(node, dict):
                raise ScenarioError(
                    f"--set {fmt_path(path)}: {fmt_path(path[:depth])} is not a mapping"
                )
            if key not in node or node[key] is None:
                node[key] = [] if isinstance(nxt, int) else {}
                made = made or tuple(path[: depth + 1])
            node = node[key]
    last = path[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            raise ScenarioError(f"--set {fmt_path(path)}: no element {fmt_path(path)}"
                                f"{_size(node, fmt_path(path[:-1]))}")
        node[last] = value
    else:
        if not isinstance(node, dict):
            raise ScenarioError(f"--set {fmt_path(path)}: parent is not a mapping")
        node[last] = value
    return made


def _size(node: Any, where: str) -> str:
    """Why an index found nothing: how long the list is, or that there is no list."""
    if isinstance(node, list):
        return f" (out of range: {where} has {len(node)} element{'s' * (len(node) != 1)})"
    return f" ({where} is not a list)"


@dataclass(frozen=True)
class Override:
    """One ``KEY=VALUE`` applied: its text as given, and the field path it set."""

    text: str
    path: tuple[str | int, ...]
    made: tuple[str | int, ...] = ()
    """The outermost mapping the override created (``grid.map`` for ``--set
    grid.map.occupied_fraction=0`` on a file without a map): a problem inside it (its
    missing ``file``) is the override's too."""

    @property
    def field(self) -> str:
        """The field path as a user writes it (``robots.team[2].v_det``)."""
        return fmt_path(self.path)


def apply_overrides(data: dict[str, Any], texts: Sequence[str]) -> list[Override]:
    """Parse and apply each ``KEY=VALUE`` of ``texts`` to ``data``, in order; returns them."""
    done = []
    for text in texts:
        key_path, value = parse_override(text)
        made = apply_override(data, key_path, value)
        done.append(Override(text, tuple(key_path), made))
    return done


def blame_overrides(e: ScenarioError, overrides: Sequence[Override]) -> ScenarioError:
    """``e`` with each problem in a field one of ``overrides`` set (the field, or one inside
    it) said of that ``--set`` instead of the file: ``--set comm.range=80m: comm.range: must
    be a positive number ...``. The last override of a field is the one that counts."""
    if not e.problems or not overrides:
        return e
    out = []
    for p in e.problems:
        by = next((o for o in reversed(overrides) if within(p.path, o.field)
                   or (o.made and within(p.path, fmt_path(o.made)))), None)
        out.append(p if by is None else Problem(f"--set {by.text}", p.path, p.what))
    return ScenarioError.of(out)


def within(path: str, field: str) -> bool:
    """Whether field path ``path`` is ``field`` or inside it, both as a user writes them
    (``robots.team[2].v_det`` is within ``robots.team``; ``comm.ranges`` is not within
    ``comm.range``)."""
    return path == field or path.startswith((f"{field}.", f"{field}["))


def switch_algorithm(data: dict[str, Any], name: str) -> None:
    """Run ``data``'s scenario with algorithm ``name`` (``--algorithm``, a study arm's
    ``algorithm``): its ``algorithm`` section is kept if it names ``name`` already, else it is
    ``{name: <name>}``, that algorithm with its defaults (the options of another algorithm
    mean nothing to it). ``--set algorithm.<option>`` applies afterwards."""
    section = data.get("algorithm")
    if not (isinstance(section, dict) and section.get("name") == name):
        data["algorithm"] = {"name": name}
