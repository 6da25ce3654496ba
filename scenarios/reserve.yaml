# What a round may not move (algorithm.reserve; docs/protocol.md, "States of one robot"): the
# paper keeps only the selected goal (the current leg's cell) out of a round, reserve: 0; the
# default keeps the next path cell too, reserve: 1. On the Fig. 4 batch (its first 8 trials, same
# study seed), and with a very slow robot 4 (v_max 0.01, v_det 0.005, v_int 0.001), which a
# round should relieve of its cells; and under 1 s latency, 50 % loss and a 100 m range.
#   mdcpp study scenarios/reserve.yaml --workers 1   -> runs/study-reserve/
name: reserve
base: paper_fig4_base.yaml
seed: 2024
trials: 8
baseline: Reserve1
arms:
  - {label: Reserve1, algorithm: mdcpp, set: [algorithm.reserve=1]}
  - {label: Reserve0, algorithm: mdcpp, set: [algorithm.reserve=0]}
  - {label: Reserve2, algorithm: mdcpp, set: [algorithm.reserve=2]}
  - {label: Slow-Reserve1, algorithm: mdcpp, set: [algorithm.reserve=1, "robots.team[3].v_max=0.01", "robots.team[3].v_det=0.005", "robots.team[3].v_int=0.001", limits.max_time_s=60000]}
  - {label: Slow-Reserve0, algorithm: mdcpp, set: [algorithm.reserve=0, "robots.team[3].v_max=0.01", "robots.team[3].v_det=0.005", "robots.team[3].v_int=0.001", limits.max_time_s=60000]}
  - {label: Slow-Reserve2, algorithm: mdcpp, set: [algorithm.reserve=2, "robots.team[3].v_max=0.01", "robots.team[3].v_det=0.005", "robots.team[3].v_int=0.001", limits.max_time_s=60000]}
  - {label: Lat1s-Reserve1, algorithm: mdcpp, set: [algorithm.reserve=1, "comm.latency={model: constant, value: 1.0}"]}
  - {label: Lat1s-Reserve0, algorithm: mdcpp, set: [algorithm.reserve=0, "comm.latency={model: constant, value: 1.0}"]}
  - {label: Loss05-Reserve1, algorithm: mdcpp, set: [algorithm.reserve=1, "comm.loss={model: bernoulli, p: 0.5}"]}
  - {label: Loss05-Reserve0, algorithm: mdcpp, set: [algorithm.reserve=0, "comm.loss={model: bernoulli, p: 0.5}"]}
  - {label: Range100-Reserve1, algorithm: mdcpp, set: [algorithm.reserve=1, comm.range=100]}
  - {label: Range100-Reserve0, algorithm: mdcpp, set: [algorithm.reserve=0, comm.range=100]}
