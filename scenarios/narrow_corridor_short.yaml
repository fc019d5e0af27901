# CI-sized Scene 3: from the start past obstacles A, B and C (about 37 m), one pedestrian.
description: Narrow corridor (Scene 3), past obstacles A, B, C one way, one pedestrian (CI size)
world: narrow_corridor
seed: 0
duration_s: 58.0
robot:
  route: there_and_back_short
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
pedestrians:
  - path: [[37.0, -0.62], [44.0, -0.62]]
    speed_mps: [0.8, 1.3]
    mode: back_and_forth
slam:
  loop_method: both
