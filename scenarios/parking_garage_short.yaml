# CI-sized run of the parking garage: 36 m east along aisle S over two speed bumps and a drain.
description: Parking garage, 36 m along aisle S over two speed bumps and a drain (CI size)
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
slam:
  loop_method: both
