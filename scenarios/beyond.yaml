# Beyond the paper (docs/algorithms.md, "Balance by predicted finish time"): the
# Fig. 4 base scenario, sweeping and the paper's MDCPP against capacities by predicted finish
# time (algorithm.balance: predicted) and, besides, proactive rounds on a predicted gap
# (algorithm.trigger: predicted), each without and with robot 1 slowed to half its speeds at
# mid-mission (1300 s, about half of MDCPP's coverage time; the robots are not told).
#   mdcpp study scenarios/beyond.yaml        -> runs/study-beyond/
name: beyond
base: paper_fig4_base.yaml       # relative to this file
seed: 2024                       # Fig. 4's study seed: the same 100 trials
trials: 100
baseline: MDCPP
arms:
  - {label: Sweeping, algorithm: sweeping}
  - {label: MDCPP, algorithm: mdcpp}
  - {label: Predicted, algorithm: mdcpp, set: [algorithm.balance=predicted]}
  - {label: Predicted+trigger, algorithm: mdcpp,
     set: [algorithm.balance=predicted, algorithm.trigger=predicted]}
  - {label: Sweeping slow, algorithm: sweeping,
     set: ["events=[{t: 1300, robot: 1, do: slow, factor: 0.5}]"]}
  - {label: MDCPP slow, algorithm: mdcpp,
     set: ["events=[{t: 1300, robot: 1, do: slow, factor: 0.5}]"]}
  - {label: Predicted slow, algorithm: mdcpp,
     set: [algorithm.balance=predicted, "events=[{t: 1300, robot: 1, do: slow, factor: 0.5}]"]}
  - {label: Predicted+trigger slow, algorithm: mdcpp,
     set: [algorithm.balance=predicted, algorithm.trigger=predicted,
           "events=[{t: 1300, robot: 1, do: slow, factor: 0.5}]"]}
