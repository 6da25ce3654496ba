"""Maps (docs/model.md, "Maps"): path lengths by hand, map files, validation, and runs on the
shipped maps that never enter an obstacle and cover every free cell once."""

from __future__ import annotations

import copy
import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import TABLE1, scenario_dict
from PIL import Image

from agents.mdcpp.planning.ccvt_swap import cell_distances, swap_until_stable
from agents.mdcpp.planning.lloyd import lloyd
from agents.mdcpp.planning.tour import nearest_neighbour_tour, two_opt
from agents.sweeping import sweep_paths
from mdcpp_sim.api.grid import Grid
from mdcpp_sim.api.paths import PathMap, paths_of, segment_cells
from mdcpp_sim.cli import main
from mdcpp_sim.errors import ScenarioError
from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.scenario import load_scenario, validate_scenario

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ["maps_warehouse", "maps_field", "maps_office"]
R2 = math.sqrt(2)

# A U: 5 x 5 cells of 1 m, a wall in column 2 from row 1 to the top; the way round is row 0.
U = Grid(5, 5, 1.0, frozenset((2, j) for j in range(1, 5)))
# Two rooms: a wall in column 3 of a 7 x 3 grid with one door, cell (3, 0).
DOOR = Grid(7, 3, 2.0, frozenset({(3, 1), (3, 2)}))


# ---- path lengths by hand --------------------------------------------------------------------


def test_u_map_hand_computed_distances():
    pm = PathMap(U)
    row = pm.row((0, 4)).reshape(5, 5)  # [j, i], from the top of the left arm
    assert row[4, 0] == 0
    assert row[1, 0] == 3  # down the arm
    assert row[0, 1] == pytest.approx(3 + R2)  # a diagonal into the bottom row
    assert row[0, 2] == pytest.approx(4 + R2)  # (2, 0), under the wall
    assert row[0, 3] == pytest.approx(5 + R2)
    # (3, 1): from (2, 0) the diagonal would cut the blocked corner (2, 1): one step up instead
    assert row[1, 3] == pytest.approx(6 + R2)
    assert row[1, 4] == pytest.approx(5 + 2 * R2)  # (4, 1): the diagonal from (3, 0)
    assert row[4, 4] == pytest.approx(8 + 2 * R2)  # the top of the right arm (4 m straight)
    assert row[4, 3] == pytest.approx(9 + R2)  # (3, 4): up the inner side of the right arm
    assert math.isinf(row[2, 2])  # blocked
    pts = pm.path(U.centroid((0, 4)), U.centroid((4, 4)))
    assert pts[0] == (0.5, 4.5) and pts[-1] == (4.5, 4.5)
    assert sum(math.dist(a, b) for a, b in itertools.pairwise(pts)) == pytest.approx(8 + 2 * R2)
    assert all(pm.line_free(a, b) for a, b in itertools.pairwise(pts))


def test_door_map_hand_computed_distances():
    pm = PathMap(DOOR)
    c = 2.0
    # from (0, 2) (top left) to (6, 2) (top right): through the door (3, 0), no corner cutting
    # at (3, 1): (0,2)->(1,1) d, (1,1)->(2,0) d, (2,0)->(4,0) 2c, (4,0)->(5,1) d, (5,1)->(6,2) d
    d = pm.row((0, 2))[pm.index((6, 2))]
    assert d == pytest.approx(2 * c + 4 * R2 * c)
    # from the point (0, 6) (the top-left corner of E0) to (6, 2)'s centroid: half a diagonal more
    assert pm.point_row((0.0, 6.0))[pm.index((6, 2))] == pytest.approx(d + R2 * c / 2)
    # straight through the wall would be 12 m
    assert pm.dist(DOOR.centroid((0, 2)), DOOR.centroid((6, 2))) == pytest.approx(d)
    pts = pm.path(DOOR.centroid((0, 2)), DOOR.centroid((6, 2)))
    assert pts == [(1.0, 5.0), (5.0, 1.0), (9.0, 1.0), (13.0, 5.0)]


def test_no_corner_is_cut_and_points_join_through_their_cells():
    g = Grid(2, 2, 1.0, frozenset({(1, 0)}))
    pm = PathMap(g)
    assert pm.row((0, 0))[pm.index((1, 1))] == pytest.approx(2.0)  # not sqrt 2
    assert g.touching((1.0, 1.0)) == [(0, 0), (0, 1), (1, 1)]
    assert g.touching((1.5, 0.5)) == []
    assert not g.free_point((1.5, 0.5)) and g.free_point((1.0, 0.5))


def test_segment_cells_and_line_of_sight():
    assert segment_cells(U, (0.5, 0.5), (4.5, 4.5)) == [(0, 0), (1, 1), (2, 2), (3, 3), (4, 4)]
    assert segment_cells(U, (0.5, 1.0), (4.5, 1.0)) == []  # along a grid line: in no cell
    pm = PathMap(U)
    assert pm.line_free((0.5, 0.5), (4.5, 0.5))
    assert not pm.line_free((0.5, 2.5), (4.5, 2.5))
    assert pm.line_free((0.5, 1.0), (4.5, 1.0))  # grazes the wall's bottom edge


# ---- algorithms with path lengths -------------------------------------------------------------


def test_swap_distances_are_path_lengths_and_open_grids_stay_euclidean():
    d = cell_distances(U, [(4, 4), (1, 0)], [(0.5, 4.5)])
    assert d[0].tolist() == pytest.approx([8 + 2 * R2, 3 + R2])
    open_grid = Grid(5, 5, 1.0)
    assert cell_distances(open_grid, [(4, 4)], [(0.5, 4.5)])[0, 0] == 4.0


def test_tours_on_a_map_follow_path_lengths():
    # from the top of the left arm, the nearest cell by path is down the arm, not across the wall
    cells = [(0, 2), (3, 4)]
    assert nearest_neighbour_tour(U, (0.5, 4.5), cells) == [(0, 2), (3, 4)]
    path = nearest_neighbour_tour(U, (0.5, 4.5), list(U.cells()))
    assert sorted(path) == sorted(U.cells())
    improved = two_opt(U, (0.5, 4.5), path)
    pm = paths_of(U)

    def length(p):
        pts = [(0.5, 4.5)] + [U.centroid(c) for c in p]
        return sum(pm.dist(a, b) for a, b in itertools.pairwise(pts))

    assert length(improved) <= length(path) + 1e-9


def test_lloyd_goals_on_a_map_are_free_and_distinct():
    g = load_scenario(ROOT / "scenarios" / "maps_warehouse.yaml").grid_model()
    for seed in range(5):
        goals = lloyd(g, [1.0] * 4, np.random.default_rng(seed), 1.0)
        assert len(set(goals)) == 4 and all(g.is_free(c) for c in goals)


def test_sweeping_skips_blocked_cells():
    paths = sweep_paths(U, [1, 2])
    cells = [c for p in paths.values() for c in p]
    assert sorted(cells) == sorted(U.cells()) and len(cells) == U.n_cells == 21


# ---- map files -------------------------------------------------------------------------------


def write_map_server(tmp: Path, pixels: np.ndarray, **meta) -> Path:
    Image.fromarray(pixels.astype(np.uint8), mode="L").save(tmp / "m.pgm")
    doc = {"image": "m.pgm", "resolution": 0.5, "origin": [0.0, 0.0, 0.0], "negate": 0,
           "occupied_thresh": 0.65, "free_thresh": 0.196, **meta}
    (tmp / "m.yaml").write_text(yaml.safe_dump(doc))
    return tmp / "m.yaml"


def map_scenario(tmp: Path, grid: dict, **changes) -> Path:
    data = scenario_dict(grid=grid, targets={"cells": []}, **changes)
    p = tmp / "s.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_map_server_negate_origin_offset_and_cells_of_four_pixels(tmp_path):
    # 12 x 8 pixels of 0.5 m, negate 1 (so 255 is occupied, 0 free), origin (-1, -2): the grid
    # (2 m cells = 4 x 4 pixels) starts 2 pixels right and 4 up from the image's corner
    # 12 x 8 pixels of 0.5 m (not square), negate 1 (255 is occupied, 0 free), the map's origin
    # at (-1, -2) and the grid's corner at (0, 0): 2 pixels right of and 4 up from the image's
    # lower-left corner. Cells of 2 m are 4 x 4 pixels, so the grid's row 0 is the image's rows
    # 0-3 (from the top), column i its pixel columns 2 + 4i .. 5 + 4i.
    px = np.zeros((8, 12))  # image row 0 is the top
    px[0:4, 2:6] = 255  # all of cell (0, 0)
    px[0:3, 6:10] = 255  # three quarters of cell (1, 0): more than occupied_fraction 0.5
    px[0:2, 10:12] = 255  # a quarter of cell (2, 0), which half lies outside the image
    write_map_server(tmp_path, px, negate=1, origin=[-1.0, -2.0, 0.0])
    robots = {"start": [1.0, 3.0], "jitter": 0.0, "team": TABLE1[:1]}
    grid = {"nx": 3, "ny": 2, "cell": 2.0, "map": {
        "file": "m.yaml", "origin": [0.0, 0.0], "unknown": "free", "occupied_fraction": 0.5}}
    sc = load_scenario(map_scenario(tmp_path, grid, robots=robots))
    assert sc.grid_model().blocked == frozenset({(0, 0), (1, 0)})
    assert sc.to_dict()["grid"]["blocked"] == [{"from": [0, 0], "to": [1, 0]}]
    # by default a cell with any occupied pixel is blocked: the quarter-occupied (2, 0) too
    del grid["map"]["occupied_fraction"]
    sc = load_scenario(map_scenario(tmp_path, grid, robots=robots))
    assert sc.to_dict()["grid"]["blocked"] == [{"from": [0, 0], "to": [2, 0]}]
    grid["map"]["occupied_fraction"] = 0.5
    # unknown pixels blocked (the default): row 1, above the image, and cell (2, 0) are too
    grid["map"]["unknown"] = "blocked"
    robots["start"] = [0.0, 0.0]
    with pytest.raises(ScenarioError, match="every cell is blocked"):
        load_scenario(map_scenario(tmp_path, grid, robots=robots))
    # the map's own origin as the grid's corner: row 0 is image rows 4-7 (free), row 1 image
    # rows 0-3, column i pixel columns 4i .. 4i + 3: cell (0, 1) is 8/16 occupied (not more
    # than half), (1, 1) 14/16, (2, 1) 10/16
    del grid["map"]["origin"]
    grid["map"]["unknown"] = "free"
    sc = load_scenario(map_scenario(tmp_path, grid, robots=robots))
    assert sc.grid_model().blocked == frozenset({(1, 1), (2, 1)})


def test_map_server_grey_levels_unknown_and_fraction(tmp_path):
    px = np.full((4, 8), 254)  # free, 2 x 1 cells of 4 x 4 pixels
    px[:, 4:6] = 205  # half of cell (1, 0) unknown
    write_map_server(tmp_path, px)
    base = {"nx": 2, "ny": 1, "cell": 2.0}
    robots = {"start": [0.0, 0.0], "jitter": 0.0, "team": TABLE1[:1]}
    for fraction, unknown, want in [(0.5, "blocked", set()), (0.4, "blocked", {(1, 0)}),
                                    (0.4, "free", set())]:
        sc = load_scenario(map_scenario(tmp_path, {**base, "map": {
            "file": "m.yaml", "occupied_fraction": fraction, "unknown": unknown}}, robots=robots))
        assert sc.grid_model().blocked == frozenset(want), (fraction, unknown)


def test_polygon_with_two_holes(tmp_path):
    # a 6 x 4 m field of 1 m cells, its corner at (10, 20): a pond over cells (1, 1) and (2, 1)
    # and a building over cell (4, 2); in the WKT a third, small hole covers 40 % of cell (4, 0)
    # and leaves it free
    (tmp_path / "f.wkt").write_text(
        "POLYGON ((10 20, 16 20, 16 24, 10 24, 10 20),"
        " (11 21, 13 21, 13 22, 11 22, 11 21),"
        " (14 22, 15 22, 15 23, 14 23, 14 22),"
        " (14 20, 14.4 20, 14.4 21, 14 21, 14 20))")
    robots = {"start": [0.0, 0.0], "jitter": 0.0, "team": TABLE1[:1]}
    sc = load_scenario(map_scenario(tmp_path, {"nx": 6, "ny": 4, "cell": 1.0, "map": {
        "file": "f.wkt", "origin": [10.0, 20.0]}}, robots=robots))
    assert sc.grid_model().blocked == frozenset({(1, 1), (2, 1), (4, 2)})
    geo = {"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {},
           "geometry": {"type": "Polygon", "coordinates": [
               [[0, 0], [6, 0], [6, 4], [0, 4], [0, 0]],
               [[1, 1], [3, 1], [3, 2], [1, 2], [1, 1]],
               [[4, 2], [5, 2], [5, 3], [4, 3], [4, 2]]]}}]}
    (tmp_path / "f.geojson").write_text(json.dumps(geo))
    sc = load_scenario(map_scenario(tmp_path, {"nx": 6, "ny": 4, "cell": 1.0, "map": {
        "file": "f.geojson"}}, robots=robots))
    assert sc.grid_model().blocked == frozenset({(1, 1), (2, 1), (4, 2)})


# ---- validation: exit 2, naming the file and the problem ---------------------------------------


def bad(tmp_path: Path, grid: dict, **changes) -> str:
    with pytest.raises(ScenarioError) as e:
        load_scenario(map_scenario(tmp_path, grid, **changes))
    return str(e.value)


@pytest.mark.parametrize(("override", "said"), [
    ("robots.team[0].start=[0.0,0.0]", "robots.team[0].start: (0.0, 0.0) in the map's frame "
     "(frame: map) is inside a blocked cell (grid.blocked holds the cells of grid.map.file "
     "maps/turtlebot3_world.yaml)"),
    ("grid.map.occupied_fraction=3", "grid.map.occupied_fraction: must be < 1.0 (got 3)"),
    ("grid.map=5", "grid.map: must be a mapping (got 5)"),
    ("grid.origin=[0,0]", "grid.origin: with a grid.map, the grid's corner in the map's frame "
     "is grid.map.origin (by default the map's own origin)"),
])
def test_a_bad_set_on_a_map_scenario_is_blamed_on_the_set(override, said, capsys):
    code = main(["validate", str(ROOT / "scenarios" / "maps_turtlebot3.yaml"), "--set",
                 override])
    assert (code, capsys.readouterr().err) == (2, f"mdcpp: error: --set {override}: {said}\n")


def test_a_set_that_makes_a_map_section_is_blamed_for_what_it_lacks(tmp_path, capsys):
    """A ``--set grid.map.<field>`` on a scenario without a map makes the ``grid.map`` whose
    missing ``file`` is refused: that ``--set`` is named; a file's own map without a ``file``
    is still the file's."""
    override = "grid.map.occupied_fraction=0.3"
    code = main(["validate", str(ROOT / "scenarios" / "paper_fig3.yaml"), "--set", override])
    assert (code, capsys.readouterr().err) == (
        2, f"mdcpp: error: --set {override}: grid.map.file: required key is missing\n")
    path = map_scenario(tmp_path, {"nx": 4, "ny": 4, "cell": 10.0, "map": {"origin": [0, 0]}})
    code = main(["validate", str(path), "--set", override])
    assert (code, capsys.readouterr().err) == (
        2, f"mdcpp: error: {path}: grid.map.file: required key is missing\n")


def test_enclosed_pocket_start_in_obstacle_and_bad_files(tmp_path, capsys):
    pocket = {"nx": 4, "ny": 4, "cell": 10.0, "blocked": [
        {"from": [2, 2], "to": [3, 2]}, [2, 3]]}  # cell (3, 3) is walled in (corners not cut)
    msg = bad(tmp_path, pocket)
    assert "grid.blocked: 1 free cell cannot be reached" in msg and "e.g. [3, 3]" in msg
    assert "s.yaml" in msg
    msg = bad(tmp_path, {"nx": 4, "ny": 4, "cell": 10.0, "blocked": [[0, 0]]})
    assert "robots.start: (0.0, 0.0) is inside a blocked cell" in msg
    msg = bad(tmp_path, {"nx": 4, "ny": 4, "cell": 10.0, "map": {"file": "nope.yaml"}})
    assert "grid.map.file" in msg and "nope.yaml: no such file" in msg
    (tmp_path / "m.yaml").write_text(yaml.safe_dump({"image": "m.pgm", "resolution": 3.0,
                                                     "origin": [0.0, 0.0, 0.0]}))
    (tmp_path / "m.pgm").write_bytes(b"not an image")
    msg = bad(tmp_path, {"nx": 4, "ny": 4, "cell": 10.0, "map": {"file": "m.yaml"}})
    assert "not a whole number of the map's pixels (resolution 3 m" in msg
    (tmp_path / "m.yaml").write_text(yaml.safe_dump({"image": "m.pgm", "resolution": 2.5,
                                                     "origin": [0.0, 0.0, 0.0]}))
    msg = bad(tmp_path, {"nx": 4, "ny": 4, "cell": 10.0, "map": {"file": "m.yaml"}})
    assert "m.pgm: cannot read the image" in msg
    # through the CLI: exit 2, one message
    code = main(["validate", str(tmp_path / "s.yaml")])
    assert code == 2 and "cannot read the image" in capsys.readouterr().err


def test_blocked_cells_travel_in_the_resolved_scenario():
    # what the kernel sends an agent process: the scenario with its blocked cells, no map file
    sc = load_scenario(ROOT / "scenarios" / "maps_field.yaml")
    sent = sc.to_dict()
    assert "map" not in sent["grid"] and sent["grid"]["blocked"]
    again = validate_scenario(json.loads(json.dumps(sent)), "<scenario from the kernel>")
    assert again.grid_model() == sc.grid_model() and again.grid_model().n_blocked == 89


# ---- runs on the shipped maps -------------------------------------------------------------------


def check_run(sc, r: dict, trace: list[dict]) -> None:
    """No move crosses a blocked cell, no blocked cell is owned or covered, every free cell is
    covered exactly once."""
    g = sc.grid_model()
    assert r["completed"], r["reason"]
    assert r["cells_total"] == g.n_cells and r["cells_blocked"] == g.n_blocked
    for e in trace:
        if e["type"] == "move":
            crossed = set(segment_cells(g, tuple(e["from"]), tuple(e["to"])))
            assert not crossed & g.blocked, e
        elif e["type"] == "partition":
            for cells in e["cells"].values():
                assert not {tuple(c) for c in cells} & g.blocked, e["t"]
    covered = [tuple(e["cell"]) for e in trace if e["type"] == "covered"]
    assert len(covered) == len(set(covered)) == g.n_cells
    assert set(covered) == set(g.cells())
    assert r["invariants"] == {"double_covered_cells": 0, "ownership_violations": 0,
                                 "double_covered": []}


def run(sc) -> tuple[dict, list[dict]]:
    trace: list[dict] = []
    with Simulation(sc, trace=trace.append) as sim:
        return sim.run().result, trace


@pytest.mark.parametrize("name", SHIPPED)
@pytest.mark.parametrize("algorithm", ["mdcpp", "sweeping"])
def test_shipped_map_runs_stay_free_and_cover_every_free_cell_once(name, algorithm):
    sc = load_scenario(ROOT / "scenarios" / f"{name}.yaml", [f"algorithm={{name: {algorithm}}}"])
    check_run(sc, *run(sc))


@pytest.mark.slow
@pytest.mark.parametrize("name", SHIPPED)
@pytest.mark.parametrize("seed", range(1, 20))
def test_shipped_maps_over_seeds(name, seed):
    for algorithm, extra in (("mdcpp", ["algorithm.idle=seek", "comm.range=60"]),
                             ("sweeping", [])):
        sc = load_scenario(ROOT / "scenarios" / f"{name}.yaml",
                           [f"algorithm={{name: {algorithm}}}", *extra], seed=seed)
        check_run(sc, *run(sc))


def improving_pairs(g: Grid, cells: dict[int, list], pos: dict[int, tuple]) -> list:
    """Brute force under path lengths: every (a, g, b, h) whose one-for-one swap lowers the
    summed path length from the heap keys by more than 1e-6."""
    pm = paths_of(g)
    out = []
    for a, b in itertools.combinations(sorted(cells), 2):
        ra, rb = pm.point_row(pos[a]), pm.point_row(pos[b])
        for c in cells[a]:
            for h in cells[b]:
                now = ra[pm.index(c)] + rb[pm.index(h)]
                swapped = rb[pm.index(c)] + ra[pm.index(h)]
                if now > swapped + 1e-6:
                    out.append((a, c, b, h))
    return out


@pytest.mark.parametrize("seed", range(2))
def test_every_committed_round_is_pairwise_stable_under_path_lengths(seed):
    sc = load_scenario(ROOT / "scenarios" / "maps_office.yaml", seed=seed)
    r, trace = run(sc)
    g = sc.grid_model()
    rounds = [e for e in trace if e["type"] == "partition"]
    assert len(rounds) == r["algorithm"]["rounds"] + 1 and r["algorithm"]["rounds"] > 3
    for e in rounds:
        cells = {int(i): [tuple(c) for c in cs] for i, cs in e["cells"].items()}
        pos = {int(i): tuple(p) for i, p in e["positions"].items()}
        assert improving_pairs(g, cells, pos) == [], e["t"]


def test_swap_until_stable_on_a_map_brute_force():
    g = load_scenario(ROOT / "scenarios" / "maps_warehouse.yaml").grid_model()
    rng = np.random.default_rng(3)
    cells = list(g.cells())
    pick = [cells[int(k)] for k in rng.choice(len(cells), 60, replace=False)]
    parts = [pick[0:20], pick[20:40], pick[40:60]]
    pos = [(5.0, 5.0), (195.0, 105.0), (105.0, 195.0)]
    out = swap_until_stable(g, parts, pos)
    assert improving_pairs(g, dict(enumerate(out)), dict(enumerate(pos))) == []
    assert [len(p) for p in out] == [20, 20, 20]


@pytest.mark.slow
def test_walls_block_the_radio_and_are_counted():
    sc = load_scenario(ROOT / "scenarios" / "maps_office.yaml",
                       ["comm.walls=block", "comm.range=100"])
    r, trace = run(sc)
    check_run(sc, r, trace)
    assert r["messages"]["dropped"]["walls"] > 0
    last = [e for e in trace if e["type"] == "messages"][-1]
    assert last["dropped"]["walls"] == r["messages"]["dropped"]["walls"]
    assert r["config"]["comm"]["walls"] == "block"
    open_r, _ = run(load_scenario(ROOT / "scenarios" / "maps_office.yaml", ["comm.range=100"]))
    assert "walls" not in open_r["messages"]["dropped"]
    assert open_r["config"]["comm"]["walls"] == "ignore"


@pytest.mark.slow
@pytest.mark.processes
def test_spawned_agents_get_the_map_over_the_wire(tmp_path):
    # the blocked cells travel in the welcome's scenario: spawned agents give the same bytes
    import subprocess
    import sys

    outs = []
    for mode in ("inprocess", "spawn"):
        out = tmp_path / mode
        subprocess.run([sys.executable, "-m", "mdcpp_sim.cli", "run",
                        str(ROOT / "scenarios" / "maps_office.yaml"), "--agents", mode,
                        "--no-figures", "--no-report", "--out", str(out)],
                       check=True, capture_output=True, timeout=300)
        outs.append((out / "result.json").read_bytes())
    assert outs[0] == outs[1]
    assert json.loads(outs[0])["cells_blocked"] == 66


def test_report_page_data_names_the_obstacles_only_on_a_map():
    from mdcpp_sim.output.report import run_report_data

    sc = load_scenario(ROOT / "scenarios" / "maps_office.yaml", ["algorithm={name: sweeping}"])
    r, trace = run(sc)
    data = run_report_data(r, iter(trace))
    g = sc.grid_model()
    assert data["blocked"] == sorted(j * g.nx + i for i, j in g.blocked)
    open_sc = load_scenario(ROOT / "scenarios" / "paper_fig3.yaml", ["algorithm={name: sweeping}"])
    r, trace = run(open_sc)
    assert "blocked" not in run_report_data(r, iter(trace))


def test_a_peer_message_naming_a_blocked_cell_is_malformed():
    """Robots check the cells a peer's round message names against the map (a blocked cell can
    never be dealt), as they check them against the grid's bounds."""
    from agents.mdcpp.protocol.messages import Malformed, read
    from mdcpp_sim.api.robot import Message

    def prepare(cells: list) -> Message:
        return Message(src=2, dst=1, seq=0, sent_at=0.0, kind="prepare",
                       body={"rid": [2, 1], "cells": cells, "position": [0.5, 0.5]})

    team = frozenset({1, 2})
    assert read(prepare([[0, 0], [4, 4]]), U, team, 1).cells == ((0, 0), (4, 4))
    blocked = next(iter(sorted(U.blocked)))
    with pytest.raises(Malformed, match="not a free cell of the grid"):
        read(prepare([[0, 0], list(blocked)]), U, team, 1)


# ---- conservative by default: no obstacle thinner than a cell is lost ---------------------------


def one_pixel_wall(tmp: Path, **map_changes) -> Path:
    """A 0.05 m map of 6 x 4 cells of 0.5 m (10 x 10 pixels each), free but for a wall one pixel
    wide at pixel column 25 (x from 1.25 to 1.30 m, inside cell column 2) from the bottom up to
    y = 1.5 m: cells (2, 0), (2, 1) and (2, 2) each hold 10 of its pixels; row 3 is the way
    round. Robots start at (0, 0), left of it."""
    px = np.full((40, 60), 254)
    px[10:40, 25] = 0  # image row 0 is the top: rows 10-39 are y from 0 to 1.5 m
    write_map_server(tmp, px, resolution=0.05)
    grid = {"nx": 6, "ny": 4, "cell": 0.5, "map": {"file": "m.yaml", **map_changes}}
    return map_scenario(tmp, grid, algorithm={"name": "mdcpp"})


def crosses_wall(trace: list[dict]) -> list[dict]:
    """The moves whose straight segment crosses the wall of :func:`one_pixel_wall` (the line
    x = 1.275 m below y = 1.5 m)."""
    out = []
    for e in trace:
        if e["type"] != "move":
            continue
        (x0, y0), (x1, y1) = e["from"], e["to"]
        if (x0 - 1.275) * (x1 - 1.275) < 0:
            y = y0 + (y1 - y0) * (1.275 - x0) / (x1 - x0)
            if y < 1.5:
                out.append(e)
    return out


WALL = frozenset({(2, 0), (2, 1), (2, 2)})


@pytest.mark.parametrize("algorithm", ["mdcpp", "sweeping"])
def test_a_one_pixel_wall_blocks_its_cells_and_no_path_crosses_it(tmp_path, algorithm):
    path = one_pixel_wall(tmp_path)
    sc = load_scenario(path, [f"algorithm={{name: {algorithm}}}"])
    assert sc.grid_model().blocked == WALL  # 10 of 100 pixels: blocked by the default
    r, trace = run(sc)
    check_run(sc, r, trace)
    assert crosses_wall(trace) == []
    # with occupied_fraction 0.5 the wall is lost: the same team drives through it
    said: list[str] = []
    lost = load_scenario(path, [f"algorithm={{name: {algorithm}}}",
                                "grid.map.occupied_fraction=0.5"], say=said.append)
    assert lost.grid_model().blocked == frozenset()
    assert crosses_wall(run(lost)[1])
    assert len(said) == 1 and "3 cells with occupied pixels left free by occupied_fraction 0.5" \
        in said[0]


def test_validate_and_run_print_the_cells_and_warn_of_a_lost_wall(tmp_path, capsys):
    path = one_pixel_wall(tmp_path)
    assert main(["validate", str(path)]) == 0
    out, err = capsys.readouterr()
    assert out.splitlines()[0] == "map: 21 free, 3 blocked cells (of 24)" and err == ""
    # exactly at 0.1 (10 of 100 pixels) a wall cell is not more occupied than that: lost
    assert main(["validate", str(path), "--set", "grid.map.occupied_fraction=0.1"]) == 0
    out, err = capsys.readouterr()
    assert out.splitlines()[0] == "map: 24 free, 0 blocked cells (of 24)"
    assert err.startswith("mdcpp: warning: ") and err.count("\n") == 1
    assert "grid.map.file" in err and "3 cells with occupied pixels left free by " \
        "occupied_fraction 0.1" in err
    assert main(["validate", str(path), "--set", "grid.map.occupied_fraction=0.09"]) == 0
    out, err = capsys.readouterr()
    assert out.splitlines()[0] == "map: 21 free, 3 blocked cells (of 24)" and err == ""
    args = ["run", str(path), "--no-figures", "--no-report", "--set",
            "grid.map.occupied_fraction=0.5"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("map: 24 free, 0 blocked cells (of 24)\n") and "3 cells" in err
    assert main([*args, "--out", str(tmp_path / "b"), "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert "map:" not in out and "3 cells" in err  # quiet, but for the warning
    # a grid without a map prints no map line
    assert main(["validate", str(ROOT / "scenarios" / "paper_fig3.yaml")]) == 0
    assert "map:" not in capsys.readouterr().out
    # a map frame of the scenario's own (grid.origin) without a map file: no map line either
    plain = map_scenario(tmp_path, {"nx": 4, "ny": 4, "cell": 10.0, "origin": [5.0, 5.0]},
                         robots={"start": [0.0, 0.0], "team": TABLE1[:2]})
    assert main(["validate", str(plain)]) == 0
    assert main(["run", str(plain), "--no-figures", "--no-report", "--out",
                 str(tmp_path / "c")]) == 0
    assert "map:" not in capsys.readouterr().out


def test_polygon_cells_touching_an_obstacle_are_blocked_by_default(tmp_path):
    # a 4 x 2 m field of 1 m cells with a 0.1 m x 0.1 m hole inside cell (1, 0) and a hole
    # whose edge is the boundary between cells (2, 0) and (3, 0), all in (3, 0)
    (tmp_path / "f.wkt").write_text(
        "POLYGON ((0 0, 4 0, 4 2, 0 2, 0 0), (1.4 0.4, 1.5 0.4, 1.5 0.5, 1.4 0.5, 1.4 0.4),"
        " (3 0.2, 3.5 0.2, 3.5 0.8, 3 0.8, 3 0.2))")
    robots = {"start": [0.0, 0.0], "jitter": 0.0, "team": TABLE1[:1]}
    grid = {"nx": 4, "ny": 2, "cell": 1.0, "map": {"file": "f.wkt"}}
    sc = load_scenario(map_scenario(tmp_path, grid, robots=robots))
    assert sc.grid_model().blocked == frozenset({(1, 0), (3, 0)})  # (2, 0) only touches one
    said: list[str] = []
    grid["map"]["occupied_fraction"] = 0.2
    sc = load_scenario(map_scenario(tmp_path, grid, robots=robots), say=said.append)
    assert sc.grid_model().blocked == frozenset({(3, 0)})  # 0.3 of it is the hole
    assert len(said) == 1 and "1 cell with area outside the free area left free" in said[0]


# ---- the map's frame ---------------------------------------------------------------------------


def test_positions_in_the_map_frame_are_moved_into_the_grids(tmp_path):
    # the map's origin at (-1, -2): by default the grid's corner; 2 m cells of 4 x 4 pixels
    write_map_server(tmp_path, np.full((8, 12), 254), origin=[-1.0, -2.0, 0.0])
    team = [{**TABLE1[0], "start": [0.5, -1.0]}, {**TABLE1[1], "start": [4.0, 1.5]}]
    grid = {"nx": 3, "ny": 2, "cell": 2.0, "map": {"file": "m.yaml"}}
    events = [{"t": 5.0, "robot": 2, "do": "join", "start": [-1.0, -2.0]}]
    path = map_scenario(tmp_path, grid, frame="map", events=events,
                        robots={"jitter": 0.0, "team": team})
    sc = load_scenario(path)
    assert [r.start for r in sc.robots.team] == [(1.5, 1.0), (5.0, 3.5)]
    assert sc.events[0].start == (0.0, 0.0) and sc.robots.start == (0.0, 0.0)
    data = sc.to_dict()
    assert "frame" not in data and data["grid"]["origin"] == [-1.0, -2.0]
    again = validate_scenario(json.loads(json.dumps(data)), "<again>")
    assert again.to_dict() == data and (sc.map_file, again.map_file) == ("m.yaml", None)
    r, trace = run(sc)
    assert r["config"]["grid"]["origin"] == [-1.0, -2.0]
    first = next(e for e in trace if e["type"] == "move" and e["robot"] == 1)
    assert first["from"] == [1.5, 1.0]  # the trace is in the grid's frame
    # the same positions read in the grid's frame: robot 2's start is outside it, and says so
    msg = bad(tmp_path, grid, frame="grid", robots={"jitter": 0.0, "team": [
        {**team[0], "start": [1.5, 1.0]}, {**team[1], "start": [4.0, 5.5]}]})
    assert ("robots.team[1].start: (4.0, 5.5) in the grid's frame (frame: grid) is outside E0 "
            "[0, 6.0] x [0, 4.0]") in msg
    # outside in the map's frame: the error gives the position and the grid as the file does
    msg = bad(tmp_path, grid, frame="map", robots={"jitter": 0.0, "team": [
        team[0], {**team[1], "start": [5.5, 1.0]}]})
    assert ("robots.team[1].start: (5.5, 1.0) in the map's frame (frame: map) is outside the "
            "grid, [-1, 5] x [-2, 2] in that frame") in msg
    msg = bad(tmp_path, grid, frame="map", events=[{**events[0], "start": [0.25, 2.5]}],
              robots={"jitter": 0.0, "team": team})
    assert "events[0].start: (0.25, 2.5) in the map's frame (frame: map) is outside" in msg


def test_moving_positions_into_the_grid_s_frame_leaves_the_data_given_as_it_was():
    """Validating one ``frame: map`` dict twice gives one scenario: the first moved no start
    of the caller's (robots without a ``start`` of their own, so its team is copied)."""
    team = [{**TABLE1[0], "start": [115.0, 205.0]}, TABLE1[1]]
    data = scenario_dict(frame="map", robots={"team": team})
    data["grid"] |= {"origin": [100.0, 200.0]}
    given = copy.deepcopy(data)
    first = validate_scenario(data)
    assert data == given
    assert first.robots.team[0].start == (15.0, 5.0)
    assert validate_scenario(data).to_dict() == first.to_dict()


def test_positions_written_as_text_are_moved_into_the_grid_s_frame_too():
    """A start or corner in the map's frame written as text that is a number (read as a
    number, as in every number field) is moved like the number: never taken as given in the
    grid's frame, and never a message about calling validate_scenario."""
    for start, origin in ((["115", "205.0"], [100.0, 200.0]), ([115.0, 205.0], ["100", "200"])):
        data = scenario_dict(frame="map", robots={"start": start, "team": TABLE1[:2]})
        data["grid"] |= {"origin": origin}
        sc = validate_scenario(data)
        assert sc.robots.start == (15.0, 5.0)
        assert sc.grid.origin == (100.0, 200.0)


def test_the_map_frame_without_a_map_and_a_corner_given_twice(tmp_path):
    grid = {"nx": 4, "ny": 4, "cell": 10.0}
    msg = bad(tmp_path, grid, frame="map")
    assert "s.yaml: frame: map gives positions in the map's frame: it needs a grid.map"\
        in msg
    # grid.origin alone is a map frame without a map file: starts and blocked cells both
    sc = load_scenario(map_scenario(tmp_path, {**grid, "origin": [100.0, 200.0],
                                               "blocked": [[0, 0]]}, frame="map",
                                    robots={"start": [115.0, 205.0], "team": TABLE1[:2]}))
    assert sc.robots.start == (15.0, 5.0)
    msg = bad(tmp_path, {**grid, "origin": [100.0, 200.0], "blocked": [[1, 0]]}, frame="map",
              robots={"start": [115.0, 205.0], "team": TABLE1[:2]})
    assert "robots.start: (115.0, 205.0) in the map's frame (frame: map) is inside a blocked " \
        "cell" in msg
    msg = bad(tmp_path, {**grid, "origin": [0.0, 0.0], "map": {"file": "m.yaml"}})
    assert "grid.origin: with a grid.map, the grid's corner in the map's frame is " \
        "grid.map.origin" in msg
    msg = bad(tmp_path, grid, frame="world")
    assert "frame" in msg and "'grid'" in msg and "'map'" in msg


# ---- the TurtleBot3 world ---------------------------------------------------------------------


TURTLEBOT3 = ROOT / "scenarios" / "maps_turtlebot3.yaml"


def pillars(g: Grid) -> list[frozenset]:
    """The groups of blocked cells (8-connected) that do not touch the grid's edge: obstacles
    inside the arena, apart from its walls."""
    from scipy.ndimage import label

    mask = np.zeros((g.ny, g.nx), dtype=bool)
    for i, j in g.blocked:
        mask[j, i] = True
    labels, n = label(mask, structure=np.ones((3, 3)))
    edge = set(labels[0]) | set(labels[-1]) | set(labels[:, 0]) | set(labels[:, -1])
    return [frozenset(zip(*np.nonzero(labels == k)[::-1], strict=True))
            for k in range(1, n + 1) if k not in edge]


def test_turtlebot3_world_blocks_all_nine_pillars_and_is_in_the_maps_frame():
    sc = load_scenario(TURTLEBOT3)
    g = sc.grid_model()
    found = pillars(g)
    assert len(found) == 9 and all(4 <= len(p) <= 6 for p in found)  # 2 x 2 or 2 x 3 cells
    assert sc.grid.origin == (-3.0, -3.0)
    # robot 1 starts at the TurtleBot3 world's spawn pose (-2, -0.5) in the map's frame
    assert sc.robots.team[0].start == (1.0, 2.5)
    # at occupied_fraction 0.5 the pillars' one-pixel rings are lost, and the warning says so
    said: list[str] = []
    lost = load_scenario(TURTLEBOT3, ["grid.map.occupied_fraction=0.5"], say=said.append)
    assert len(pillars(lost.grid_model())) < 9 and len(said) == 1


def test_turtlebot3_world_run_covers_every_free_cell_once():
    sc = load_scenario(TURTLEBOT3)
    check_run(sc, *run(sc))
