# Paper Scene 2: two counter-clockwise laps (241.6 m) of the 40 x 25 m building corridor ring, no pedestrians.
description: Building loop corridor (40 x 25 m ring, 2 m wide, 3 m high), two full laps back to the start, about 242 m
world: loop_corridor
seed: 0
duration_s: 340.0
robot:
  start: {x: 0.0, y: -11.35, yaw_deg: 0.0}
  route: [[0.0, -11.35], [18.85, -11.35], [18.85, 11.35], [-18.85, 11.35], [-18.85, -11.35], [0.0, -11.35],
          [18.85, -11.35], [18.85, 11.35], [-18.85, 11.35], [-18.85, -11.35], [0.0, -11.35]]
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
slam:
  loop_method: both
