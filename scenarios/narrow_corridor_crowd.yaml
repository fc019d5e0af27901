# Dynamic-object filtering (issue 22): a crowd of 10 people walking the narrow corridor (paper Scene 3) while
# the robot drives it there and back. Lanes keep to the walls (y = +-0.62) and stay clear of obstacles A, B, C
# and of the route's lane changes past them (x 11-17.5, 21-27.5, 30-36.5 for every seed).
description: Narrow corridor (Scene 3) there and back through a crowd of 10 walking people
world: narrow_corridor
seed: 0
duration_s: 140.0
robot:
  route: there_and_back
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
pedestrians:
  - {path: [[3.0, -0.62], [10.5, -0.62]], speed_mps: [0.8, 1.4], count: 3, mode: back_and_forth}
  - {path: [[3.0, 0.62], [10.5, 0.62]], speed_mps: [0.8, 1.4], count: 2, mode: back_and_forth}
  - {path: [[17.8, 0.62], [20.8, 0.62]], speed_mps: [0.6, 1.0], count: 1, mode: back_and_forth}
  - {path: [[37.0, -0.62], [44.5, -0.62]], speed_mps: [0.8, 1.4], count: 2, mode: back_and_forth}
  - {path: [[37.0, 0.62], [44.5, 0.62]], speed_mps: [0.8, 1.4], count: 2, mode: back_and_forth}
slam:
  loop_method: both

# Goals (issue 22), written by hand: what a user filtering people out of a map needs (every bound binds the
# worst seed). Per point of the final map (KTH DynamicMap benchmark): the paper's SOR + OctoMap clearing chain
# keeps 99 % of the static points and removes 95 % of the people's.
expect:
  ate_rmse_pct: {max: 0.3}
  loops_false: {max: 0}
  dynamic_sa: {min: 0.99}
  dynamic_da: {min: 0.95}
  dynamic_ghost_cells: {max: 0}
  grid_precision: {min: 0.95}
  grid_recall: {min: 0.95}
  grid_iou: {min: 0.8}
  static_obstacle_recall: {min: 0.98}
  grid_recall_as_built: {min: 0.9}
  objects_missing: {max: 0}
