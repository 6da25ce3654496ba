"""Opening the run's zenoh session.

Errors: a configuration zenoh rejects is an :class:`~mdcpp_sim.errors.InputError` naming the
file or the setting; a valid configuration whose session cannot be opened (a port in use) is a
:class:`~mdcpp_sim.errors.SetupError`. :data:`BLOCK` is the congestion control every publisher
of a run uses (a run must never drop a message at the transport).

The embedded default (:class:`~mdcpp_sim.scenario.ZenohConfig` defaults) is a zenoh peer that
listens on ``tcp/127.0.0.1:0`` (loopback, a free port), with multicast and gossip scouting off,
so a run never talks to anything but its own processes. The keys a run uses are in
:mod:`mdcpp_sim.comm.keys`.

With ``tls`` (secure LAN mode, :mod:`mdcpp_sim.comm.security`) the session is zenoh's mutual
TLS with the :class:`~mdcpp_sim.comm.security.Role`'s certificate, every endpoint is ``tls/``
(the embedded default becomes ``tls/127.0.0.1:0``), and the kernel's session enforces its
access-control policy.
"""

from __future__ import annotations

import json
import re
import time
from typing import Any

import zenoh

from mdcpp_sim.comm.security import KERNEL, TLS_DEFAULT_LISTEN, Role, tls_settings
from mdcpp_sim.errors import InputError, SetupError
from mdcpp_sim.scenario import ZenohConfig

BLOCK = zenoh.CongestionControl.BLOCK

_SETTINGS = {"mode": "comm.zenoh.mode", "listen/endpoints": "comm.zenoh.listen (--listen)",
             "connect/endpoints": "comm.zenoh.connect (--connect)",
             "transport/link/tx/lease": "comm.zenoh.lease_ms",
             "transport/link/tls": "comm.zenoh.tls (--tls)",
             "access_control": "the kernel's access control (comm.zenoh.tls)"}
"""The scenario setting behind each zenoh key the scenario sets (for error messages)."""


def _zenoh_message(e: Exception) -> str:
    """Zenoh's error text without its Rust wrapping and source locations."""
    text = str(e)
    m = re.search(r'msg: "(.*?)", location', text, re.S)
    if m:
        text = m.group(1)
    text = re.sub(r"\s+at \S+\.rs:\d+\.?", "", text)
    return " ".join(text.split())


def make_config(cfg: ZenohConfig, role: Role | None = None) -> zenoh.Config:
    """The zenoh ``Config`` for ``cfg``: its JSON5 file first, then the scenario's keys.

    Gossip scouting follows ``multicast_scouting`` (both off by default); shared memory is
    off. The admin space is
    enabled read-only so that :func:`listen_endpoints` can tell which port a ``:0`` endpoint got.
    With ``cfg.tls``, ``role`` says whose certificate the session shows (default: the kernel's,
    without its access control: enough to check the settings).
    """
    try:
        conf = zenoh.Config.from_file(cfg.config_file) if cfg.config_file else zenoh.Config()
    except Exception as e:
        raise InputError(f"{cfg.config_file}: not a usable zenoh JSON5 config "
                         f"(--zenoh-config, comm.zenoh.config_file): {_zenoh_message(e)}") from None

    def put(key: str, value: Any) -> None:
        try:
            conf.insert_json5(key, json.dumps(value))
        except Exception as e:
            setting = _SETTINGS.get(key, f"zenoh key {key}")
            raise InputError(f"{setting} = {value!r}: {_zenoh_message(e)}") from None

    listen, connect = list(cfg.listen), list(cfg.connect)
    if cfg.tls is not None:
        listen, connect = _tls_endpoints(cfg)
    put("mode", cfg.mode)
    if cfg.mode == "peer":
        put("listen/endpoints", listen)
    put("connect/endpoints", connect)
    put("scouting/multicast/enabled", bool(cfg.multicast_scouting))
    put("scouting/gossip/enabled", bool(cfg.multicast_scouting))
    # our messages are small and never allocated in shared memory; with it on, every session
    # leaves a /dev/shm descriptor open in its process after it closes
    put("transport/shared_memory/enabled", False)
    if cfg.lease_ms is not None:
        put("transport/link/tx/lease", cfg.lease_ms)
    put("adminspace/enabled", True)
    put("adminspace/permissions/read", True)
    put("adminspace/permissions/write", False)
    if cfg.tls is not None:
        put("transport/link/tls", tls_settings(cfg.tls, role.name if role else KERNEL))
        if role is not None and role.access is not None:
            put("access_control", role.access)
    return conf


def _tls_endpoints(cfg: ZenohConfig) -> tuple[list[str], list[str]]:
    """Listen and connect endpoints of a TLS session: all ``tls/``, in peer mode (the kernel's
    access control sees each robot's own certificate only on a direct link)."""
    if cfg.mode != "peer":
        raise InputError("comm.zenoh.tls needs comm.zenoh.mode: peer (agents connect straight "
                         "to the kernel, whose access control checks each robot's certificate)")
    listen = list(cfg.listen) if "listen" in cfg.model_fields_set else [TLS_DEFAULT_LISTEN]
    for setting, endpoints in (("comm.zenoh.listen (--listen)", listen),
                               ("comm.zenoh.connect (--connect)", cfg.connect)):
        plain = [ep for ep in endpoints if not ep.startswith("tls/")]
        if plain:
            raise InputError(f"{setting} = {plain[0]!r}: with --tls (comm.zenoh.tls) every "
                             f"endpoint must be tls/HOST:PORT")
    return listen, list(cfg.connect)


def open_session(cfg: ZenohConfig, role: Role | None = None) -> zenoh.Session:
    """Open a zenoh session for ``cfg`` (``ZenohConfig()`` is the embedded loopback default) as
    ``role`` (the kernel of a run, or a robot's agent; it matters only with ``cfg.tls``, see
    :func:`make_config`).

    The caller owns the session and must close it, best with ``with open_session(cfg) as s:``
    (a session left open at interpreter exit with callback subscribers hangs the exit).
    """
    conf = make_config(cfg, role)
    try:
        return zenoh.open(conf)
    except Exception as e:
        where = f"listening on {', '.join(cfg.listen)}" if cfg.mode == "peer" and cfg.listen \
            else f"in {cfg.mode} mode"
        raise SetupError(f"cannot open a zenoh session {where} (comm.zenoh): "
                         f"{_zenoh_message(e)}") from None


def close_session(session: zenoh.Session) -> None:
    """Close ``session``. Zenoh's close waits for its links to wind down and raises when that
    times out (a peer that froze is still linked); the session is closed all the same as far as
    this process is concerned, so that is not an error."""
    try:
        session.close()
    except zenoh.ZError:
        pass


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
            raise SetupError("the zenoh session reports no listen endpoint")
        time.sleep(0.01)
