"""Writing a run's records: ``result.json``, ``trace.jsonl``, ``timing.json``.

``result.json`` holds only what the scenario and seed determine, serialised with fixed key order
and indentation, so that identical runs give identical bytes. Wall-clock figures go to
``timing.json``. Files are written to a temporary name and renamed, so an interrupted run never
leaves a half-written record behind; one that cannot be written (a full disk, a file over the
size limit, an I/O error) is removed and reported as a :class:`~mdcpp_sim.errors.WriteError`
naming it, never a traceback (``docs/records.md``, "When a record cannot be written").
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any, NoReturn

from mdcpp_sim import RESULT_SCHEMA
from mdcpp_sim.errors import InputError, WriteError

ROS2_BAG, ROS2_BAG_FILES = "ros2_bag", ("metadata.yaml", "ros2_bag_*.mcap")
"""The folder ``mdcpp ros2-bag`` writes into a run's folder, and what it writes there."""


class AtomicFile:
    """A file written under a temporary name, ``<name><suffix>``, then renamed into place.

    As a context manager it removes a stale temporary file (never writing through a symlink or
    into a FIFO left there), gives the temporary path, renames it when the block ends normally
    and removes it when the block fails, so a reader never sees a half-written file; an
    ``OSError`` of the block or of the rename becomes a :class:`WriteError` naming the file.
    Writers that outlive a block (:class:`TraceWriter`) call :meth:`end` themselves.
    ``suffix`` keeps the real extension last where a writer picks the format by it
    (``.part.png``)."""

    def __init__(self, path: Path, suffix: str = ".part") -> None:
        self.path = path
        self.tmp = path.with_name(path.name + suffix)

    def commit(self) -> None:
        """Give the temporary file its final name (removed if it cannot be: a
        :class:`WriteError`)."""
        try:
            os.replace(self.tmp, self.path)
        except OSError as e:
            self.fail(e)

    def discard(self) -> None:
        """Remove the temporary file, if there is one (a failure to is left unsaid: the error
        that made the file useless is the one to report)."""
        with contextlib.suppress(OSError):
            self.tmp.unlink(missing_ok=True)

    def fail(self, e: OSError) -> NoReturn:
        """Remove the temporary file and raise the :class:`WriteError` of ``e``."""
        self.discard()
        raise WriteError.of(self.path, e) from None

    def fail_unsaid(self, e: Exception) -> NoReturn:
        """Remove the temporary file and raise a :class:`WriteError` for a writer that failed
        without saying why in an ``OSError`` (a library writing the file itself: foxglove's
        MCAP writer says only "I/O error"). The system is asked why: the temporary file, about
        to be removed, is appended to until a write fails (at most 1 MiB), and that error is
        the one told; ``e`` if every write goes through."""
        why = _append_fails(self.tmp)
        self.discard()
        if why is not None:
            raise WriteError.of(self.path, why) from None
        raise WriteError(f"cannot write {self.path}: {e}") from None

    def end(self, keep: bool) -> None:
        """:meth:`commit` with ``keep``, else :meth:`discard`."""
        if keep:
            self.commit()
        else:
            self.discard()

    def __enter__(self) -> Path:
        self.discard()  # a stale one, which may be a symlink or a FIFO: never written through
        return self.tmp

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: object) -> None:
        if isinstance(exc, OSError):
            self.fail(exc)
        self.end(keep=exc_type is None)


def _append_fails(path: Path, limit: int = 1 << 20) -> OSError | None:
    """The error of appending to ``path`` (a full disk, a file at its size limit), or None if
    ``limit`` bytes go in."""
    block = memoryview(bytes(1 << 16))
    try:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
    except OSError as e:
        return e
    try:
        written = 0
        while written < limit:
            written += os.write(fd, block)
    except OSError as e:
        return e
    finally:
        os.close(fd)
    return None


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Write ``data`` as JSON to ``path`` atomically, with fixed key order and indentation."""
    with AtomicFile(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2, sort_keys=False, allow_nan=False) + "\n",
                       encoding="utf-8")


def write_error_txt(out: Path, text: str) -> str:
    """Write ``out/error.txt`` (atomically, if at all: it may fail for the very reason it
    tells, a full disk); returns where the details are, for the one-line message."""
    try:
        with AtomicFile(out / "error.txt") as tmp:
            tmp.write_text(text, encoding="utf-8")
    except WriteError as e:
        return f"no error.txt either: {e}"
    return f"details in {out / 'error.txt'}"


def check_result(result: Any, path: Path) -> None:
    """``result`` (read from ``path``) is a ``result.json`` of this version's layout; else an
    :class:`InputError` saying what it is (``docs/records.md`` lists the versions)."""
    version = None
    if isinstance(result, dict):  # version 1 had no schema_version, and always mdcpp_sim
        version = result.get("schema_version", 1 if "mdcpp_sim" in result else None)
    if version != RESULT_SCHEMA:
        what = (f"schema_version {version}, written by an older mdcpp-sim" if version == 1
                else "not a result.json mdcpp wrote")
        raise InputError(f"{path}: {what}; this version reads schema_version {RESULT_SCHEMA} "
                         f"(docs/records.md): run the scenario again")


_COMPACT = json.JSONEncoder(separators=(",", ":"), allow_nan=False)  # strict JSON, as result.json
"""What ``json.dumps(event, separators=(",", ":"))`` does, without a new encoder per event."""


def _compact_encoder() -> Callable[[Any], str]:
    """``_COMPACT.encode``, without the C encoder it makes for every call (a quarter of the
    cost of a trace event): one C encoder with ``_COMPACT``'s settings, the same text (its
    circular-reference markers are empty again after every event it encodes)."""
    make = json.encoder.c_make_encoder
    if make is None:  # no C accelerator in this interpreter
        return _COMPACT.encode
    c = _COMPACT
    chunks = make({}, c.default, json.encoder.encode_basestring_ascii, c.indent,
                  c.key_separator, c.item_separator, c.sort_keys, c.skipkeys, c.allow_nan)
    return lambda event: "".join(chunks(event, 0))


_encode_event = _compact_encoder()


class TraceWriter:
    """Streams trace events to ``trace.jsonl`` (via ``trace.jsonl.part`` until closed).

    The file is flushed at least every ``FLUSH_S`` seconds of wall time, so that the trace is on
    disk as the run goes (a run killed with SIGKILL keeps ``trace.jsonl.part`` up to about
    then), not only in the buffer until the end."""

    FLUSH_S = 1.0

    def __init__(self, path: Path) -> None:
        self.path = path
        self._target = AtomicFile(path)
        self._file: IO[str] | None = self._target.tmp.open("w", encoding="utf-8")
        self._flushed = time.monotonic()
        self.failed = False  # a write failed: the file was removed

    def __call__(self, event: dict[str, Any]) -> None:
        if self._file is None:
            assert self.failed, "the trace is closed"
            return  # a run stopping after a failed write: the trace is gone already
        try:
            self._file.write(_encode_event(event) + "\n")
            now = time.monotonic()
            if now - self._flushed >= self.FLUSH_S:
                self._file.flush()
                self._flushed = now
        except OSError as e:
            self._fail(e)

    def close(self, keep: bool = True) -> None:
        """Finish the file; with ``keep`` it takes its final name (a failed run keeps it too),
        without it is removed (a run that could not start leaves no trace file). One whose
        last bytes cannot be written is removed: a :class:`WriteError`."""
        if self._file is None:
            return
        try:
            self._file.close()
        except OSError as e:
            self._fail(e)
        self._file = None
        self._target.end(keep)

    def _fail(self, e: OSError) -> NoReturn:
        """A write failed: the file has a torn last line, so it is closed and removed, and the
        run stops with the :class:`WriteError` (a trace is whole or not there)."""
        file, self._file = self._file, None
        self.failed = True
        if file is not None:
            with contextlib.suppress(OSError):
                file.close()  # its buffer cannot be written either
        self._target.fail(e)
