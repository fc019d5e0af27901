# Underground parking garage (paper Scene 1): one counter-clockwise perimeter loop, back to the start.
description: Parking garage, perimeter loop (146 m) over 4 speed bumps and 3 drains, no pedestrians
world: parking_garage
seed: 0
duration_s: 215.0
robot:
  start: {x: -20.0, y: -9.25, yaw_deg: 0.0}
  route: [[-20.0, -9.25], [27.3, -9.25], [27.3, 9.25], [-27.3, 9.25], [-27.3, -9.25], [-20.0, -9.25]]
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
# The paper's Scene 1 had no pedestrians; an example group, if wanted:
# pedestrians:
#   - path: [[-24.0, 9.25], [20.0, 9.25]]
#     speed_mps: [0.8, 1.4]
#     count: 2
#     mode: back_and_forth
slam:
  loop_method: both
