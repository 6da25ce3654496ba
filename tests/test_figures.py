"""The run's maps (``coverage.png``, ``partitions/``): what each pixel shows, and how many
snapshots ``--snapshots`` draws."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import yaml
from conftest import scenario_dict
from PIL import Image

from mdcpp_sim.api.grid import Grid
from mdcpp_sim.cli import main
from mdcpp_sim.output import figures
from mdcpp_sim.output.figures import MapCanvas, nice_ticks, rgb, robot_colour, tint


def _pixel(img: np.ndarray, canvas: MapCanvas, x: float, y: float) -> tuple[int, ...]:
    px, py = canvas.px(x, y)
    return tuple(int(v) for v in img[round(py), round(px)])


def test_a_map_shows_cells_grid_targets_paths_and_goals(tmp_path):
    grid = Grid(4, 4, 10.0)
    canvas = MapCanvas(grid, frozenset({(0, 0)}), [1, 2])
    path = tmp_path / "map.png"
    canvas.render(path, {1: [(1, 0)], 2: [(3, 3), (3, 2)]}, {1: [(0.0, 22.0), (40.0, 22.0)]},
                  "a title", {2: (2, 1)})
    with Image.open(path) as f:
        assert f.size == figures.SIZE and f.mode == "P"
        img = np.asarray(f.convert("RGB"))
    assert not list(tmp_path.glob("*.part*"))
    assert _pixel(img, canvas, 15, 5) == tuple(tint(robot_colour(0)))  # robot 1's cell (1, 0)
    assert _pixel(img, canvas, 35, 35) == tuple(tint(robot_colour(1)))  # robot 2's (3, 3)
    assert _pixel(img, canvas, 35, 25) == tuple(tint(robot_colour(1)))  # and (3, 2)
    assert _pixel(img, canvas, 5, 35) == (255, 255, 255)  # nobody's
    assert _pixel(img, canvas, 5, 5) == (0, 0, 0)  # the target cell's dot
    assert _pixel(img, canvas, 25, 15) == (0, 0, 0)  # robot 2's goal (2, 1)
    assert _pixel(img, canvas, 15, 22) == rgb(robot_colour(0))  # robot 1's path
    assert _pixel(img, canvas, 10, 35) == figures.GRID_LINE  # between cells (0, 3) and (1, 3)
    assert _pixel(img, canvas, 10, 5) == figures.GRID_LINE  # also over a robot's cell


def test_a_failed_robot_is_a_cross_where_it_stopped(tmp_path):
    data = scenario_dict(events=[{"t": 30, "robot": 2, "do": "fail"}])
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(data))
    assert main(["run", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "o"), "--quiet",
                 "--no-report"]) == 1  # robot 2's rectangle is left uncovered
    with Image.open(tmp_path / "o" / "coverage.png") as f:
        img = np.asarray(f.convert("RGB"))
    trace = [json.loads(line) for line in (tmp_path / "o" / "trace.jsonl").open()]
    stop = [e for e in trace if e["type"] == "move" and e["robot"] == 2][-1]
    assert stop["t"] == 30 and stop["from"] == stop["to"]  # it stopped there, mid-part
    canvas = MapCanvas(Grid(4, 4, 10.0), frozenset({(0, 0), (3, 3)}), [1, 2])
    x, y = canvas.px(*stop["to"])
    for dx, dy in ((0, 0), (5, 5), (-5, 5), (5, -5), (-5, -5)):
        assert tuple(img[round(y + dy), round(x + dx)]) == (0, 0, 0), (dx, dy)


def test_tiny_cells_get_no_grid_lines(tmp_path):
    grid = Grid(300, 300, 10.0)
    canvas = MapCanvas(grid, frozenset(), [1])
    canvas.render(tmp_path / "m.png", {1: [(i, j) for i in range(300) for j in range(300)]},
                  {}, "all robot 1's")
    with Image.open(tmp_path / "m.png") as f:
        img = np.asarray(f.convert("RGB"))
    inside = img[canvas.y0 + 1: canvas.y0 + canvas.ph - 1, canvas.x0 + 1: canvas.x0 + canvas.pw - 1]
    assert (inside == tint(robot_colour(0))).all()


def test_ticks_step_through_nice_values():
    assert nice_ticks(200.0) == [0, 25, 50, 75, 100, 125, 150, 175, 200]
    assert nice_ticks(40.0) == [0, 5, 10, 15, 20, 25, 30, 35, 40]
    assert nice_ticks(3000.0) == [0, 500, 1000, 1500, 2000, 2500, 3000]


@pytest.mark.slow
@pytest.mark.processes
def test_a_run_draws_its_snapshots_without_pyplot(tmp_path):
    data = scenario_dict(grid={"nx": 6, "ny": 6, "cell": 10.0}, algorithm={"name": "mdcpp"})
    scenario = tmp_path / "s.yaml"
    scenario.write_text(yaml.safe_dump(data), encoding="utf-8")
    out = tmp_path / "out"
    code = ("import sys; from mdcpp_sim.cli import main; "
            f"code = main(['run', {str(scenario)!r}, '--out', {str(out)!r}, '--snapshots', '2']);"
            "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'; sys.exit(code)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert (out / "coverage.png").exists()
    assert sorted(p.name for p in (out / "partitions").iterdir()) == [
        "partition_000.png", "partition_001.png"]


@pytest.mark.slow
def test_snapshots_all_draws_every_partition(tmp_path, capsys):
    data = scenario_dict(grid={"nx": 6, "ny": 6, "cell": 10.0}, algorithm={"name": "mdcpp"})
    scenario = tmp_path / "s.yaml"
    scenario.write_text(yaml.safe_dump(data), encoding="utf-8")
    out = tmp_path / "out"
    assert main(["run", str(scenario), "--out", str(out), "--snapshots", "all",
                 "--no-report"]) == 0
    partitions = sum(1 for line in (out / "trace.jsonl").read_text().splitlines()
                     if '"type":"partition"' in line.replace(" ", ""))
    assert partitions >= 2
    assert len(list((out / "partitions").iterdir())) == partitions


def test_every_colour_a_map_draws_is_kept_exactly():
    canvas = MapCanvas(Grid(4, 4, 10.0), frozenset(), list(range(1, 11)))
    colours = np.array(canvas.palette.getpalette(), dtype=np.uint8).reshape(1, -1, 3)
    img = Image.fromarray(colours).quantize(palette=canvas.palette, dither=Image.Dither.NONE)
    assert (np.asarray(img.convert("RGB")) == colours).all()


@pytest.mark.parametrize("title", ["a title", "paper-fig3 - mdcpp - seed 7: round 3.1, leader 1 "
                                   "(92 cells moved) at t = 1010.7 s, members 1, 2, 3, 4"])
def test_a_title_is_whole_inside_the_image(tmp_path, title):
    """Centred over the plot when it fits there, moved right when half of it would not; either
    way its first and last letters are inside the band, clear of the edges."""
    canvas = MapCanvas(Grid(4, 4, 10.0), frozenset(), [1])
    canvas.render(tmp_path / "map.png", {1: [(0, 0)]}, {}, title, {})
    with Image.open(tmp_path / "map.png") as f:
        mid = canvas.y0 // 2  # the title's line (the band's lower part holds a tick label)
        band = np.asarray(f.convert("L"))[mid - 9: mid + 9]
    ink = np.flatnonzero((band < 128).any(axis=0))
    assert ink[0] >= 3 and ink[-1] <= figures.SIZE[0] - 4
    if title == "a title":  # short: centred over the plot
        assert abs((ink[0] + ink[-1]) / 2 - (canvas.x0 + canvas.pw / 2)) < 3
