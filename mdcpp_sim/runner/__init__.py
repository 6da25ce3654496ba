"""Carrying out one run: the run API (:func:`run`), where its agents run, its out folder and
its views.

The rule: this is the one way a run is built, for the command line (``mdcpp run``), the studies
(each trial) and Python users (:func:`mdcpp_sim.run`); it sits above the kernel and the outputs
and below the studies and the command line.
"""

from mdcpp_sim.runner.deployment import Deployment
from mdcpp_sim.runner.runs import RunResult, load, run
from mdcpp_sim.runner.views import Live, Ros2

__all__ = ["Deployment", "Live", "Ros2", "RunResult", "load", "run"]
