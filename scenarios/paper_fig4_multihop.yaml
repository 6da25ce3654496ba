# Multi-hop rounds against one-hop rounds (algorithm.max_hops; docs/protocol.md, "Multi-hop
# rounds") on the paper's Fig. 4 batch at the limited ranges, robots waiting when idle:
#   mdcpp study scenarios/paper_fig4_multihop.yaml   -> runs/study-paper-fig4-multihop/
name: paper-fig4-multihop
base: paper_fig4_base.yaml       # relative to this file
seed: 2024                       # the seed of paper_fig4.yaml: the same trials
trials: 100
baseline: Sweeping
arms:
  - {label: Sweeping, algorithm: sweeping}
  - {label: 1hop80, algorithm: mdcpp, set: [comm.range=80, algorithm.max_hops=1]}
  - {label: Multi80, algorithm: mdcpp, set: [comm.range=80, algorithm.max_hops=unlimited]}
  - {label: 1hop100, algorithm: mdcpp, set: [comm.range=100, algorithm.max_hops=1]}
  - {label: Multi100, algorithm: mdcpp, set: [comm.range=100, algorithm.max_hops=unlimited]}
  - {label: 1hop120, algorithm: mdcpp, set: [comm.range=120, algorithm.max_hops=1]}
  - {label: Multi120, algorithm: mdcpp, set: [comm.range=120, algorithm.max_hops=unlimited]}
  - {label: 1hop150, algorithm: mdcpp, set: [comm.range=150, algorithm.max_hops=1]}
  - {label: Multi150, algorithm: mdcpp, set: [comm.range=150, algorithm.max_hops=unlimited]}
