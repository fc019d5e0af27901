# Sensor-fault scenario (issue 23): clock faults: 3 ms jitter, a +2 s jump at 12 s, a -5 s reset at 20 s, duplicated stamps at 8 and 16 s, late scans at 10 and 24 s.
# Judged against the same scenario and seed without the fault (the bench's clean twin).
description: Narrow corridor (Scene 3) past obstacle A, about 28 m, with clock faults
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
  stamps: {jitter_ms: 3.0, jumps: [{at_s: 12.0, offset_s: 2.0}, {at_s: 20.0, offset_s: -5.0}],
           duplicates_at_s: [8.0, 16.0], swaps_at_s: [10.0, 24.0]}

expect:
  ate_vs_clean: {max: 2.0}             # the fault may cost accuracy, at most twice the clean run's ATE
  loops_false: {max: 0}                # a fault must never make a false loop
  grid_recall: {min: 0.95}             # the map still shows the walls and obstacles (static cells found)
