"""Robot logic for mdcpp-sim.

Each agent sees the world only through :mod:`mdcpp_sim.api.robot` (a body, a clock, a radio,
telemetry) and may use :mod:`mdcpp_sim.api.grid` for geometry. Nothing here imports the kernel's
internals, which is what lets an agent run in-process or as a process of its own.

Note: another PyPI distribution also installs a top-level package named ``agents``; do not
install both into one environment.
"""
