# The paper's Fig. 3 team while it changes (docs/scenario.md, "Team events"): robot 1 stops for
# five minutes, robot 2's speeds drop to 40 % (a worn battery) and a fifth robot joins at 1500 s
# with no share of the first partition, obtaining cells by Algorithm 2's rounds.
name: changing-team
seed: 7
grid: {nx: 20, ny: 20, cell: 10.0}
targets:
  random: {count: 100, layout: uniform}
robots:
  start: [0.0, 0.0]
  jitter: 0.5
  team:
    - {id: 1, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.10}
    - {id: 2, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12}
    - {id: 3, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08}
    - {id: 4, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}
    - {id: 5, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.10}
algorithm: {name: mdcpp, n0: 2}
events:
  - {t: 400, robot: 1, do: pause, until: 700}
  - {t: 1200, robot: 2, do: slow, factor: 0.4}
  - {t: 1500, robot: 5, do: join, start: [0.0, 0.0]}
