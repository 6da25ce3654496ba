# The Fig. 4 batch again, with idle MDCPP robots that seek work (algorithm.idle: seek) instead of
# waiting where they ran out of cells: a robot with no cells and nobody in reach moves 20 m at a
# time towards the other robots' goals until a round finds it work. Same study seed, so trial k
# meets the same targets and jitter draws as in paper_fig4.yaml.
#   mdcpp study scenarios/paper_fig4_seek.yaml   -> runs/study-paper-fig4-seek/
name: paper-fig4-seek
base: paper_fig4_base.yaml
seed: 2024
trials: 100
baseline: Sweeping
set: [algorithm.idle=seek]
arms:
  - {label: Sweeping, algorithm: sweeping}
  - {label: MDCPP80, algorithm: mdcpp, set: [comm.range=80]}
  - {label: MDCPP100, algorithm: mdcpp, set: [comm.range=100]}
  - {label: MDCPP120, algorithm: mdcpp, set: [comm.range=120]}
  - {label: MDCPP150, algorithm: mdcpp, set: [comm.range=150]}
  - {label: MDCPP, algorithm: mdcpp, set: [comm.range=unlimited]}
