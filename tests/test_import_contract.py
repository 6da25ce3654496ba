"""The architecture's import rules, checked by import-linter against pyproject.toml's contracts.

Agents see only ``mdcpp_sim.api`` (and neither simpy nor zenoh); the api imports no other part
of mdcpp_sim; the agent side of deploy (what an ``mdcpp agent`` process loads) reaches neither
the kernel nor the router, bus or link models; and the packages form layers, each importing only
those below it. ``lint-imports`` runs the same contracts from the command line.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import grimp
import pytest
from importlinter.api import read_configuration

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "pyproject.toml"


def lint(root: Path = ROOT, only: str | None = None) -> subprocess.CompletedProcess:
    """Run ``lint-imports`` with the project's contracts (or ``only`` one) on ``root``'s packages.

    In a subprocess: the packages are found from ``root`` (first on the path), and import-linter's
    logging set-up stays out of the test process.
    """
    code = ("import sys; from importlinter.cli import lint_imports; "
            f"sys.exit(lint_imports(config_filename={str(CONFIG)!r}, no_cache=True, "
            f"no_logo=True, limit_to_contracts={(only,) if only else ()!r}))")
    env = {**os.environ, "PYTHONPATH": str(root)}
    return subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True,
                          text=True, timeout=120, env=env)


def contract(contract_id: str) -> dict:
    for c in read_configuration(str(CONFIG))["contracts_options"]:
        if c.get("id") == contract_id:
            return c
    raise KeyError(contract_id)


def test_the_import_contracts_are_kept():
    r = lint()
    assert r.returncode == 0, r.stdout + r.stderr
    assert "5 kept, 0 broken" in r.stdout, r.stdout


@pytest.mark.parametrize("contract_id", ["agents", "api"])
def test_the_forbidden_list_names_every_part_of_mdcpp_sim_but_the_api(contract_id):
    # A new subpackage must not slip past "anything of mdcpp_sim but mdcpp_sim.api".
    parts = grimp.build_graph("mdcpp_sim").find_children("mdcpp_sim") - {"mdcpp_sim.api"}
    forbidden = set(contract(contract_id)["forbidden_modules"])
    assert parts == forbidden - {"simpy", "zenoh"}


def test_the_layers_name_every_part_of_mdcpp_sim():
    parts = grimp.build_graph("mdcpp_sim").find_children("mdcpp_sim")
    layers = contract("layers")["layers"]
    assert {name for name in layers if not name.startswith("(")} <= parts
    assert parts <= {name.strip("()") for name in layers}  # "(name)": a layer that may be absent


# A forbidden import added to a copy of the packages breaks the named contract.
BREAKS = [
    ("agents/sweeping.py", "import mdcpp_sim.kernel.world", "agents"),
    *(pytest.param(*case, marks=pytest.mark.slow) for case in [  # the inner loop tries one
        ("agents/mdcpp/planning/tour.py", "import simpy", "agents"),
        ("mdcpp_sim/api/grid.py", "from mdcpp_sim.scenario import Scenario", "api"),
        ("mdcpp_sim/deploy/agent_process.py", "import mdcpp_sim.comm.router", "agent-side"),
        ("mdcpp_sim/deploy/agent_host.py", "from mdcpp_sim.kernel import world", "agent-side"),
        ("mdcpp_sim/comm/keys.py", "import mdcpp_sim.deploy.stepping", "layers"),
        ("mdcpp_sim/kernel/world.py", "from agents.mdcpp.report import MdcppReport",
         "platform"),
    ]),
]


@pytest.mark.parametrize(("path", "line", "contract_id"), BREAKS)
def test_a_forbidden_import_breaks_its_contract(tmp_path, path, line, contract_id):
    for pkg in ("mdcpp_sim", "agents"):
        shutil.copytree(ROOT / pkg, tmp_path / pkg,
                        ignore=shutil.ignore_patterns("__pycache__"))
    f = tmp_path / path
    f.write_text(f.read_text(encoding="utf-8") + f"\n{line}\n", encoding="utf-8")
    r = lint(tmp_path, only=contract_id)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "0 kept, 1 broken" in r.stdout, r.stdout


def loaded_by_a_paper_run(tmp_path: Path, *options: str) -> tuple[list[str], int]:
    """Run ``mdcpp run scenarios/paper_fig3.yaml --quiet *options`` in a fresh interpreter:
    which of scipy, matplotlib and Pillow (PIL) it imported, and its exit code."""
    args = ["run", str(ROOT / "scenarios" / "paper_fig3.yaml"), "--out", str(tmp_path / "o"),
            "--quiet", *options]
    code = ("import json, sys; from mdcpp_sim.cli import main; "
            f"code = main({args!r}); "
            "print(json.dumps([[m for m in ('PIL', 'matplotlib', 'scipy') if m in sys.modules], "
            "code]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    loaded, exit_code = json.loads(out.stdout.splitlines()[-1])
    return loaded, exit_code


def test_a_run_on_an_open_grid_imports_neither_scipy_nor_matplotlib(tmp_path):
    """scipy (path lengths, only on a map) and matplotlib (study figures) stay off a plain
    run's start-up: together they cost the paper's run more than its simulation."""
    loaded, code = loaded_by_a_paper_run(tmp_path)
    assert code == 0 and "scipy" not in loaded and "matplotlib" not in loaded, loaded


def test_a_run_without_figures_does_not_load_pillow(tmp_path):
    """Pillow draws the maps only: a run with --no-figures (its report.html included, which
    takes the robots' colours from mdcpp_sim.output.colours) never imports it."""
    assert loaded_by_a_paper_run(tmp_path, "--no-figures") == ([], 0)
    assert (tmp_path / "o" / "report.html").is_file()
