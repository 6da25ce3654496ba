"""Same scenario and seed: the same result.json, byte for byte; common random numbers across
algorithms (docs/model.md, "Random streams and determinism")."""

from __future__ import annotations

import random
import time
from pathlib import Path

import pytest
from conftest import scenario_dict

import mdcpp_sim.deploy.agent_host
from mdcpp_sim.cli import main
from mdcpp_sim.kernel.simulation import Simulation
from mdcpp_sim.scenario import load_scenario, validate_scenario

FIG3 = Path(__file__).resolve().parents[1] / "scenarios" / "paper_fig3.yaml"


def run_to(tmp_path: Path, name: str, *args: str) -> bytes:
    out = tmp_path / name
    assert main(["run", str(FIG3), "--out", str(out), "--no-figures", *args]) == 0
    return (out / "result.json").read_bytes()


@pytest.mark.parametrize("algorithm", ["sweeping", "mdcpp"])
def test_same_seed_same_bytes_other_seed_differs(algorithm, tmp_path, capsys):
    lossy = ["--set", "comm.loss={model: bernoulli, p: 0.2}",
             "--set", "comm.latency={model: exponential, min: 0.01, mean: 0.1}"]
    a = run_to(tmp_path, "a", "--seed", "3", "--algorithm", algorithm, *lossy)
    b = run_to(tmp_path, "b", "--seed", "3", "--algorithm", algorithm, *lossy)
    c = run_to(tmp_path, "c", "--seed", "4", "--algorithm", algorithm, *lossy)
    assert a == b
    assert a != c


def test_sweeping_without_jitter_does_not_depend_on_the_seed(tmp_path, capsys):
    fixed = ["--algorithm", "sweeping", "--set", "robots.jitter=0"]
    z1 = run_to(tmp_path, "z1", "--seed", "3", *fixed)
    z2 = run_to(tmp_path, "z2", "--seed", "4", *fixed)
    # with no jitter and explicit targets the seed changes nothing but the seed field itself
    assert z1.replace(b'"seed": 3', b'"seed": 4') == z2


def test_same_seed_same_targets_whatever_the_algorithm():
    data = scenario_dict(grid={"nx": 10, "ny": 10, "cell": 10.0},
                         targets={"random": {"count": 30, "layout": "clustered"}})
    for seed in range(10):
        sims = []
        for alg in ("sweeping", "mdcpp"):
            sc = validate_scenario({**data, "seed": seed, "algorithm": {"name": alg}})
            with Simulation(sc) as sim:
                sims.append(sim)
        assert sims[0].targets == sims[1].targets and len(sims[0].targets) == 30
        for rid in (1, 2):  # jitter streams are the robot's own, named, and algorithm-blind
            a = sims[0].streams.get(f"jitter/{rid}/in_cell").uniform(size=5)
            b = sims[1].streams.get(f"jitter/{rid}/in_cell").uniform(size=5)
            assert (a == b).all()
    seeds = {}
    for seed in range(5):
        with Simulation(validate_scenario({**data, "seed": seed})) as sim:
            seeds[seed] = sim.targets
    assert len(set(seeds.values())) == 5


@pytest.mark.slow
def test_trace_and_result_written_for_a_run(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", str(FIG3), "--out", str(out)]) == 0
    line = capsys.readouterr().out
    assert line.startswith("paper-fig3 mdcpp seed=7: covered 400/400 cells in ")
    for name in ("result.json", "trace.jsonl", "timing.json", "coverage.png",
                 "partitions/partition_000.png"):
        assert (out / name).stat().st_size > 0
    assert not list(out.glob("*.part*"))


@pytest.mark.slow
def test_default_out_is_a_fresh_folder_under_runs(tmp_cwd, capsys):
    assert main(["run", str(FIG3), "--no-figures"]) == 0
    assert main(["run", str(FIG3), "--no-figures"]) == 0
    made = sorted((tmp_cwd / "runs").iterdir())
    assert len(made) == 2 and all((d / "result.json").exists() for d in made)


def test_loaded_fig3_matches_the_paper_setup():
    sc = load_scenario(FIG3)
    cells = {tuple(c) for c in sc.targets.cells}
    assert len(cells) == 100
    assert not any(i >= 10 and j < 10 for i, j in cells)  # none in the lower-right quarter
    ll = sum(1 for i, j in cells if i < 10 and j < 10)
    ur = sum(1 for i, j in cells if i >= 10 and j >= 10)
    assert ll + ur > 70
    assert sc.robots.jitter == 0.5 and sc.algorithm.control == "event" and sc.algorithm.n0 == 2


class SlowInbox:
    """A host's inbox that is slow at random: a copy is "not here yet" (the host polls again),
    or comes after a random sleep, or after copies that arrived later."""

    takes = 0

    def __init__(self, real) -> None:  # noqa: ANN001 - HostRadio._next_arrived
        self.real = real
        self.held: dict[int, list[bytes]] = {}  # by radio

    def __call__(self, radio) -> bytes | None:  # noqa: ANN001
        SlowInbox.takes += 1
        held = self.held.setdefault(id(radio), [])
        if random.random() < 0.3:
            return None
        time.sleep(random.random() * 0.002)
        payload = self.real(radio)
        if payload is not None:
            held.append(payload)
        if not held:
            return None
        return held.pop(random.randrange(len(held)))


@pytest.mark.slow
def test_results_do_not_depend_on_zenoh_thread_timing(tmp_path, capsys, monkeypatch):
    lossy = ["--set", "comm.loss={model: bernoulli, p: 0.2}",
             "--set", "comm.latency={model: exponential, min: 0.01, mean: 0.1}"]
    calm = run_to(tmp_path, "calm", "--seed", "11", *lossy)
    radio = mdcpp_sim.deploy.agent_host.HostRadio
    slow = SlowInbox(radio._next_arrived)
    monkeypatch.setattr(radio, "_next_arrived", lambda self: slow(self))
    random.seed(1)
    shaken = run_to(tmp_path, "shaken", "--seed", "11", *lossy)
    assert SlowInbox.takes > 500  # every inbox copy went through a delayed, shuffled take
    assert shaken == calm
