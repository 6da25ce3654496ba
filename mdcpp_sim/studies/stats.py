"""Statistics of a study: ``summary.json`` from the rows of ``runs.csv``.

Per arm (and sweep value), over the runs that covered every cell:

- coverage time and total distance: mean, sample standard deviation (n - 1), median, first and
  third quartiles (numpy's default linear interpolation), min, max, and a 95 % t-interval of the
  mean, ``mean +- t(0.975, n-1) * sd / sqrt(n)``;
- for each of the two lower bounds on the expected coverage time (:data:`BOUNDS`,
  docs/model.md, "The lower bounds"), the mean of the per-run ratios of coverage time to the
  bound and its 95 % t-interval (one run can be below 1, the mean over many should not be);
- against the study's baseline arm, paired by trial (common random numbers make trial k of two
  arms a matched pair): over the trials K where both runs completed, ``d_k = T_base,k - T_arm,k``,
  ``reduction = mean(d) / mean(T_base over K)`` and its 95 % interval
  ``(mean(d) +- t(0.975, |K|-1) * sd(d) / sqrt(|K|)) / mean(T_base over K)``. The interval treats
  the baseline mean as fixed (its own sampling error is ignored), which is what "a fraction of the
  baseline mean" means here; a positive reduction means the arm is faster than the baseline.

Runs that did not complete (or raised) count in ``n`` but not in any of the figures above. The
means of the message counts and of the algorithms' own figures (their columns of
``runs.csv``), and the totals of ownership violations and double covered cells, are over
every run with a result, complete or not (not over runs that raised, nor over the rows of an
algorithm that has no such figure).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.special import stdtrit

from mdcpp_sim.api.algorithm import round_record
from mdcpp_sim.output.comparison import caption, change_text
from mdcpp_sim.studies.layout import Layout, sweep_label

CONFIDENCE = 0.95


@dataclass
class Group:
    """The runs of one (arm, sweep value): per-trial figures of the completed ones."""

    n: int = 0
    failed: int = 0  # runs that raised
    time: dict[int, float] = field(default_factory=dict)
    distance: dict[int, float] = field(default_factory=dict)
    ratios: dict[str, dict[int, float]] = field(  # per bound: coverage time over it
        default_factory=lambda: {b: {} for b in BOUNDS})
    counts: dict[str, list[float]] = field(default_factory=dict)

    @property
    def completed(self) -> int:
        return len(self.time)


BOUNDS = ("blind", "fluid")
"""The lower bounds a run's result gives (``<name>_bound_s``), in the order the tables show them."""

COUNTED = ("messages_sent", "messages_delivered", "messages_dropped", "ownership_violations",
           "double_covered_cells")
"""The kernel's figures whose means (and totals) a summary gives, besides the algorithms'."""


def collect(rows: Iterable[Mapping[str, str]], layout: Layout) -> dict[tuple[str, str], Group]:
    """Group ``runs.csv`` rows by (arm, sweep label), in the layout's order."""
    groups = {g: Group() for g in layout.groups()}
    for row in rows:
        g = groups.setdefault((row["arm"], row["sweep_value"]), Group())
        trial = int(row["trial"])
        g.n += 1
        if row.get("error"):
            g.failed += 1
            continue
        for c in (*COUNTED, *layout.figures):  # over every run with a result, complete or not
            v = _num(row.get(c))
            if v is not None:
                g.counts.setdefault(c, []).append(v)
        if row["completed"] != "true":
            continue
        t = float(row["coverage_time_s"])
        g.time[trial] = t
        g.distance[trial] = float(row["total_distance_m"])
        for bound in BOUNDS:
            if lb := _num(row.get(f"{bound}_bound_s")):
                g.ratios[bound][trial] = t / lb
    return groups


def _num(text: str | None) -> float | None:
    return float(text) if text not in (None, "") else None


def _t(n: int) -> float:
    """Student's t quantile for a two-sided ``CONFIDENCE`` interval from ``n`` values.

    ``scipy.special.stdtrit`` is what ``scipy.stats.t.ppf`` computes (the same bits for every
    ``n``), without importing ``scipy.stats``: 0.7 s of a study's summary."""
    return float(stdtrit(n - 1, 0.5 + CONFIDENCE / 2))


def describe(values: Sequence[float]) -> dict[str, Any] | None:
    """n, mean, std (n - 1), median, q1, q3, min, max and the t-interval of the mean."""
    if not values:
        return None
    x = np.asarray(values, dtype=float)
    n = len(x)
    mean = float(x.mean())
    std = float(x.std(ddof=1)) if n > 1 else None
    half = _t(n) * std / math.sqrt(n) if std is not None else None
    q1, med, q3 = (float(q) for q in np.percentile(x, [25, 50, 75]))
    r = round_record
    return {
        "n": n, "mean": r(mean), "std": r(std), "median": r(med), "q1": r(q1),
        "q3": r(q3), "min": r(float(x.min())), "max": r(float(x.max())),
        "ci95": [r(mean - half), r(mean + half)] if half is not None else None,
    }


def _mean_ci(values: Sequence[float]) -> dict[str, Any] | None:
    """The mean of ``values`` and its t-interval (None without values; no interval from one)."""
    d = describe(values)
    return None if d is None else {"mean": d["mean"], "ci95": d["ci95"]}


def paired_reduction(base: Mapping[int, float], arm: Mapping[int, float],
                     baseline: str) -> dict[str, Any] | None:
    """Reduction of mean coverage time against the baseline, paired by trial (module doc)."""
    trials = sorted(set(base) & set(arm))
    if not trials:
        return None
    b = np.array([base[k] for k in trials])
    d = b - np.array([arm[k] for k in trials])
    m, mean_d, mean_b = len(trials), float(d.mean()), float(b.mean())
    r = round_record
    out: dict[str, Any] = {"baseline": baseline, "pairs": m, "baseline_mean_s": r(mean_b),
                           "mean_difference_s": r(mean_d), "reduction": r(mean_d / mean_b),
                           "difference_ci95_s": None, "ci95": None}
    if m > 1:
        half = _t(m) * float(d.std(ddof=1)) / math.sqrt(m)
        out["difference_ci95_s"] = [r(mean_d - half), r(mean_d + half)]
        out["ci95"] = [r((mean_d - half) / mean_b), r((mean_d + half) / mean_b)]
    return out


def summarise(rows: Iterable[Mapping[str, str]], layout: Layout, name: str, trials: int, *,
              seed: int | None = None, overrides: Sequence[str] = ()) -> dict[str, Any]:
    """The content of ``summary.json``; ``seed`` and ``overrides`` are the study seed and the
    command line's ``--set`` it ran with, recorded as they are."""
    groups = collect(rows, layout)
    out = []
    for (arm, label), g in groups.items():
        ref = layout.baseline_of(arm, label)
        red = None
        if ref is not None and ref in groups:
            red = paired_reduction(groups[ref].time, g.time, ref[0])
        out.append({
            "arm": arm,
            "sweep_value": layout.value_of(label) if label else None,
            "n": g.n,
            "completed": g.completed,
            "failed": g.failed,
            "coverage_time_s": describe(list(g.time.values())),
            "total_distance_m": describe(list(g.distance.values())),
            **{f"ratio_to_{b}_bound": _mean_ci(list(g.ratios[b].values())) for b in BOUNDS},
            "reduction_vs_baseline": red,
            "means": {c: round_record(float(np.mean(v))) for c, v in g.counts.items()},
            "totals": {c: int(sum(v)) for c, v in g.counts.items()
                       if c in ("ownership_violations", "double_covered_cells")},
        })
    return {
        "study": name,
        "trials": trials,
        "seed": seed,
        "overrides": list(overrides),
        "confidence": CONFIDENCE,
        "baseline": layout.baseline,
        "figures": list(layout.figures),
        "sweep": ({"key": layout.sweep_key, "values": list(layout.sweep_values),
                   "arms": [a for a in layout.arms if a in layout.swept]}
                  if layout.sweep_key else None),
        "groups": out,
    }


def markdown_table(summary: Mapping[str, Any]) -> str:
    """The summary as a Markdown table (printed at the end of a study, kept as summary.md),
    then a line saying the seed and the command line's ``--set``; the change against the
    baseline as every picture of a study says it (:func:`change_text`)."""
    sweep = summary.get("sweep")
    head = ["arm"] + (["value"] if sweep else []) + [
        "completed", "coverage time mean +- std (s)", "change of mean time vs baseline [95% CI]",
        "total distance mean (m)", *(f"ratio to {b} bound [95% CI]" for b in BOUNDS)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for g in summary["groups"]:
        ct, dist = g["coverage_time_s"], g["total_distance_m"]
        time_txt = "-" if ct is None else f"{ct['mean']:.0f}"
        if ct is not None and ct["std"] is not None:
            time_txt += f" +- {ct['std']:.0f}"
        red_txt = ("(baseline)" if g["arm"] == summary.get("baseline")
                   else change_text(g["reduction_vs_baseline"]))
        cells = [g["arm"]] + ([_value_text(g["sweep_value"])] if sweep else []) + [
            f"{g['completed']}/{g['n']}", time_txt, red_txt,
            "-" if dist is None else f"{dist['mean']:.0f}",
            *(ratio_text(g[f"ratio_to_{b}_bound"]) for b in BOUNDS)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n\n" + caption(summary) + "\n"


def ratio_text(ratio: Mapping[str, Any] | None) -> str:
    """A mean ratio to a bound as the tables show it: ``1.36 [1.34, 1.38]``."""
    if ratio is None:
        return "-"
    ci = ratio["ci95"]
    return f"{ratio['mean']:.2f}" + ("" if ci is None else f" [{ci[0]:.2f}, {ci[1]:.2f}]")


def _value_text(v: Any) -> str:
    return "-" if v is None else (str(v) if isinstance(v, int | float | str) else sweep_label(v))
