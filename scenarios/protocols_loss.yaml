# The protocols of Algorithm 2 under message loss (docs/algorithms.md, "Round cost"): pooled
# rounds (max_hops: unlimited) against the paper's literal pairwise exchanges, unlimited range,
# independent loss p = 0 ... 0.7 and bursty loss at a mean rate of 0.3 (the Gilbert-Elliott
# link of comm_failure_loss.yaml); the trials of comm_failure_loss.yaml (same study seed).
#   mdcpp study scenarios/protocols_loss.yaml --workers 1   -> runs/study-protocols-loss/
name: protocols-loss
base: paper_fig4_base.yaml
seed: 2025
trials: 20
baseline: Pooled
sweep:
  key: comm.loss.p
  values: [0.0, 0.1, 0.3, 0.5, 0.7]
  label: message loss probability p (Bernoulli)
arms:
  - label: Pooled
    algorithm: mdcpp
    set: ["comm.loss={model: bernoulli, p: 0.0}", algorithm.protocol=pooled, algorithm.max_hops=unlimited]
  - label: Pairwise
    algorithm: mdcpp
    set: ["comm.loss={model: bernoulli, p: 0.0}", algorithm.protocol=pairwise]
  - label: Pooled-bursty
    algorithm: mdcpp
    sweep: false
    set: ["comm.loss={model: gilbert_elliott, p_gb: 0.05, p_bg: 0.1167, loss_good: 0.0, loss_bad: 1.0}", algorithm.protocol=pooled, algorithm.max_hops=unlimited]
  - label: Pairwise-bursty
    algorithm: mdcpp
    sweep: false
    set: ["comm.loss={model: gilbert_elliott, p_gb: 0.05, p_bg: 0.1167, loss_good: 0.0, loss_bad: 1.0}", algorithm.protocol=pairwise]
