# A field with a pond and a building, its boundary not convex (a GeoJSON polygon with two holes).
# The paper's team and grid size (20 x 20 cells of 10 m), 80 target cells drawn
# uniformly over the free cells; made by scripts/make_maps.py.
name: maps-field
seed: 7
grid: {nx: 20, ny: 20, cell: 10.0, map: {file: maps/field.geojson}}
targets:
  random: {count: 80, layout: uniform}
robots:
  start: [0.0, 0.0]
  jitter: 0.5
  team:
    - {id: 1, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.10}
    - {id: 2, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12}
    - {id: 3, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08}
    - {id: 4, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06}
algorithm: {name: mdcpp, n0: 2}
