"""Re-score the maps of finished bench runs with the current map code and config, without re-running SLAM.

The map stage (ground, SOR, OctoMap, grid) and its scoring change far more often than the SLAM trajectory
under it. Each run folder (``legosm-bench run`` or ``regress``: ``sequence/``, ``map_keyframes.npz``,
``trajectory.tum``) is rebuilt from its map keyframes exactly as ``legosm-bench run`` builds it (SE(3)-aligned
and as built), scored against the truth, and for scenes with moving objects, every dynamic filter side by side.
Prints one row per run and the worst over each scenario's seeds; ``--json OUT`` writes the rows.

    .venv/bin/python benchmarks/rescore_maps.py runs/regress [--jobs 2] [--set maps.octomap.prob_hit=0.55]
"""
from __future__ import annotations

import argparse
import json
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

KEYS = ("grid_precision", "grid_recall", "grid_iou", "static_obstacle_recall", "dynamic_ghost_cells",
        "grid_recall_as_built", "objects_missing", "dynamic_sa", "dynamic_da", "dynamic_aa", "dufomap_aa")
LOWER = {"dynamic_ghost_cells", "objects_missing"}


def rescore(job) -> dict:
    run, overrides = job
    from legosm.config import LegoSMConfig
    from legosm.io.sequence import SequenceReader
    from legosm.io.tum import read_tum
    from legosm.maps import build_map_products
    from legosm.maps.pointcloud import MapKeyframes
    from sim.bench.run import dynamic_metrics
    from sim.truth.map_scoring import aligned_products, map_truth, score_maps

    run = Path(run)
    cfg = LegoSMConfig().with_overrides(overrides) if overrides else LegoSMConfig()
    mc = cfg.maps
    seq = SequenceReader(run / "sequence")
    kf = MapKeyframes.load(run / "map_keyframes.npz")
    truth = map_truth(seq, mc.grid.band_m, mc.grid.resolution_m, kf, mc.max_range_m, cfg.projection.min_range_m)
    aligned = aligned_products(kf, read_tum(run / "trajectory.tum"), seq.ground_truth, mc)
    s = score_maps(aligned, truth, mc.grid.band_m)
    built = score_maps(build_map_products(kf, mc), truth, mc.grid.band_m)
    row = {"run": str(run), **{k: s[k] for k in KEYS if k in s}, "grid_recall_as_built": built["grid_recall"],
           "objects_missing_names": s["objects_missing_names"]}
    d = dynamic_metrics(seq, aligned.keyframes, cfg, truth)
    if d.get("dynamic_filtering"):
        row.update({k: v for k, v in d.items() if k != "dynamic_score_s"})
    return row


def _overrides(items) -> dict:
    import yaml

    from legosm.presets import nested_overrides

    return nested_overrides({k: yaml.safe_load(v) for k, v in (i.split("=", 1) for i in items)}) if items else {}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("root", help="a run folder, or a folder of <scenario>/seed<k>/ runs")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    root = Path(a.root)
    runs = [root] if (root / "map_keyframes.npz").exists() else sorted(p.parent for p in root.glob("*/seed*/map_keyframes.npz"))
    ov = _overrides(a.set)
    with ProcessPoolExecutor(a.jobs) as ex:
        rows = list(ex.map(rescore, [(str(r), ov) for r in runs]))
    head = "".join(f"{k[:12]:>13s}" for k in KEYS)
    print(f"{'run':42s}{head}")
    by_scene: dict[str, list] = {}
    for r in rows:
        name = "/".join(Path(r["run"]).parts[-2:])
        by_scene.setdefault(Path(r["run"]).parent.name, []).append(r)
        print(f"{name:42s}" + "".join(_cell(r.get(k)) for k in KEYS))
    print("\nworst over seeds")
    for scene, rs in by_scene.items():
        cells = []
        for k in KEYS:
            v = [r[k] for r in rs if r.get(k) is not None]
            cells.append(_cell((max(v) if k in LOWER else min(v)) if v else None))
        print(f"{scene + f' ({len(rs)})':42s}" + "".join(cells))
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1, default=float) + "\n")


def _cell(v) -> str:
    if v is None:
        return f"{'-':>13s}"
    return f"{v:13.3f}" if isinstance(v, float) else f"{v:>13}"


if __name__ == "__main__":
    main()
