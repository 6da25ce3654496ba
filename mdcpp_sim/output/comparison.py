"""How a study's arms look alike in every picture of it: each arm's colour, and the change of
its mean coverage time against the baseline as text.

The study's figure (``<study name>.png``), ``summary.md`` and the study page (``report.html``)
all take both from here (``docs/studies.md``, "Outputs"):

- an arm's colour is its algorithm's (the plugin's ``colour``, or one of a palette chosen by
  the algorithm's name), the first arm of an algorithm in the study's order in that colour
  itself and each further one in a shade of it: an algorithm's arms are shades of one colour in
  every study;
- the line under ``summary.md``'s table and atop the page says what the study ran with: its
  trials, its seed and the command line's ``--set`` (:func:`caption`);
- the change against the baseline is the change of the mean coverage time, signed: ``-47.5 %``
  is 47.5 % less time than the baseline (``summary.json`` keeps ``reduction``, the same
  fraction with the opposite sign: positive when the arm is faster).
"""

from __future__ import annotations

import zlib
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from mdcpp_sim.output.colours import ROBOT_COLOURS, rgb
from mdcpp_sim.scenario.algorithms import AlgorithmUnavailable, algorithm_spec

SHADES = (0.0, -0.35, 0.4, -0.6, 0.6, -0.18, 0.2, -0.75, 0.75, -0.45, 0.5)
"""How far the k-th arm of one algorithm is mixed towards black (negative) or white
(positive); past the last, the sequence starts again."""


def algorithm_colour(name: str) -> str:
    """The colour of algorithm ``name``'s arms: its plugin's, or (none given, or not
    installed) a colour of the palette chosen by a hash of the name (the same anywhere)."""
    try:
        colour = algorithm_spec(name).colour
    except AlgorithmUnavailable:
        colour = ""
    return colour or ROBOT_COLOURS[zlib.crc32(name.encode()) % len(ROBOT_COLOURS)]


def shade(colour: str, f: float) -> str:
    """``colour`` mixed towards black (``f`` < 0) or white (``f`` > 0) by ``|f|``."""
    parts = [round(c * (1 + f)) if f < 0 else round(c + (255 - c) * f) for c in rgb(colour)]
    return "#" + "".join(f"{c:02x}" for c in parts)


def arm_colours(arms: Sequence[str], rows: Iterable[Mapping[str, str]]) -> dict[str, str]:
    """Each arm's colour, for ``arms`` in the study's order and the algorithm each arm's rows
    of ``runs.csv`` name (an arm without rows that name one is taken for an algorithm of its
    own name)."""
    algorithm: dict[str, str] = {}
    for r in rows:
        if r.get("algorithm"):
            algorithm.setdefault(r.get("arm", ""), r["algorithm"])
    seen: dict[str, int] = {}
    out = {}
    for arm in arms:
        name = algorithm.get(arm, arm)
        k = seen[name] = seen.get(name, -1) + 1
        out[arm] = shade(algorithm_colour(name), SHADES[k % len(SHADES)])
    return out


def change_text(reduction: Mapping[str, Any] | None, interval: bool = True) -> str:
    """A group's ``reduction_vs_baseline`` as the signed change of the mean coverage time,
    ``-47.5 %``, with its 95 % interval ``[-50.1, -44.9]`` when it has one and ``interval``
    (``-`` without a reduction; the page reads ``summary.json`` trusting nothing in it)."""
    try:
        text = f"{_pct(reduction['reduction'])} %"  # type: ignore[index]
    except (KeyError, TypeError, ValueError, OverflowError):  # none (or not one mdcpp wrote)
        return "-"
    ci = reduction.get("ci95") if interval and isinstance(reduction, Mapping) else None
    if isinstance(ci, list | tuple) and len(ci) == 2:
        try:
            text += f" [{_pct(ci[1])}, {_pct(ci[0])}]"
        except (TypeError, ValueError, OverflowError):  # not numbers: no interval shown
            pass
    return text


def _pct(reduction: Any) -> str:
    """A reduction as the signed change, a percentage with one decimal (``+0.0`` for no
    change at all); raises on what is not a number."""
    value = round(-100 * float(reduction), 1)
    return f"{value + 0.0:+.1f}"  # -0.0 + 0.0 is 0.0: no "-0.0"


def caption(summary: Mapping[str, Any]) -> str:
    """What a study ran with, in one line: its name, trials, seed and ``--set`` overrides."""
    text = f"Study {summary.get('study')}: {summary.get('trials')} trials per arm"
    if summary.get("seed") is not None:
        text += f", study seed {summary['seed']}"
    sets = summary.get("overrides")
    if not (isinstance(sets, list) and all(isinstance(o, str) for o in sets)):
        sets = []  # none, or not what mdcpp writes (the page trusts nothing in summary.json)
    return text + ("".join(f", --set {o}" for o in sets) if sets else ", no --set") + "."
