# CI-sized run of the simple loop corridor: three sides of the lap (about 33 m), two pedestrians.
description: Simple loop corridor, three sides of the lap, about 33 m (CI size)
world: simple_loop
seed: 0
duration_s: 55.0
robot:
  start: {x: 0.0, y: -5.75, yaw_deg: 0.0}
  route: [[0.0, -5.75], [10.75, -5.75], [10.75, 5.75], [0.0, 5.75]]
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
pedestrians:
  - path: [[-6.0, -5.0], [8.0, -5.0]]
    speed_mps: [0.8, 1.6]
    count: 1
    mode: back_and_forth
  - path: [[10.0, -2.0], [10.0, 5.0]]
    speed_mps: 1.1
    mode: back_and_forth
slam:
  loop_method: both
