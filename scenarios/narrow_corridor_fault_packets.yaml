# Sensor-fault scenario (issue 23): lost packets: 5 % of the 12-column packets of every sweep.
# Judged against the same scenario and seed without the fault (the bench's clean twin).
description: Narrow corridor (Scene 3) past obstacle A, about 28 m, with lost packets
world: narrow_corridor
seed: 0
duration_s: 36.0
robot:
  route: there_and_back_short
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
slam:
  loop_method: both
faults:
  packet_loss: {probability: 0.05, columns_per_packet: 12}

expect:
  ate_vs_clean: {max: 2.0}             # the fault may cost accuracy, at most twice the clean run's ATE
  loops_false: {max: 0}                # a fault must never make a false loop
  grid_recall: {min: 0.95}             # the map still shows the walls and obstacles (static cells found)
