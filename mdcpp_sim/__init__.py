"""mdcpp-sim: a discrete-event simulator of multi-robot dynamic coverage path planning.

The kernel (this package) owns the world: the grid and its targets, the robots' bodies and their
motion, the simulated clock, the message router and the records of a run. Robot logic lives in
algorithm plugins (the ``agents`` package holds the two that ship) and reaches the world only
through :mod:`mdcpp_sim.api`.

For Python users, two calls (imported on first use, so that ``import mdcpp_sim`` stays light)::

    import mdcpp_sim
    r = mdcpp_sim.run("scenarios/paper_fig3.yaml", seed=3)   # a RunResult: .result, .trace
    s = mdcpp_sim.study("scenarios/paper_fig4.yaml", trials=5)  # a StudyResult: .rows, .summary

:func:`mdcpp_sim.runner.runs.run` and :func:`mdcpp_sim.studies.api.study` say what they take.
"""

__version__ = "0.1.0"

RESULT_SCHEMA = 3
"""The version of ``result.json``'s layout, its ``schema_version`` (``docs/records.md`` says
what each version changed)."""


def __getattr__(name: str):  # noqa: ANN202 - the lazy API: run, study, Budget
    if name == "run":
        from mdcpp_sim.runner.runs import run

        return run
    if name == "study":
        from mdcpp_sim.studies.api import study

        return study
    if name == "Budget":  # run(..., budget=Budget.scaled(4)) or budget=None
        from mdcpp_sim.scenario.budget import Budget

        return Budget
    raise AttributeError(f"module 'mdcpp_sim' has no attribute {name!r}")
