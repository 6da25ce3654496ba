"""Scenario files: the schema every run is described by, overrides, and loading with clear errors.

The rule: this package knows nothing of how a run is carried out; it only says what a valid
scenario is (``docs/scenario.md`` lists every field).
"""

from mdcpp_sim.scenario.schema import (
    ALGORITHMS,
    AlgorithmConfig,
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
    ScenarioError,
    TargetsConfig,
    UniformLatency,
    ZenohConfig,
    apply_override,
    load_scenario,
    parse_override,
    read_yaml,
    validate_scenario,
)

__all__ = [
    "ALGORITHMS", "AlgorithmConfig", "BernoulliLoss", "Blackout", "CommConfig", "ConstantLatency",
    "ExponentialLatency", "GilbertElliottLoss", "GridConfig", "LimitsConfig", "NoLoss",
    "RandomTargets", "RobotConfig", "RobotsConfig", "Scenario", "ScenarioError", "TargetsConfig",
    "UniformLatency", "ZenohConfig", "apply_override", "load_scenario", "parse_override",
    "read_yaml", "validate_scenario",
]
