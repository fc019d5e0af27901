"""Loop closure on the bench worlds: none / euclidean (LeGO-LOAM) / both (LeGO-LOAM-SM), the paper's tables.

Run: ``.venv/bin/python benchmarks/bench_loops.py [--scenarios loop_corridor,parking_garage]
[--seeds 0,1,2] [--methods none,euclidean,both] [--jobs 2]``.

Every scenario x seed is simulated once into ``runs/bench-loops/<scenario>-seed<k>/sequence``
(seeded: the same scans every time) and each method runs on it in a worker process (one core each).
Prints, per run: trajectory length and deviation (paper Table 1), ATE max/min/mean/std/RMSE and RPE
over one scan (Table 2), return-to-start error x/y/z and roll/pitch/yaw (Table 3), loops accepted /
true / false and recall against the truth loop pairs (< 3 m, > 30 s), and SegMatch's time per
keyframe. Merges the rows into ``runs/bench-loops/results.json``.
"""
from __future__ import annotations

import argparse
import json
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "runs" / "bench-loops"
DEFAULT = "loop_corridor_revisit,loop_corridor_lap_degraded,loop_corridor,parking_garage"


def _sequence(name: str, seed: int) -> Path:
    from sim.bench.scenario import load_scenario
    from sim.bench.simulate import simulate_once

    return simulate_once(load_scenario(ROOT / "scenarios" / f"{name}.yaml", {"seed": seed}),
                         OUT / f"{name}-seed{seed}" / "sequence")


def run_one(job) -> dict:
    """SLAM with one loop method on one sequence, scored against its truth."""
    name, seed, method = job
    from legosm.config import LegoSMConfig
    from legosm.io.loops import read_loops_csv
    from legosm.io.sequence import SequenceReader
    from legosm.metrics.loops import score_loops
    from legosm.metrics.trajectory import ate, end_drift, end_drift_components, rpe
    from legosm.runner import run_slam
    from sim.truth.loops import true_loop_pairs

    seq = SequenceReader(_sequence(name, seed))
    out = OUT / f"{name}-seed{seed}" / method
    res = run_slam(seq, out, LegoSMConfig().with_overrides({"loop": {"method": method}}), progress=False,
                   overwrite=True)
    gt, est = seq.ground_truth, res.trajectory
    a = ate(gt, est)
    rt, rr = rpe(gt, est, 1)
    drift_m, drift_deg = end_drift(gt, est)
    pairs = true_loop_pairs(gt.stamps, gt.positions_xyz)
    loops = read_loops_csv(out / "loops.csv")
    score = score_loops(loops, gt, pairs.query_scans)
    timing = res.timing
    n_kf = max(int(json.loads((out / "timing.json").read_text())["keyframes"]), 1)
    loop_ms = timing.get("loop", {})
    row = {"scenario": name, "seed": seed, "method": method,
           "length_est_m": est.path_length(), "length_gt_m": gt.path_length(),
           "ate_rmse_m": a.rmse, "ate_mean_m": a.mean, "ate_std_m": a.std, "ate_min_m": a.min, "ate_max_m": a.max,
           "rpe_trans_rmse_m": rt.rmse, "rpe_rot_rmse_deg": rr.rmse, "end_drift_m": drift_m,
           "end_drift_deg": drift_deg, **{f"return_{k}": v for k, v in end_drift_components(gt, est).items()},
           **score.as_dict(), "scans_per_s": timing.get("scans_per_s", 0.0),
           "loop_ms_median": loop_ms.get("median_ms", 0.0), "loop_ms_p95": loop_ms.get("p95_ms", 0.0),
           "segmatch_ms_per_keyframe": res.counters.get("segmatch_ms", 0.0) / n_kf,
           "loops_by_method": {m: int(np.sum(loops.method == m)) for m in np.unique(loops.method)},
           "false_by_method": {m: int(np.sum((loops.method == m) & ~score.per_loop_true))
                               for m in np.unique(loops.method)}}
    row["length_deviation_m"] = row["length_est_m"] - row["length_gt_m"]
    return row


def _tables(rows: list[dict]) -> None:
    from rich.console import Console
    from rich.table import Table

    con = Console(width=200)
    specs = [
        ("Table 1: trajectory length", ["length_gt_m", "length_est_m", "length_deviation_m"]),
        ("Table 2: ATE (m) and RPE over 1 scan",
         ["ate_max_m", "ate_min_m", "ate_mean_m", "ate_std_m", "ate_rmse_m", "rpe_trans_rmse_m", "rpe_rot_rmse_deg"]),
        ("Table 3: return-to-start error",
         ["return_x_m", "return_y_m", "return_z_m", "return_roll_deg", "return_pitch_deg", "return_yaw_deg"]),
        ("Loops (true = constraint within 0.5 m / 2 deg of truth)",
         ["loops_accepted", "loops_true", "loops_false", "loop_recall", "loop_windows", "loop_error_max_m",
          "segmatch_ms_per_keyframe", "scans_per_s"]),
    ]
    for title, cols in specs:
        t = Table(title=title)
        for c in ["scenario", "seed", "method", *cols]:
            t.add_column(c, justify="left" if c in ("scenario", "method") else "right")
        for r in rows:
            vals = [f"{r[c]:.3f}" if isinstance(r[c], float) else str(r[c]) for c in cols]
            t.add_row(r["scenario"], str(r["seed"]), r["method"], *vals)
        con.print(t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default=DEFAULT)
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--methods", default="none,euclidean,both")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    names, seeds = args.scenarios.split(","), [int(s) for s in args.seeds.split(",")]
    OUT.mkdir(parents=True, exist_ok=True)
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:  # simulate first, one process per sequence
        list(pool.map(_sequence, *zip(*[(n, s) for n in names for s in seeds])))
        rows = list(pool.map(run_one, [(n, s, m) for n in names for s in seeds for m in args.methods.split(",")]))
    # results.json keeps every (scenario, seed, method) measured so far; this run's rows replace older ones.
    path = OUT / "results.json"
    old = json.loads(path.read_text()) if path.is_file() else []
    key = {(r["scenario"], r["seed"], r["method"]) for r in rows}
    merged = [r for r in old if (r["scenario"], r["seed"], r["method"]) not in key] + rows
    path.write_text(json.dumps(merged, indent=1) + "\n")
    _tables(rows)


if __name__ == "__main__":
    main()
