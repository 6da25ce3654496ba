"""mdcpp-sim: a discrete-event simulator of multi-robot dynamic coverage path planning.

The kernel (this package) owns the world: the grid and its targets, the robots' bodies and their
motion, the simulated clock, the message router and the records of a run. Robot logic lives in the
separate ``agents`` package and reaches the world only through :mod:`mdcpp_sim.api.robot`.
"""

__version__ = "0.1.0"

RESULT_SCHEMA = 2
"""The version of ``result.json``'s layout, its ``schema_version`` (``docs/records.md`` says
what each version changed)."""
