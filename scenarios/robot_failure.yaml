# Robot failure: robot 3 fails at 10 %, 30 %, 50 % and 70 % of the expected sweeping
# coverage time on the Fig. 4 batch (sweeping's mean over 20 seeds is 5715 s: failures at 570,
# 1715, 2860 and 4000 s). Sweeping has no reclaiming: robot 3's rectangle stays uncovered and the
# run ends incomplete. MDCPP with algorithm.failures: reclaim presumes robot 3 dead from its
# silence and takes its cells over (docs/protocol.md, "Failures"); MDCPP-ignore is the paper's model
# (the run stops at the failure). Unswept: both algorithms without a failure, and a join arm
# (a fifth robot, Table 1's robot 1 again, joins at 570 s).
#   mdcpp study scenarios/robot_failure.yaml --workers 2   -> runs/study-robot-failure/
name: robot-failure
base: paper_fig4_base.yaml
seed: 2026
trials: 20
baseline: MDCPP-nofail
sweep:
  key: events
  values:
    - [{t: 570, robot: 3, do: fail}]
    - [{t: 1715, robot: 3, do: fail}]
    - [{t: 2860, robot: 3, do: fail}]
    - [{t: 4000, robot: 3, do: fail}]
  label: robot 3 fails at t (s)
arms:
  - {label: Sweeping-nofail, algorithm: sweeping, sweep: false}
  - {label: MDCPP-nofail, algorithm: mdcpp, sweep: false, set: [algorithm.failures=reclaim]}
  - {label: Sweeping, algorithm: sweeping}
  - {label: MDCPP-ignore, algorithm: mdcpp, set: [algorithm.failures=ignore]}
  - {label: MDCPP, algorithm: mdcpp, set: [algorithm.failures=reclaim]}
  # the same under 30 % loss and a 120 m range, with the default unreported_cells (1: a robot
  # covers on only once a teammate holds its last cover) and with unlimited (it covers on
  # out of everybody's range: faster, and the cells it covered unheard are covered again)
  - label: MDCPP-120m-loss
    algorithm: mdcpp
    set: [algorithm.failures=reclaim, comm.range=120, "comm.loss={model: bernoulli, p: 0.3}"]
  - label: MDCPP-120m-loss-unreported
    algorithm: mdcpp
    set: [algorithm.failures=reclaim, comm.range=120, "comm.loss={model: bernoulli, p: 0.3}",
          algorithm.unreported_cells=unlimited]
  - label: MDCPP-join
    algorithm: mdcpp
    sweep: false
    set:
      - algorithm.failures=reclaim
      - "robots.team=[{id: 1, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.10}, {id: 2, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12}, {id: 3, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08}, {id: 4, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}, {id: 5, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.10}]"
      - "events=[{t: 570, robot: 5, do: join, start: [0.0, 0.0]}]"
