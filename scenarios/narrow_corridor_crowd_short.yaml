# CI-sized dynamic-object filtering run (issue 22): the narrow corridor one way (58 s) through 8 walking people.
# Lanes by the walls, clear of obstacles A, B, C and the route's lane changes past them for every seed.
description: Narrow corridor (Scene 3) one way through a crowd of 8 walking people (CI size)
world: narrow_corridor
seed: 0
duration_s: 58.0
robot:
  route: there_and_back_short
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
pedestrians:  # all behind the robot well before the end of the run (x <= 30), so later rays can clear them
  - {path: [[3.0, -0.62], [10.5, -0.62]], speed_mps: [0.8, 1.4], count: 2, mode: back_and_forth}
  - {path: [[3.0, 0.62], [10.5, 0.62]], speed_mps: [0.8, 1.4], count: 2, mode: back_and_forth}
  - {path: [[17.8, 0.62], [20.8, 0.62]], speed_mps: [0.6, 1.0], count: 1, mode: back_and_forth}
  - {path: [[17.8, -0.62], [20.8, -0.62]], speed_mps: [0.6, 1.0], count: 1, mode: back_and_forth}
  - {path: [[27.5, 0.62], [30.0, 0.62]], speed_mps: [0.6, 1.0], count: 1, mode: back_and_forth}
  - {path: [[27.5, -0.62], [30.0, -0.62]], speed_mps: [0.6, 1.0], count: 1, mode: back_and_forth}
slam:
  loop_method: both

# Goals (issue 22), written by hand, the full crowd scenario's filtering goals. No ghost-cell bound here: on a
# one-way run the people seen in its last seconds are never looked at again, so nothing can clear them; the
# full there-and-back scenario carries dynamic_ghost_cells 0.
expect:
  ate_rmse_pct: {max: 0.3}
  dynamic_sa: {min: 0.99}
  dynamic_da: {min: 0.95}
