# Five robots along a corridor, each starting 50 m from the next with a 60 m range: at the
# start each hears only its neighbours (robots.team[k].start; docs/scenario.md).
name: corridor-five
seed: 3
grid: {nx: 25, ny: 2, cell: 10.0}
targets:
  random: {count: 10}
robots:
  start: [5.0, 10.0]             # robots without a start of their own (none here)
  jitter: 0.5
  team:
    - {id: 1, v_max: 3.0, v_det: 1.0, v_int: 0.10, start: [25.0, 10.0]}
    - {id: 2, v_max: 2.0, v_det: 0.8, v_int: 0.12, start: [75.0, 10.0]}
    - {id: 3, v_max: 5.0, v_det: 0.6, v_int: 0.08, start: [125.0, 10.0]}
    - {id: 4, v_max: 4.0, v_det: 0.12, v_int: 0.06, start: [175.0, 10.0]}
    - {id: 5, v_max: 3.0, v_det: 0.5, v_int: 0.10, start: [225.0, 10.0]}
comm:
  range: 60
  latency: {model: constant, value: 0.05}
algorithm: {name: mdcpp, n0: 2, idle: seek}
limits: {max_time_s: 20000}
