"""An animated GIF of one run's coverage (``mdcpp run ... --animate`` writes ``coverage.gif``).

Frames are evenly spaced in simulated time from 0 to the end of the run. A cell fills in with
its covering robot's colour at the moment it was covered (``World.covered_at``), target cells are
dots, each robot is a marker trailing its path so far, and a label gives the simulated time.

Robot positions are interpolated linearly between the body's waypoints (the ends of its leg
parts). A robot that waited before a part is drawn as moving slowly over the wait instead of
standing still and then moving; the cells' colours, which carry the result, are exact.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mdcpp_sim.output.colours import rgb, robot_colour
from mdcpp_sim.output.records import AtomicFile

if TYPE_CHECKING:
    from mdcpp_sim.kernel.simulation import RunOutcome

FRAMES = 80  # frames in motion, plus HOLD copies of the last one
HOLD = 10
FPS = 15


def robot_positions(waypoints: list[tuple[float, tuple[float, float]]],
                    times: np.ndarray) -> np.ndarray:
    """Positions (len(times) x 2) interpolated between waypoints, held before and after."""
    ts = np.array([t for t, _ in waypoints], dtype=float)
    ps = np.array([p for _, p in waypoints], dtype=float)
    return np.column_stack([np.interp(times, ts, ps[:, 0]), np.interp(times, ts, ps[:, 1])])


def frame_times(end: float, frames: int) -> np.ndarray:
    """``frames`` simulated times from 0 to ``end`` inclusive."""
    return np.linspace(0.0, max(end, 0.0), frames)


def write_animation(path: Path, outcome: RunOutcome) -> None:
    """Write the run's coverage over time as a GIF of :data:`FRAMES` frames (and :data:`HOLD`
    copies of the last) at ``path``, via a temporary name."""
    # here: the report imports this module for the helpers above, and needs no matplotlib
    from matplotlib.animation import PillowWriter

    from mdcpp_sim.output.figures import OBSTACLE, plt

    world, r = outcome.world, outcome.result
    grid = world.grid
    ids = sorted(outcome.bodies)
    colour = {robot_id: robot_colour(k) for k, robot_id in enumerate(ids)}
    tint = {robot_id: 1.0 - 0.45 * (1.0 - np.array(rgb(colour[robot_id])) / 255)
            for robot_id in ids}
    end = float(r["coverage_time_s"] if r["completed"] else r["end_time_s"])
    times = frame_times(end, FRAMES)
    order = sorted(world.covered_at.items(), key=lambda kv: kv[1])
    pos = {robot_id: robot_positions(outcome.bodies[robot_id].waypoints, times) for robot_id in ids}

    fig, ax = plt.subplots(figsize=(5.6, 5.0), dpi=80)
    image = np.ones((grid.ny, grid.nx, 3))
    for i, j in grid.blocked:  # obstacles (docs/model.md, "Maps"), as in coverage.png
        image[j, i] = np.array(OBSTACLE) / 255
    shown = ax.imshow(image, origin="lower", extent=(0, grid.width, 0, grid.height),
                      interpolation="nearest", zorder=0)
    c = grid.cell
    ax.vlines([k * c for k in range(grid.nx + 1)], 0, grid.height, colors="#cccccc", lw=0.3)
    ax.hlines([k * c for k in range(grid.ny + 1)], 0, grid.width, colors="#cccccc", lw=0.3)
    if world.targets:
        tx, ty = zip(*[((i + 0.5) * c, (j + 0.5) * c) for i, j in sorted(world.targets)],
                     strict=True)
        ax.scatter(tx, ty, marker="o", s=4, color="black", zorder=2)
    trails = {robot_id: ax.plot([], [], color=colour[robot_id], lw=1.0, zorder=3)[0]
              for robot_id in ids}
    marks = {robot_id: ax.plot([], [], "o", color=colour[robot_id], mec="black", ms=7, zorder=4,
                          label=f"robot {robot_id}")[0] for robot_id in ids}
    ax.set_xlim(0, grid.width)
    ax.set_ylim(0, grid.height)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, frameon=False)
    label = ax.set_title("", fontsize=9)
    fig.subplots_adjust(left=0.02, right=0.80, bottom=0.03, top=0.92)

    head = f"{r['scenario']} - {r['algorithm']['name']} - seed {r['seed']}"
    writer = PillowWriter(fps=FPS)
    try:
        with AtomicFile(path, ".part.gif") as tmp, writer.saving(fig, str(tmp), dpi=80):
            filled = 0
            for k, t in enumerate(times):
                while filled < len(order) and order[filled][1] <= t + 1e-9:
                    (i, j), _ = order[filled]
                    image[j, i] = tint[world.covered_by[(i, j)]]
                    filled += 1
                shown.set_data(image)
                for robot_id in ids:
                    p = pos[robot_id]
                    trails[robot_id].set_data(p[: k + 1, 0], p[: k + 1, 1])
                    marks[robot_id].set_data([p[k, 0]], [p[k, 1]])
                label.set_text(f"{head}\nt = {t:7.1f} s, {filled}/{grid.n_cells} cells covered")
                writer.grab_frame()
            for _ in range(HOLD):
                writer.grab_frame()
    finally:
        plt.close(fig)
