# CI-sized loop closure on the loop corridor: one counter-clockwise lap at 1.2 m/s and 15 m past the start, so the
# robot comes back to where it was 100 s earlier (SegMatch needs >= 60 s between visits).
description: Building loop corridor, one lap (120.8 m) and 15 m of overlap at 1.2 m/s, about 136 m (CI-short loop)
world: loop_corridor
seed: 0
duration_s: 117.0
robot:
  start: {x: 0.0, y: -11.35, yaw_deg: 0.0}
  route: [[0.0, -11.35], [18.85, -11.35], [18.85, 11.35], [-18.85, 11.35], [-18.85, -11.35], [0.0, -11.35],
          [15.0, -11.35]]
  speed_mps: 1.2
  lidar_height_m: 0.35
lidar:
  model: vlp16
slam:
  loop_method: both
