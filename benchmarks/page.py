"""A benchmark's table as a page of ``docs/benchmarks/``, stamped with what made it: the
command, the commit, the date and the machine (``--write PATH`` of the benchmarks that make
one), so that no figure there is edited by hand."""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def machine() -> str:
    """Cores, processor, OS and Python, as a results page names them."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f
                        if line.startswith("model name")), cpu)
    except OSError:
        pass
    return (f"{os.cpu_count()} cores, {cpu}, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}")


def write_page(path: Path, title: str, about: str, body: list[str], wall_s: float) -> None:
    """Write ``body`` (Markdown lines) under ``title``, stamped; ``about`` says what the
    columns mean (a sentence, or a link)."""
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                            capture_output=True, text=True).stdout.strip() or "unknown"
    dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--",
                            "mdcpp_sim", "agents"], capture_output=True, text=True).stdout
    command = " ".join(["python", f"benchmarks/{Path(sys.argv[0]).name}", *sys.argv[1:]])
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join([
        f"# {title}", "",
        f"<!-- made by benchmarks/{Path(sys.argv[0]).name}: change the code and run it again "
        "-->", "",
        f"Made by `{command}` at commit `{commit}`"
        f"{' with uncommitted changes' if dirty else ''} on {datetime.date.today()} "
        f"({machine()}), in {wall_s:.0f} s. {about}", "",
        *body, ""]), encoding="utf-8")
