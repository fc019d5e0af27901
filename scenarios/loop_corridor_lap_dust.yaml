# Drift beyond the search radius (issue 21): one lap of the loop corridor and 20 m on with a LiDAR in thick dust
# (8 m range, 3 cm noise, 50 % drop-out). Along a 2 m corridor 8 m of range leaves the travel to a few metres of
# wall texture, so the odometry drifts along the straights; when the drift at the return exceeds LeGO-LOAM's 7 m
# search radius, only a place recogniser (SegMatch) can find the revisit.
description: Loop corridor lap with a LiDAR in thick dust (8 m range, 3 cm noise, 50 % drop-out), about 141 m
world: loop_corridor
seed: 0
duration_s: 135.0
robot:
  start: {x: 0.0, y: -11.35, yaw_deg: 0.0}
  route: [[0.0, -11.35], [18.85, -11.35], [18.85, 11.35], [-18.85, 11.35], [-18.85, -11.35], [0.0, -11.35],
          [20.0, -11.35]]
  speed_mps: 1.2
  lidar_height_m: 0.35
lidar:
  model: vlp16
  max_range_m: 8.0
  noise_sigma_m: 0.03
  noise_clip_m: 0.06
  dropout_prob: 0.5
slam:
  loop_method: both

expect:
  ate_rmse_pct: {max: 1.0}      # dusty LiDAR: 1 % of the path, still enough to find the way back
  loops_false: {max: 0}         # one false loop bends the whole map
  loops_true: {min: 1}          # the lap closes at every seed, or the drift stays in the map
