"""MDCPP: the paper's distributed coverage, as an algorithm plugin of mdcpp-sim.

- :mod:`.plugin`, :mod:`.params`, :mod:`.report`: its spec, its options, its figures in
  ``result.json`` (what mdcpp-sim knows of it);
- :mod:`.planning`: the pure algorithms (``docs/algorithms.md``): Lloyd's goals, capacity
  shares, Algorithm 2's deal and heap swaps, Algorithm 3's tours, the first partition, the
  online estimates;
- :mod:`.protocol`: the re-partitioning protocol (``docs/protocol.md``): its messages, the
  rounds' state, the trigger's, the leader's and the member's sides of a round, timers,
  timeouts, back-off;
- :mod:`.policies`: what the options choose: pairwise exchanges, idle robots' rendezvous,
  failures and beacons, the control rate;
- :mod:`.agent` (the robot: its loop and its dispatch), :mod:`.driving` (its cells, path and
  legs), :mod:`.parts` (the parts its sides share), :mod:`.settings` (its knobs).
"""
