# Paper Scene 2: two counter-clockwise laps (241.6 m) of the 40 x 25 m building corridor ring, no pedestrians.
description: Building loop corridor (40 x 25 m ring, 2 m wide, 3 m high), two full laps back to the start, about 242 m
world: loop_corridor
seed: 0
duration_s: 340.0
robot:
  start: {x: 0.0, y: -11.35, yaw_deg: 0.0}
  route: [[0.0, -11.35], [18.85, -11.35], [18.85, 11.35], [-18.85, 11.35], [-18.85, -11.35], [0.0, -11.35],
          [18.85, -11.35], [18.85, 11.35], [-18.85, 11.35], [-18.85, -11.35], [0.0, -11.35]]
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
slam:
  loop_method: both

# Goals (issue 17): the accuracy a user of the map needs, written by hand, never fitted to a measured run
# (every bound binds the worst seed). Regressions against the last measured state are a separate check:
# `legosm-bench regress --baseline OLD/summary.json`.
expect:
  ate_rmse_pct: {max: 0.3}      # 3 mm per metre travelled: a fitting placed within ~10 cm anywhere on the route
  length_error_pct: {max: 0.5}  # the paper's Table 1 criterion: surveyed route length within 0.5 %
  loops_false: {max: 0}         # one false loop bends the whole map
  loops_true: {min: 1}          # the revisit must be recognised: that is what loop closure is for
  # Map goals (issue 22), written by hand: what CI map-accuracy checks and a navigating robot need.
  grid_precision: {min: 0.95}        # on observable cells, 1-cell tolerance
  grid_recall: {min: 0.95}
  grid_iou: {min: 0.8}
  static_obstacle_recall: {min: 0.98}
  dynamic_ghost_cells: {max: 0}
  grid_recall_as_built: {min: 0.9}   # the grid as written, what the robot navigates by
  objects_missing: {max: 0}          # every wheel stop, column, obstacle, conveyor stand the sensor saw
