"""Pictures of a study (matplotlib, Agg backend), one file named for the study,
``<study name>.png`` (:func:`~mdcpp_sim.studies.layout.figure_name`):

- a study without a sweep, in the form of the paper's Fig. 4: per arm, a bar of the mean
  coverage time with a box plot of the trials over it, and the change of the mean against the
  baseline; beside it the same for the total distance travelled;
- a study with a sweep: mean coverage time and mean total distance against the swept value,
  one line per swept arm with its 95 % t-interval as a band; an arm outside the sweep (a floor
  such as sweeping) is a horizontal line with its band.

Each arm has the colour it has in the study page, and the change is worded as in
``summary.md`` (:mod:`mdcpp_sim.output.comparison`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from mdcpp_sim.output.comparison import arm_colours, change_text
from mdcpp_sim.output.figures import plt, save_png
from mdcpp_sim.studies.layout import Layout, figure_name
from mdcpp_sim.studies.stats import Group, collect

_METRICS = (("coverage_time_s", "time", "coverage time (s)"),
            ("total_distance_m", "distance", "total distance (m)"))


def write_study_figures(out: Path, summary: Mapping[str, Any],
                        rows: Sequence[Mapping[str, str]], layout: Layout) -> list[Path]:
    """Write the study's figure into ``out``; returns its path in a list."""
    path = out / figure_name(summary["study"])
    colour = arm_colours(layout.arms, rows)
    if layout.sweep_key is None:
        write_arms_figure(path, summary, collect(rows, layout), layout, colour)
    else:
        write_sweep_figure(path, summary, layout, colour)
    return [path]


def write_arms_figure(path: Path, summary: Mapping[str, Any],
                      groups: Mapping[tuple[str, str], Group], layout: Layout,
                      colour: Mapping[str, str]) -> None:
    """Bars of the mean with box plots over trials, per arm: coverage time, then distance."""
    by_arm = {g["arm"]: g for g in summary["groups"]}
    arms = list(layout.arms)
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.6), dpi=110)
    for ax, (key, attr, label) in zip(axes, _METRICS, strict=True):
        xs = list(range(len(arms)))
        means = [(by_arm[a][key] or {}).get("mean") or 0.0 for a in arms]
        ax.bar(xs, means, width=0.7, color=[colour[a] for a in arms], alpha=0.45,
               edgecolor=[colour[a] for a in arms], label="mean")
        samples = [list(getattr(groups[(a, "")], attr).values()) for a in arms]
        keep = [k for k, s in enumerate(samples) if s]
        if keep:
            ax.boxplot([samples[k] for k in keep], positions=[xs[k] for k in keep], widths=0.35,
                       showfliers=True, flierprops={"markersize": 3, "alpha": 0.5},
                       medianprops={"color": "black"}, manage_ticks=False)
        if attr == "time":
            for x, a in zip(xs, arms, strict=True):
                red = by_arm[a]["reduction_vs_baseline"]
                if red is not None:
                    top = max(samples[x]) if samples[x] else means[x]
                    ax.annotate(change_text(red, interval=False), (x, top), ha="center",
                                va="bottom", fontsize=8, xytext=(0, 3),
                                textcoords="offset points")
        _arm_ticks(ax, xs, arms)
        ax.set_ylabel(label)
        ax.set_ylim(bottom=0)
        ax.grid(axis="y", alpha=0.3)
    n = max((g["n"] for g in summary["groups"]), default=0)
    base = f", change of the mean vs {layout.baseline}" if layout.baseline else ""
    fig.suptitle(f"{summary['study']}: {n} trials per arm (bars: mean, boxes: trials{base})",
                 fontsize=10)
    fig.tight_layout()
    save_png(fig, path)


def _arm_ticks(ax: Any, xs: list[int], arms: list[str]) -> None:
    """The arms' names under their bars: slanted a little, or, when there are many or long
    ones that would run into each other, steeply and ending at their bar."""
    if len(arms) * max(map(len, arms), default=0) > 80:
        ax.set_xticks(xs, arms, rotation=40, ha="right", rotation_mode="anchor")
    else:
        ax.set_xticks(xs, arms, rotation=20)


def _numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def write_sweep_figure(path: Path, summary: Mapping[str, Any], layout: Layout,
                       colour: Mapping[str, str]) -> None:
    """Mean coverage time and distance against the swept value, with 95 % bands per arm."""
    values = list(layout.sweep_values)
    numeric = _numeric(values)
    xs = [float(v) for v in values] if numeric else list(range(len(values)))
    log = numeric and min(xs) > 0 and max(xs) / min(xs) >= 20
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.4), dpi=110)
    for ax, (key, _, label) in zip(axes, _METRICS, strict=True):
        for arm in layout.arms:
            rows = [g for g in summary["groups"] if g["arm"] == arm]
            if arm in layout.swept:
                pts = [(x, g[key]) for x, v in zip(xs, values, strict=True) for g in rows
                       if g["sweep_value"] == v and g[key] is not None]
                if not pts:
                    continue
                px = [p for p, _ in pts]
                ax.plot(px, [d["mean"] for _, d in pts], "o-", color=colour[arm], label=arm,
                        ms=4)
                bands = [(p, d["ci95"]) for p, d in pts if d["ci95"] is not None]
                if bands:
                    ax.fill_between([p for p, _ in bands], [c[0] for _, c in bands],
                                    [c[1] for _, c in bands], color=colour[arm], alpha=0.2)
            elif rows and rows[0][key] is not None:
                d = rows[0][key]
                ax.axhline(d["mean"], color=colour[arm], ls="--", label=f"{arm} (not swept)")
                if d["ci95"] is not None:
                    ax.axhspan(d["ci95"][0], d["ci95"][1], color=colour[arm], alpha=0.15)
        if log:
            ax.set_xscale("log")
        if not numeric:
            ax.set_xticks(xs, [str(v) for v in values], rotation=20)
        ax.set_xlabel(layout.sweep_axis or layout.sweep_key or "")
        ax.set_ylabel(label)
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, frameon=False)
    n = max((g["n"] for g in summary["groups"]), default=0)
    fig.suptitle(f"{summary['study']}: mean over {n} trials, bands: 95 % t-interval of the mean",
                 fontsize=10)
    fig.tight_layout()
    save_png(fig, path)
