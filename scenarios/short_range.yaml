# Teams that can barely talk. MDCPP on the Fig. 4 base scenario at communication
# ranges from one cell (10 m) to unlimited, with idle robots that wait where they ran out of
# cells (the paper's reading, algorithm.idle: wait), that seek the other robots' goals (seek),
# or that go to meet the teammate with the most work left (rendezvous; docs/protocol.md, "Idle
# robots"). Same study seed as paper_fig4.yaml: trial k meets the same targets and speed draws.
#   mdcpp study scenarios/short_range.yaml   -> runs/study-short-range/ (short-range.png)
name: short-range
base: paper_fig4_base.yaml
seed: 2024
trials: 100
arms:
  - {label: wait, algorithm: mdcpp, set: [algorithm.idle=wait]}
  - {label: seek, algorithm: mdcpp, set: [algorithm.idle=seek]}
  - {label: rendezvous, algorithm: mdcpp, set: [algorithm.idle=rendezvous]}
sweep:
  key: comm.range
  values: [10, 20, 30, 50, 80, unlimited]
  label: communication range (m)
