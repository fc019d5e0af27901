# The coal-mine roadway network loop driven five times over (30 minutes of data): the bounded-memory run of issue 19.
# Not gated (no expect): run it by hand, `/usr/bin/time -v .venv/bin/legosm-bench run scenarios/mine_roadway_30min.yaml --out runs/mine_30min`.
description: Mine roadway network loop driven five times (about 1440 m in 30 minutes, 3 deg grade) with two miners
world: mine_roadway
seed: 0
duration_s: 1800.0
robot:
  start: {x: 5.3, y: 0.5, yaw_deg: 0.0}
  route: [[5.0, 0.5], [160.0, 0.5], [160.0, 25.0], [0.0, 25.0], [0.0, 0.5], [5.0, 0.5], [160.0, 0.5], [160.0, 25.0], [0.0, 25.0], [0.0, 0.5], [5.0, 0.5], [160.0, 0.5], [160.0, 25.0], [0.0, 25.0], [0.0, 0.5], [5.0, 0.5], [160.0, 0.5], [160.0, 25.0], [0.0, 25.0], [0.0, 0.5], [5.0, 0.5], [160.0, 0.5], [160.0, 25.0], [0.0, 25.0], [0.0, 0.5], [5.0, 0.5]]
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
pedestrians:
  - path: [[15.0, 1.3], [75.0, 1.3]]
    speed_mps: [0.8, 1.4]
    count: 2
    mode: back_and_forth
slam:
  loop_method: both

