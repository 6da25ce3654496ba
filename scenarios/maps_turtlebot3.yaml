# The TurtleBot3 world (ROBOTIS-GIT/turtlebot3, turtlebot3_navigation2/map; Apache-2.0, see
# maps/NOTICE-turtlebot3): a hexagonal arena with nine pillars, mapped at 0.05 m by ROS's
# map_server. Cells of 0.25 m (5 x 5 pixels): every cell with an occupied or unknown pixel is
# blocked, so each pillar is. frame: map: the starts are poses in the map's frame, as RViz
# shows them (the first is the TurtleBot3 world's own spawn pose).
name: maps-turtlebot3
seed: 7
frame: map
# the grid's corner at (-3, -3) in the map's frame, 6 m x 6 m around the arena
grid: {nx: 24, ny: 24, cell: 0.25, map: {file: maps/turtlebot3_world.yaml, origin: [-3.0, -3.0]}}
targets:
  random: {count: 80, layout: uniform}
robots:
  jitter: 0.5
  team:
    - {id: 1, alpha: 1.0, v_max: 3.0, v_det: 1.0, v_int: 0.10, start: [-2.0, -0.5]}
    - {id: 2, alpha: 1.0, v_max: 2.0, v_det: 0.8, v_int: 0.12, start: [-2.0, 0.5]}
    - {id: 3, alpha: 1.0, v_max: 5.0, v_det: 0.6, v_int: 0.08, start: [1.5, -0.5]}
    - {id: 4, alpha: 1.0, v_max: 4.0, v_det: 0.12, v_int: 0.06, start: [1.5, 0.5]}
algorithm: {name: mdcpp, n0: 2}
