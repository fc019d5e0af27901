# The paper's Scene 2 (issue 21): one counter-clockwise lap of the looped corridor and 10 m on past the start
# (about 132 m), so the return is driven, not only reached: the pose error at the end is Table 3's return error,
# and the whole run gives Table 2's ATE / RPE.
description: Loop corridor, one full lap and 10 m past the start (about 132 m), the paper's looped-corridor scene
world: loop_corridor
seed: 0
duration_s: 120.0
robot:
  start: {x: 0.0, y: -11.35, yaw_deg: 0.0}
  route: [[0.0, -11.35], [18.85, -11.35], [18.85, 11.35], [-18.85, 11.35], [-18.85, -11.35], [0.0, -11.35],
          [10.0, -11.35]]
  speed_mps: 1.2
  lidar_height_m: 0.35
lidar:
  model: vlp16
slam:
  loop_method: both

expect:
  ate_rmse_pct: {max: 0.3}      # 3 mm per metre travelled
  length_error_pct: {max: 0.5}  # the paper's Table 1 criterion
  end_drift_m: {max: 0.1}       # within 10 cm after the return: what Table 3 measures
  loops_false: {max: 0}         # one false loop bends the whole map
  # Map goals (issue 22), written by hand: what CI map-accuracy checks and a navigating robot need.
  grid_precision: {min: 0.95}        # on observable cells, 1-cell tolerance
  grid_recall: {min: 0.95}
  grid_iou: {min: 0.8}
  static_obstacle_recall: {min: 0.98}
  dynamic_ghost_cells: {max: 0}
  grid_recall_as_built: {min: 0.9}   # the grid as written, what the robot navigates by
  objects_missing: {max: 0}          # every wheel stop, column, obstacle, conveyor stand the sensor saw
