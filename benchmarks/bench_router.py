"""Router throughput beside raw zenoh pub/sub throughput, measured in the same run.

Raw: one publisher puts N envelope-sized payloads (congestion control BLOCK) to one subscriber in
the same session, either a Python callback (the usual pattern) or a zenoh FIFO channel drained by
the publishing thread; the rate is N over the time until the last one has been taken.

Router: ``robots`` robots send N unicast messages in ``bursts`` bursts through the production
path, the agent hosts' radios (:class:`~mdcpp_sim.deploy.agent_host.HostRadio`) on the kernel's
session and the :class:`~mdcpp_sim.comm.bus.Bus`: radio put -> the kernel's radio subscriber ->
decode, range filter, loss and latency draws, latency queue -> inbox put -> the host's inbox
subscriber -> handed over when due -> the receiving agent's event. The rate is N over the wall
time of the simulation loop. Every router message crosses zenoh twice (radio and inbox), a raw
message once.

    python benchmarks/bench_router.py [--messages 50000] [--robots 8] [--bursts 10] [--repeat 3]
"""

from __future__ import annotations

import argparse
import math
import threading
import time
from typing import Any

import simpy
import zenoh

from mdcpp_sim.api.random_streams import RandomStreams
from mdcpp_sim.comm import bus as bus_module
from mdcpp_sim.comm.bus import Bus
from mdcpp_sim.comm.envelope import pack
from mdcpp_sim.comm.zenoh_session import BLOCK, open_session
from mdcpp_sim.deploy import agent_host
from mdcpp_sim.deploy.agent_host import HostRadio
from mdcpp_sim.scenario import CommConfig, ZenohConfig

LATENCIES: dict[str, dict[str, Any]] = {
    "constant": {"model": "constant", "value": 0.05},
    "uniform": {"model": "uniform", "low": 0.01, "high": 0.1},
}


def raw_callback_rate(n: int, payload: bytes) -> float:
    """Messages per second through one put -> Python callback hop."""
    session = open_session(ZenohConfig())
    try:
        done = threading.Event()
        count = [0]
        lock = threading.Lock()

        def on_sample(sample: zenoh.Sample) -> None:
            data = sample.payload.to_bytes()  # as the bus does
            with lock:
                count[0] += 1
                if count[0] == n and data:
                    done.set()

        sub = session.declare_subscriber("bench/raw/**", on_sample)
        pub = session.declare_publisher("bench/raw/1/2", congestion_control=BLOCK)
        t0 = time.perf_counter()
        for _ in range(n):
            pub.put(payload)
        if not done.wait(60):
            raise RuntimeError(f"raw: only {count[0]} of {n} arrived")
        dt = time.perf_counter() - t0
        sub.undeclare()
        return n / dt
    finally:
        session.close()


def raw_channel_rate(n: int, payload: bytes, chunk: int = 1000) -> float:
    """Messages per second through one put -> FIFO channel hop (drained every ``chunk``)."""
    session = open_session(ZenohConfig())
    try:
        sub = session.declare_subscriber("bench/raw/**", zenoh.handlers.FifoChannel(1 << 20))
        pub = session.declare_publisher("bench/raw/1/2", congestion_control=BLOCK)
        got = 0
        t0 = time.perf_counter()
        for k in range(n):
            pub.put(payload)
            if k % chunk == chunk - 1 or k == n - 1:
                while got < k + 1:
                    sample = sub.try_recv()
                    if sample is not None and sample.payload.to_bytes():
                        got += 1
        dt = time.perf_counter() - t0
        sub.undeclare()
        return n / dt
    finally:
        session.close()


def router_rate(n: int, robots: int, bursts: int, latency: str) -> float:
    """Messages per second through the whole bus, from send to the receiver's event."""
    env = simpy.Environment()
    comm = CommConfig.model_validate(
        {"range": 1000.0, "latency": LATENCIES[latency], "loss": {"model": "bernoulli", "p": 0.0}}
    )
    ids = list(range(1, robots + 1))
    positions = {r: (float(r), 0.0) for r in ids}
    radios: dict[int, HostRadio] = {}

    def on_due(r: int, copies: list[tuple[int, int]]) -> None:
        radios[r].deliver_due([list(c) for c in copies])  # what AgentHost.step does

    bus_module.SETTLE_TIMEOUT_S = agent_host.WAIT_TIMEOUT_S = 60.0  # big bursts take a while
    bus = Bus(env, comm, RandomStreams(7), "bench", positions.__getitem__, ids, on_due)
    radios.update({r: HostRadio(env, bus.session, bus.keys, r, ids) for r in ids})
    per_burst = n // (robots * bursts)
    total = per_burst * robots * bursts
    received = [0]

    def sender(r: int):  # noqa: ANN202
        radio = radios[r]
        others = [o for o in ids if o != r]
        for _ in range(bursts):
            for k in range(per_burst):
                radio.send(others[k % len(others)], "bench", {"k": k, "pad": "x" * 16})
            yield env.timeout(1.0)

    def receiver(r: int):  # noqa: ANN202
        radio = radios[r]
        while True:
            yield radio.receive()
            received[0] += 1

    for r in ids:
        env.process(sender(r))
        env.process(receiver(r))
    try:
        t0 = time.perf_counter()
        while True:  # the kernel's loop: hosts report what they sent; settle before time moves
            for r, radio in radios.items():
                bus.expect_sent(r, radio.sent)
            if env.peek() > env.now:
                bus.settle()
            if env.peek() == math.inf:
                break
            env.step()
        dt = time.perf_counter() - t0
    finally:
        for radio in radios.values():
            radio.close()
        bus.close()
    if received[0] != total:
        raise RuntimeError(f"router: {received[0]} of {total} received")
    return total / dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=50_000)
    ap.add_argument("--robots", type=int, default=8)
    ap.add_argument("--bursts", type=int, default=10)
    ap.add_argument("--repeat", type=int, default=3, help="best of this many runs each")
    args = ap.parse_args()
    payload = pack(3, 5, 12345, 12.5, "bench", {"k": 7, "pad": "x" * 16})
    n = args.messages
    best = range(args.repeat)
    raw_callback_rate(2000, payload)  # warm-up
    raw = max(raw_callback_rate(n, payload) for _ in best)
    raw_ch = max(raw_channel_rate(n, payload) for _ in best)
    print(f"{n} messages of {len(payload)} bytes, best of {args.repeat}; router: "
          f"{args.robots} robots, {args.bursts} bursts, two zenoh hops per message")
    print(f"  raw zenoh pub/sub, callback subscriber   {raw:10,.0f} msg/s")
    print(f"  raw zenoh pub/sub, FIFO channel          {raw_ch:10,.0f} msg/s")
    for latency in LATENCIES:
        rate = max(router_rate(n, args.robots, args.bursts, latency) for _ in best)
        print(f"  router, {latency:8} latency                {rate:10,.0f} msg/s"
              f"   {rate / raw:6.1%} of raw callback, {rate / raw_ch:6.1%} of raw channel")


if __name__ == "__main__":
    main()
