"""Map files: an occupancy grid (ROS ``map_server``) or a polygon with holes, read into
``grid.blocked`` (docs/scenario.md, "Maps").

A scenario's ``grid.map`` names a file, relative to the scenario file. :func:`resolve_map` reads
it when the scenario is validated (once the rest of the scenario is known good and within the
run budget) and replaces ``grid.map`` by the blocked cells it gives (added
to any ``grid.blocked`` the scenario lists itself), so that the resolved scenario, the one the
kernel sends its agents and writes into ``result.json``, is self-contained: an agent on another
machine never needs the file. Blocked cells are written as row runs (``{from: [i0, j], to:
[i1, j]}``, or ``[i, j]`` for a run of one).

- ``map_server``: the YAML of ROS's map_server (``image``, ``resolution``, ``origin``,
  ``negate``, ``occupied_thresh``, ``free_thresh``, ``mode``) and its PGM/PNG image, read with
  Pillow. A pixel is occupied when its occupancy ``p`` (``(255 - v) / 255``, or ``v / 255`` with
  ``negate: 1``; RGB channels averaged) is above ``occupied_thresh``, free below
  ``free_thresh``, unknown between (and outside the image). The cell side must be a whole number
  ``k`` of pixels, and the grid's corner (``grid.map.origin``, by default the map's own origin)
  a whole number of pixels from the map's origin. A cell's occupied fraction is the share of its
  ``k x k`` pixels that are occupied (unknown ones count as occupied unless ``unknown: free``).
- ``polygon``: a GeoJSON (Polygon, MultiPolygon, Feature or FeatureCollection) or WKT file in
  metres, the free area with its holes; ``grid.map.origin`` is where the grid's corner is in the
  polygon's coordinates (default [0, 0]). A cell's occupied fraction is the share of its area
  outside the free area. Rasterised with shapely.

A cell is blocked when its occupied fraction is more than ``occupied_fraction`` (by more than
:data:`TOLERANCE`): by default 0, so a cell with any occupied pixel, or any area outside a
polygon, is blocked and no obstacle thinner than a cell is lost. The grid's corner in the map's
frame goes into the resolved scenario as ``grid.origin`` (docs/scenario.md, "The map's frame").
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import Field

from mdcpp_sim.api.params import StrictModel
from mdcpp_sim.errors import Problem, ScenarioError
from mdcpp_sim.scenario.budget import MEMORY_MAX, Budget
from mdcpp_sim.scenario.validation import load_yaml, validate


class MapConfig(StrictModel):
    """``grid.map``: where the obstacles come from."""

    file: str
    format: Literal["map_server", "polygon"] | None = None  # None: by the file's extension
    # a cell is blocked when more than this share of it is occupied: 0, any occupied pixel
    occupied_fraction: Annotated[float, Field(ge=0, lt=1)] = 0.0
    origin: tuple[float, float] | None = None  # the grid's corner in the map's frame, metres
    unknown: Literal["blocked", "free"] = "blocked"  # map_server: unknown pixels


TOLERANCE = 1e-9
"""How far a cell's occupied fraction must exceed ``occupied_fraction`` for it to be blocked: a
polygon's area is computed in floating point, so a cell that only touches an obstacle's edge is
not blocked by its rounding."""


@dataclass(frozen=True)
class MapCells:
    """What a map file says of the grid's cells: each one's occupied fraction, ``(ny, nx)``,
    and where the grid's corner is in the map's frame (metres)."""

    fraction: np.ndarray
    corner: tuple[float, float]

    def blocked(self, occupied_fraction: float) -> np.ndarray:
        """The cells more than ``occupied_fraction`` occupied."""
        return self.fraction > occupied_fraction + TOLERANCE

    def dropped(self, occupied_fraction: float) -> int:
        """How many cells hold something occupied yet are left free by ``occupied_fraction``."""
        return int(np.count_nonzero((self.fraction > TOLERANCE)
                                    & ~self.blocked(occupied_fraction)))


MAP_SERVER_EXT = (".yaml", ".yml")
POLYGON_EXT = (".geojson", ".json", ".wkt")


MAP_PIXELS_MAX = 2**24
"""The most pixels a map_server image, and the grid's raster of it (the grid at the map's
resolution), may have under the default run budget: 16,777,216 (4096 x 4096), about 400 MiB
while it is read; scaled with the budget's memory (``--budget-factor``), unlimited without
one."""
MAP_FILE_BYTES_MAX = 2**24
"""The largest polygon file under the default run budget: 16 MiB (about a million vertices);
scaled with the budget's memory, unlimited without one."""


def map_config(raw: Any, source: str) -> MapConfig:
    """``grid.map`` validated; each problem names ``source`` and its field's whole path
    (``grid.map.file``), as a scenario's do, so that it can be blamed on a ``--set``."""
    try:
        return validate(MapConfig, raw, source)
    except ScenarioError as e:
        raise ScenarioError.of([Problem(p.source, "grid.map" + (
            "" if p.path == "(top level)" else f".{p.path}"), p.what) for p in e.problems]
                               ) from None


def resolve_map(bare: dict[str, Any], sc: Any, cfg: MapConfig, source: str,
                budget: Budget | None,
                say: Callable[[str], None] | None = None) -> dict[str, Any]:
    """``bare`` (a scenario's data without its ``grid.map``) with the map's blocked cells added
    to ``grid.blocked`` and the grid's corner in the map's frame as ``grid.origin``. ``sc`` is
    ``bare`` validated (so the grid is known good); ``cfg`` the map's config; ``budget`` bounds
    what reading the map may cost (None: no bound); ``say`` is told, in one line, of cells that
    hold something occupied and are left free by an ``occupied_fraction`` above 0.

    ``source`` is the scenario file (its folder is where a relative map path starts; a source
    that is not a file: the current folder). Problems are :class:`ScenarioError` naming
    ``source``, ``grid.map`` and the map file."""
    nx, ny, cell = sc.grid.nx, sc.grid.ny, sc.grid.cell
    base = Path(source).parent if Path(source).is_file() else Path.cwd()
    path = base / cfg.file
    where = f"{source}: grid.map.file: {path}"
    fmt = cfg.format or _format_of(path, where)
    if not path.is_file():
        raise ScenarioError(f"{where}: no such file")
    scale = None if budget is None else budget.memory_bytes / MEMORY_MAX
    try:
        with warnings.catch_warnings():  # what the libraries warn of is checked, and said once
            warnings.simplefilter("ignore")
            if fmt == "map_server":
                cells = read_map_server(path, nx, ny, cell, cfg,
                                        None if scale is None else MAP_PIXELS_MAX * scale)
            else:
                cells = read_polygon(path, nx, ny, cell, cfg,
                                     None if scale is None else MAP_FILE_BYTES_MAX * scale)
    except ScenarioError as e:
        raise ScenarioError(f"{source}: {e}") from None
    except MemoryError:
        raise ScenarioError(f"{where}: not enough memory to read the map for a {nx} x {ny} "
                            "grid") from None
    dropped = cells.dropped(cfg.occupied_fraction)
    if dropped and say is not None:
        what = "occupied pixels" if fmt == "map_server" else "area outside the free area"
        say(f"warning: {where}: {dropped} cell{'s' * (dropped > 1)} with {what} left free by "
            f"occupied_fraction {cfg.occupied_fraction:g} (the default, 0, blocks every cell "
            "with any)")
    runs = row_runs(cells.blocked(cfg.occupied_fraction))
    grid = bare["grid"]
    own = grid.get("blocked") or []
    if not isinstance(own, list):
        own = [own]  # the schema reports it
    return {**bare, "grid": {**grid, "blocked": [*own, *runs], "origin": list(cells.corner)}}


def _format_of(path: Path, where: str) -> str:
    ext = path.suffix.lower()
    if ext in MAP_SERVER_EXT:
        return "map_server"
    if ext in POLYGON_EXT:
        return "polygon"
    raise ScenarioError(f"{where}: cannot tell the map's format from '{ext}'; set grid.map.format "
                        f"(map_server: {', '.join(MAP_SERVER_EXT)}; polygon: "
                        f"{', '.join(POLYGON_EXT)})")


def row_runs(blocked: np.ndarray) -> list[Any]:
    """A ``(ny, nx)`` mask of blocked cells as row runs, bottom row first, left to right."""
    out: list[Any] = []
    for j in range(blocked.shape[0]):
        row = blocked[j]
        i = 0
        while i < len(row):
            if not row[i]:
                i += 1
                continue
            k = i
            while k + 1 < len(row) and row[k + 1]:
                k += 1
            out.append([i, j] if k == i else {"from": [i, j], "to": [k, j]})
            i = k + 1
    return out


# --- map_server ------------------------------------------------------------------------------


def read_map_server(path: Path, nx: int, ny: int, cell: float, cfg: MapConfig,
                    max_pixels: float | None = None) -> MapCells:
    """The cells of a map_server map (see the module doc); an image, or a raster of the grid
    at the map's resolution, of more than ``max_pixels`` pixels is refused before it is read
    or made."""
    where = f"grid.map.file: {path}"
    try:
        meta = load_yaml(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise ScenarioError(f"{where}: cannot read: {_one_line(e)}") from None
    if not isinstance(meta, dict):
        raise ScenarioError(f"{where}: a map_server map is a YAML mapping")

    def need(key: str, ok: Any, what: str) -> Any:
        if key not in meta:
            raise ScenarioError(f"{where}: '{key}' is missing")
        v = meta[key]
        if not ok(v):
            raise ScenarioError(f"{where}: '{key}' must be {what} (got {v!r})")
        return v

    def num(v: Any) -> bool:
        return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)

    image = need("image", lambda v: isinstance(v, str) and v, "a file name")
    res = float(need("resolution", lambda v: num(v) and v > 0, "a number of metres > 0"))
    origin = need("origin", lambda v: isinstance(v, list) and len(v) == 3 and all(map(num, v)),
                  "[x, y, yaw]")
    if origin[2] != 0:
        raise ScenarioError(f"{where}: origin yaw {origin[2]} is not supported (only 0: the "
                            "map's axes are the grid's)")
    negate = meta.get("negate", 0)
    if negate not in (0, 1) or isinstance(negate, bool):
        raise ScenarioError(f"{where}: 'negate' must be 0 or 1 (got {negate!r})")
    occ_t = meta.get("occupied_thresh", 0.65)
    free_t = meta.get("free_thresh", 0.196)
    for key, v in (("occupied_thresh", occ_t), ("free_thresh", free_t)):
        if not (num(v) and 0 <= v <= 1):
            raise ScenarioError(f"{where}: '{key}' must be a number in [0, 1] (got {v!r})")
    mode = meta.get("mode", "trinary")
    if mode not in ("trinary", "scale"):
        raise ScenarioError(f"{where}: mode {mode!r} is not supported (trinary or scale)")
    k = cell / res
    raster = k * k * nx * ny
    if not math.isfinite(raster) or (max_pixels is not None and raster > max_pixels):
        raise ScenarioError(f"{where}: the grid at the map's resolution ({res:g} m, {k:.6g} "
                            f"pixels a cell) is {raster:.3g} pixels, over the cap of "
                            f"{max_pixels:.0f} (docs/scenario.md, \"Maps\"; --budget-factor "
                            f"or --no-budget to read it anyway)")
    if k < 1 - 1e-9 or abs(k - round(k)) > 1e-6 * max(1.0, k):
        raise ScenarioError(f"{where}: the cell side {cell:g} m is not a whole number of the "
                            f"map's pixels (resolution {res:g} m, {k:g} pixels a cell)")
    k = round(k)
    gx, gy = cfg.origin if cfg.origin is not None else (origin[0], origin[1])
    off = []
    for name, g, o in (("x", gx, origin[0]), ("y", gy, origin[1])):
        px = (g - o) / res
        if abs(px - round(px)) > 1e-6 * max(1.0, abs(px)):
            raise ScenarioError(f"{where}: the grid's corner {name} = {g:g} m is not a whole "
                                f"number of pixels ({res:g} m) from the map's origin {o:g} m")
        off.append(round(px))
    pixels = _read_image(path.parent / image, f"{where}: image", max_pixels)
    p = pixels / 255.0 if negate else (255.0 - pixels) / 255.0
    occupied = p > occ_t
    unknown = ~occupied & ~(p < free_t)
    bad = occupied | (unknown if cfg.unknown == "blocked" else False)
    bad = bad[::-1]  # row 0 at the bottom, as j
    full = np.full((ny * k, nx * k), cfg.unknown == "blocked")  # outside the image: unknown
    h, w = bad.shape
    x0, y0 = off  # the grid's pixel (0, 0) in the image's
    sx, sy = max(0, x0), max(0, y0)
    ex, ey = min(w, x0 + nx * k), min(h, y0 + ny * k)
    if ex > sx and ey > sy:
        full[sy - y0:ey - y0, sx - x0:ex - x0] = bad[sy:ey, sx:ex]
    return MapCells(full.reshape(ny, k, nx, k).mean(axis=(1, 3)), (float(gx), float(gy)))


def _read_image(path: Path, where: str, max_pixels: float | None) -> np.ndarray:
    """The image's grey levels (0-255) as floats; one of more than ``max_pixels`` pixels
    (None: Pillow's own limit) is refused from its header, before its pixels are read."""
    from PIL import Image, UnidentifiedImageError

    if not path.is_file():
        raise ScenarioError(f"{where}: {path}: no such file")
    try:
        with warnings.catch_warnings():  # its size is checked here, and said once
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            im = Image.open(path)
    except Image.DecompressionBombError as e:
        raise ScenarioError(f"{where}: {path}: {_one_line(e)}") from None
    except (OSError, UnidentifiedImageError, ValueError) as e:
        raise ScenarioError(f"{where}: {path}: cannot read the image: {_one_line(e)}") from None
    w, h = im.size
    if max_pixels is not None and w * h > max_pixels:
        im.close()
        raise ScenarioError(f"{where}: {path}: {w} x {h} pixels, over the cap of "
                            f"{max_pixels:.0f} (docs/scenario.md, \"Maps\"; --budget-factor "
                            f"or --no-budget to read it anyway)")
    try:
        with im:
            im.load()
            if im.mode in ("RGB", "RGBA"):
                return np.asarray(im.convert("RGB"), dtype=float).mean(axis=2)
            if im.mode in ("I", "I;16", "I;16B", "I;16L", "F"):
                a = np.asarray(im, dtype=float)
                return a * (255.0 / max(1.0, float(a.max()))) if a.max() > 255 else a
            return np.asarray(im.convert("L"), dtype=float)
    except (OSError, UnidentifiedImageError, ValueError) as e:
        raise ScenarioError(f"{where}: {path}: cannot read the image: {_one_line(e)}") from None


# --- polygon ---------------------------------------------------------------------------------


def read_polygon(path: Path, nx: int, ny: int, cell: float, cfg: MapConfig,
                 max_bytes: float | None = None) -> MapCells:
    """The cells of a polygon map (see the module doc); a file
    of more than ``max_bytes`` bytes is refused before it is read, and a coordinate that is
    not a finite number before it reaches GEOS."""
    import shapely
    from shapely import wkt
    from shapely.geometry import shape

    where = f"grid.map.file: {path}"
    try:
        size = path.stat().st_size
    except OSError as e:
        raise ScenarioError(f"{where}: cannot read: {_one_line(e)}") from None
    if max_bytes is not None and size > max_bytes:
        raise ScenarioError(f"{where}: {size} bytes, over the cap of {max_bytes:.0f} for a "
                            "polygon file (docs/scenario.md, \"Maps\"; --budget-factor or "
                            "--no-budget to read it anyway)")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"{where}: cannot read: {_one_line(e)}") from None
    try:
        if path.suffix.lower() == ".wkt":
            parts = [wkt.loads(text)]
        else:
            doc = json.loads(text)
            if isinstance(doc, dict) and doc.get("type") == "FeatureCollection":
                parts = [shape(f["geometry"]) for f in doc["features"]]
            elif isinstance(doc, dict) and doc.get("type") == "Feature":
                parts = [shape(doc["geometry"])]
            else:
                parts = [shape(doc)]
        for part in parts:  # before GEOS computes anything with them
            _check_finite(part, where)
        geom = parts[0] if len(parts) == 1 else shapely.union_all(parts)
    except ScenarioError:
        raise
    except Exception as e:  # noqa: BLE001 - json, shapely and GEOS raise many kinds
        raise ScenarioError(f"{where}: not a polygon: {_one_line(e)}") from None
    if geom.geom_type not in ("Polygon", "MultiPolygon") or not geom.area > 0:
        raise ScenarioError(f"{where}: the map must be a Polygon or MultiPolygon with an area "
                            f"(got a {geom.geom_type})")
    if not geom.is_valid:
        geom = shapely.make_valid(geom)
    gx, gy = cfg.origin if cfg.origin is not None else (0.0, 0.0)
    ii, jj = np.meshgrid(np.arange(nx), np.arange(ny))
    boxes = shapely.box(gx + ii * cell, gy + jj * cell, gx + (ii + 1) * cell, gy + (jj + 1) * cell)
    shapely.prepare(geom)
    inside = shapely.area(shapely.intersection(boxes, geom)) / (cell * cell)
    return MapCells(1.0 - inside, (float(gx), float(gy)))


def _check_finite(geom: Any, where: str) -> None:
    """Every coordinate of ``geom`` is a finite number (GEOS fails on the others, or worse)."""
    import shapely

    coords = shapely.get_coordinates(geom)
    finite = np.isfinite(coords).all(axis=1)
    if not finite.all():
        x, y = coords[~finite][0]
        raise ScenarioError(f"{where}: the point ({x}, {y}) is not finite: every coordinate "
                            "must be a finite number")


def _one_line(e: BaseException) -> str:
    return str(e).splitlines()[0] if str(e) else type(e).__name__
