# Communication failure in one study: MDCPP under independent loss (a sweep of p), bursty loss,
# and latencies from 10 ms to 2 s (one arm each), against sweeping as the floor. A study has one
# sweep, so latency is a set of arms here; comm_failure_loss.yaml and comm_failure_latency.yaml
# run each as a sweep of its own, with a curve against the swept value.
#   mdcpp study scenarios/comm_failure.yaml      -> runs/study-comm-failure/
name: comm-failure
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
  - {label: MDCPP, algorithm: mdcpp, set: ["comm.loss={model: bernoulli, p: 0.0}"]}
  # Gilbert-Elliott per directed link, stationary loss 0.30 in bursts of 8.6 messages on average
  - label: MDCPP-bursty
    algorithm: mdcpp
    sweep: false
    set: ["comm.loss={model: gilbert_elliott, p_gb: 0.05, p_bg: 0.1167, loss_good: 0.0, loss_bad: 1.0}"]
  - {label: MDCPP-lat0.01, algorithm: mdcpp, sweep: false, set: ["comm.latency={model: constant, value: 0.01}"]}
  - {label: MDCPP-lat0.1, algorithm: mdcpp, sweep: false, set: ["comm.latency={model: constant, value: 0.1}"]}
  - {label: MDCPP-lat0.5, algorithm: mdcpp, sweep: false, set: ["comm.latency={model: constant, value: 0.5}"]}
  - {label: MDCPP-lat1, algorithm: mdcpp, sweep: false, set: ["comm.latency={model: constant, value: 1.0}"]}
  - {label: MDCPP-lat2, algorithm: mdcpp, sweep: false, set: ["comm.latency={model: constant, value: 2.0}"]}
