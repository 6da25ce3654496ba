# MDCPP against sweeping on the three shipped maps (scripts/make_maps.py): the sweep
# swaps the map file of the base scenario, so every trial meets each map once.
#   mdcpp study scenarios/maps.yaml      -> runs/study-maps/
name: maps
base: maps_warehouse.yaml
seed: 2026
trials: 20
baseline: Sweeping
sweep:
  key: grid.map.file
  values: [maps/warehouse.yaml, maps/field.geojson, maps/office.yaml]
  label: map
arms:
  - {label: Sweeping, algorithm: sweeping}
  - {label: MDCPP, algorithm: mdcpp}
