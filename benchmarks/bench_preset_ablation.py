"""Which LeGO-LOAM rule costs what: the ``lego-loam`` preset with one field at a time set back to our default.

    python benchmarks/bench_preset_ablation.py scenarios/loop_corridor_revisit.yaml --seed 0 --limit 900 --jobs 2

Simulates the scenario once (into ``--work``, reused), then runs SLAM without loop closure or maps for the preset
and for each variant, and prints ATE RMSE, length error and the odometry's length error and RPE per scan against
the truth. Answers "is it LeGO-LOAM's front end or its loop closure that fails here".
"""
from __future__ import annotations

import argparse
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path


def _variant(args):
    seq, limit, reverted = args
    from legosm import LegoSMConfig, evaluate, open_source, run_slam
    from legosm.metrics.trajectory import associate
    from legosm.presets import LEGO_LOAM, nested_overrides

    ov = {} if reverted == "default" else {f.key: f.value for f in LEGO_LOAM if f.key != reverted}
    ov.update({"maps.enabled": False, "loop.method": "none"})
    cfg = LegoSMConfig().with_overrides(nested_overrides(ov))
    src = open_source(seq)
    res = run_slam(src, None, cfg, progress=False, limit=limit)
    gt = src.ground_truth
    m = evaluate(*associate(gt, res.trajectory))
    mo = evaluate(*associate(gt, res.odometry))
    return reverted, m["ate_rmse_m"], m["length_error_pct"], mo["length_error_pct"], mo["rpe_trans_rmse_m"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--limit", type=int, default=None, help="first N scans only")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--work", default="runs/preset_ablation")
    a = ap.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from legosm.presets import LEGO_LOAM
    from sim.bench.scenario import load_scenario
    from sim.bench.simulate import simulate_once

    sc = load_scenario(a.scenario, {"seed": a.seed})
    seq = simulate_once(sc, Path(a.work) / f"{sc.name}_seed{a.seed}")
    names = ["default", "lego-loam"] + [f.key for f in LEGO_LOAM if not f.key.startswith("loop.")]
    print(f"{sc.name} seed {a.seed}, {a.limit or 'all'} scans, no loop closure; 'default' = ours, 'lego-loam' = the "
          "preset, others = the preset with that field at our default")
    print(f"| {'variant':34s} | ATE RMSE m | length err % | odometry length err % | odometry RPE m/scan |")
    print(f"|{'-' * 36}|---|---|---|---|")
    with ProcessPoolExecutor(a.jobs) as ex:
        for name, ate, le, ole, orpe in ex.map(_variant, [(seq, a.limit, n) for n in names]):
            print(f"| {name:34s} | {ate:10.3f} | {le:12.1f} | {ole:21.1f} | {orpe:19.4f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
