# CI-sized loop closure on the loop corridor: one and a half counter-clockwise laps at 1.2 m/s, so the whole south
# and east sides are driven again 100-120 s after the first pass (SegMatch needs >= 60 s between visits).
description: Building loop corridor, one and a half laps at 1.2 m/s, about 181 m (CI-short loop closure)
world: loop_corridor
seed: 0
duration_s: 185.0
robot:
  start: {x: 0.0, y: -11.35, yaw_deg: 0.0}
  route: [[0.0, -11.35], [18.85, -11.35], [18.85, 11.35], [-18.85, 11.35], [-18.85, -11.35], [0.0, -11.35],
          [18.85, -11.35], [18.85, 11.35], [0.0, 11.35]]
  speed_mps: 1.2
  lidar_height_m: 0.35
lidar:
  model: vlp16
slam:
  loop_method: both
