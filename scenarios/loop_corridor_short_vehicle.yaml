# Speed sweep (issue 18): the route of loop_corridor_short at vehicle speed, default SLAM config.
# The crawler tops out at 1.5 m/s, so a moving-sensor rig (sim.physics.rig) carries the same LiDAR mount:
# 10 m/s on the straight, already moving when the recording starts (as a drive logged mid-way),
# braking at 3 m/s^2 into the 1 m-radius corner (90 deg/s there), pitch/roll vibration 0.3 deg.
description: Loop corridor, the short route on a moving-sensor rig at 10 m/s (vehicle speed)
world: loop_corridor
seed: 0
duration_s: 20.0
robot:
  kind: rig
  start: {x: 0.0, y: -11.35, yaw_deg: 0.0}
  route: [[0.0, -11.35], [18.85, -11.35], [18.85, 8.0]]
  speed_mps: 10.0
  lidar_height_m: 0.35
lidar:
  model: vlp16
slam:
  loop_method: both

# Goals (issue 17/18): the same goals as at crawler speed, written by hand, never fitted to a measured run.
expect:
  ate_rmse_pct: {max: 0.3}      # 3 mm per metre travelled
  length_error_pct: {max: 0.5}  # the paper's Table 1 criterion
  loops_false: {max: 0}
