"""Router throughput beside raw zenoh pub/sub throughput, measured in the same run.

Raw: one publisher puts N envelope-sized payloads (congestion control BLOCK) to one callback
subscriber in the same session; the rate is N over the time until the last one arrived.

Router: ``robots`` robots, each sending ``N / robots`` unicast messages per burst through a
:class:`~mdcpp_sim.bus.Bus`: radio put -> router subscriber -> decode, range filter, loss and
latency draws, latency queue -> SimPy delivery -> inbox put -> inbox subscriber -> settle ->
the receiving agent's SimPy event. The rate is N over the wall time of the simulation loop.
Every router message crosses zenoh twice (radio and inbox), raw messages once.

    python benchmarks/bench_router.py [--messages 50000] [--robots 8] [--latency uniform]
"""

from __future__ import annotations

import argparse
import threading
import time

import simpy
import zenoh

from mdcpp_sim.bus import Bus
from mdcpp_sim.envelope import encode
from mdcpp_sim.random_streams import RandomStreams
from mdcpp_sim.robot_api import Message
from mdcpp_sim.scenario import CommConfig
from mdcpp_sim.zenoh_session import open_session


def raw_rate(n: int, payload: bytes) -> float:
    """Messages per second through one zenoh put -> callback hop."""
    session = open_session()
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
        pub = session.declare_publisher("bench/raw/1/2", congestion_control=zenoh.CongestionControl.BLOCK)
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


def router_rate(n: int, robots: int, latency: str, bursts: int) -> tuple[float, dict]:
    """Messages per second through the whole bus (send to agent's receive event)."""
    env = simpy.Environment()
    lat = {
        "constant": {"model": "constant", "value": 0.05},
        "uniform": {"model": "uniform", "low": 0.01, "high": 0.1},
        "exponential": {"model": "exponential", "min": 0.01, "mean": 0.05},
    }[latency]
    comm = CommConfig.model_validate(
        {"range": 1000.0, "latency": lat, "loss": {"model": "bernoulli", "p": 0.0}}
    )
    ids = list(range(1, robots + 1))
    positions = {r: (float(r), 0.0) for r in ids}
    bus = Bus(env, comm, RandomStreams(7), "bench", positions.__getitem__, ids,
              settle_timeout=60)
    per_robot = n // (robots * bursts)
    received = [0]

    def sender(r: int):
        radio = bus.radio(r)
        others = [o for o in ids if o != r]
        for _ in range(bursts):
            for k in range(per_robot):
                radio.send(others[k % len(others)], "bench", {"k": k, "pad": "x" * 16})
            yield env.timeout(1.0)

    def receiver(r: int):
        radio = bus.radio(r)
        while True:
            yield radio.receive()
            received[0] += 1

    for r in ids:
        env.process(sender(r))
        env.process(receiver(r))
    try:
        t0 = time.perf_counter()
        while True:
            if env.peek() > env.now:
                bus.settle()
            if env.peek() == float("inf"):
                break
            env.step()
        dt = time.perf_counter() - t0
        total = per_robot * robots * bursts
        if received[0] != total:
            raise RuntimeError(f"router: {received[0]} of {total} received")
        return total / dt, bus.stats()
    finally:
        bus.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=50_000)
    ap.add_argument("--robots", type=int, default=8)
    ap.add_argument("--bursts", type=int, default=10)
    ap.add_argument("--latency", choices=["constant", "uniform", "exponential"], default="uniform")
    args = ap.parse_args()
    payload = encode(Message(3, 5, 12345, 12.5, "bench", {"k": 7, "pad": "x" * 16}))
    raw_rate(2000, payload)  # warm-up
    raw = raw_rate(args.messages, payload)
    router, stats = router_rate(args.messages, args.robots, args.latency, args.bursts)
    print(f"payload               {len(payload)} bytes, {args.messages} messages")
    print(f"raw zenoh pub/sub     {raw:12,.0f} msg/s  (one hop)")
    print(f"router ({args.latency:>11}) {router:12,.0f} msg/s  "
          f"(two hops, {args.robots} robots, {args.bursts} bursts)")
    print(f"ratio router / raw    {router / raw:12.1%}")
    print(f"delivered {stats['delivered']}, dropped {stats['dropped']}")


if __name__ == "__main__":
    main()
