"""The wire format of a robot-to-robot message: a msgpack map, validated strictly on decode.

Every publication on a robot key (``mdcpp/<run>/radio/...`` and ``mdcpp/<run>/robot/<id>/inbox``,
see ``docs/bus.md``) carries exactly one envelope::

    {"v": 1, "src": 3, "dst": 1 | nil, "seq": 17, "sent_at": 12.5, "kind": "request", "body": ...}

``v`` is the schema version, ``dst`` is nil for a broadcast, ``seq`` counts the sender's messages
from 0, ``sent_at`` is the *simulated* send time (zenoh's own timestamps are wall-clock and are not
used), ``kind`` names the message type (stats are broken down by it) and ``body`` is any msgpack
value. Anything else on a robot key is *malformed*: :func:`decode` raises
:class:`EnvelopeError`, which the bus counts and drops, so a stray publisher can never crash a run.

A decoded envelope is a :class:`mdcpp_sim.api.robot.Message`, the same object agents receive.
Bodies travel as msgpack: tuples come back as lists, maps may have str or int keys, and values
must be plain Python (no numpy scalars, no msgpack extension types).
"""

from __future__ import annotations

import math
from typing import Any

import msgpack

from mdcpp_sim.api.robot import Message

SCHEMA_VERSION = 1
KEYS = frozenset({"v", "src", "dst", "seq", "sent_at", "kind", "body"})
_INT64_MAX = 2**63 - 1
_MAX_KIND_LEN = 256


class EnvelopeError(ValueError):
    """Bytes that are not a valid envelope (undecodable, wrong schema, wrong types or values)."""


def pack(src: int, dst: int | None, seq: int, sent_at: float, kind: str, body: Any) -> bytes:
    """The envelope bytes for these fields; raises :class:`EnvelopeError` if they are invalid.

    Validation happens here too, so that a sender learns about a bad message at once instead of
    the receiver silently counting it as malformed.
    """
    sent_at = float(sent_at)
    if not _fields_ok(src, dst, seq, sent_at, kind):
        _check_fields(src, dst, seq, sent_at, kind)
    try:
        return msgpack.packb(
            {
                "v": SCHEMA_VERSION,
                "src": src,
                "dst": dst,
                "seq": seq,
                "sent_at": sent_at,
                "kind": kind,
                "body": body,
            },
            use_bin_type=True,
        )
    except (TypeError, ValueError, OverflowError) as e:
        raise EnvelopeError(f"message body cannot be encoded as msgpack: {e}") from None


def _no_ext(code: int, data: bytes) -> Any:
    raise EnvelopeError(f"msgpack extension type {code} is not allowed in an envelope")


def decode(data: bytes) -> Message:
    """Parse and validate envelope bytes; raises :class:`EnvelopeError` on any deviation.

    Strict means: exactly one msgpack map (no trailing bytes) with exactly the schema's keys,
    ``v == 1``, integer ``src`` >= 0, ``dst`` an integer >= 0 or nil, integer ``seq`` >= 0 (booleans
    are not integers here), finite ``sent_at`` >= 0, non-empty ``kind`` string.
    """
    try:
        obj = msgpack.unpackb(data, raw=False, strict_map_key=False, ext_hook=_no_ext)
    except EnvelopeError:
        raise
    except Exception as e:  # msgpack raises many types: ExtraData, FormatError, Unicode...
        raise EnvelopeError(f"not a msgpack document: {type(e).__name__}: {e}") from None
    if type(obj) is not dict:
        raise EnvelopeError(f"envelope must be a map, got {type(obj).__name__}")
    if obj.keys() != KEYS:
        keys = sorted(map(str, obj.keys()))
        raise EnvelopeError(f"envelope keys must be {sorted(KEYS)}, got {keys}")
    v = obj["v"]
    if type(v) is not int or v != SCHEMA_VERSION:
        raise EnvelopeError(f"unsupported envelope schema version {v!r}")
    src, dst, seq, sent_at, kind = obj["src"], obj["dst"], obj["seq"], obj["sent_at"], obj["kind"]
    if type(sent_at) is int:
        sent_at = float(sent_at)
    if not _fields_ok(src, dst, seq, sent_at, kind):
        _check_fields(src, dst, seq, sent_at, kind)
    msg = _new(Message)  # what Message(...) makes, without a frozen dataclass's six setattrs
    msg.__dict__.update(src=src, dst=dst, seq=seq, sent_at=sent_at, kind=kind, body=obj["body"])
    return msg


_new = object.__new__


def _fields_ok(src: Any, dst: Any, seq: Any, sent_at: Any, kind: Any) -> bool:
    """The fast path of :func:`_check_fields`: True iff all fields are valid."""
    return (
        type(src) is int
        and 0 <= src <= _INT64_MAX
        and (dst is None or (type(dst) is int and 0 <= dst <= _INT64_MAX))
        and type(seq) is int
        and 0 <= seq <= _INT64_MAX
        and type(sent_at) is float
        and 0.0 <= sent_at < math.inf
        and type(kind) is str
        and 0 < len(kind) <= _MAX_KIND_LEN
    )


def _is_id(x: Any) -> bool:
    return type(x) is int and 0 <= x <= _INT64_MAX


def _check_fields(src: Any, dst: Any, seq: Any, sent_at: Any, kind: Any) -> None:
    """Raise :class:`EnvelopeError` naming the first invalid field."""
    if not _is_id(src):
        raise EnvelopeError(f"'src' must be an integer >= 0, got {src!r}")
    if dst is not None and not _is_id(dst):
        raise EnvelopeError(f"'dst' must be an integer >= 0 or nil, got {dst!r}")
    if not _is_id(seq):
        raise EnvelopeError(f"'seq' must be an integer >= 0, got {seq!r}")
    if type(sent_at) is not float or not math.isfinite(sent_at) or sent_at < 0:
        raise EnvelopeError(f"'sent_at' must be a finite number >= 0, got {sent_at!r}")
    if type(kind) is not str or not kind or len(kind) > _MAX_KIND_LEN:
        raise EnvelopeError(f"'kind' must be a non-empty string of <= {_MAX_KIND_LEN} chars")
    raise EnvelopeError("invalid envelope field")  # pragma: no cover (fast path disagreed)
