"""Pictures of a run: the coverage map with trajectories (the paper's Fig. 2).

Matplotlib with the non-interactive Agg backend; nothing here needs a screen.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from mdcpp_sim.grid import Cell, Grid, Point  # noqa: E402

if TYPE_CHECKING:
    from mdcpp_sim.simulation import RunOutcome

ROBOT_COLOURS = [
    "#1f77b4",
    "#d62728",
    "#2ca02c",
    "#ff7f0e",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#17becf",
    "#bcbd22",
    "#7f7f7f",
]


def robot_colour(index: int) -> str:
    return ROBOT_COLOURS[index % len(ROBOT_COLOURS)]


def draw_map(
    ax: plt.Axes,
    grid: Grid,
    targets: frozenset[Cell],
    cells_by_robot: Mapping[int, Sequence[Cell]],
    paths: Mapping[int, Sequence[Point]],
    goals: Mapping[int, Cell] | None = None,
) -> None:
    """Cells in their robot's colour, target cells marked, trajectories as lines."""
    c = grid.cell
    order = sorted(set(cells_by_robot) | set(paths))
    colour = {rid: robot_colour(k) for k, rid in enumerate(order)}
    for rid, cells in cells_by_robot.items():
        for i, j in cells:
            ax.add_patch(Rectangle((i * c, j * c), c, c, facecolor=colour[rid], alpha=0.28, lw=0))
    if targets:
        tx, ty = zip(*[((i + 0.5) * c, (j + 0.5) * c) for i, j in sorted(targets)], strict=True)
        ax.scatter(tx, ty, marker="o", s=9, color="black", zorder=3, label="target cell")
    for rid in order:
        pts = paths.get(rid, ())
        if pts:
            xs, ys = zip(*pts, strict=True)
            ax.plot(xs, ys, color=colour[rid], lw=1.2, label=f"robot {rid}")
    for i, j in (goals or {}).values():
        ax.plot((i + 0.5) * c, (j + 0.5) * c, marker="s", color="black", ms=7)
    ax.set_xlim(0, grid.width)
    ax.set_ylim(0, grid.height)
    ax.set_xticks([k * c for k in range(grid.nx + 1)], minor=True)
    ax.set_yticks([k * c for k in range(grid.ny + 1)], minor=True)
    ax.grid(which="minor", color="#bbbbbb", lw=0.4)
    ax.set_axisbelow(False)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if order:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)


def save_coverage_figure(
    path: Path,
    grid: Grid,
    targets: frozenset[Cell],
    cells_by_robot: Mapping[int, Sequence[Cell]],
    paths: Mapping[int, Sequence[Point]],
    title: str,
    goals: Mapping[int, Cell] | None = None,
) -> None:
    """Write one map (coverage at the end, or a partition snapshot) as a PNG."""
    fig, ax = plt.subplots(figsize=(7.2, 6.0), dpi=110)
    try:
        draw_map(ax, grid, targets, cells_by_robot, paths, goals)
        ax.set_title(title, fontsize=10)
        fig.tight_layout()
        tmp = path.with_name(path.name + ".part.png")
        fig.savefig(tmp)
        tmp.replace(path)
    finally:
        plt.close(fig)


def write_run_figures(out: Path, outcome: RunOutcome) -> None:
    """``coverage.png``: each robot's covered cells in its colour and its trajectory."""
    w, r = outcome.world, outcome.result
    by_robot: dict[int, list] = {rid: [] for rid in outcome.bodies}
    for cell, rid in w.covered_by.items():
        by_robot[rid].append(cell)
    paths = {rid: [p for _, p in b.waypoints] for rid, b in outcome.bodies.items()}
    if r["completed"]:
        status = f"covered in {r['coverage_time_s']:.0f} s"
    else:
        status = f"incomplete: {r['cells_covered']}/{r['cells_total']} cells"
    title = f"{r['scenario']} - {r['algorithm']} - seed {r['seed']}: {status}"
    save_coverage_figure(out / "coverage.png", w.grid, w.targets, by_robot, paths, title)
