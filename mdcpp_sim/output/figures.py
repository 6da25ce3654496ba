"""Pictures of a run: the coverage map with trajectories (the paper's Fig. 2).

Matplotlib with the non-interactive Agg backend; nothing here needs a screen. This module is
where the backend is chosen: the animation and the study figures take ``plt`` from here.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import to_rgb  # noqa: E402

from mdcpp_sim.api.grid import Cell, Grid, Point  # noqa: E402
from mdcpp_sim.output.records import AtomicFile  # noqa: E402

if TYPE_CHECKING:
    from mdcpp_sim.kernel.simulation import RunOutcome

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
    image = np.ones((grid.ny, grid.nx, 3))  # white, then each robot's cells in a light tint
    for rid, cells in cells_by_robot.items():
        tint = 1.0 - 0.3 * (1.0 - np.array(to_rgb(colour[rid])))
        for i, j in cells:
            image[j, i] = tint
    ax.imshow(image, origin="lower", extent=(0, grid.width, 0, grid.height),
              interpolation="nearest", zorder=0)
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
    xs, ys = [k * c for k in range(grid.nx + 1)], [k * c for k in range(grid.ny + 1)]
    ax.vlines(xs, 0, grid.height, colors="#bbbbbb", lw=0.4, zorder=1)
    ax.hlines(ys, 0, grid.width, colors="#bbbbbb", lw=0.4, zorder=1)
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
        fig.subplots_adjust(left=0.09, right=0.80, bottom=0.09, top=0.93)
    except BaseException:
        plt.close(fig)
        raise
    save_png(fig, path)


def save_png(fig: plt.Figure, path: Path) -> None:
    """Save ``fig`` as a PNG at ``path`` (via a temporary name), then close it."""
    try:
        with AtomicFile(path, ".part.png") as tmp:
            fig.savefig(tmp)
    finally:
        plt.close(fig)


def write_run_figures(out: Path, outcome: RunOutcome, snapshots: int | None) -> None:
    """``coverage.png`` at the end, and the first partition and one snapshot per committed round
    of Algorithm 2 (the first ``snapshots`` of them; None for all) under ``partitions/``; a
    round's title says how many cells changed owner in it."""
    w, r = outcome.world, outcome.result
    by_robot: dict[int, list] = {rid: [] for rid in outcome.bodies}
    for cell, rid in w.covered_by.items():
        by_robot[rid].append(cell)
    if r["completed"]:
        status = f"covered in {r['coverage_time_s']:.0f} s"
    else:
        status = f"incomplete: {r['cells_covered']}/{r['cells_total']} cells"
    head = f"{r['scenario']} - {r['algorithm']} - seed {r['seed']}"
    save_coverage_figure(out / "coverage.png", w.grid, w.targets, by_robot,
                         trajectories(outcome), f"{head}: {status}")
    shots = w.partitions if snapshots is None else w.partitions[:snapshots]
    if shots:
        (out / "partitions").mkdir(exist_ok=True)
    goals: dict[int, Cell] = {}
    for k, snap in enumerate(shots):
        e = snap.event
        goals.update({int(i): tuple(g) for i, g in e.get("goals", {}).items()})
        owners = {rid: [c for c in cells if c not in snap.covered]
                  for rid, cells in snap.owners.items()}
        for rid, cells in e["cells"].items():  # the round's result, as its leader decided it
            mine = set(owners.get(int(rid), ())) | {tuple(c) for c in cells}
            if e.get("initial"):
                mine.add(goals[int(rid)])  # the goal is the first leg's cell, locked
            owners[int(rid)] = sorted(mine)
        what = ("first partition" if e.get("initial")
                else f"round {k} ({snap.cells_moved} cells moved)")
        title = (f"{head}: {what} at t = {e['t']:.1f} s, members "
                 f"{', '.join(str(m) for m in e['members'])}")
        save_coverage_figure(out / "partitions" / f"partition_{k:03d}.png", w.grid, w.targets,
                             owners, trajectories(outcome, until=e["t"]), title, goals)


def trajectories(outcome: RunOutcome, until: float | None = None) -> dict[int, list[Point]]:
    """Each robot's waypoints (leg-part ends), up to time ``until``."""
    return {rid: [p for t, p in b.waypoints if until is None or t <= until]
            for rid, b in outcome.bodies.items()}
