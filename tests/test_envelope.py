"""The envelope: round trips, and strict rejection of everything that is not one."""

from __future__ import annotations

import math
import random

import msgpack
import pytest

from mdcpp_sim.api.robot import Message
from mdcpp_sim.comm.envelope import SCHEMA_VERSION, EnvelopeError, decode, pack


def encode(msg: Message) -> bytes:
    """What a host's radio publishes for ``msg``."""
    return pack(msg.src, msg.dst, msg.seq, msg.sent_at, msg.kind, msg.body)


def _raw(**changes):
    obj = {"v": 1, "src": 2, "dst": 3, "seq": 7, "sent_at": 1.25, "kind": "req", "body": [1, 2]}
    obj.update(changes)
    return obj


def test_round_trip_unicast_and_broadcast():
    for msg in (
        Message(2, 3, 7, 1.25, "request", {"cells": [[1, 2], [3, 4]], "round": 2}),
        Message(1, None, 0, 0.0, "hello", None),
        Message(4, 1, 2**40, 1e6, "x", {"nested": {"a": [1.5, "s", b"raw", True, None]}}),
    ):
        assert decode(encode(msg)) == msg


def test_body_comes_back_as_plain_msgpack_values():
    got = decode(encode(Message(1, 2, 0, 0.5, "k", {"t": (1, 2), 5: "int key"})))
    assert got.body == {"t": [1, 2], 5: "int key"}


def test_wire_format_is_a_map_with_the_schema_keys():
    obj = msgpack.unpackb(pack(1, None, 3, 2.0, "k", [1]))
    assert obj == {"v": SCHEMA_VERSION, "src": 1, "dst": None, "seq": 3, "sent_at": 2.0,
                   "kind": "k", "body": [1]}


def test_integer_sent_at_from_another_encoder_is_accepted_as_float():
    msg = decode(msgpack.packb(_raw(sent_at=3)))
    assert msg.sent_at == 3.0 and type(msg.sent_at) is float


def test_random_bytes_are_rejected():
    rng = random.Random(5)
    for _ in range(2000):
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 64)))
        with pytest.raises(EnvelopeError):
            decode(data)


def test_truncated_and_padded_envelopes_are_rejected():
    good = encode(Message(1, 2, 3, 4.0, "k", {"a": 1}))
    for cut in range(len(good)):
        with pytest.raises(EnvelopeError):
            decode(good[:cut])
    with pytest.raises(EnvelopeError):
        decode(good + b"\x00")


@pytest.mark.parametrize(
    "changes",
    [
        {"v": 2},
        {"v": True},
        {"v": "1"},
        {"src": -1},
        {"src": True},
        {"src": 1.0},
        {"src": "1"},
        {"dst": -3},
        {"dst": False},
        {"dst": [1]},
        {"seq": -1},
        {"seq": 1.5},
        {"seq": None},
        {"sent_at": -0.5},
        {"sent_at": math.nan},
        {"sent_at": math.inf},
        {"sent_at": "0"},
        {"sent_at": None},
        {"kind": ""},
        {"kind": 3},
        {"kind": b"bytes"},
        {"kind": "k" * 257},
    ],
)
def test_wrong_field_types_and_values_are_rejected(changes):
    with pytest.raises(EnvelopeError):
        decode(msgpack.packb(_raw(**changes), use_bin_type=True))


def test_wrong_key_sets_are_rejected():
    missing = _raw()
    del missing["body"]
    for obj in (missing, _raw(extra=1), {**_raw(), 1: 2}):
        with pytest.raises(EnvelopeError, match="keys"):
            decode(msgpack.packb(obj))


def test_other_msgpack_documents_are_rejected():
    for obj in ([1, 2, 3, 4, 5, 6, 7], "envelope", 17, None, list(_raw().values())):
        with pytest.raises(EnvelopeError):
            decode(msgpack.packb(obj))


def test_extension_types_and_bad_utf8_are_rejected():
    with pytest.raises(EnvelopeError):
        decode(msgpack.packb(_raw(body=msgpack.ExtType(5, b"xyz"))))
    bad_utf8 = msgpack.packb(_raw(kind="K")).replace(b"\xa1K", b"\xa1\xff")
    with pytest.raises(EnvelopeError):
        decode(bad_utf8)


def test_pack_refuses_what_decode_would_refuse():
    with pytest.raises(EnvelopeError, match="body"):
        encode(Message(1, 2, 0, 0.0, "k", object()))
    with pytest.raises(EnvelopeError, match="kind"):
        encode(Message(1, 2, 0, 0.0, "", None))
    with pytest.raises(EnvelopeError, match="sent_at"):
        encode(Message(1, 2, 0, -1.0, "k", None))
    with pytest.raises(EnvelopeError, match="seq"):
        encode(Message(1, 2, -1, 0.0, "k", None))
    with pytest.raises(EnvelopeError, match="dst"):
        encode(Message(1, True, 0, 0.0, "k", None))  # type: ignore[arg-type]
