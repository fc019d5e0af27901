# Paper Scene 3: the 46.803 x 1.822 m corridor with obstacles A, B, C and two walking pedestrians (D).
description: Narrow corridor (Scene 3), to the far end and back past obstacles A, B, C, two pedestrians
world: narrow_corridor
seed: 0
duration_s: 140.0
robot:
  route: there_and_back   # the world's route: it follows the obstacles the seed places
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
pedestrians:
  # Lanes by the walls where the robot keeps to the centre line for every seed.
  - path: [[37.0, -0.62], [44.0, -0.62]]
    speed_mps: [0.8, 1.3]
    mode: back_and_forth
  - path: [[3.5, 0.62], [10.5, 0.62]]
    speed_mps: [0.8, 1.3]
    mode: back_and_forth
slam:
  loop_method: both
