# Paper Scene 3: the 46.803 x 1.822 m corridor with obstacles A, B, C and two walking pedestrians (D).
description: Narrow corridor (Scene 3), to the far end and back past obstacles A, B, C, two pedestrians
world: narrow_corridor
seed: 0
duration_s: 140.0
robot:
  route: there_and_back   # the world's route: it follows the obstacles the seed places
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
pedestrians:
  # Lanes by the walls where the robot keeps to the centre line for every seed.
  - path: [[37.0, -0.62], [44.0, -0.62]]
    speed_mps: [0.8, 1.3]
    mode: back_and_forth
  - path: [[3.5, 0.62], [10.5, 0.62]]
    speed_mps: [0.8, 1.3]
    mode: back_and_forth
slam:
  loop_method: both

# Goals (issue 17): the accuracy a user of the map needs, written by hand, never fitted to a measured run
# (every bound binds the worst seed). Regressions against the last measured state are a separate check:
# `legosm-bench regress --baseline OLD/summary.json`.
expect:
  ate_rmse_pct: {max: 0.3}      # 3 mm per metre travelled: a fitting placed within ~10 cm anywhere on the route
  length_error_pct: {max: 0.5}  # the paper's Table 1 criterion: surveyed route length within 0.5 %
  loops_false: {max: 0}         # one false loop bends the whole map
  nav_success_rate: {min: 0.95} # a crawler planning on the built grid reaches 95 % of its goals (truth-judged)
  dimension_error_max_m: {max: 0.02}  # Table 4: corridor and obstacles A/B/C within 2 cm
  # Map goals (issue 22), written by hand: what CI map-accuracy checks and a navigating robot need.
  grid_precision: {min: 0.95}        # on observable cells, 1-cell tolerance
  grid_recall: {min: 0.95}
  grid_iou: {min: 0.8}
  static_obstacle_recall: {min: 0.98}
  dynamic_ghost_cells: {max: 0}
  grid_recall_as_built: {min: 0.9}   # the grid as written, what the robot navigates by
  objects_missing: {max: 0}          # every wheel stop, column, obstacle, conveyor stand the sensor saw
