# Dynamic-object filtering (issue 22): a semi-static person. One person stands still by the right wall at
# x = 30 m for the first 20 s (the robot sees them standing from 25 m away), then walks to the far end and
# leaves; the robot passes the spot twice afterwards. Their 20 s of returns must not stay in the map.
description: Narrow corridor (Scene 3) there and back; a person stands 20 s, then walks away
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
  - {path: [[30.0, -0.62], [46.0, -0.62]], speed_mps: 1.0, mode: once, wait_s: 20.0}
slam:
  loop_method: both

# Goals (issue 22), written by hand.
expect:
  ate_rmse_pct: {max: 0.3}
  dynamic_sa: {min: 0.99}
  dynamic_da: {min: 0.95}
  dynamic_ghost_cells: {max: 0}
