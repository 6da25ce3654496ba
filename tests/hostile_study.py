"""A finished study's folder, damaged, then resumed (the ``study`` family of
``hostile_runs.py``)::

    python tests/hostile_study.py STUDY DAMAGE OUT

Runs ``mdcpp study STUDY --out OUT`` to the end, applies each ``[file, damage, n]`` of the JSON
file DAMAGE to OUT (a record removed, cut, replaced by junk, by a folder, by a link to
/dev/null, a value made NaN or 200 KiB long, the file any JSON value, or emptied), then runs
the same command again, which resumes. Exit status and last line are the resume's; a resume
refused as bad input (exit 2) that changed anything in OUT exits 3.
"""

from __future__ import annotations

import json
import os
import random
import shutil
import sys
from pathlib import Path

from mdcpp_sim.cli import main as mdcpp


def damage(path: Path, how: str, n: int) -> None:
    rng = random.Random(n)
    if path.is_symlink() or path.is_dir():  # damaged already: only removed or replaced again
        if how not in ("delete", "folder", "devnull"):
            return
        shutil.rmtree(path) if path.is_dir() and not path.is_symlink() else path.unlink()
    data = path.read_bytes() if path.is_file() else b""
    if how in ("delete", "folder", "devnull") and path.exists():
        path.unlink()
    if how == "folder":
        path.mkdir()
        (path / "keep.txt").write_text("the user's\n")
    elif how == "devnull":
        path.symlink_to("/dev/null")
    elif how == "truncate":
        path.write_bytes(data[: rng.randrange(max(1, len(data)))])
    elif how == "junk":
        path.write_bytes(bytes(rng.getrandbits(8) for _ in range(rng.randrange(1, 400))))
    elif how in ("nan", "huge"):
        text = data.decode("utf-8", "replace")
        new = rng.choice(["nan", "inf", "-inf", "NaN"]) if how == "nan" else "9" * 200_000
        digits = [k for k, c in enumerate(text) if c.isdigit()]
        if digits:
            k = rng.choice(digits)
            text = text[:k] + new + text[k + 1:]
        path.write_text(text, encoding="utf-8")
    elif how == "json_any":
        path.write_text(json.dumps(rng.choice([[], None, "x", 2, {"definition": "x"},
                                               {"name": 7, "definition": {}}])))
    elif how == "empty":
        path.write_bytes(b"")


def snapshot(folder: Path) -> dict[str, bytes | str]:
    got: dict[str, bytes | str] = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        got[rel] = (f"-> {os.readlink(p)}" if p.is_symlink() else
                    "<folder>" if p.is_dir() else p.read_bytes())
    return got


def main(study: str, damages: str, out: str) -> int:
    command = ["study", study, "--out", out]
    if mdcpp(command) != 0:
        print("mdcpp-campaign: the study did not finish before it was damaged", file=sys.stderr)
        return 3
    for name, how, n in json.loads(Path(damages).read_text()):
        damage(Path(out) / name, how, n)
    before = snapshot(Path(out))
    code = mdcpp(command)
    if code == 2 and snapshot(Path(out)) != before:
        print("mdcpp-campaign: a refused resume changed the study folder", file=sys.stderr)
        return 3
    shutil.rmtree(Path(out) / "runs", ignore_errors=True)
    return code


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:4]))
