# Sensor-fault scenario (issue 23): LiDAR blackouts (no returns) of 2 s at 10 s and 1 s at 22 s while the robot drives on.
# Judged against the same scenario and seed without the fault (the bench's clean twin).
description: Loop corridor, the first long side and the corner, about 28 m, with LiDAR blackouts (no returns) of 2 s at 10 s and 1 s at 22 s while the robot drives on
world: loop_corridor
seed: 0
duration_s: 36.0
robot:
  start: {x: 0.0, y: -11.35, yaw_deg: 0.0}
  route: [[0.0, -11.35], [18.85, -11.35], [18.85, 8.0]]
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
slam:
  loop_method: both
faults:
  blackouts: [{at_s: 10.0, duration_s: 2.0}, {at_s: 22.0, duration_s: 1.0}]

expect:
  ate_vs_clean: {max: 2.0}             # the fault may cost accuracy, at most twice the clean run's ATE
  loops_false: {max: 0}                # a fault must never make a false loop
  grid_recall: {min: 0.95}             # the map still shows the walls and obstacles (static cells found)
