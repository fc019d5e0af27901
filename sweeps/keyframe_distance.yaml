# The tuning question of the notes: SLAM keyframes every 0.3 m (default) or every 1.0 m, over every gated
# scenario (those with `expect` goals, without the 30-minute soak) x 3 seeds, each cut to 30 s.
#   legosm-bench sweep sweeps/keyframe_distance.yaml --out runs/sweep-kf --engine ray --jobs 2
name: keyframe_distance
scenarios:
  - ../scenarios/loop_corridor.yaml
  - ../scenarios/loop_corridor_fault_blackout.yaml
  - ../scenarios/loop_corridor_fault_bump.yaml
  - ../scenarios/loop_corridor_fault_drops.yaml
  - ../scenarios/loop_corridor_fault_dust.yaml
  - ../scenarios/loop_corridor_fault_packets.yaml
  - ../scenarios/loop_corridor_fault_stamps.yaml
  - ../scenarios/loop_corridor_lap.yaml
  - ../scenarios/loop_corridor_lap_degraded.yaml
  - ../scenarios/loop_corridor_lap_dust.yaml
  - ../scenarios/loop_corridor_return_short.yaml
  - ../scenarios/loop_corridor_reverse.yaml
  - ../scenarios/loop_corridor_revisit.yaml
  - ../scenarios/loop_corridor_short.yaml
  - ../scenarios/loop_corridor_short_fast.yaml
  - ../scenarios/loop_corridor_short_slow.yaml
  - ../scenarios/loop_corridor_short_vehicle.yaml
  - ../scenarios/mine_roadway.yaml
  - ../scenarios/mine_roadway_short.yaml
  - ../scenarios/mine_roadway_shuttle_car.yaml
  - ../scenarios/mine_roadway_small_loop.yaml
  - ../scenarios/mine_roadway_vehicle.yaml
  - ../scenarios/narrow_corridor.yaml
  - ../scenarios/narrow_corridor_crowd.yaml
  - ../scenarios/narrow_corridor_crowd_short.yaml
  - ../scenarios/narrow_corridor_fault_blackout.yaml
  - ../scenarios/narrow_corridor_fault_bump.yaml
  - ../scenarios/narrow_corridor_fault_drops.yaml
  - ../scenarios/narrow_corridor_fault_dust.yaml
  - ../scenarios/narrow_corridor_fault_packets.yaml
  - ../scenarios/narrow_corridor_fault_stamps.yaml
  - ../scenarios/narrow_corridor_semistatic.yaml
  - ../scenarios/narrow_corridor_short.yaml
  - ../scenarios/parking_garage.yaml
  - ../scenarios/parking_garage_crossing.yaml
  - ../scenarios/parking_garage_short.yaml
  - ../scenarios/simple_loop.yaml
  - ../scenarios/simple_loop_short.yaml
seeds: [0, 1, 2]
duration_s: 30.0
grid:
  mapping.keyframe_distance_m: [0.3, 1.0]
objective: {metric: ate_rmse_m, over: worst}
