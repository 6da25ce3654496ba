"""A run's out folder: where its records go, and never over another run's.

``mdcpp run --out DIR`` (and :func:`mdcpp_sim.run` with ``out``) claims ``DIR``; without one,
the command line makes a fresh folder
``runs/<name>-<algorithm>-s<seed>[-<overrides>]-<date>-<time>`` (:func:`run_folder_name`). A
run that cannot start removes the folders it made (spawned agents' logs are kept, and with them
their folder).
"""

from __future__ import annotations

import datetime as _dt
import errno
import hashlib
import os
import re
from collections.abc import Sequence
from pathlib import Path

from mdcpp_sim.errors import InputError, WriteError
from mdcpp_sim.output.records import ROS2_BAG, ROS2_BAG_FILES
from mdcpp_sim.scenario import Scenario

DISK_ERRORS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO})
"""The errors of a folder that cannot be made because of the disk (full, over quota, failing),
not of the name given: a :class:`WriteError` (exit 1), not an :class:`InputError`."""


OVERRIDES_CHARS_MAX = 60
"""The most characters the overrides take of a run folder's name (longer: cut, and a hash)."""
_UNSAFE = re.compile(r"[^A-Za-z0-9._=,+-]")


def run_folder_name(scenario: Scenario, overrides: Sequence[str] = ()) -> str:
    """A fresh run folder's name without its time: ``<name>-<algorithm>-s<seed>``, then the
    overrides in order, each with spaces dropped and any character but letters, digits and
    ``. _ = , + -`` made ``_``, joined by ``-`` (``paper-fig3-mdcpp-s3-comm.range=80``). Past
    :data:`OVERRIDES_CHARS_MAX` characters they are cut, and 8 hex digits of a hash of them
    all are added, so that two runs with other overrides get other names."""
    name = f"{scenario.name}-{scenario.algorithm.name}-s{scenario.seed}"
    if not overrides:
        return name
    shown = "-".join(_UNSAFE.sub("_", re.sub(r"\s+", "", text)) for text in overrides)
    if len(shown) > OVERRIDES_CHARS_MAX:
        digest = hashlib.sha256("\0".join(overrides).encode()).hexdigest()[:8]
        shown = f"{shown[:OVERRIDES_CHARS_MAX - 9]}~{digest}"
    return f"{name}-{shown}"


def fresh_out_dir(root: Path, scenario: Scenario, overrides: Sequence[str] = ()) -> Path:
    """Create and return a new folder ``<root>/<run_folder_name>-<date>-<time>``."""
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = f"{run_folder_name(scenario, overrides)}-{stamp}"
    for k in range(1000):
        out = root / (base if k == 0 else f"{base}-{k}")
        try:
            out.mkdir(parents=True)
            return out
        except FileExistsError:
            continue
        except OSError as e:
            if e.errno in DISK_ERRORS:
                raise WriteError.of(out, e) from None
            raise InputError(f"cannot create a folder under {root}: {e.strerror or e}; "
                             f"give one with --out") from None
    raise InputError(f"cannot make a fresh folder under {root}; give one with --out")


def missing_folders(path: Path) -> list[Path]:
    """``path`` and its ancestors that do not exist yet, deepest first."""
    missing = []
    while not path.exists() and path != path.parent:
        missing.append(path)
        path = path.parent
    return missing


PARTITIONS = "partitions"
RECORD_FOLDERS = {PARTITIONS: ("partition_*.png", "partition_*.part.png"),
                  ROS2_BAG: ROS2_BAG_FILES}
"""The folders a run's tools write into its folder (the partition maps, ``mdcpp ros2-bag``'s
bag), and what each writes in it."""

RECORD_PATTERNS = ("result.json", "timing.json", "error.txt", "trace.jsonl", "run.mcap",
                   "coverage.png", "coverage.gif", "report.html", *RECORD_FOLDERS,
                   "agent-*.log", "*.part", "*.part.png", "*.part.gif")
"""What ``mdcpp run`` and the tools on its folder write into it: what ``--force`` clears
before a new run (files only, and the folders of :data:`RECORD_FOLDERS` with what they
wrote)."""

RUN_MARKERS = ("result.json", "timing.json", "trace.jsonl", "trace.jsonl.part", "run.mcap",
               "coverage.png", "coverage.gif", *RECORD_FOLDERS)
"""What only a run writes: a folder holding any of them is a run's (a study refuses it)."""

STUDY_MARKERS = ("study.json", "runs.csv", "runs.rejected.csv", "summary.json", "summary.md")
"""What only a study writes: a folder holding any of them is a study's (a run refuses it, even
with ``--force``: it would remove the study's ``report.html``)."""


def claim_run_folder(out: Path, force: bool) -> None:
    """A run never destroys or mixes earlier results: an ``--out`` folder of ``mdcpp run``
    that already holds anything is refused, unless ``force``, which first removes an earlier
    run's records (:data:`RECORD_PATTERNS`; other files stay). A study's folder is refused
    whatever ``force`` says. A missing folder is fine."""
    if out.is_dir() and any(out.iterdir()):
        study = [name for name in STUDY_MARKERS if os.path.lexists(out / name)]
        if study:
            raise InputError(f"--out {out}: a study's folder ({', '.join(study)}), not a "
                             f"run's: give the run another --out")
        if not force:
            raise InputError(f"--out {out}: folder is not empty (an earlier run's records?); "
                             f"give a new folder, or add --force to replace that run's records")
        clear_records(out)


def make_out_dir(out: Path) -> list[Path]:
    """Create the output folder ``out`` (and missing parents), as an :class:`InputError` naming
    ``--out`` if it cannot be; returns the folders this call created, deepest first, so that a
    command that could not start can remove them again (:func:`remove_empty`)."""
    made = missing_folders(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        if e.errno in DISK_ERRORS:  # not the user's input: the disk's state
            raise WriteError.of(out, e) from None
        raise InputError(f"--out {out}: cannot create folder: {e.strerror or e}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise InputError(f"--out {out}: folder is not writable")
    return made


def clear_records(out: Path) -> None:
    """Remove what an earlier run wrote into ``out`` (:data:`RECORD_PATTERNS`): files (and
    symbolic links, not what they point to) of those names, empty folders of those names, and
    each of :data:`RECORD_FOLDERS` if it holds only what the tools write there. Anything else
    under those names (a folder ``result.json`` with files in it, a ``partitions`` with other
    files) is the user's: refused, before anything is removed."""
    doomed: list[Path] = []
    for pattern in RECORD_PATTERNS:
        for path in sorted(out.glob(pattern)):
            if path.is_symlink() or path.is_file():
                doomed.append(path)
            elif path.name in RECORD_FOLDERS and path.is_dir() and not path.is_symlink():
                doomed.extend(_folder_records(out, path))
                doomed.append(path)
            elif path.is_dir() and not any(path.iterdir()):
                doomed.append(path)  # empty: in the way, and nothing of the user's
            else:
                what = "a folder with files in it" if path.is_dir() else "not a file"
                raise InputError(f"--out {out}: --force removes only the files a run writes, "
                                 f"and {path} is {what}: move it away, or give another --out")
    for path in doomed:
        try:
            if path.is_dir() and not path.is_symlink():
                path.rmdir()
            else:
                path.unlink()
        except OSError as e:
            raise InputError(f"--out {out}: --force cannot remove {path}: "
                             f"{e.strerror or e}") from None


def _folder_records(out: Path, folder: Path) -> list[Path]:
    """What the tools wrote in ``folder``, one of :data:`RECORD_FOLDERS`, or an
    :class:`InputError` if it holds anything else."""
    maps, other = [], []
    for path in sorted(folder.iterdir()):
        ours = any(path.match(p) for p in RECORD_FOLDERS[folder.name])
        (maps if ours and (path.is_symlink() or path.is_file()) else other).append(path)
    if other:
        raise InputError(f"--out {out}: --force removes only the files a run writes, and "
                         f"{folder} holds others ({', '.join(p.name for p in other[:3])}"
                         f"{', ...' if len(other) > 3 else ''}): move them away, or give "
                         f"another --out")
    return maps


def remove_empty(folders: list[Path]) -> None:
    """Remove the folders a command created, deepest first, as long as they are empty."""
    for folder in folders:
        try:
            folder.rmdir()
        except OSError:
            return
