"""The errors mdcpp raises on purpose, and what each means for the user.

One small hierarchy; :func:`mdcpp_sim.cli.main` maps each class to an exit status in one place
(``docs/architecture.md``, "Errors"):

- :class:`InputError` (exit 2): the command's input is wrong as written: a scenario or study
  file, an override, a command-line argument, an output folder, a zenoh configuration, a dask
  scheduler address. The same command fails the same way anywhere; the message names the file
  and the field, or the setting. :class:`ScenarioError` is the kind raised for scenario and
  study files and ``--set`` overrides.
- :class:`SetupError` (exit 1): the input is valid but the run could not start: a zenoh session
  could not be opened with a valid configuration (a port in use, no such interface), the agents
  did not join or failed to start, the dask scheduler cannot be reached. Nothing is written.
- :class:`RunError` (exit 1): a run that started and then failed (an agent crashed, the bus
  broke its contract). ``mdcpp run`` writes ``error.txt`` with :attr:`RunError.details`.
  :class:`WriteError` is the kind raised when a record cannot be written (a full disk, a file
  over the size limit, an I/O error, a permission lost midway): the records already written
  are whole, the one being written is not left half-written.

Every message is meant for the user, without a traceback.
"""

from __future__ import annotations

import errno
from collections.abc import Sequence
from dataclasses import dataclass


class MdcppError(Exception):
    """Base of the errors mdcpp raises on purpose; the message is meant for the user."""


class InputError(MdcppError):
    """Input the user can fix (exit 2); the message names the file and field, or the setting."""


@dataclass(frozen=True)
class Problem:
    """One problem of a validated input: where it came from (a file, or a ``--set``), the
    field path as a user writes it, and what is wrong there."""

    source: str
    path: str
    what: str

    def __str__(self) -> str:
        return f"{self.source}: {self.path}: {self.what}"


class ScenarioError(InputError):
    """A scenario or study file, or an override of one, that cannot be used.

    Raised by validation, it carries its :class:`Problem`\\ s (its message is one line each),
    so that a loader can name the ``--set`` a problem came from instead of the file
    (:func:`mdcpp_sim.scenario.overrides.blame_overrides`)."""

    def __init__(self, message: str, problems: Sequence[Problem] = ()) -> None:
        super().__init__(message)
        self.problems = tuple(problems)

    @classmethod
    def of(cls, problems: Sequence[Problem]) -> ScenarioError:
        """The error of ``problems``, one line each."""
        return cls("\n".join(map(str, problems)), problems)


class SetupError(MdcppError):
    """Valid input, but the run could not start (exit 1); nothing is written."""


class TeamError(SetupError):
    """The agents could not be assembled: missing, refused, or failed to start."""


class RunError(MdcppError):
    """A run that started and failed (exit 1); ``details`` go into ``error.txt``."""

    def __init__(self, message: str, details: str = "") -> None:
        super().__init__(message)
        self.details = details


class WriteError(RunError):
    """A record could not be written (``OSError``: ENOSPC, EFBIG, EIO, EACCES...): exit 1.

    The message names the file and the system's reason; the file being written was removed
    (its ``.part``), the records written before it are whole."""

    @classmethod
    def of(cls, path: object, e: OSError) -> WriteError:
        """The error of writing ``path`` that failed with ``e``."""
        name = errno.errorcode.get(e.errno or 0)
        reason = f"{e.strerror or e}" + (f" ({name})" if name else "")
        return cls(f"cannot write {path}: {reason}")


class BusError(RunError):
    """The bus cannot keep its contract (a message never arrived, a party broke the protocol)."""


class HostError(RunError):
    """An agent host cannot keep its side of the step protocol (a copy due now never arrived)."""


class ExecutorError(RunError):
    """A study's executor failed (a worker process died, the cluster went away)."""
