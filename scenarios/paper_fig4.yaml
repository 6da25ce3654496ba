# The paper's Fig. 4 batch: sweeping against MDCPP at communication ranges of 80, 100, 120 and
# 150 m and unlimited, over 100 trials. Trial k has the same 100 random target cells and the same
# jitter draws in every arm ("the identical 100 target distributions are applied"). The Static
# arm is the ablation: MDCPP's first partition and tours, never re-partitioned (the static plugin,
# pip install ./examples/static-partition); it uses no radio, so the range does not matter.
#   mdcpp study scenarios/paper_fig4.yaml        -> runs/study-paper-fig4/
name: paper-fig4
base: paper_fig4_base.yaml       # relative to this file
seed: 2024                       # the study seed: trial k's run seed derives from it and k
trials: 100
baseline: Sweeping
arms:
  - {label: Sweeping, algorithm: sweeping}
  - {label: Static, algorithm: static}
  - {label: MDCPP80, algorithm: mdcpp, set: [comm.range=80]}
  - {label: MDCPP100, algorithm: mdcpp, set: [comm.range=100]}
  - {label: MDCPP120, algorithm: mdcpp, set: [comm.range=120]}
  - {label: MDCPP150, algorithm: mdcpp, set: [comm.range=150]}
  - {label: MDCPP, algorithm: mdcpp, set: [comm.range=unlimited]}
