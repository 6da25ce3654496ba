"""What ``mdcpp validate`` (and optionally ``mdcpp run``) costs on hostile scenarios: peak
memory, wall time, exit status and the first line of the message, each in a process of its own.

Run by hand::

    python benchmarks/bench_validate.py CASES_DIR [--command validate|run] [--timeout 60]
                                        [--memory-gib 4]

Each ``CASES_DIR/*.yaml`` is one ``mdcpp validate FILE`` (or ``mdcpp run FILE --no-figures
--no-report --out TMP``) process, limited to ``--memory-gib`` of address space and killed
after ``--timeout`` seconds. Peak memory is the child's maximum resident set
(``os.wait4``'s ``ru_maxrss``). Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run_case(path: Path, command: str, timeout: float,
             memory: int) -> tuple[str, float, float, str]:
    """Exit status (or ``killed``/``timeout``), peak MiB, wall seconds, first stderr line."""
    args = [sys.executable, "-m", "mdcpp_sim.cli", command, str(path)]
    with tempfile.TemporaryDirectory() as tmp:
        if command == "run":
            args += ["--no-figures", "--no-report", "--out", str(Path(tmp) / "o")]

        def limit() -> None:
            resource.setrlimit(resource.RLIMIT_AS, (memory, memory))

        t0 = time.monotonic()
        with open(Path(tmp) / "err", "w+b") as err:
            proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=err,
                                    preexec_fn=limit, cwd=path.parent)
            status = ""
            while True:
                pid, code, usage = os.wait4(proc.pid, os.WNOHANG)
                if pid:
                    break
                if time.monotonic() - t0 > timeout:
                    proc.send_signal(signal.SIGKILL)
                    status = "timeout"
                time.sleep(0.05)
            wall = time.monotonic() - t0
            err.seek(0)
            text = err.read().decode(errors="replace").strip().splitlines()
    if not status:
        status = str(os.waitstatus_to_exitcode(code))
    first = next((line for line in text if line.strip()), "")
    if any("Traceback" in line for line in text):
        first = "TRACEBACK: " + text[-1]
    return status, usage.ru_maxrss / 1024, wall, first[:110]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("cases", type=Path)
    p.add_argument("--command", choices=("validate", "run"), default="validate")
    p.add_argument("--timeout", type=float, default=60.0)
    p.add_argument("--memory-gib", type=float, default=4.0)
    args = p.parse_args()
    print("| case | exit | peak MiB | wall s | message |\n| --- | --- | --- | --- | --- |")
    for path in sorted(args.cases.glob("*.yaml")):
        status, mib, wall, first = run_case(path.resolve(), args.command, args.timeout,
                                            int(args.memory_gib * 2**30))
        print(f"| {path.stem} | {status} | {mib:.0f} | {wall:.1f} | {first.replace('|', '/')} |",
              flush=True)


if __name__ == "__main__":
    main()
