# scenarios/short_range.yaml on a second team: eight unlike robots on a 300 m x 300 m field
# (short_range_eight_base.yaml), idle robots that wait, seek or rendezvous, at ranges from one
# cell to unlimited; 10 trials (docs/protocol.md, "Idle robots").
#   mdcpp study scenarios/short_range_eight.yaml   -> runs/study-short-range-eight/ (short-range-eight.png)
name: short-range-eight
base: short_range_eight_base.yaml
seed: 2024
trials: 10
arms:
  - {label: wait, algorithm: mdcpp, set: [algorithm.idle=wait]}
  - {label: seek, algorithm: mdcpp, set: [algorithm.idle=seek]}
  - {label: rendezvous, algorithm: mdcpp, set: [algorithm.idle=rendezvous]}
sweep:
  key: comm.range
  values: [10, 30, 80, unlimited]
  label: communication range (m)
