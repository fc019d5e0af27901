# CI-sized run of the mine roadway: 38 m straight along the repetitive main roadway (arches, duct, conveyor).
description: Mine roadway, 38 m along the main roadway past a refuge niche (CI size)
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
slam:
  loop_method: both
