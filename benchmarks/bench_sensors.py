"""SLAM speed and accuracy per sensor preset on an analytic street drive (no MuJoCo): scans/s on one core.

Run: ``.venv/bin/python benchmarks/bench_sensors.py [--presets vlp16,hdl64e,...] [--speed 14] [--scans 40]
[--set projection.max_rings=null ...]``. The scans are cast once per preset (tests/legosm/synthetic.py, the street
of ``synthetic.street``: 14 m wide, boxes every 9 m) before timing; the table gives the points per scan, the
processed range image, scans/s of ``LegoSM.process`` (median stage times in ms), and the end error in % of the path.
Map products off. Pin one core with ``taskset -c 0`` for a clean number.
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _synthetic():
    spec = importlib.util.spec_from_file_location("synthetic", ROOT / "tests" / "legosm" / "synthetic.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main() -> int:
    from legosm.config import LegoSMConfig
    from legosm.lie import se3_exp
    from legosm.pipeline import LegoSM
    from legosm.sensors import SENSOR_PRESETS, sensor_preset
    from sim.bench.cli import set_overrides

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default=",".join(SENSOR_PRESETS))
    ap.add_argument("--speed", type=float, default=14.0, help="m/s (default: %(default)s)")
    ap.add_argument("--scans", type=int, default=40)
    ap.add_argument("--set", action="append", default=[], help="dotted SLAM-config override")
    args = ap.parse_args()
    syn = _synthetic()
    tree = set_overrides(args.set)
    tree.setdefault("maps", {})["enabled"] = False
    cfg = LegoSMConfig().with_overrides(tree, source="--set")
    step = se3_exp(np.array([args.speed * 0.1, 0.0, 0.0, 0.0, 0.0, np.radians(0.3)]))
    room, boxes = syn.street(length_m=args.speed * 0.1 * args.scans + 40.0)
    print(f"{'preset':12s} {'pts/scan':>8s} {'image':>9s} {'scans/s':>7s} {'end %':>6s}  median ms per stage")
    for name in args.presets.split(","):
        spec = sensor_preset(name)
        T, truth, scans = np.eye(4), [], []
        for i in range(args.scans):
            scans.append(syn.cast(spec, T, step, room=room, boxes=boxes, noise_m=0.01, seed=i))
            truth.append(T.copy())
            T = T @ step
        slam = LegoSM(cfg, spec)
        t0 = time.perf_counter()
        for i, s in enumerate(scans):
            slam.process(s, 0.1 * i)
        wall = time.perf_counter() - t0
        truth = np.array(truth)
        est = slam.trajectory().poses
        path = np.sum(np.linalg.norm(np.diff(truth[:, :3, 3], axis=0), axis=1))
        end = 100 * np.linalg.norm(est[-1, :3, 3] - truth[-1, :3, 3]) / path
        stages = {k: v["median_ms"] for k, v in slam.timing().items() if k not in ("scans_per_s", "total")}
        print(f"{name:12s} {np.mean([len(s) for s in scans]):8.0f} {slam.sensor.rings:>4d}x{slam.sensor.columns:<4d} "
              f"{len(scans) / wall:7.1f} {end:6.2f}  " + " ".join(f"{k} {v:.0f}" for k, v in stages.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
