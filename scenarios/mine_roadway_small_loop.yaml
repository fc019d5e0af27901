# Aliasing (issue 21): the west loop of the mine network (main roadway, middle cross-cut, return airway, x = 0
# cross-cut, 209 m) and 20 m on along the main roadway, so the return is driven for ~17 s, not only reached.
# Steel arches every 1.2 m, the same duct, cables and conveyor on every tile, and the airway 24.5 m from the main
# roadway with the same profile: segments of the airway look like those of the main roadway seen more than 60 s
# before. A loop closure may close only the true loops along the first 20 m.
description: Mine roadway west loop through the middle cross-cut and 20 m on (229 m), repetitive steel arches (aliasing)
world: mine_roadway
seed: 0
duration_s: 215.0
robot:
  start: {x: 5.3, y: 0.5, yaw_deg: 0.0}
  route: [[5.0, 0.5], [80.0, 0.5], [80.0, 25.0], [0.0, 25.0], [0.0, 0.5], [25.0, 0.5]]
  speed_mps: 1.2
  lidar_height_m: 0.35
lidar:
  model: vlp16
slam:
  loop_method: both

expect:
  ate_rmse_pct: {max: 0.3}      # 3 mm per metre travelled
  loops_false: {max: 0}         # an aliased loop moves the map by an arch spacing or a roadway
  loops_true: {min: 1}          # the return to the start is recognised
  # Map goals (issue 22), written by hand: what CI map-accuracy checks and a navigating robot need.
  grid_precision: {min: 0.95}        # on observable cells, 1-cell tolerance
  grid_recall: {min: 0.95}
  grid_iou: {min: 0.8}
  static_obstacle_recall: {min: 0.98}
  dynamic_ghost_cells: {max: 0}
  grid_recall_as_built: {min: 0.9}   # the grid as written, what the robot navigates by
  objects_missing: {max: 0}          # every wheel stop, column, obstacle, conveyor stand the sensor saw
