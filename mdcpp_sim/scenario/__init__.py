"""Scenario files: the schema every run is described by, overrides, and loading with clear errors.

The rule: this package knows nothing of how a run is carried out; it only says what a valid
scenario is (``docs/scenario.md`` lists every field). :mod:`.schema` holds the models,
:mod:`.loading` reads files, :mod:`.overrides` applies ``--set``, :mod:`.validation` turns
pydantic's errors into messages naming the file and field, and :mod:`.algorithms` is the one
registry of algorithms (the installed plugins).

What this package exports is its public API: the schema's models (one per section of a scenario
file), loading and validating, the algorithm registry, and what the study file builds on
(:class:`StrictModel`, :func:`validate`, :class:`FieldError`, :func:`apply_overrides`,
:func:`scenario_with`). The
helpers behind them (one ``--set`` at a time, error formatting) stay in their modules.
"""

from mdcpp_sim.api.params import FieldError, StrictModel
from mdcpp_sim.errors import ScenarioError
from mdcpp_sim.scenario.algorithms import AlgorithmUnavailable, algorithm_spec, installed
from mdcpp_sim.scenario.loading import (
    load_scenario,
    read_yaml,
    scenario_with,
    validate_scenario,
)
from mdcpp_sim.scenario.overrides import apply_overrides
from mdcpp_sim.scenario.schema import (
    ROBOT_ID_MAX,
    BernoulliLoss,
    Blackout,
    CommConfig,
    ConstantLatency,
    ExponentialLatency,
    GilbertElliottLoss,
    GridConfig,
    LimitsConfig,
    NoLoss,
    RandomTargets,
    RobotConfig,
    RobotsConfig,
    Scenario,
    TargetsConfig,
    UniformLatency,
    ZenohConfig,
)
from mdcpp_sim.scenario.validation import validate

__all__ = [
    "AlgorithmUnavailable", "BernoulliLoss",
    "Blackout", "CommConfig", "ConstantLatency", "ExponentialLatency", "FieldError",
    "GilbertElliottLoss", "GridConfig", "LimitsConfig", "NoLoss", "ROBOT_ID_MAX", "RandomTargets",
    "RobotConfig", "RobotsConfig", "Scenario", "ScenarioError", "StrictModel", "TargetsConfig",
    "UniformLatency", "ZenohConfig", "apply_overrides", "installed", "load_scenario", "read_yaml",
    "algorithm_spec", "scenario_with", "validate", "validate_scenario",
]
