# The soak run of issue 23: the mine roadway network loop driven five times over (30 minutes of data) with every
# fault family on. Run by hand: `.venv/bin/python benchmarks/soak.py scenarios/mine_roadway_30min_faults.yaml --out runs/soak`
# (peak RSS over time, ATE over time).
description: Mine roadway network loop driven five times (about 1440 m in 30 minutes) with two miners and sensor faults
world: mine_roadway
seed: 0
duration_s: 1800.0
robot:
  start: {x: 5.3, y: 0.5, yaw_deg: 0.0}
  route: [[5.0, 0.5], [160.0, 0.5], [160.0, 25.0], [0.0, 25.0], [0.0, 0.5], [5.0, 0.5], [160.0, 0.5], [160.0, 25.0], [0.0, 25.0], [0.0, 0.5], [5.0, 0.5], [160.0, 0.5], [160.0, 25.0], [0.0, 25.0], [0.0, 0.5], [5.0, 0.5], [160.0, 0.5], [160.0, 25.0], [0.0, 25.0], [0.0, 0.5], [5.0, 0.5], [160.0, 0.5], [160.0, 25.0], [0.0, 25.0], [0.0, 0.5], [5.0, 0.5]]
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
pedestrians:
  - path: [[15.0, 1.3], [75.0, 1.3]]
    speed_mps: [0.8, 1.4]
    count: 2
    mode: back_and_forth
slam:
  loop_method: both
faults:
  drops: {probability: 0.02, bursts: [{at_s: 300.0, scans: 10}, {at_s: 900.0, scans: 20}, {at_s: 1500.0, scans: 10}]}
  blackouts: [{at_s: 450.0, duration_s: 2.0}, {at_s: 1050.0, duration_s: 3.0}, {at_s: 1650.0, duration_s: 2.0}]
  packet_loss: {probability: 0.02, columns_per_packet: 12}
  dust: {rate_per_m: 0.01, min_range_m: 0.5, max_range_m: 5.0}
  multipath: {wet_fraction: 0.05, probability: 0.3, patch_m: 1.0, extra_m: [0.5, 3.0]}
  stamps: {jitter_ms: 2.0, jumps: [{at_s: 600.0, offset_s: 3.0}, {at_s: 1200.0, offset_s: -10.0}],
           duplicates_at_s: [200.0, 800.0, 1400.0], swaps_at_s: [250.0, 850.0, 1450.0]}
  bumps: [{at_s: 360.0, lateral_m: 0.3}, {at_s: 960.0, lateral_m: -0.3}, {at_s: 1560.0, lateral_m: 0.3}]

expect:
  ate_rmse_pct: {max: 0.3}      # the mine's own goal: 3 mm per metre travelled, faults or not
  loops_false: {max: 0}         # a fault must never make a false loop

