# Scale: 128 x 128 cells of 10 m (16,384 cells), 64 robots with the paper's Table 1 speeds
# (its four robots repeated 16 times), starting at the lower-left corner, speeds jittered
# 50-150 %, and 4,096 target cells (25 %) in 8 clusters. benchmarks/bench_scale.py times it
# beside the other sizes (docs/algorithms.md, "Performance").
name: scale-128-64
seed: 0
grid: {nx: 128, ny: 128, cell: 10.0}
targets:
  random: {count: 4096, layout: clustered, clusters: 8, spread: 12.0}
robots:
  start: [0.0, 0.0]
  jitter: 0.5
  team:
    - {id: 1, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.1}
    - {id: 2, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12}
    - {id: 3, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08}
    - {id: 4, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}
    - {id: 5, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.1}
    - {id: 6, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12}
    - {id: 7, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08}
    - {id: 8, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}
    - {id: 9, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.1}
    - {id: 10, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12}
    - {id: 11, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08}
    - {id: 12, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}
    - {id: 13, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.1}
    - {id: 14, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12}
    - {id: 15, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08}
    - {id: 16, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}
    - {id: 17, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.1}
    - {id: 18, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12}
    - {id: 19, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08}
    - {id: 20, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}
    - {id: 21, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.1}
    - {id: 22, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12}
    - {id: 23, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08}
    - {id: 24, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}
    - {id: 25, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.1}
    - {id: 26, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12}
    - {id: 27, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08}
    - {id: 28, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}
    - {id: 29, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.1}
    - {id: 30, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12}
    - {id: 31, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08}
    - {id: 32, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}
    - {id: 33, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.1}
    - {id: 34, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12}
    - {id: 35, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08}
    - {id: 36, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}
    - {id: 37, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.1}
    - {id: 38, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12}
    - {id: 39, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08}
    - {id: 40, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}
    - {id: 41, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.1}
    - {id: 42, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12}
    - {id: 43, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08}
    - {id: 44, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}
    - {id: 45, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.1}
    - {id: 46, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12}
    - {id: 47, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08}
    - {id: 48, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}
    - {id: 49, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.1}
    - {id: 50, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12}
    - {id: 51, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08}
    - {id: 52, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}
    - {id: 53, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.1}
    - {id: 54, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12}
    - {id: 55, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08}
    - {id: 56, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}
    - {id: 57, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.1}
    - {id: 58, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12}
    - {id: 59, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08}
    - {id: 60, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}
    - {id: 61, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.1}
    - {id: 62, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12}
    - {id: 63, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08}
    - {id: 64, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}
comm:
  range: unlimited
  latency: {model: constant, value: 0.05}
  loss: {model: bernoulli, p: 0.0}
algorithm: {name: mdcpp}         # every option at its default
