"""Opening the run's zenoh session, and the key expressions of the bus.

Every key of a run lives under ``mdcpp/<run>/`` so that two runs on one machine or one LAN never
cross-talk (see ``docs/bus.md``)::

    mdcpp/<run>/radio/<src>/<dst>      what robot <src> sends to robot <dst>
    mdcpp/<run>/radio/<src>/all        what robot <src> broadcasts
    mdcpp/<run>/robot/<id>/inbox       what the router delivers to robot <id>
    mdcpp/<run>/kernel/...             the kernel's own plane, never range-filtered:
        kernel/party/<id>/report       a remote party's accounting report (bus.py)
        kernel/stop                    the kernel is closing; remote parties may leave
        kernel/host/<id>/up|down       the stepping protocol of agent hosts (remote_team.py)
        kernel/alive/<id>              an agent process's liveliness token

The embedded default (:class:`~mdcpp_sim.scenario.ZenohConfig` defaults) is a zenoh peer that
listens on ``tcp/127.0.0.1:0`` (loopback, a free port), with multicast and gossip scouting off,
so a run never talks to anything but its own processes.
"""

from __future__ import annotations

import json
import re
import time
import uuid
from typing import Any

import zenoh

from mdcpp_sim.scenario import ZenohConfig

ROOT = "mdcpp"
_RUN_ID = re.compile(r"^[A-Za-z0-9_.\-]{1,64}$")


class ZenohSetupError(RuntimeError):
    """The zenoh session could not be configured or opened."""


def new_run_id() -> str:
    """A fresh run id (random; it names keys only and never affects results)."""
    return uuid.uuid4().hex[:16]


def make_config(cfg: ZenohConfig) -> zenoh.Config:
    """The zenoh ``Config`` for ``cfg``: its JSON5 file first, then the scenario's keys.

    Gossip scouting follows ``multicast_scouting`` (both off by default). The admin space is
    enabled read-only so that :func:`listen_endpoints` can tell which port a ``:0`` endpoint got.
    """
    try:
        conf = zenoh.Config.from_file(cfg.config_file) if cfg.config_file else zenoh.Config()
    except Exception as e:
        raise ZenohSetupError(f"comm.zenoh.config_file {cfg.config_file!r}: {e}") from None

    def put(key: str, value: Any) -> None:
        try:
            conf.insert_json5(key, json.dumps(value))
        except Exception as e:
            raise ZenohSetupError(f"zenoh config {key} = {value!r}: {e}") from None

    put("mode", cfg.mode)
    if cfg.mode == "peer":
        put("listen/endpoints", list(cfg.listen))
    put("connect/endpoints", list(cfg.connect))
    put("scouting/multicast/enabled", bool(cfg.multicast_scouting))
    put("scouting/gossip/enabled", bool(cfg.multicast_scouting))
    if cfg.lease_ms is not None:
        put("transport/link/tx/lease", cfg.lease_ms)
    put("adminspace/enabled", True)
    put("adminspace/permissions/read", True)
    put("adminspace/permissions/write", False)
    return conf


def open_session(cfg: ZenohConfig | None = None) -> zenoh.Session:
    """Open a zenoh session for ``cfg`` (the embedded loopback default if None).

    The caller owns the session and must ``close()`` it (a session left open at interpreter exit
    with callback subscribers hangs the exit).
    """
    conf = make_config(cfg if cfg is not None else ZenohConfig())
    try:
        return zenoh.open(conf)
    except Exception as e:
        raise ZenohSetupError(f"cannot open zenoh session: {e}") from None


def listen_endpoints(session: zenoh.Session, timeout: float = 5.0) -> list[str]:
    """The endpoints the session actually listens on (e.g. ``tcp/127.0.0.1:40233``).

    Read from the session's own admin space, so a ``:0`` port is resolved to the real one;
    another process connects to one of these.
    """
    zid = str(session.zid())
    deadline = time.monotonic() + timeout
    while True:
        for key in (f"@/{zid}/peer", f"@/{zid}/router", f"@/{zid}/client"):
            for reply in session.get(key, timeout=min(timeout, 2.0)):
                if reply.ok is None:
                    continue
                try:
                    info = json.loads(reply.ok.payload.to_string())
                except (ValueError, UnicodeDecodeError):
                    continue
                locators = info.get("locators") if isinstance(info, dict) else None
                if locators:
                    return [str(loc) for loc in locators]
        if time.monotonic() > deadline:
            raise ZenohSetupError("the zenoh session reports no listen endpoint")
        time.sleep(0.01)


class KeySpace:
    """The key expressions of one run (see the module docstring)."""

    def __init__(self, run_id: str) -> None:
        if not _RUN_ID.match(run_id):
            raise ValueError(
                f"run id {run_id!r} must be 1-64 characters of letters, digits, '_', '-', '.'"
            )
        self.run_id = run_id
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

    @property
    def inbox_wildcard(self) -> str:
        return f"{self.prefix}/robot/*/inbox"

    # the kernel plane
    def kernel(self, *parts: str | int) -> str:
        """A key on the kernel plane, ``mdcpp/<run>/kernel/<parts...>`` (never range-filtered)."""
        if not parts:
            raise ValueError("a kernel key needs at least one part")
        return self.kernel_prefix + "/".join(str(p) for p in parts)

    def report(self, robot_id: int) -> str:
        """Where the remote party of robot ``robot_id`` sends its accounting reports."""
        return self.kernel("party", robot_id, "report")

    @property
    def report_wildcard(self) -> str:
        return self.kernel("party", "*", "report")

    @property
    def stop(self) -> str:
        return self.kernel("stop")

    # parsing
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

    def parse_robot(self, key: str, leaf: str) -> int:
        """The id in ``mdcpp/<run>/robot/<id>/<leaf>``; raises ``ValueError`` otherwise."""
        if not key.startswith(self.robot_prefix):
            raise ValueError(f"not a robot key of run {self.run_id}: {key!r}")
        parts = key[len(self.robot_prefix):].split("/")
        if len(parts) != 2 or parts[1] != leaf:
            raise ValueError(f"expected .../robot/<id>/{leaf}: {key!r}")
        return _parse_id(parts[0])

    def parse_report(self, key: str) -> int:
        """The id in a report key; raises ``ValueError`` otherwise."""
        prefix = self.kernel_prefix + "party/"
        if not key.startswith(prefix) or not key.endswith("/report"):
            raise ValueError(f"not a report key of run {self.run_id}: {key!r}")
        return _parse_id(key[len(prefix):-len("/report")])


def _parse_id(text: str) -> int:
    leading_zero = text.startswith("0") and text != "0"
    if not (text.isascii() and text.isdigit()) or len(text) > 18 or leading_zero:
        raise ValueError(f"not a robot id: {text!r}")
    return int(text)
