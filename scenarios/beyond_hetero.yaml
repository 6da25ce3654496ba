# Beyond the paper: scenarios/beyond.yaml's arms on a strongly heterogeneous team
# (scenarios/beyond_hetero_base.yaml), without and with robot 1 slowed to half at 1300 s.
#   mdcpp study scenarios/beyond_hetero.yaml   -> runs/study-beyond-hetero/
name: beyond-hetero
base: beyond_hetero_base.yaml
seed: 2024
trials: 100
baseline: MDCPP
arms:
  - {label: Sweeping, algorithm: sweeping}
  - {label: MDCPP, algorithm: mdcpp}
  - {label: Predicted, algorithm: mdcpp, set: [algorithm.balance=predicted]}
  - {label: Predicted+trigger, algorithm: mdcpp,
     set: [algorithm.balance=predicted, algorithm.trigger=predicted]}
  - {label: MDCPP slow, algorithm: mdcpp,
     set: ["events=[{t: 1300, robot: 1, do: slow, factor: 0.5}]"]}
  - {label: Predicted slow, algorithm: mdcpp,
     set: [algorithm.balance=predicted, "events=[{t: 1300, robot: 1, do: slow, factor: 0.5}]"]}
  - {label: Predicted+trigger slow, algorithm: mdcpp,
     set: [algorithm.balance=predicted, algorithm.trigger=predicted,
           "events=[{t: 1300, robot: 1, do: slow, factor: 0.5}]"]}
