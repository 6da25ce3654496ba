"""The key expressions of a run.

Every key of a run lives under ``mdcpp/<run>/`` so that two runs on one machine or one LAN never
cross-talk (see ``docs/bus.md``)::

    mdcpp/<run>/radio/<src>/<dst>      what robot <src> sends to robot <dst>
    mdcpp/<run>/radio/<src>/all        what robot <src> broadcasts
    mdcpp/<run>/robot/<id>/inbox       the copies the router delivers to robot <id>
    mdcpp/<run>/kernel/...             the kernel's own plane, never range-filtered:
        kernel/host/<id>/up|down       agent processes' step protocol (deploy/remote_team.py)
        kernel/alive/<id>/<tag>        an agent process's liveliness token (tag: its join's)
        kernel/present                 the kernel's liveliness token, watched by agent processes
"""

from __future__ import annotations

import re
import secrets

ROOT = "mdcpp"
_RUN_ID = re.compile(r"[A-Za-z0-9_.\-]{1,64}")


def new_run_id() -> str:
    """A fresh run id (random; it names keys only and never affects results): 16 hex digits
    (``secrets``, not ``uuid``, whose import costs a run's start 3 ms)."""
    return secrets.token_hex(8)


def check_run_id(run_id: str) -> str:
    """``run_id`` if it can name a run's keys (1-64 letters, digits, ``_``, ``-``, ``.``: no
    ``/`` or wildcard), else ``ValueError``. The command line checks ``--run`` with it."""
    if not _RUN_ID.fullmatch(run_id):
        raise ValueError(
            f"run id {run_id!r} must be 1-64 characters of letters, digits, '_', '-', '.'"
        )
    return run_id


class KeySpace:
    """The key expressions of one run (see the module docstring)."""

    def __init__(self, run_id: str) -> None:
        self.run_id = check_run_id(run_id)
        self.prefix = f"{ROOT}/{run_id}"
        self.radio_prefix = f"{self.prefix}/radio/"
        self.robot_prefix = f"{self.prefix}/robot/"
        self.kernel_prefix = f"{self.prefix}/kernel/"

    # what robots send
    def radio(self, src: int, dst: int | None) -> str:
        """The key robot ``src`` publishes on to reach ``dst`` (``None``: broadcast)."""
        return f"{self.radio_prefix}{src}/{'all' if dst is None else dst}"

    @property
    def radio_wildcard(self) -> str:
        return f"{self.prefix}/radio/**"

    # what the router delivers
    def inbox(self, robot_id: int) -> str:
        """The key the router delivers robot ``robot_id``'s copies on."""
        return f"{self.robot_prefix}{robot_id}/inbox"

    # the kernel plane
    def kernel(self, *parts: str | int) -> str:
        """A key on the kernel plane, ``mdcpp/<run>/kernel/<parts...>`` (never range-filtered)."""
        if not parts:
            raise ValueError("a kernel key needs at least one part")
        return self.kernel_prefix + "/".join(str(p) for p in parts)

    # the kernel plane of agent processes (mdcpp_sim.deploy.remote_team, .agent_process)
    def host_up(self, robot_id: int | str) -> str:
        """Agent -> kernel messages of robot ``robot_id``'s agent (``"*"``: every robot)."""
        return self.kernel("host", robot_id, "up")

    def host_down(self, robot_id: int | str) -> str:
        """Kernel -> agent messages for robot ``robot_id``'s agent."""
        return self.kernel("host", robot_id, "down")

    def alive(self, robot_id: int | str, tag: str = "*") -> str:
        """The liveliness token of robot ``robot_id``'s agent process that joined with
        ``tag`` (``"*"``: any agent of that robot, or of every robot)."""
        return self.kernel("alive", robot_id, tag)

    @property
    def kernel_present(self) -> str:
        """The kernel's liveliness token: agent processes leave the run when it goes."""
        return self.kernel("present")

    # parsing
    def parse_host_up(self, key: str) -> int | None:
        """The robot id of a :meth:`host_up` key, or None if ``key`` is not one."""
        parts = self._kernel_parts(key)
        if len(parts) == 3 and parts[0] == "host" and parts[2] == "up":
            return _id_or_none(parts[1])
        return None

    def parse_alive(self, key: str) -> tuple[int, str] | None:
        """The robot id and tag of an :meth:`alive` key, or None if ``key`` is not one."""
        parts = self._kernel_parts(key)
        if len(parts) == 3 and parts[0] == "alive":
            robot_id = _id_or_none(parts[1])
            return None if robot_id is None else (robot_id, parts[2])
        return None

    def _kernel_parts(self, key: str) -> list[str]:
        if not key.startswith(self.kernel_prefix):
            return []
        return key[len(self.kernel_prefix):].split("/")

    def parse_radio(self, key: str) -> tuple[int, int | None]:
        """``(src, dst)`` of a radio key; raises ``ValueError`` if ``key`` is not one."""
        if not key.startswith(self.radio_prefix):
            raise ValueError(f"not a radio key of run {self.run_id}: {key!r}")
        parts = key[len(self.radio_prefix):].split("/")
        if len(parts) != 2:
            raise ValueError(f"radio key must be .../radio/<src>/<dst|all>: {key!r}")
        src = _parse_id(parts[0])
        dst = None if parts[1] == "all" else _parse_id(parts[1])
        return src, dst


def _id_or_none(text: str) -> int | None:
    try:
        return _parse_id(text)
    except ValueError:
        return None


def _parse_id(text: str) -> int:
    leading_zero = text.startswith("0") and text != "0"
    if not (text.isascii() and text.isdigit()) or len(text) > 18 or leading_zero:
        raise ValueError(f"not a robot id: {text!r}")
    return int(text)
