"""Studies: many seeded trials of one scenario across arms, their records and statistics.

The rule: a study runs ordinary single runs (:class:`~mdcpp_sim.kernel.simulation.Simulation`)
and only reads their results (``docs/studies.md``).
"""
