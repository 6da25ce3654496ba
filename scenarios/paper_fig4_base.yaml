# The base scenario of the paper's Fig. 4 batch (scenarios/paper_fig4.yaml): paper_fig3's field
# and Table 1 team with 100 target cells drawn at random, clustered, from the run's seed, so
# each trial of a study gets its own target distribution (the same one in every arm).
name: paper-fig4
seed: 0                          # a study replaces it with each trial's seed
grid: {nx: 20, ny: 20, cell: 10.0}
targets:
  random: {count: 100, layout: clustered}   # 3 clusters, spread 2 cells (the defaults)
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
# waits where it is (docs/protocol.md, "Defaults that differ from the paper"); every study on
# this base inherits them unless its arms set them
algorithm: {name: mdcpp, n0: 2, failures: ignore, idle: wait}
# A safety cap for long studies: a run still going at 20000 simulated s (10x the lower bound of
# about 2000 s, 2.5x the slowest sweeping run) stops and is recorded as incomplete rather than
# running on to the default 1e6 s. No run of the Fig. 4 study comes near it.
limits: {max_time_s: 20000}
