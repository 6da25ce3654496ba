"""A trivial robot in its own OS process: it echoes what the router delivers to it.

Run by ``tests/test_bus_remote.py``::

    python tests/echo_agent.py --connect tcp/127.0.0.1:PORT --run RUN_ID --id 4

It opens its own zenoh session connected to the kernel's, and talks to the bus only through
:class:`mdcpp_sim.comm.bus.RemoteParty`. :func:`replies` is also used by the in-process echo, so
both behave alike. On exit it prints ``handled=<n> sent=<m>``."""

from __future__ import annotations

import argparse
from typing import Any

from mdcpp_sim.api.robot import Message
from mdcpp_sim.comm.bus import RemoteParty
from mdcpp_sim.comm.zenoh_session import open_session
from mdcpp_sim.scenario import ZenohConfig


def replies(me: int, msg: Message) -> list[tuple[int | None, str, Any]]:
    """What the echo robot sends when ``msg`` is delivered to it: ``(dst or None, kind, body)``."""
    if msg.kind == "ping":
        return [(msg.src, "echo", {"n": msg.body["n"], "by": me})]
    if msg.kind == "shout":  # a broadcast answered by a broadcast and a unicast
        return [(None, "echo-all", {"n": msg.body["n"]}), (msg.src, "ack", msg.body["n"])]
    return []


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", required=True)
    ap.add_argument("--run", required=True)
    ap.add_argument("--id", type=int, required=True)
    args = ap.parse_args()
    session = open_session(ZenohConfig(connect=[args.connect]))
    try:
        party = RemoteParty(session, args.run, args.id)
        party.connect()
        handled = 0
        try:
            for msg in party.deliveries():
                handled += 1
                for dst, kind, body in replies(args.id, msg):
                    if dst is None:
                        party.broadcast(kind, body)
                    else:
                        party.send(dst, kind, body)
        finally:
            party.close()
        print(f"handled={handled} sent={party.sent}", flush=True)
    finally:
        session.close()


if __name__ == "__main__":
    main()
