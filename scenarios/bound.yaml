# How close MDCPP comes to the blind lower bound (docs/model.md, "The lower bounds"): the paper's
# MDCPP and predicted-finish balance (algorithm.balance: predicted) on three teams and fields,
# at unlimited range and at 80 m with the recommended idle mode (idle robots rendezvous). Fig4
# is the Fig. 4 base (Table 1's team, 100 clustered target cells); Hetero the same field with
# the strongly heterogeneous team of beyond_hetero_base.yaml; Map Table 1's team on the field
# map of maps_field.yaml (311 free cells, 80 target cells drawn uniformly, where the blind bound
# holds for every policy). The summary's table gives each arm's mean ratio to both bounds, with
# its 95 % interval.
#   mdcpp study scenarios/bound.yaml   -> runs/study-bound/
name: bound
base: paper_fig4_base.yaml
seed: 2024
trials: 100
arms:
  - {label: Fig4 MDCPP, algorithm: mdcpp}
  - {label: Fig4 Predicted, algorithm: mdcpp, set: [algorithm.balance=predicted]}
  - {label: Fig4 MDCPP 80m, algorithm: mdcpp,
     set: [comm.range=80, algorithm.idle=rendezvous]}
  - {label: Fig4 Predicted 80m, algorithm: mdcpp,
     set: [comm.range=80, algorithm.idle=rendezvous, algorithm.balance=predicted]}
  - {label: Hetero MDCPP, algorithm: mdcpp, set: [&hetero "robots.team=[
       {id: 1, v_max: 3.0, v_det: 1.0, v_int: 0.10}, {id: 2, v_max: 2.0, v_det: 0.8, v_int: 0.024},
       {id: 3, v_max: 15.0, v_det: 0.6, v_int: 0.08}, {id: 4, v_max: 4.0, v_det: 0.12, v_int: 0.06}]"]}
  - {label: Hetero Predicted, algorithm: mdcpp, set: [*hetero, algorithm.balance=predicted]}
  - {label: Hetero MDCPP 80m, algorithm: mdcpp,
     set: [*hetero, comm.range=80, algorithm.idle=rendezvous]}
  - {label: Hetero Predicted 80m, algorithm: mdcpp,
     set: [*hetero, comm.range=80, algorithm.idle=rendezvous, algorithm.balance=predicted]}
  - {label: Map MDCPP, algorithm: mdcpp, set: &map ["grid.map={file: maps/field.geojson}",
       "targets.random={count: 80, layout: uniform}"]}
  - {label: Map Predicted, algorithm: mdcpp,
     set: ["grid.map={file: maps/field.geojson}", "targets.random={count: 80, layout: uniform}",
           algorithm.balance=predicted]}
  - {label: Map MDCPP 80m, algorithm: mdcpp,
     set: ["grid.map={file: maps/field.geojson}", "targets.random={count: 80, layout: uniform}",
           comm.range=80, algorithm.idle=rendezvous]}
  - {label: Map Predicted 80m, algorithm: mdcpp,
     set: ["grid.map={file: maps/field.geojson}", "targets.random={count: 80, layout: uniform}",
           comm.range=80, algorithm.idle=rendezvous, algorithm.balance=predicted]}
