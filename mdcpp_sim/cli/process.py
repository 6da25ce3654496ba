"""The command line as a process: SIGTERM ends it as Ctrl-C does, and a reader of its output
that leaves early stops nothing."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from collections.abc import Iterator


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that it is cleaned up exactly like Ctrl-C."""


def interrupt_behind(e: BaseException) -> KeyboardInterrupt | None:
    """The Ctrl-C or SIGTERM that caused ``e``, if one did (through ``__cause__`` or
    ``__context__``)."""
    seen: set[int] = set()
    cause: BaseException | None = e
    while cause is not None and id(cause) not in seen:
        if isinstance(cause, KeyboardInterrupt):
            return cause
        seen.add(id(cause))
        cause = cause.__cause__ or cause.__context__
    return None


class _Stdout:
    """``sys.stdout`` while a command runs: once its reader has gone (``mdcpp run ... | head
    -1``), the rest of the command's output is dropped and the command goes on, so that its
    records are still written. Each write is flushed, so that a reader's going is noticed at
    the write it cuts off rather than at exit."""

    def __init__(self, stream: object) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            n = self._stream.write(text)
            self._stream.flush()
            return n
        except BrokenPipeError:
            self._drop()
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._drop()

    def _drop(self) -> None:
        """Point the stream at /dev/null, so that its last unwritten bytes do not fail again
        when the interpreter flushes it at exit."""
        with contextlib.suppress(OSError, ValueError):  # a stream without a descriptor
            fd = self._stream.fileno()
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, fd)
            os.close(devnull)

    def __getattr__(self, name: str) -> object:
        return getattr(self._stream, name)


@contextlib.contextmanager
def reader_may_leave() -> Iterator[None]:
    """Run a command with :class:`_Stdout` as ``sys.stdout``."""
    stream = sys.stdout
    sys.stdout = _Stdout(stream)
    try:
        yield
    finally:
        sys.stdout = stream


@contextlib.contextmanager
def sigterm_as_terminated(raised: list[Terminated]) -> Iterator[None]:
    """While a command runs, SIGTERM raises :class:`Terminated` in the main thread (and
    appends it to ``raised``), so that a run killed politely removes or keeps its files as
    Ctrl-C does; a repeat while cleaning up is ignored (the clean-up is bounded). Off the main
    thread (a library caller) nothing changes.
    """
    def on_term(signum: int, frame: object) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        raised.append(Terminated())
        raise raised[-1]

    try:
        previous = signal.signal(signal.SIGTERM, on_term)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)

