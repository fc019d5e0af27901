# Dynamic-object filtering (issue 22): people crossing the robot's path. Aisle S of the parking garage (the CI
# route, over two speed bumps and a drain) with five people walking across the aisle between the parked rows.
description: Parking garage, 36 m along aisle S while five people cross the aisle in front of the robot
world: parking_garage
seed: 0
duration_s: 58.0
robot:
  start: {x: -20.0, y: -9.25, yaw_deg: 0.0}
  route: [[-20.0, -9.25], [16.0, -9.25]]
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
pedestrians:
  - {path: [[-14.0, -12.6], [-14.0, -5.9]], speed_mps: [0.8, 1.4], mode: back_and_forth}
  - {path: [[-6.5, -5.9], [-6.5, -12.6]], speed_mps: [0.8, 1.4], mode: back_and_forth}
  - {path: [[0.5, -12.6], [0.5, -5.9]], speed_mps: [0.8, 1.4], mode: back_and_forth}
  - {path: [[8.0, -5.9], [8.0, -12.6]], speed_mps: [0.8, 1.4], mode: back_and_forth}
  - {path: [[18.5, -12.6], [18.5, -5.9]], speed_mps: [0.8, 1.4], mode: back_and_forth}
slam:
  loop_method: both

# Goals (issue 22), written by hand.
expect:
  ate_rmse_pct: {max: 0.3}
  dynamic_sa: {min: 0.99}
  dynamic_da: {min: 0.95}
  dynamic_ghost_cells: {max: 0}
  static_obstacle_recall: {min: 0.98}
