# CI-sized run of the loop corridor: half the south side, the chamfered SE corner and most of the east side (38 m).
description: Building loop corridor, half a long side, a corner and most of a short side, about 38 m (CI size)
world: loop_corridor
seed: 0
duration_s: 58.0
robot:
  start: {x: 0.0, y: -11.35, yaw_deg: 0.0}
  route: [[0.0, -11.35], [18.85, -11.35], [18.85, 8.0]]
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
slam:
  loop_method: both
