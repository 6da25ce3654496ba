# The Fig. 4 batch again, with idle MDCPP robots that go to meet the teammate with the most work
# left (algorithm.idle: rendezvous; docs/protocol.md, "Idle robots") instead of waiting where
# they ran out of cells. Same study seed as paper_fig4.yaml: trial k meets the same targets and
# speed draws.
#   mdcpp study scenarios/paper_fig4_rendezvous.yaml   -> runs/study-paper-fig4-rendezvous/
name: paper-fig4-rendezvous
base: paper_fig4_base.yaml
seed: 2024
trials: 100
baseline: Sweeping
set: [algorithm.idle=rendezvous]
arms:
  - {label: Sweeping, algorithm: sweeping}
  - {label: MDCPP80, algorithm: mdcpp, set: [comm.range=80]}
  - {label: MDCPP100, algorithm: mdcpp, set: [comm.range=100]}
  - {label: MDCPP120, algorithm: mdcpp, set: [comm.range=120]}
  - {label: MDCPP150, algorithm: mdcpp, set: [comm.range=150]}
  - {label: MDCPP, algorithm: mdcpp, set: [comm.range=unlimited]}
