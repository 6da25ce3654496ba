# The base scenario of scenarios/short_range_eight.yaml (the short-range studies' second team): a 300 m x 300 m
# field (30 x 30 cells of 10 m), 150 clustered target cells drawn from the run's seed, and eight
# robots of unlike capability and speeds (the fastest transits four times as fast as the
# slowest), all starting at one corner.
name: short-range-eight
seed: 0                          # a study replaces it with each trial's seed
grid: {nx: 30, ny: 30, cell: 10.0}
targets:
  random: {count: 150, layout: clustered, clusters: 4}
robots:
  start: [0.0, 0.0]
  jitter: 0.5
  team:
    - {id: 1, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.10}
    - {id: 2, alpha: 0.8, v_max: 2.0, v_det: 0.8, v_int: 0.12}
    - {id: 3, alpha: 1.2, v_max: 5.0, v_det: 0.6, v_int: 0.08}
    - {id: 4, alpha: 0.6, v_max: 4.0, v_det: 0.3, v_int: 0.06}
    - {id: 5, alpha: 1.0, v_max: 2.5, v_det: 1.2, v_int: 0.15}
    - {id: 6, alpha: 1.5, v_max: 6.0, v_det: 1.5, v_int: 0.20}
    - {id: 7, alpha: 0.5, v_max: 1.5, v_det: 0.5, v_int: 0.05}
    - {id: 8, alpha: 1.0, v_max: 3.5, v_det: 0.9, v_int: 0.10}
comm:
  range: unlimited
  latency: {model: constant, value: 0.05}
  loss: {model: bernoulli, p: 0.0}
algorithm: {name: mdcpp, n0: 2}
limits: {max_time_s: 20000}
