# Communication failure, loss: MDCPP (unlimited range) with independent message loss
# p = 0, 0.1, 0.3, 0.5, 0.7, one MDCPP arm with bursty loss at a mean rate of 0.3, and sweeping
# (which sends no message) as the floor. A study has one sweep, so the latency sweep is its own
# file: comm_failure_latency.yaml.
name: comm-failure-loss
base: paper_fig4_base.yaml
seed: 2025
trials: 20
baseline: Sweeping
sweep:
  key: comm.loss.p
  values: [0.0, 0.1, 0.3, 0.5, 0.7]
  label: message loss probability p (Bernoulli)
arms:
  - {label: Sweeping, algorithm: sweeping, sweep: false}
  - label: MDCPP
    algorithm: mdcpp
    set: ["comm.loss={model: bernoulli, p: 0.0}"]
  # Gilbert-Elliott per directed link: good -> bad w.p. 0.05 per message, bad -> good w.p.
  # 0.1167; every message sent in the bad state is lost. Stationary loss 0.05 / (0.05 + 0.1167)
  # = 0.30 (as the p = 0.3 point), in bursts of 1 / 0.1167 = 8.6 messages on average.
  - label: MDCPP-bursty
    algorithm: mdcpp
    sweep: false
    set: ["comm.loss={model: gilbert_elliott, p_gb: 0.05, p_bg: 0.1167, loss_good: 0.0, loss_bad: 1.0}"]
