"""A run whose agents' reports also carry random commands and trace events (the ``agents``
family of ``hostile_runs.py``)::

    python tests/hostile_agent.py SCENARIO SEED OUT

Every report of every robot goes through the wire form a report takes between processes, with
up to three random commands added (covers and moves anywhere, claims of any cells, trace events
of any kind with any fields, from ``fuzz_targets.values``); a report whose commands do not
pack is sent without them, as a host in another process could only send what packs. The
kernel must take or refuse each; the run's records go into OUT as ``mdcpp run`` writes them,
and ``mdcpp report`` and ``mdcpp mcap`` must read them. Exit status and last line as
``mdcpp run``'s.
"""

from __future__ import annotations

import json
import math
import random
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from mdcpp_sim.deploy.local_team import LocalTeam  # noqa: E402
from mdcpp_sim.deploy.records import Command, Cover, Input, Move, Owned, Trace  # noqa: E402
from mdcpp_sim.deploy.stepping import Report, ReportError  # noqa: E402
from mdcpp_sim.errors import InputError, RunError, SetupError  # noqa: E402
from mdcpp_sim.kernel.simulation import Simulation  # noqa: E402
from mdcpp_sim.output.records import TraceWriter, write_json  # noqa: E402
from mdcpp_sim.scenario import load_scenario  # noqa: E402

KINDS = ["note", "partition", "lock", "search_start", "search_end", "covered", "failed",
         "move", "messages", "presumed", "round", "x" * 300]
NUMBERS = [0, 1, -1, 5, 2**62, 2**63 - 1, -(2**63), 0.5, 1e300, -1e-300, math.nan, math.inf]


def junk(rng: random.Random, depth: int = 0) -> Any:
    """A plain value of any shape (what msgpack can carry)."""
    pick = rng.randrange(9 if depth < 4 else 5)
    if pick == 0:
        return rng.choice(NUMBERS)
    if pick == 1:
        return rng.choice(["", "x", "<script>", "\u0000", "é" * 50, "a" * 70000])
    if pick == 2:
        return None if rng.random() < 0.5 else rng.random() < 0.5
    if pick == 3:
        return bytes(rng.getrandbits(8) for _ in range(rng.randrange(8)))
    if pick == 4:
        return [rng.randrange(-2, 30), rng.randrange(-2, 30)]
    if pick in (5, 6):
        return [junk(rng, depth + 1) for _ in range(rng.randrange(4))]
    return {rng.choice(["members", "cells", "rid", "leader", "positions", "goals", "mode", "1",
                        "t", "robot", "type"]): junk(rng, depth + 1) for _ in range(3)}


def command(rng: random.Random) -> Command:
    cell = (rng.choice([rng.randrange(-2, 12), rng.choice(NUMBERS[:7])]), rng.randrange(-2, 12))
    match rng.choice([0, 1] + [2, 3] * 4):  # a cover or move the body takes desyncs the host
        case 0:
            return Cover(cell)
        case 1:
            return Move((rng.uniform(-20, 80), rng.choice([rng.uniform(-20, 80), 1e300])))
        case 2:
            cells = tuple((rng.randrange(-1, 8), rng.randrange(-1, 8))
                          for _ in range(rng.choice([0, 1, 3, 2000])))
            return Owned(cells[: len(cells) // 2], cells[len(cells) // 2:])
        case _:
            fields = junk(rng)
            return Trace(rng.choice(KINDS), fields if isinstance(fields, dict) else {"v": fields})


class HostileTeam(LocalTeam):
    """The in-process team, every report carrying random commands through the wire form."""

    def __init__(self, sim: Simulation, rng: random.Random) -> None:
        super().__init__(sim.scenario, sim.bus.session, sim.run_id)
        self.rng = rng

    def step(self, due: Mapping[int, tuple[float, list[Input]]]) -> dict[int, Report]:
        reports = super().step(due)
        for robot_id, r in reports.items():
            extra = [command(self.rng) for _ in range(self.rng.randrange(4))]
            try:
                reports[robot_id] = Report.unpack(Report([*r.commands, *extra], r.sent, r.next,
                                                         r.error).pack())
            except (ReportError, OverflowError, ValueError, TypeError):
                pass  # it does not pack (or not as a report): a remote host could not send it
        return reports


def main(scenario: str, seed: int, out: Path) -> int:
    from mdcpp_sim.output.report import write_run_report
    from mdcpp_sim.output.viz import write_run_mcap

    rng = random.Random(seed)
    out.mkdir()
    sc = load_scenario(scenario)
    trace = TraceWriter(out / "trace.jsonl")
    try:
        with Simulation(sc, trace=trace, team=lambda s: HostileTeam(s, rng)) as sim:
            outcome = sim.run()
    finally:
        trace.close()
    write_json(out / "result.json", outcome.result)
    json.loads((out / "result.json").read_text(encoding="utf-8"))  # strict JSON, or raises
    write_run_report(out)
    write_run_mcap(out)
    print(f"mdcpp: refused {sim.refused} of the agents' commands and trace events",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv[1], int(sys.argv[2]), Path(sys.argv[3])))
    except InputError as e:
        print(f"mdcpp: error: {e}", file=sys.stderr)
        sys.exit(2)
    except (SetupError, RunError) as e:
        print(f"mdcpp: error: {e}", file=sys.stderr)
        sys.exit(1)
