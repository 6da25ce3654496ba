"""Secure LAN mode: who a session is, its TLS files, and the kernel's access-control policy.

With ``comm.zenoh.tls`` (``--tls DIR``, a folder made by ``mdcpp certs``, see
:mod:`mdcpp_sim.comm.certs`) every link of the run is zenoh's TLS with mutual authentication:
each side proves it holds a certificate of the run's CA (``DIR/ca.pem``), the kernel with
``kernel.pem``/``kernel.key``, robot K's agent with ``robot-K.pem``/``robot-K.key``. The kernel's
session also enforces zenoh access control, default deny, with one subject per robot named by
its certificate's common name (docs/bus.md, "Security"). Robot K's certificate may only

- put on its own radio keys (``radio/K/**``) and its own ``kernel/host/K/up``;
- declare its own liveliness token ``kernel/alive/K/<tag>``;
- subscribe to, and be sent, its own ``robot/K/inbox`` and ``kernel/host/K/down``;
- watch the kernel's liveliness token ``kernel/present`` (agents leave when it goes);

and it is told of the kernel's subscriptions (``radio/**``, ``kernel/host/*/up``, the liveliness
of ``kernel/alive/*``) so that its puts are routed at all. Nothing else from a robot is
accepted (no queries, no other keys) and nothing else is sent to it; a certificate with another
common name (or none, or of another CA) gets nothing. Only the kernel publishes steps and
deliveries: no robot may put on a ``down`` or ``inbox`` key. Zenoh fixes the policy when the
session opens, so it names the run and its team.

Agents dial out and listen nowhere and scouting is off, so robots never learn each other's
addresses; the kernel (a zenoh peer) does not route between peers, and a robot that connects in
client mode to be routed to gets only its own keys from the egress rules. Only the kernel's
certificate may serve TLS (:mod:`mdcpp_sim.comm.certs`), so no robot can pose as the kernel.
"""

from __future__ import annotations

import ipaddress
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mdcpp_sim.comm.keys import KeySpace
from mdcpp_sim.errors import InputError

CA_FILE = "ca.pem"
KERNEL = "kernel"  # the common name of the kernel's certificate
TLS_DEFAULT_LISTEN = "tls/127.0.0.1:0"  # the kernel's endpoint with --tls and no --listen


def robot_identity(robot_id: int) -> str:
    """The common name of robot ``robot_id``'s certificate."""
    return f"robot-{robot_id}"


def identity_files(directory: Path, name: str) -> tuple[Path, Path]:
    """``(certificate, private key)`` of identity ``name`` in a certificate folder."""
    return directory / f"{name}.pem", directory / f"{name}.key"


@dataclass(frozen=True)
class Role:
    """Who a session is: its certificate's common name and, for the kernel, the access-control
    policy it enforces (used only when the session's configuration has ``tls``)."""

    name: str
    access: dict[str, Any] | None = None

    @classmethod
    def kernel(cls, run_id: str, robot_ids: Sequence[int]) -> Role:
        """The kernel of run ``run_id`` with team ``robot_ids``."""
        return cls(KERNEL, kernel_access(KeySpace(run_id), robot_ids))

    @classmethod
    def robot(cls, robot_id: int) -> Role:
        """Robot ``robot_id``'s agent (it dials the kernel; the kernel's policy binds it)."""
        return cls(robot_identity(robot_id))


def tls_settings(directory: str, name: str) -> dict[str, Any]:
    """The zenoh ``transport/link/tls`` value for identity ``name`` from certificate folder
    ``directory``: mutual TLS, the peer's name checked against its certificate. Raises
    :class:`InputError` naming the missing or unreadable file."""
    folder = Path(directory)
    ca = folder / CA_FILE
    cert, key = identity_files(folder, name)
    for path in (ca, cert, key):
        if not path.is_file() or not os.access(path, os.R_OK):
            raise InputError(
                f"--tls {directory} (comm.zenoh.tls): {path.name} "
                f"{'is not readable' if path.is_file() else 'is missing'}; this folder must "
                f"hold {CA_FILE}, {cert.name} and {key.name} (made by mdcpp certs)")
    return {"root_ca_certificate": str(ca),
            "listen_certificate": str(cert), "listen_private_key": str(key),
            "connect_certificate": str(cert), "connect_private_key": str(key),
            "enable_mtls": True}


def kernel_access(keys: KeySpace, robot_ids: Sequence[int]) -> dict[str, Any]:
    """The kernel session's zenoh ``access_control`` value (see the module docstring)."""
    p = keys.prefix
    rules: list[dict[str, Any]] = []
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []

    def rule(rule_id: str, messages: list[str], flow: str, key_exprs: list[str]) -> str:
        rules.append({"id": rule_id, "messages": messages, "flows": [flow], "permission": "allow",
                      "key_exprs": key_exprs})
        return rule_id

    # what every robot is told the kernel listens to (else its puts are never routed)
    shared = [
        rule("kernel-subscriptions", ["declare_subscriber"], "egress",
             [keys.radio_wildcard, keys.host_up("*")]),
        rule("kernel-liveliness", ["declare_liveliness_subscriber", "liveliness_query"],
             "egress", [keys.alive("*")]),
        rule("kernel-presence", ["liveliness_token"], "egress", [keys.kernel_present]),
    ]
    for r in sorted(robot_ids):
        own = [
            rule(f"robot-{r}-puts", ["put"], "ingress", [f"{p}/radio/{r}/**", keys.host_up(r)]),
            rule(f"robot-{r}-token", ["liveliness_token"], "ingress", [keys.alive(r)]),
            rule(f"robot-{r}-subscriptions", ["declare_subscriber"], "ingress",
                 [keys.inbox(r), keys.host_down(r)]),
            rule(f"robot-{r}-watches", ["declare_liveliness_subscriber", "liveliness_query"],
                 "ingress", [keys.kernel_present]),
            rule(f"robot-{r}-receives", ["put"], "egress", [keys.inbox(r), keys.host_down(r)]),
        ]
        subjects.append({"id": f"robot-{r}", "cert_common_names": [robot_identity(r)]})
        policies.append({"id": f"robot-{r}", "rules": shared + own, "subjects": [f"robot-{r}"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}


def exposed_endpoints(endpoints: Sequence[str]) -> list[str]:
    """The endpoints among ``endpoints`` that are not loopback-only (what ``mdcpp run`` warns
    about when it listens without TLS); an endpoint it cannot read counts as exposed."""
    exposed = []
    for ep in endpoints:
        address = ep.split("/", 1)[1] if "/" in ep else ep
        address = address.split("#", 1)[0]
        host = address.rsplit(":", 1)[0].strip("[]")
        if host == "localhost":
            continue
        try:
            if ipaddress.ip_address(host).is_loopback:
                continue
        except ValueError:
            pass
        exposed.append(ep)
    return exposed
