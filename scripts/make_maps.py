"""Make the shipped maps and their scenarios (docs/scenario.md, "Maps"): run from the repository.

    python scripts/make_maps.py

Writes, under ``scenarios/``:

- ``maps/warehouse.yaml`` + ``maps/warehouse.pgm``: a warehouse floor in ROS ``map_server``
  format (0.5 m pixels, its origin 10 m outside the grid's corner, an outer wall): four double
  rows of shelves with aisles between them and a cross aisle;
- ``maps/field.geojson``: a field with a pond and a building, a polygon with two holes;
- ``maps/office.yaml`` + ``maps/office.png``: an office floor (map_server, an RGB PNG): six
  rooms off a corridor, each with a door;
- ``maps_warehouse.yaml``, ``maps_field.yaml``, ``maps_office.yaml``: one run on each (the paper's
  team and grid size: 20 x 20 cells of 10 m);
- ``maps.yaml``: the study, MDCPP against sweeping on all three maps.

Everything is drawn from fixed numbers, so running it again writes the same bytes. The maps are
drawn cell by cell, so they block the same cells whatever ``occupied_fraction`` is but for the
field's, whose pond, building and slanted edge cut cells (89 blocked at the default 0).

``maps/turtlebot3_world.yaml`` + ``.pgm`` and ``maps_turtlebot3.yaml`` are not made here: the map
is the TurtleBot3 world's, copied from ROBOTIS-GIT/turtlebot3 (``maps/NOTICE-turtlebot3``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "scenarios"
NX = NY = 20
CELL = 10.0

FREE, OCCUPIED, UNKNOWN = 254, 0, 205  # map_server's usual grey levels


def warehouse() -> None:
    res = 0.5
    k = round(CELL / res)  # pixels a cell
    border = round(10.0 / res)  # the map's origin is 10 m outside the grid's corner
    h = w = NY * k + 2 * border
    img = np.full((h, w), UNKNOWN, dtype=np.uint8)  # image row 0 is the top

    def fill(i0: int, j0: int, i1: int, j1: int, value: int) -> None:
        """Cells [i0, i1] x [j0, j1] of the grid (pixels from the bottom-left)."""
        x0, x1 = border + i0 * k, border + (i1 + 1) * k
        y0, y1 = border + j0 * k, border + (j1 + 1) * k
        img[h - y1:h - y0, x0:x1] = value

    wall = border // 2  # an outer wall half the border thick, just outside the grid
    img[border - wall:h - border + wall, border - wall:w - border + wall] = OCCUPIED
    fill(0, 0, NX - 1, NY - 1, FREE)
    for i in (2, 6, 10, 14):  # double shelf rows, two cells wide, a cross aisle at j = 9, 10
        fill(i, 3, i + 1, 8, OCCUPIED)
        fill(i, 11, i + 1, 16, OCCUPIED)
    fill(18, 17, 19, 19, OCCUPIED)  # the loading office in the top right corner
    Image.fromarray(img, mode="L").save(OUT / "maps" / "warehouse.pgm")
    (OUT / "maps" / "warehouse.yaml").write_text(
        "# A warehouse floor (scripts/make_maps.py): ROS map_server format.\n"
        "image: warehouse.pgm\n"
        f"resolution: {res}\n"
        f"origin: [{-border * res}, {-border * res}, 0.0]\n"
        "negate: 0\n"
        "occupied_thresh: 0.65\n"
        "free_thresh: 0.196\n"
    )


def office() -> None:
    res = 0.5
    k = round(CELL / res)
    h, w = NY * k, NX * k
    img = np.full((h, w, 3), 255, dtype=np.uint8)

    def wall(i0: int, j0: int, i1: int, j1: int) -> None:
        img[h - (j1 + 1) * k:h - j0 * k, i0 * k:(i1 + 1) * k] = (40, 40, 40)

    def door(i: int, j: int) -> None:
        img[h - (j + 1) * k:h - j * k, i * k:(i + 1) * k] = (255, 255, 255)

    wall(0, 8, NX - 1, 8)  # the corridor is rows 9 and 10
    wall(0, 11, NX - 1, 11)
    for i in (6, 13):  # walls between the rooms
        wall(i, 0, i, 7)
        wall(i, 12, i, NY - 1)
    for i in (3, 10, 16):  # one door into each room
        door(i, 8)
        door(i, 11)
    Image.fromarray(img, mode="RGB").save(OUT / "maps" / "office.png")
    (OUT / "maps" / "office.yaml").write_text(
        "# An office floor, six rooms off a corridor (scripts/make_maps.py): map_server format.\n"
        "image: office.png\n"
        f"resolution: {res}\n"
        "origin: [0.0, 0.0, 0.0]\n"
        "negate: 0\n"
        "occupied_thresh: 0.65\n"
        "free_thresh: 0.196\n"
    )


def field() -> None:
    outer = [(0, 0), (200, 0), (200, 130), (140, 200), (60, 200), (60, 170), (0, 170), (0, 0)]
    pond = [(130 + 28 * math.cos(2 * math.pi * t / 32), 70 + 22 * math.sin(2 * math.pi * t / 32))
            for t in range(32)]
    pond.append(pond[0])
    building = [(30, 110), (70, 110), (70, 140), (30, 140), (30, 110)]
    doc = {
        "type": "Feature",
        "properties": {"name": "field with a pond and a building (scripts/make_maps.py)"},
        "geometry": {"type": "Polygon", "coordinates": [
            [[round(x, 3), round(y, 3)] for x, y in ring] for ring in (outer, pond, building)]},
    }
    (OUT / "maps" / "field.geojson").write_text(json.dumps(doc, indent=1) + "\n")


TEAM = """robots:
  start: [0.0, 0.0]
  jitter: 0.5
  team:
    - {id: 1, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.10}
    - {id: 2, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12}
    - {id: 3, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08}
    - {id: 4, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}
"""

SCENARIOS = {
    "warehouse": ("A warehouse: four double rows of shelves, aisles and a cross aisle "
                  "(a ROS map_server map whose origin is 10 m outside the grid's corner).",
                  "maps/warehouse.yaml"),
    "field": ("A field with a pond and a building, its boundary not convex (a GeoJSON polygon "
              "with two holes).", "maps/field.geojson"),
    "office": ("An office floor: six rooms off a corridor, one door each (a map_server map).",
               "maps/office.yaml"),
}


def scenarios() -> None:
    for name, (what, file) in SCENARIOS.items():
        (OUT / f"maps_{name}.yaml").write_text(
            f"# {what}\n"
            "# The paper's team and grid size (20 x 20 cells of 10 m), 80 target cells drawn\n"
            "# uniformly over the free cells; made by scripts/make_maps.py.\n"
            f"name: maps-{name}\n"
            "seed: 7\n"
            + ("# the grid's corner is at (0, 0) in the map's frame: 20 pixels into its image\n"
               if name == "warehouse" else "")
            + f"grid: {{nx: {NX}, ny: {NY}, cell: {CELL}, map: {{file: {file}"
            + (", origin: [0.0, 0.0]" if name == "warehouse" else "") + "}}\n"
            "targets:\n"
            "  random: {count: 80, layout: uniform}\n"
            f"{TEAM}"
            "algorithm: {name: mdcpp, n0: 2}\n"
        )
    files = ", ".join(f for _, f in SCENARIOS.values())
    (OUT / "maps.yaml").write_text(
        "# MDCPP against sweeping on the three shipped maps (scripts/make_maps.py): the sweep\n"
        "# swaps the map file of the base scenario, so every trial meets each map once.\n"
        "#   mdcpp study scenarios/maps.yaml      -> runs/study-maps/\n"
        "name: maps\n"
        "base: maps_warehouse.yaml\n"
        "seed: 2026\n"
        "trials: 20\n"
        "baseline: Sweeping\n"
        "sweep:\n"
        "  key: grid.map.file\n"
        f"  values: [{files}]\n"
        "  label: map\n"
        "arms:\n"
        "  - {label: Sweeping, algorithm: sweeping}\n"
        "  - {label: MDCPP, algorithm: mdcpp}\n"
    )


def main() -> None:
    (OUT / "maps").mkdir(parents=True, exist_ok=True)
    warehouse()
    office()
    field()
    scenarios()


if __name__ == "__main__":
    main()
