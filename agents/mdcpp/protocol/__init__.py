"""MDCPP's re-partitioning protocol (``docs/protocol.md``): the messages, the rounds' state, and
the three sides of a round.

:mod:`.messages` (the kinds, the check of every body, the outbox), :mod:`.rounds` (what a robot
knows of rounds: plain data), :mod:`.discovery` (starting a round), :mod:`.leader` (leading one),
:mod:`.member` (taking part), and the robot's timers (:mod:`.timers`), timeouts
(:mod:`.latency`) and back-off (:mod:`.backoff`).
"""
