"""Whether the kernel at an endpoint speaks TLS: what tells a TLS/plain mismatch between an
agent and its kernel (``mdcpp agent``, docs/agents.md) from a kernel that is not there yet.

Zenoh itself only fails the link, and the agent would only see no answer. The probe opens a
TCP connection of its own to the endpoint's address, sends a TLS ClientHello (padded, so that a
plain zenoh peer has a whole frame to refuse at once) and reads the first bytes back: a TLS
server answers with a handshake or alert record, a plain zenoh peer with a zenoh frame. It
authenticates nothing and sends nothing of the run.
"""

from __future__ import annotations

import re
import socket
import ssl

PROBE_TIMEOUT_S = 2.0
_TLS_RECORDS = (0x15, 0x16)  # a TLS record's first byte: alert, handshake
_PADDING = bytes(2048)  # after the ClientHello: a plain zenoh peer reads a whole frame of it


def address(endpoint: str) -> tuple[str, str, int] | None:
    """``(protocol, host, port)`` of a ``tcp/`` or ``tls/`` endpoint (brackets of an IPv6
    host removed, ``?...``/``#...`` ignored), or None for any other endpoint."""
    m = re.fullmatch(r"(tcp|tls)/(\[[^\]]+\]|[^:/?#]+):(\d{1,5})([?#].*)?", endpoint)
    if m is None or int(m.group(3)) > 65535:
        return None
    return m.group(1), m.group(2).strip("[]"), int(m.group(3))


def _client_hello() -> bytes:
    """The first bytes of a TLS handshake, as this Python's ``ssl`` makes them."""
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    ctx.check_hostname = False
    ctx.verify_mode = ssl.CERT_NONE
    incoming, outgoing = ssl.MemoryBIO(), ssl.MemoryBIO()
    try:
        ctx.wrap_bio(incoming, outgoing).do_handshake()
    except ssl.SSLWantReadError:
        pass
    return outgoing.read()


def speaks_tls(host: str, port: int, timeout: float = PROBE_TIMEOUT_S) -> bool | None:
    """True if what listens at ``host:port`` answers a TLS ClientHello as TLS, False if it
    answers otherwise (a plain zenoh peer), None if nothing answers (nothing listens, the
    address does not resolve, no answer within ``timeout`` seconds). Never raises."""
    try:
        with socket.create_connection((host, port), timeout) as sock:
            sock.sendall(_client_hello() + _PADDING)
            first = sock.recv(2)
    except (OSError, ValueError, ssl.SSLError):
        return None
    if not first:
        return None
    return first[0] in _TLS_RECORDS and (len(first) < 2 or first[1] == 0x03)
