# Beyond the paper (scenarios/beyond_hetero.yaml): the Fig. 4 base scenario with strongly
# heterogeneous robots: robot 2 five times slower at interacting than Table 1's (v_int 0.024),
# robot 3 three times faster in transit (v_max 15).
name: beyond-hetero
seed: 0                          # a study replaces it with each trial's seed
grid: {nx: 20, ny: 20, cell: 10.0}
targets:
  random: {count: 100, layout: clustered}
robots:
  start: [0.0, 0.0]
  jitter: 0.5
  team:
    - {id: 1, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.10}
    - {id: 2, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.024}
    - {id: 3, alpha: 1.0, v_max: 15.0, v_det: 0.6, v_int: 0.08}
    - {id: 4, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}
comm:
  range: unlimited
  latency: {model: constant, value: 0.05}
  loss: {model: bernoulli, p: 0.0}
algorithm: {name: mdcpp, n0: 2}
limits: {max_time_s: 40000}
