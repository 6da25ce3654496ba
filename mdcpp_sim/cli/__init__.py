"""The ``mdcpp`` command line: ``mdcpp run``, ``validate``, ``study``, ``report``, ``mcap``,
``algorithms``, ``agent`` and ``certs``: argument parsing (:mod:`.arguments`), the call that
carries each out (:mod:`.commands`: the run API, the study API and the rest), and the exit
mapping (:func:`main`).

Exit status, decided in one place (:func:`main`, from the classes of :mod:`mdcpp_sim.errors`):
0 on success; 2 on input the user can fix (:class:`InputError`: the message names the file and
the field, or the setting); 1 when the run could not start (:class:`SetupError`: nothing is
written), when it started and failed (:class:`RunError`: ``error.txt`` has the details), or when
it did not cover every cell (its records are written), or when a record could not be written
(:class:`WriteError`: a full disk; the records left are whole); 130 when interrupted (Ctrl-C), 143
when terminated (SIGTERM), after the same clean-up. Never a traceback for any of these.
"""

from __future__ import annotations

import gc
import sys

from mdcpp_sim.cli.arguments import EXIT_BAD_INPUT, build_parser
from mdcpp_sim.cli.commands import COMMANDS, EXIT_FAILED
from mdcpp_sim.cli.process import (
    Terminated,
    interrupt_behind,
    reader_may_leave,
    sigterm_as_terminated,
)
from mdcpp_sim.errors import InputError, RunError, SetupError, WriteError

EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143

EXIT_STATUS: tuple[tuple[type[BaseException], int, str], ...] = (
    (InputError, EXIT_BAD_INPUT, "error: "),
    (SetupError, EXIT_FAILED, "error: "),
    (WriteError, EXIT_FAILED, "error: "),
    (RunError, EXIT_FAILED, ""),
    (Terminated, EXIT_TERMINATED, "terminated"),
    (KeyboardInterrupt, EXIT_INTERRUPTED, "interrupted"),
)
"""Each error class, its exit status and the prefix of its one-line message."""


def main(argv: list[str] | None = None) -> int:
    """Run one command; every error class becomes its exit status and one message here."""
    freeze_imports()
    args = build_parser().parse_args(argv)
    prog = "mdcpp" if args.command != "agent" else "mdcpp agent"
    sigterm: list[Terminated] = []  # the SIGTERM raised, once one is
    try:
        with sigterm_as_terminated(sigterm), reader_may_leave():
            return COMMANDS[args.command](args)
    except (InputError, SetupError, RunError, KeyboardInterrupt) as e:
        return _exit_status(prog, e)
    except Exception as e:
        # Ctrl-C or SIGTERM that landed inside a library's call back into Python (pydantic
        # turns it into a PydanticSerializationError, chained to it or only naming it in its
        # text): the interrupt it is, not a traceback
        interrupt = interrupt_behind(e) or (sigterm[0] if sigterm else None)
        if interrupt is None:
            raise
        return _exit_status(prog, interrupt)


def freeze_imports() -> None:
    """Move every object alive now out of the cyclic garbage collector's reach (``gc.freeze``):
    called when the modules a command needs are imported, before it builds anything (and again
    by ``mdcpp run`` once the kernel and the agents are loaded).

    What is alive then is those modules, their classes and constants, which live until the
    process ends. A full collection walks every tracked object, and the interpreter runs
    several at exit: with the ~460 modules of a run that was about 40 ms of the paper's
    0.55 s run, besides every full collection during a run. Only the time changes: objects
    freed by their reference counts are freed as before, and the run's own objects (built
    after the freeze) are collected as before."""
    gc.freeze()


def _exit_status(prog: str, e: BaseException) -> int:
    """Print the one-line message of error ``e`` and give its exit status."""
    status, prefix = next((code, prefix) for cls, code, prefix in EXIT_STATUS
                          if isinstance(e, cls))
    message = "" if isinstance(e, KeyboardInterrupt) else str(e)
    print(f"{prog}: {prefix}{message}", file=sys.stderr)
    return status
