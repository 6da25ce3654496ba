"""Robot logic reaches the world only through the robot API (and grid geometry)."""

from __future__ import annotations

import ast
from pathlib import Path

ALLOWED = {"mdcpp_sim.api.grid", "mdcpp_sim.api.robot"}
AGENTS = Path(__file__).resolve().parents[1] / "agents"


def imported_modules(path: Path) -> set[str]:
    mods: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            mods.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            mods.add(node.module)
            if node.module == "mdcpp_sim":
                mods.update(f"mdcpp_sim.{a.name}" for a in node.names)
    return mods


def test_agents_import_nothing_of_the_kernel_but_the_api():
    files = sorted(AGENTS.rglob("*.py"))
    assert files
    for f in files:
        kernel = {m for m in imported_modules(f) if m == "mdcpp_sim" or m.startswith("mdcpp_sim.")}
        assert kernel <= ALLOWED | {"mdcpp_sim"}, f"{f.relative_to(AGENTS.parent)}: {kernel}"
        assert "simpy" not in imported_modules(f), f"{f}: agents use the Clock, not simpy"
