# The paper's single case (Fig. 2 and Fig. 3): 20 x 20 cells of 10 m, Table 1's team starting
# at the lower-left corner, speeds jittered 50-150 %, 100 target cells clustered in the
# lower-left (45) and upper-right (40) quarters, 15 in the upper-left, none in the lower-right.
name: paper-fig3
seed: 7
grid: {nx: 20, ny: 20, cell: 10.0}
targets:
  cells: [
      [3, 0], [5, 0], [6, 0], [8, 0], [7, 1], [1, 2], [2, 2], [3, 2], [5, 2], [6, 2],
      [0, 3], [2, 3], [3, 3], [4, 3], [5, 3], [6, 3], [7, 3], [0, 4], [2, 4], [3, 4],
      [4, 4], [5, 4], [6, 4], [9, 4], [1, 5], [2, 5], [3, 5], [4, 5], [6, 5], [1, 6],
      [2, 6], [3, 6], [4, 6], [5, 6], [6, 6], [7, 6], [9, 6], [2, 7], [3, 7], [4, 7],
      [5, 7], [1, 8], [5, 8], [7, 8], [5, 9], [5, 10], [11, 10], [12, 10], [13, 10], [15, 10],
      [11, 11], [13, 11], [14, 11], [17, 11], [3, 12], [15, 12], [16, 12], [9, 13], [12, 13], [14, 13],
      [17, 13], [5, 14], [6, 14], [11, 14], [13, 14], [14, 14], [15, 14], [16, 14], [18, 14], [4, 15],
      [9, 15], [11, 15], [13, 15], [14, 15], [15, 15], [16, 15], [1, 16], [3, 16], [4, 16], [5, 16],
      [10, 16], [12, 16], [13, 16], [14, 16], [16, 16], [19, 16], [3, 17], [4, 17], [11, 17], [12, 17],
      [14, 17], [15, 17], [16, 17], [7, 18], [12, 18], [15, 18], [17, 18], [3, 19], [11, 19], [13, 19]
  ]
robots:
  start: [0.0, 0.0]
  jitter: 0.5
  team:
    - {id: 1, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.10}
    - {id: 2, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12}
    - {id: 3, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08}
    - {id: 4, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}
comm:
  range: unlimited
  latency: {model: constant, value: 0.05}
  loss: {model: bernoulli, p: 0.0}
# the paper's literal model, whatever the defaults: a silent robot keeps its cells, an idle one
# waits where it is (docs/protocol.md, "Defaults that differ from the paper")
algorithm: {name: mdcpp, n0: 2, failures: ignore, idle: wait}
