# Short communication ranges with seeking idle robots (docs/protocol.md, "A late
# outcome"): every run must complete, with either protocol (algorithm.protocol). `mdcpp study scenarios/short_ranges.yaml` runs the 50-seed
# check; tests/test_rounds_outcome.py runs a few seeds of it.
name: short-ranges
base: paper_fig4_base.yaml
seed: 2027
trials: 50
set: [algorithm.idle=seek]
arms:
  - {label: MDCPP-seek, algorithm: mdcpp}
  - {label: MDCPP-seek-pairwise, algorithm: mdcpp, set: [algorithm.protocol=pairwise]}
sweep:
  key: comm.range
  values: [10, 20, 30]
  label: communication range (m)
