# Dynamic-object filtering (issue 22): a moving vehicle in the mine roadway. A shuttle car (2.8 x 1.2 x 1.4 m)
# waits in the driving lane 9 m ahead of the crawler for 8 s, then drives off down the roadway at 2.5 m/s and
# out of range; the crawler follows it along the CI route (38 m).
description: Mine roadway, 38 m along the main roadway behind a shuttle car that waits 8 s, then drives off
world: mine_roadway
seed: 0
duration_s: 58.0
robot:
  start: {x: 5.3, y: 0.5, yaw_deg: 0.0}
  route: [[5.3, 0.5], [43.3, 0.5]]
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
pedestrians:
  - {path: [[15.0, 0.5], [156.0, 0.5]], speed_mps: 2.5, mode: once, wait_s: 8.0, kind: vehicle}
slam:
  loop_method: both

# Goals (issue 22), written by hand.
expect:
  ate_rmse_pct: {max: 0.3}
  dynamic_sa: {min: 0.99}
  dynamic_da: {min: 0.95}
  dynamic_ghost_cells: {max: 0}
