"""LeGO-LOAM-SM on a recording, as a library: open it, run the SLAM, score it against its ground truth.

    python examples/slam_on_a_recording.py RECORDING [OUT]

RECORDING: a sequence folder, a ROS 1/2 bag, a KITTI folder or a Velodyne pcap. Needs only the core install.
"""
import sys

from legosm import LegoSMConfig, evaluate, open_source, run_slam

source = open_source(sys.argv[1])  # sensor: the recording's own; open_source(path, "vlp16") to choose
config = LegoSMConfig()  # defaults; legosm.load_config("my.yaml") reads a config file
result = run_slam(source, out=sys.argv[2] if len(sys.argv) > 2 else None, config=config, progress=False)
print(f"{len(result.trajectory)} poses, {len(result.loops)} loops, {result.timing['scans_per_s']:.1f} scans/s")
if source.ground_truth is not None:
    m = evaluate(source.ground_truth, result.trajectory)
    print(f"ATE {m['ate_rmse_m']:.3f} m ({m['ate_rmse_pct']:.2f} % of {m['length_gt_m']:.1f} m), "
          f"RPE {m['rpe_trans_rmse_m']:.3f} m / {m['rpe_rot_rmse_deg']:.2f} deg")
