# Speed sweep (issue 18): a vehicle-speed drive down the mine's main roadway (the 3 deg grade, arched,
# repetitive), default SLAM config. A moving-sensor rig (sim.physics.rig) carries the LiDAR at 10 m/s (1 m per
# 10 Hz sweep; a mine shuttle car drives 2-5 m/s), already moving when the recording starts,
# braking at 6 m/s^2 to the end of the roadway; pitch follows the floor, vibration 0.3 deg.
description: Mine main roadway, 150 m on a moving-sensor rig at 10 m/s (vehicle speed)
world: mine_roadway
seed: 0
duration_s: 30.0
robot:
  kind: rig
  start: {x: 5.0, y: 0.5, yaw_deg: 0.0}
  route: [[5.0, 0.5], [155.0, 0.5]]
  speed_mps: 10.0
  max_accel_mps2: 6.0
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
