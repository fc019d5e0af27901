"""SLAM accuracy per scenario x seed on simulated sequences: ATE, path-length deviation, odometry length error, loops.

Run: ``.venv/bin/python benchmarks/accuracy_seeds.py --scenarios narrow_corridor_short,loop_corridor_short
--seeds 0-4 [--set odometry.max_iterations=10 ...] [--jobs 2] [--json OUT.json]``.

Sequences are simulated once into ``runs/seq/<scenario>_s<seed>`` (seeded: identical scans every time) and
reused; the SLAM runs without map products (trajectory accuracy only), one thread per process. ``--set`` takes
dotted SLAM-config overrides (YAML values). Prints one row per run and the worst per scenario:
ATE RMSE (SE(3)-aligned) in m and % of the true path, length deviation %, odometry (front end alone, as
integrated by the pipeline) ATE and length error %, loops accepted / false (0.5 m / 2 deg from truth), scans/s;
with ``--peers kiss-icp,genz-icp`` each peer's ATE on the same scans (same first-pose anchoring) and how many seeds
LegoSM beats it on.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def parse_seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            out += list(range(int(a), int(b) + 1))
        else:
            out.append(int(part))
    return out


def overrides(sets: list[str]) -> dict:
    """``--set`` items as a nested override tree, map products off (trajectory accuracy only)."""
    from sim.bench.cli import set_overrides

    tree = set_overrides(sets)
    tree.setdefault("maps", {}).setdefault("enabled", False)
    return tree


def sequence(name: str, seed: int) -> Path:
    from sim.bench.scenario import load_scenario
    from sim.bench.simulate import simulate_once

    out = ROOT / "runs" / "seq" / f"{name}_s{seed}"
    if not (out / "sequence.yaml").is_file():
        sc = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
        simulate_once(sc.model_copy(update={"seed": seed}), out, progress=False)
    return out


def one(job) -> dict:
    name, seed, tree, peers = job
    from legosm.io.loops import read_loops_csv
    from legosm.io.sequence import SequenceReader
    from legosm.metrics.loops import loop_errors
    from legosm.metrics.trajectory import ate
    from legosm.runner import run_slam
    from sim.bench.scenario import load_scenario

    seq = SequenceReader(sequence(name, seed))
    cfg = load_scenario(ROOT / "scenarios" / f"{name}.yaml").slam_config(tree)  # the scenario's slam:, then --set
    gt = seq.ground_truth
    with tempfile.TemporaryDirectory() as tmp:
        res = run_slam(seq, Path(tmp) / "out", cfg, progress=False, initial_pose=gt.poses[0])
        err_m, err_deg = loop_errors(read_loops_csv(Path(tmp) / "out" / "loops.csv"), gt)
    Lg = gt.path_length()
    est, odo = res.trajectory, res.odometry
    row = {"scenario": name, "seed": seed, "path_m": Lg,
           "ate_m": ate(gt, est).rmse, "len_dev_pct": 100 * (est.path_length() - Lg) / Lg,
           "odo_ate_m": ate(gt, odo).rmse, "odo_len_pct": 100 * (odo.path_length() - Lg) / Lg,
           "scans_per_s": res.timing["scans_per_s"], "loops": len(res.loops),
           "loops_false": int(np.count_nonzero((err_m > 0.5) | (err_deg > 2.0)))}
    row["ate_pct"] = 100 * row["ate_m"] / Lg
    if peers:
        from sim.bench.peers import run_peer

        for pname in peers:
            traj, _ = run_peer(pname, seq, gt.poses[0])
            row[f"{pname}_ate_m"] = ate(gt, traj).rmse
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="narrow_corridor_short")
    ap.add_argument("--seeds", default="0-4")
    ap.add_argument("--set", action="append", default=[], help="dotted SLAM-config override, e.g. mapping.knn=5")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--peers", default="", help="comma-separated peers to run on the same scans (kiss-icp,genz-icp)")
    args = ap.parse_args()
    tree = overrides(args.set)
    peers = [p for p in args.peers.split(",") if p]
    jobs = [(n, s, tree, peers) for n in args.scenarios.split(",") for s in parse_seeds(args.seeds)]
    for n, s, *_ in jobs:  # simulate serially first (the simulator uses both cores itself)
        sequence(n, s)
    with ProcessPoolExecutor(args.jobs) as ex:
        rows = list(ex.map(one, jobs))
    hdr = f"{'scenario':28s} {'seed':>4s} {'path':>6s} {'ATE m':>8s} {'ATE %':>6s} {'len %':>7s} " \
          f"{'odoATE':>7s} {'odoLen%':>7s} {'loops':>5s} {'false':>5s} {'sc/s':>5s}"
    print(hdr)
    for r in rows:
        print(f"{r['scenario']:28s} {r['seed']:4d} {r['path_m']:6.1f} {r['ate_m']:8.4f} {r['ate_pct']:6.3f} "
              f"{r['len_dev_pct']:+7.3f} {r['odo_ate_m']:7.3f} {r['odo_len_pct']:+7.2f} {r['loops']:5d} "
              f"{r['loops_false']:5d} {r['scans_per_s']:5.1f}"
              + "".join(f"  {p} {r[p + '_ate_m']:.4f}" for p in peers))
    for n in dict.fromkeys(r["scenario"] for r in rows):
        rs = [r for r in rows if r["scenario"] == n]
        print(f"worst {n:22s} ATE {max(r['ate_pct'] for r in rs):.3f} %  len {max(abs(r['len_dev_pct']) for r in rs):.3f} %"
              f"  odo len {max(abs(r['odo_len_pct']) for r in rs):.2f} %  false {sum(r['loops_false'] for r in rs)}"
              f"  min sc/s {min(r['scans_per_s'] for r in rs):.1f}"
              + "".join(f"  beats {p} {sum(r['ate_m'] < r[p + '_ate_m'] for r in rs)}/{len(rs)}" for p in peers))
    if args.json:
        args.json.write_text(json.dumps({"overrides": tree, "rows": rows}, indent=1))


if __name__ == "__main__":
    sys.exit(main())
