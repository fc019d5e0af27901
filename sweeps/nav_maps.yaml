# Built maps for the navigation baseline (issue 25): corridors and two other worlds x 5 seeds x 2 SLAM
# configurations (the default, and 1 m keyframes, which drift more), each run cut to 40 s (~32 m of route).
#   legosm-bench sweep sweeps/nav_maps.yaml --out runs/nav-sweep --jobs 2
#   legosm-bench nav-maps runs/nav-sweep --out runs/navmaps            # the map set (with each run's ATE)
name: nav_maps
scenarios:
  - ../scenarios/narrow_corridor_short.yaml
  - ../scenarios/loop_corridor_short.yaml
  - ../scenarios/mine_roadway_short.yaml
  - ../scenarios/narrow_corridor_fault_dust.yaml
  - ../scenarios/parking_garage_short.yaml
  - ../scenarios/simple_loop_short.yaml
seeds: 5
duration_s: 40.0
configs:
  - {name: default, set: {}}
  - {name: kf1, set: {mapping.keyframe_distance_m: 1.0}}
objective: {metric: ate_rmse_m, over: worst}
