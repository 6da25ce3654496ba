# The protocols of Algorithm 2 side by side on the paper's Fig. 4 batch (the 100 trials of
# paper_fig4.yaml, robots waiting when idle; docs/protocol.md, "Pairwise exchanges"): at each
# range, pooled rounds over the trigger's component (max_hops: unlimited), the paper's literal
# pairwise exchanges, and one-hop pooled rounds (max_hops: 1, rounds among the robots in range).
#   mdcpp study scenarios/paper_fig4_protocols.yaml --workers 1  -> runs/study-paper-fig4-protocols/
name: paper-fig4-protocols
base: paper_fig4_base.yaml       # relative to this file
seed: 2024                       # the seed of paper_fig4.yaml: the same trials
trials: 100
baseline: Sweeping
arms:
  - {label: Sweeping, algorithm: sweeping}
  - {label: Pooled80, algorithm: mdcpp, set: [comm.range=80, algorithm.protocol=pooled, algorithm.max_hops=unlimited]}
  - {label: Pairwise80, algorithm: mdcpp, set: [comm.range=80, algorithm.protocol=pairwise]}
  - {label: 1hop80, algorithm: mdcpp, set: [comm.range=80, algorithm.protocol=pooled, algorithm.max_hops=1]}
  - {label: Pooled100, algorithm: mdcpp, set: [comm.range=100, algorithm.protocol=pooled, algorithm.max_hops=unlimited]}
  - {label: Pairwise100, algorithm: mdcpp, set: [comm.range=100, algorithm.protocol=pairwise]}
  - {label: 1hop100, algorithm: mdcpp, set: [comm.range=100, algorithm.protocol=pooled, algorithm.max_hops=1]}
  - {label: Pooled120, algorithm: mdcpp, set: [comm.range=120, algorithm.protocol=pooled, algorithm.max_hops=unlimited]}
  - {label: Pairwise120, algorithm: mdcpp, set: [comm.range=120, algorithm.protocol=pairwise]}
  - {label: 1hop120, algorithm: mdcpp, set: [comm.range=120, algorithm.protocol=pooled, algorithm.max_hops=1]}
  - {label: Pooled150, algorithm: mdcpp, set: [comm.range=150, algorithm.protocol=pooled, algorithm.max_hops=unlimited]}
  - {label: Pairwise150, algorithm: mdcpp, set: [comm.range=150, algorithm.protocol=pairwise]}
  - {label: 1hop150, algorithm: mdcpp, set: [comm.range=150, algorithm.protocol=pooled, algorithm.max_hops=1]}
  - {label: Pooled, algorithm: mdcpp, set: [comm.range=unlimited, algorithm.protocol=pooled, algorithm.max_hops=unlimited]}
  - {label: Pairwise, algorithm: mdcpp, set: [comm.range=unlimited, algorithm.protocol=pairwise]}
  - {label: 1hop, algorithm: mdcpp, set: [comm.range=unlimited, algorithm.protocol=pooled, algorithm.max_hops=1]}
