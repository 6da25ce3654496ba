"""A benchmark's table as a page of ``docs/benchmarks/``, stamped with what made it: the
command, the commit and the machine, as ``scripts/results.py`` stamps a results page
(``--write PATH`` of the benchmarks that make one), so that no figure there is edited by hand."""

from __future__ import annotations

import datetime
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

from results import commit, machine  # noqa: E402


def write_page(path: Path, title: str, about: str, body: list[str], wall_s: float) -> None:
    """Write ``body`` (Markdown lines) under ``title``, stamped; ``about`` says what the
    columns mean (a sentence, or a link)."""
    script = Path(sys.argv[0]).name
    command = " ".join(["python", f"benchmarks/{script}", *sys.argv[1:]])
    made_at = commit(pages="docs/benchmarks")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join([
        f"# {title}", "",
        f"<!-- made by benchmarks/{script}: change the code and run it again -->", "",
        f"Made by `{command}` at commit `{made_at}` on {datetime.date.today()} ({machine()}), "
        f"in {wall_s:.0f} s. {about}", "",
        *body, ""]), encoding="utf-8")
