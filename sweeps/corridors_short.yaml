# A small sweep (8 runs, a few minutes on 2 cores): two corridors x 2 seeds x 2 keyframe distances, 10 s each.
#   legosm-bench sweep sweeps/corridors_short.yaml --out runs/sweep-demo
name: corridors_short
scenarios: [../scenarios/loop_corridor_short.yaml, ../scenarios/narrow_corridor_short.yaml]
seeds: [0, 1]
duration_s: 10.0
grid:
  mapping.keyframe_distance_m: [0.3, 1.0]
objective: {metric: ate_rmse_m, over: worst}
