"""Pictures of a run: the coverage map with trajectories (the paper's Fig. 2) and the partition
snapshots, drawn straight from arrays with Pillow.

A run writes up to 25 maps (``coverage.png`` and 24 snapshots by default). Building a
matplotlib figure for each cost about 0.12 s a map and importing pyplot 0.3-0.6 s, three
quarters of the paper's whole run; here the frame, axes, legend, grid lines and target dots are
drawn once into a :class:`MapCanvas`, and each map only pastes its cell colours (an
``ny x nx`` array scaled up), draws its trajectories, goals and title, and writes the PNG.

Matplotlib (Agg backend, nothing needs a screen) stays for the animation and the study
figures: they take ``plt`` from here, which imports pyplot on first use, so a run that only
writes its maps never imports it.
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Mapping, Sequence
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from mdcpp_sim.api.grid import Cell, Grid, Point
from mdcpp_sim.errors import WriteError
from mdcpp_sim.output.colours import rgb, robot_colour
from mdcpp_sim.output.records import AtomicFile
from mdcpp_sim.output.replay import PartitionNamer

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from mdcpp_sim.kernel.simulation import RunOutcome
    from mdcpp_sim.kernel.world import PartitionSnapshot

SIZE = (792, 660)  # pixels, as the matplotlib figure these maps replace (7.2 x 6.0 in, 110 dpi)
AXES = (0.09, 0.07, 0.80, 0.93)  # left, top, right, bottom of the axes box, fractions of SIZE
TINT = 0.3  # a robot's cells: its colour mixed 30 % into white
GRID_LINE = (187, 187, 187)
OBSTACLE = (90, 90, 90)  # blocked cells (docs/model.md, "Maps")
MIN_GRID_PX = 4  # cells narrower than this (pixels) get no grid lines: they would be a grey mass
PNG_LEVEL = 1  # zlib level: flat colours compress well at once; level 6 costs 5x the time


def __getattr__(name: str) -> Any:
    """``plt``: matplotlib's pyplot with the Agg backend, imported on first use."""
    if name == "plt":
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot

        return matplotlib.pyplot
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def save_png(fig: Figure, path: Path) -> None:
    """Save the matplotlib figure ``fig`` as a PNG at ``path`` (via a temporary name), then
    close it."""
    import matplotlib.pyplot as plt

    try:
        with AtomicFile(path, ".part.png") as tmp:
            fig.savefig(tmp)
    finally:
        plt.close(fig)


def tint(colour: str) -> np.ndarray:
    """A robot's cell colour: :data:`TINT` of its colour over white."""
    return np.rint(255 - TINT * (255 - np.array(rgb(colour), dtype=float))).astype(np.uint8)


@lru_cache(maxsize=8)
def font(px: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """DejaVu Sans (matplotlib's own font file, found without importing matplotlib) at ``px``
    pixels; Pillow's built-in font if it is missing."""
    spec = importlib.util.find_spec("matplotlib")
    for folder in (spec.submodule_search_locations or []) if spec else []:
        path = Path(folder) / "mpl-data" / "fonts" / "ttf" / "DejaVuSans.ttf"
        if path.exists():
            return ImageFont.truetype(str(path), px)
    return ImageFont.load_default(px)


def nice_ticks(top: float, most: int = 9) -> list[float]:
    """Tick values from 0 to ``top`` at a step of 1, 2, 2.5 or 5 times a power of ten, at most
    ``most`` of them (matplotlib's choice for these axes)."""
    raw = top / (most - 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw * (1 - 1e-9))
    return [k * step for k in range(int(top / step + 1e-9) + 1)]


def tick_label(value: float) -> str:
    return f"{value:.10g}"


class MapCanvas:
    """One grid's map: the parts every map of a run shares, drawn once (:meth:`render` draws a
    map over a copy)."""

    def __init__(self, grid: Grid, targets: frozenset[Cell], robots: Sequence[int]) -> None:
        self.grid = grid
        self.colour = {robot_id: robot_colour(k) for k, robot_id in enumerate(robots)}
        self.tints = {robot_id: tint(c) for robot_id, c in self.colour.items()}
        w, h = SIZE
        left, top, right, bottom = (AXES[0] * w, AXES[1] * h, AXES[2] * w, AXES[3] * h)
        self.scale = min((right - left) / grid.width, (bottom - top) / grid.height)  # px/m
        self.pw, self.ph = round(grid.width * self.scale), round(grid.height * self.scale)
        self.x0 = round((left + right - self.pw) / 2)
        self.y0 = round((top + bottom - self.ph) / 2)  # the top edge of the plot, in pixels
        self.background = self._background()
        self._layers(targets)
        self.palette = self._palette()
        self.background_px = np.asarray(
            self.background.quantize(palette=self.palette, dither=Image.Dither.NONE)).copy()

    def px(self, x: float, y: float) -> tuple[float, float]:
        """Pixel position of the point (x, y) metres."""
        return self.x0 + x * self.scale, self.y0 + self.ph - y * self.scale

    def _background(self) -> Image.Image:
        """White, the axes' frame, ticks and labels, and the legend."""
        g, img = self.grid, Image.new("RGB", SIZE, "white")
        d, small, normal = ImageDraw.Draw(img), font(12), font(15)
        x1, y1 = self.x0 + self.pw, self.y0 + self.ph
        for v in nice_ticks(g.width):
            x = round(self.px(v, 0)[0])
            d.line([(x, y1), (x, y1 + 4)], fill="black")
            d.text((x, y1 + 6), tick_label(v), fill="black", font=small, anchor="mt")
        for v in nice_ticks(g.height):
            y = round(self.px(0, v)[1])
            d.line([(self.x0 - 4, y), (self.x0, y)], fill="black")
            d.text((self.x0 - 7, y), tick_label(v), fill="black", font=small, anchor="rm")
        d.text(((self.x0 + x1) / 2, y1 + 24), "x (m)", fill="black", font=normal, anchor="mt")
        label = Image.new("L", (60, 20), 0)
        ImageDraw.Draw(label).text((30, 10), "y (m)", fill=255, font=normal, anchor="mm")
        label = label.rotate(90, expand=True)
        img.paste(Image.new("RGB", label.size, "black"), (self.x0 - 62, (self.y0 + y1) // 2 - 30),
                  label)
        lx, ly = round(x1 + 0.01 * SIZE[0]) + 6, self.y0 + 8
        d.ellipse([lx + 10, ly - 2, lx + 14, ly + 2], fill="black")
        d.text((lx + 36, ly), "target cell", fill="black", font=small, anchor="lm")
        for robot_id, colour in self.colour.items():
            ly += 20
            d.line([(lx, ly), (lx + 24, ly)], fill=colour, width=2)
            d.text((lx + 36, ly), f"robot {robot_id}", fill="black", font=small, anchor="lm")
        if g.blocked:
            ly += 20
            d.rectangle([lx + 6, ly - 6, lx + 18, ly + 6], fill=OBSTACLE)
            d.text((lx + 36, ly), "obstacle", fill="black", font=small, anchor="lm")
        self.legend_next = (lx, ly + 20)  # where a map's own legend entries go (render)
        return img

    def _layers(self, targets: frozenset[Cell]) -> None:
        """Which cell each plot pixel shows, the grid lines' pixels (over the cells, under the
        paths) and the target dots (over the paths), as arrays and a mask."""
        g, c, s = self.grid, self.grid.cell, self.scale
        across = (np.arange(self.pw) + 0.5) / (s * c)
        up = (self.ph - np.arange(self.ph) - 0.5) / (s * c)  # pixel rows run top to bottom
        self.cols = np.minimum(across.astype(np.intp), g.nx - 1)
        self.rows = np.minimum(up.astype(np.intp), g.ny - 1)
        self.grid_x = self.grid_y = np.zeros(0, dtype=np.intp)  # pixel columns, rows
        if c * s >= MIN_GRID_PX:
            xs = np.rint(np.arange(g.nx + 1) * c * s).astype(np.intp)
            ys = self.ph - np.rint(np.arange(g.ny + 1) * c * s).astype(np.intp)
            self.grid_x, self.grid_y = np.clip(xs, 0, self.pw - 1), np.clip(ys, 0, self.ph - 1)
        self.dots = Image.new("L", (self.pw + 1, self.ph + 1), 0)
        d, r = ImageDraw.Draw(self.dots), min(2.3, c * s / 4)
        for i, j in targets:
            x, y = (i + 0.5) * c * s, self.ph - (j + 0.5) * c * s
            if r >= 1:
                d.ellipse([x - r, y - r, x + r, y + r], fill=255)
            else:
                d.point((x, y), fill=255)

    def _palette(self) -> Image.Image:
        """The maps' colours: white, black, the grid's grey, each robot's colour and tint, and
        14 greys for anti-aliased text. A map is drawn in palette indices and written as a
        palette PNG: a third of the bytes to fill, filter and compress of an RGB one, and no
        colour is lost (everything but text is drawn in these colours exactly)."""
        colours = [(255, 255, 255), (0, 0, 0), GRID_LINE]
        for robot_id, colour in self.colour.items():
            colours += [rgb(colour), tuple(int(v) for v in self.tints[robot_id])]
        if self.grid.blocked:  # only on a map: an open grid's figures stay as they were
            colours.append(OBSTACLE)
        colours = list(dict.fromkeys(colours))  # at most 3 + 2 x 10 (the colours repeat)
        colours += [(v, v, v) for v in range(17, 255, 17)]  # apart, as Pillow's palette
        # cache needs (it maps boxes of nearby colours to one entry)
        self.index = {col: k for k, col in reversed(list(enumerate(colours)))}
        greys = np.array([k for k, col in enumerate(colours) if col[0] == col[1] == col[2]])
        levels = np.array([colours[k][0] for k in greys])
        nearest = np.abs(np.arange(256)[:, None] - levels[None, :]).argmin(axis=1)
        self.grey = greys[nearest].astype(np.uint8)  # a grey level's nearest palette index
        pal = Image.new("P", (1, 1))
        pal.putpalette([v for col in colours for v in col])
        return pal

    def render(self, path: Path, cells_by_robot: Mapping[int, Sequence[Cell]],
               paths: Mapping[int, Sequence[Point]], title: str,
               goals: Mapping[int, Cell] | None = None,
               failed: Mapping[int, Point] | None = None,
               outlined: Sequence[Cell] = ()) -> None:
        """Write one map as a PNG at ``path`` (via a temporary name): each robot's cells in its
        tint, the grid and target cells, trajectories as lines, goals as black squares, where
        robots failed as black crosses, ``outlined`` cells (taken over from a silent robot)
        framed in black."""
        g, c, (x0, y0) = self.grid, self.grid.cell, (self.x0, self.y0)
        cells = np.zeros((g.ny, g.nx), dtype=np.uint8)  # palette indices: 0 is white
        for robot_id, mine in cells_by_robot.items():
            if mine:
                ij = np.asarray(mine, dtype=np.intp).reshape(-1, 2)
                cells[ij[:, 1], ij[:, 0]] = self.index[tuple(int(v) for v in self.tints[robot_id])]
        if g.blocked:
            ij = np.asarray(sorted(g.blocked), dtype=np.intp)
            cells[ij[:, 1], ij[:, 0]] = self.index[OBSTACLE]
        plot = cells[self.rows][:, self.cols]
        plot[:, self.grid_x] = self.index[GRID_LINE]
        plot[self.grid_y, :] = self.index[GRID_LINE]
        pixels = self.background_px.copy()
        pixels[y0:y0 + self.ph, x0:x0 + self.pw] = plot
        self._title(pixels, title)
        img = Image.fromarray(pixels)
        img.putpalette(self.palette.getpalette())  # now a "P" image: inks are palette indices
        d, black = ImageDraw.Draw(img), self.index[(0, 0, 0)]
        d.rectangle([x0, y0, x0 + self.pw, y0 + self.ph], outline=black)
        for robot_id, colour in self.colour.items():
            pts = [self.px(x, y) for x, y in paths.get(robot_id, ())]
            if len(pts) > 1:
                d.line(pts, fill=self.index[rgb(colour)], width=2, joint="curve")
        for i, j in (goals or {}).values():
            x, y = self.px((i + 0.5) * c, (j + 0.5) * c)
            d.rectangle([x - 5, y - 5, x + 5, y + 5], fill=black)
        for i, j in outlined:
            xa, ya = self.px(i * c, (j + 1) * c)
            xb, yb = self.px((i + 1) * c, j * c)
            d.rectangle([xa + 2, ya + 2, xb - 2, yb - 2], outline=black, width=2)
        for x, y in (failed or {}).values():
            self._cross(d, *self.px(x, y), black)
        lx, ly = self.legend_next
        small = font(12)
        if failed:
            self._cross(d, lx + 12, ly, black)
            d.text((lx + 36, ly), "robot failed", fill=black, font=small, anchor="lm")
            ly += 20
        if outlined:
            d.rectangle([lx + 5, ly - 7, lx + 19, ly + 7], outline=black, width=2)
            d.text((lx + 36, ly), "taken over", fill=black, font=small, anchor="lm")
        img.paste(black, (x0, y0), self.dots)
        with AtomicFile(path, ".part.png") as tmp:
            img.save(tmp, format="PNG", compress_level=PNG_LEVEL)

    @staticmethod
    def _cross(d: ImageDraw.ImageDraw, x: float, y: float, ink: int) -> None:
        """A black cross centred on pixel (x, y): where a robot failed."""
        d.line([x - 7, y - 7, x + 7, y + 7], fill=ink, width=3)
        d.line([x - 7, y + 7, x + 7, y - 7], fill=ink, width=3)

    def _title(self, pixels: np.ndarray, title: str) -> None:
        """Write ``title`` (anti-aliased, in the palette's greys) into the white band above the
        plot of ``pixels``: centred over the plot, moved right as far as it must to start
        inside the image; too long for the image, it starts at the left edge."""
        band = Image.new("L", (SIZE[0], self.y0), 0)
        d, text = ImageDraw.Draw(band), font(15)
        width = d.textlength(title, font=text)
        if width > SIZE[0] - 8:
            d.text((4, self.y0 / 2), title, fill=255, font=text, anchor="lm")
        else:
            centre = min(max(self.x0 + self.pw / 2, 4 + width / 2), SIZE[0] - 4 - width / 2)
            d.text((centre, self.y0 / 2), title, fill=255, font=text, anchor="mm")
        ink = np.asarray(band)
        on = ink > 0
        pixels[: self.y0][on] = self.grey[255 - ink[on]]


def write_run_figures(out: Path, outcome: RunOutcome, snapshots: int | None) -> None:
    """``coverage.png`` at the end (a cross where a robot failed, cells taken over from a
    silent robot framed), and one snapshot per partition the algorithm wrote, the first and
    each re-partition (the first ``snapshots`` of them; None for all) under ``partitions/``;
    a re-partition's title names it as the algorithm does and says how many cells changed
    owner in it."""
    w, r = outcome.world, outcome.result
    by_robot: dict[int, list] = {robot_id: [] for robot_id in outcome.bodies}
    for cell, robot_id in w.covered_by.items():
        by_robot[robot_id].append(cell)
    if r["completed"]:
        status = f"covered in {r['coverage_time_s']:.0f} s"
    else:
        status = f"incomplete: {r['cells_covered']}/{r['cells_total']} cells"
    name = r["algorithm"]["name"]
    head = f"{r['scenario']} - {name} - seed {r['seed']}"
    canvas = MapCanvas(w.grid, w.targets, sorted(outcome.bodies))
    failed = {f["robot"]: outcome.bodies[f["robot"]].position() for f in r["failures"]}
    canvas.render(out / "coverage.png", by_robot, trajectories(outcome), f"{head}: {status}",
                  failed=failed, outlined=taken_over(w.partitions))
    shots = w.partitions if snapshots is None else w.partitions[:snapshots]
    namer = PartitionNamer(name)
    if shots:
        try:
            (out / "partitions").mkdir(exist_ok=True)
        except OSError as e:
            raise WriteError.of(out / "partitions", e) from None
    goals: dict[int, Cell] = {}
    for k, snap in enumerate(shots):
        e = snap.event
        goals.update({int(i): tuple(g) for i, g in e.get("goals", {}).items()})
        owners = {robot_id: [c for c in cells if c not in snap.covered]
                  for robot_id, cells in snap.owners.items()}
        for robot_id, cells in e["cells"].items():  # the partition's result, as its agent wrote it
            mine = set(owners.get(int(robot_id), ())) | {tuple(c) for c in cells}
            if e.get("initial"):
                mine.add(goals[int(robot_id)])  # the goal is the first leg's cell, locked
            owners[int(robot_id)] = sorted(mine)
        what = namer(e) + ("" if e.get("initial") else f" ({snap.cells_moved} cells moved)")
        title = (f"{head}: {what} at t = {e['t']:.1f} s, members "
                 f"{', '.join(str(m) for m in e['members'])}")
        canvas.render(out / "partitions" / f"partition_{k:03d}.png", owners,
                      trajectories(outcome, until=e["t"]), title, goals)


def taken_over(partitions: Sequence[PartitionSnapshot]) -> list[Cell]:
    """The cells a partition gave away from a silent robot (a failed or paused one, or one in a
    radio blackout, whose claim was dormant then): taken over by its teammates."""
    out: set[Cell] = set()
    for snap in partitions:
        if not snap.dormant:
            continue
        silent = {c: r for r, cells in snap.owners.items() if r in snap.dormant for c in cells}
        out.update(c for member, cells in snap.event["cells"].items() for c in map(tuple, cells)
                   if c in silent and silent[c] != int(member))
    return sorted(out)


def trajectories(outcome: RunOutcome, until: float | None = None) -> dict[int, list[Point]]:
    """Each robot's waypoints (leg-part ends), up to time ``until``."""
    return {robot_id: [p for t, p in b.waypoints if until is None or t <= until]
            for robot_id, b in outcome.bodies.items()}
