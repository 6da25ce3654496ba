"""``HostClock.any_of`` (``FirstOf``) against ``simpy.AnyOf``: the same steps, the same values."""

from __future__ import annotations

import random

import pytest
import simpy

from mdcpp_sim.deploy.agent_host import FirstOf


def _script(env: simpy.Environment, make_any, seed: int) -> list[tuple]:
    """Processes that wait on the first of random events (timeouts, events succeeded or failed
    by another process, events already processed, the same pending event waited on again and
    again) and log when they resume, what the value holds and how many callbacks the shared
    events hold then (a waiter's callback leaves the events it did not fire on)."""
    rng = random.Random(seed)
    log: list[tuple] = []
    shared = [env.event() for _ in range(3)]

    def trigger():
        for ev in shared:
            yield env.timeout(rng.choice([0, 0.5, 1, 2]))
            if rng.random() < 0.2:
                ev.fail(ValueError("boom"))
                ev.defused = True  # one nobody waits on must not end the run
            else:
                ev.succeed(rng.random())

    def waiter(k: int):
        done = env.timeout(0)
        yield done
        for step in range(12):
            events = [env.timeout(rng.choice([0, 0.5, 1, 3])) for _ in range(rng.randint(0, 2))]
            events += rng.sample(shared, rng.randint(0, 2))
            if rng.random() < 0.3:
                events.append(done)  # already processed
            try:
                value = yield make_any(env, events)
                log.append((k, step, env.now, "ok", [events.index(e) for e in value.events],
                            sorted(map(repr, value.todict().values())),
                            [None if e.callbacks is None else len(e.callbacks) for e in shared]))
            except ValueError as e:
                log.append((k, step, env.now, "failed", str(e)))

    env.process(trigger())
    for k in range(4):
        env.process(waiter(k))
    env.run()
    return log


@pytest.mark.parametrize("seed", range(30))
def test_first_of_resumes_as_any_of_does(seed: int) -> None:
    expected = _script(simpy.Environment(), lambda env, evs: env.any_of(evs), seed)
    got = _script(simpy.Environment(), FirstOf, seed)
    assert got == expected


def test_first_of_refuses_events_of_another_environment() -> None:
    with pytest.raises(ValueError, match="mix events"):
        FirstOf(simpy.Environment(), [simpy.Environment().event()])
