# Static crawler in the empty calibration room: for sensor checks against closed-form ranges.
description: Static robot in the calibration room
world: calibration_room
seed: 0
duration_s: 1.0
robot:
  start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
lidar:
  model: vlp16
  distortion: true
