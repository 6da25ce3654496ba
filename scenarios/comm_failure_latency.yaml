# Communication failure, latency: MDCPP (unlimited range, no loss) with a constant one-way
# latency from 10 ms to 2 s, against sweeping (which sends no message) as the floor. The loss
# sweep is comm_failure_loss.yaml (a study has one sweep).
name: comm-failure-latency
base: paper_fig4_base.yaml
seed: 2026
trials: 20
baseline: Sweeping
sweep:
  key: comm.latency.value        # the base's latency is {model: constant}
  values: [0.01, 0.05, 0.1, 0.25, 0.5, 1.0, 2.0]
  label: one-way message latency (s)
arms:
  - {label: Sweeping, algorithm: sweeping, sweep: false}
  - {label: MDCPP, algorithm: mdcpp, set: ["comm.latency={model: constant, value: 0.05}"]}
