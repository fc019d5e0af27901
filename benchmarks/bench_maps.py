"""Map products on the bench worlds: grid accuracy, dynamic-obstacle filtering, Table 4 dimensions, Table 5 storage.

Run: ``.venv/bin/python benchmarks/bench_maps.py [--scenarios narrow_corridor_short,parking_garage_short]
[--seeds 0] [--jobs 2] [--variants]``.

Every scenario x seed is simulated once into ``runs/bench-maps/<scenario>-seed<k>/sequence``, then
``legosm slam`` runs on it with the scenario's loop method and the first true pose as the initial pose
(the map is then in the world frame the truth grid uses). The map is scored after the trajectory's
SE(3) alignment (as ATE; ``sim.truth.map_scoring.score_run``), and also as built (anchored at the start:
the "start" columns). Prints per run: grid IoU / precision / recall / F1 against the truth grid of
the same height band, ghost cells and static-obstacle recall (``--variants``: also with SOR and
free-space clearing switched off), the Table 4 dimensions of the corridor and obstacles, the Table 5
storage, the ATE and the time the map products took. Merges the
rows into ``runs/bench-maps/results.json``.
"""
from __future__ import annotations

import argparse
import json
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "runs" / "bench-maps"
DEFAULT = "narrow_corridor_short,narrow_corridor,parking_garage_short,loop_corridor_short,mine_roadway_short"


def run_one(job) -> dict:
    name, seed, variants = job
    from legosm.io.sequence import SequenceReader
    from legosm.metrics.trajectory import ate
    from legosm.runner import run_slam
    from sim.bench.scenario import load_scenario
    from sim.bench.simulate import simulate_once
    from sim.truth.map_scoring import VARIANTS, map_truth, score_run, storage_bytes

    scenario = load_scenario(ROOT / "scenarios" / f"{name}.yaml", {"seed": seed})
    seq = SequenceReader(simulate_once(scenario, OUT / f"{name}-seed{seed}" / "sequence"))
    out = OUT / f"{name}-seed{seed}" / "slam"
    cfg = scenario.slam_config()
    res = run_slam(seq, out, cfg, progress=False, overwrite=True, initial_pose=seq.ground_truth.poses[0])
    kf = res.maps.keyframes
    truth = map_truth(seq, cfg.maps.grid.band_m, cfg.maps.grid.resolution_m, kf, cfg.maps.max_range_m)
    s = score_run(seq, kf, res.trajectory, cfg.maps, align="se3", variants=list(VARIANTS) if variants else None,
                  truth=truth)
    start = score_run(seq, kf, res.trajectory, cfg.maps, align="start", truth=truth, products=res.maps)
    timing = json.loads((out / "timing.json").read_text())
    row = {"scenario": name, "seed": seed, "duration_s": float(seq.stamps[-1] - seq.stamps[0]),
           "ate_rmse_m": ate(seq.ground_truth, res.trajectory).rmse, **s, **storage_bytes(out),
           "start_anchored": {k: start[k] for k in ("grid_iou", "grid_precision", "grid_recall", "grid_f1",
                                                    "dynamic_ghost_cells", "static_obstacle_recall")},
           "maps_s": sum(res.maps.timing_s.values()), "maps_timing_s": res.maps.timing_s,
           "octree_leaves": timing["maps"]["octree_leaves"], "map_keyframes": len(kf)}
    return row


def _fmt(x, nd=3):
    return "-" if x is None or x != x else f"{x:.{nd}f}"


def _tables(rows: list[dict]) -> None:
    from rich.console import Console
    from rich.table import Table

    con = Console()
    t = Table(title="Grid vs truth (one-cell tolerance; IoU strict), dynamic filtering, storage, build time")
    for c in ("scenario", "seed", "ATE m", "IoU", "P", "R", "F1", "ghosts", "static R", "start IoU / static R / ghosts",
              "pcd kB", "bt kB", "grid kB", "pcd/grid", "maps s", "kf"):
        t.add_column(c)
    for r in rows:
        ratio = r["bytes_pcd"] / r["bytes_grid"] if r.get("bytes_grid") else float("nan")
        st = r["start_anchored"]
        t.add_row(r["scenario"], str(r["seed"]), _fmt(r["ate_rmse_m"]), _fmt(r["grid_iou"]), _fmt(r["grid_precision"]),
                  _fmt(r["grid_recall"]), _fmt(r["grid_f1"]), str(r["dynamic_ghost_cells"]),
                  _fmt(r["static_obstacle_recall"]),
                  f"{_fmt(st['grid_iou'])} / {_fmt(st['static_obstacle_recall'])} / {st['dynamic_ghost_cells']}",
                  _fmt(r["bytes_pcd"] / 1e3, 0), _fmt(r["bytes_octomap"] / 1e3, 1),
                  _fmt(r["bytes_grid"] / 1e3, 1), _fmt(ratio, 0), _fmt(r["maps_s"], 1), str(r["map_keyframes"]))
    con.print(t)
    d = Table(title="Table 4: dimensions from the built map (face line fits), metres")
    for c in ("scenario", "seed", "object", "true L", "est L", "err L", "true W", "est W", "err W", "sides"):
        d.add_column(c)
    for r in rows:
        for n, v in r["dimensions"].items():
            d.add_row(r["scenario"], str(r["seed"]), n, _fmt(v["true_length_m"]), _fmt(v["length_m"]),
                      _fmt(v["length_error_m"]), _fmt(v["true_width_m"]), _fmt(v["width_m"]), _fmt(v["width_error_m"]),
                      " ".join(f"{k}:{m[0]}" for k, m in v["methods"].items()))
    con.print(d)
    if any("variants" in r for r in rows):
        v = Table(title="Dynamic-obstacle filtering: SOR and free-space clearing on / off")
        for c in ("scenario", "seed", "variant", "IoU", "P", "R", "ghosts", "static R"):
            v.add_column(c)
        for r in rows:
            for name, s in r.get("variants", {}).items():
                v.add_row(r["scenario"], str(r["seed"]), name, _fmt(s["grid_iou"]), _fmt(s["grid_precision"]),
                          _fmt(s["grid_recall"]), str(s["dynamic_ghost_cells"]), _fmt(s["static_obstacle_recall"]))
        con.print(v)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", default=DEFAULT)
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--variants", action="store_true", help="also score SOR / clearing switched off")
    args = ap.parse_args()
    jobs = [(n, int(s), args.variants) for n in args.scenarios.split(",") for s in args.seeds.split(",")]
    with ProcessPoolExecutor(max_workers=args.jobs) as ex:
        rows = list(ex.map(run_one, jobs))
    _tables(rows)
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / "results.json"
    old = json.loads(path.read_text()) if path.exists() else []
    keep = [r for r in old if (r["scenario"], r["seed"]) not in {(j[0], j[1]) for j in jobs}]
    path.write_text(json.dumps(keep + rows, indent=1, default=float) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
