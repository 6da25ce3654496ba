"""``mdcpp run --animate``: a GIF whose frames fill the grid in over time."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from conftest import run_dict, scenario_dict
from PIL import Image

from mdcpp_sim.cli import main
from mdcpp_sim.output import animation
from mdcpp_sim.output.animation import FRAMES, HOLD, robot_positions, write_animation


def test_positions_interpolate_between_waypoints_and_hold_after():
    wp = [(0.0, (0.0, 0.0)), (10.0, (10.0, 0.0)), (20.0, (10.0, 20.0))]
    p = robot_positions(wp, np.array([0.0, 5.0, 15.0, 30.0]))
    assert p.tolist() == [[0.0, 0.0], [5.0, 0.0], [10.0, 10.0], [10.0, 20.0]]


def _white_share(frame: Image.Image) -> float:
    rgb = np.asarray(frame.convert("RGB"), dtype=int)
    return float((rgb.min(axis=2) >= 250).mean())


@pytest.mark.slow
def test_gif_fills_in(tmp_path):
    outcome = run_dict(scenario_dict(grid={"nx": 6, "ny": 6, "cell": 10.0}))
    path = tmp_path / "coverage.gif"
    write_animation(path, outcome)
    assert not list(tmp_path.glob("*.part*"))
    with Image.open(path) as gif:
        assert gif.format == "GIF"
        assert gif.n_frames == FRAMES  # the time label makes every frame differ
        gif.seek(0)
        first, step = _white_share(gif), gif.info["duration"]
        gif.seek(gif.n_frames - 1)
        last = _white_share(gif)
        assert gif.info["duration"] >= HOLD * step  # the end is held (identical frames merge)
    assert first - last > 0.2  # the covered cells took their robots' colours


@pytest.mark.slow
def test_run_animate_writes_coverage_gif(tmp_path, capsys):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(scenario_dict()), encoding="utf-8")
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--no-figures", "--animate"]) == 0
    assert (out / "coverage.gif").stat().st_size > 1000


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ["mdcpp"])
def test_gif_of_an_mdcpp_run(tmp_path, algorithm, monkeypatch):
    monkeypatch.setattr(animation, "FRAMES", 20)
    outcome = run_dict(scenario_dict(grid={"nx": 5, "ny": 5, "cell": 10.0},
                                     algorithm={"name": algorithm}))
    write_animation(tmp_path / "m.gif", outcome)
    with Image.open(tmp_path / "m.gif") as gif:
        assert gif.n_frames == 20
