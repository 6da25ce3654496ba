"""Studies: many seeded trials of one scenario across arms, their records and statistics.

The rule: a study runs ordinary single runs (:class:`~mdcpp_sim.kernel.simulation.Simulation`)
and only reads their results (``docs/studies.md``). By concern: :mod:`.spec` (the study file),
:mod:`.layout` (its arms, sweep and baseline), :mod:`.plan` (trials, seeds, arms x sweep),
:mod:`.trial` (one run, in a worker), :mod:`.store` (the out folder: ``study.json`` and
``runs.csv``), :mod:`.executors` (a local pool, dask), :mod:`.command` (``mdcpp study``),
:mod:`.stats` and :mod:`.figures`.
"""
