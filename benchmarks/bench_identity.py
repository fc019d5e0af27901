"""Bit-identity check of bench runs across a refactor: run a set of (scenario, seed) bench runs and store every
metric (timings excluded) plus a SHA-256 of each output product; compare against a stored snapshot.

    python benchmarks/bench_identity.py --write before.json                # on the old commit
    python benchmarks/bench_identity.py --compare before.json --write after.json   # on the new one

Each run is ``python -m <module> run SCENARIO --seed N --out DIR --quiet`` in its own process (``--module``:
the bench CLI module, ``sim.bench.cli`` by default). Prints one line per run and, with ``--compare``, every metric or
file that differs; exits 1 if any does.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# The CI scenarios (tests/integration/test_bench_short.py) plus one short run of every other bundled world.
RUNS = [("narrow_corridor_short", 0), ("narrow_corridor_short", 1), ("loop_corridor_return_short", 0),
        ("loop_corridor_short_vehicle", 3), ("loop_corridor_short", 0), ("simple_loop_short", 0),
        ("parking_garage_short", 0), ("mine_roadway_short", 0), ("calibration_room", 0)]
# Wall-clock figures: they differ run to run by nature (the registry's timing metrics, phase times, and any key
# that names a duration or a rate of the machine).
TIMING_KEYS = ("scans_per_s", "sim_realtime_factor", "wall", "time_s", "_ms", "per_s", "seconds", "rss",
               "map_build_s", "map_score_s", "phase_s.")
PRODUCTS = ("trajectory.tum", "odometry.tum", "loops.csv", "map.pcd", "octomap.bt", "grid.pgm", "grid.yaml",
            "ground_truth.tum", "truth_grid.pgm")


def _is_timing(key: str) -> bool:
    return any(t in key for t in TIMING_KEYS)


def _flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        elif not _is_timing(key):
            out[key] = v
    return out


def snapshot(module: str, runs) -> dict:
    res = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, seed in runs:
            out = Path(tmp) / f"{name}_{seed}"
            t0 = time.perf_counter()
            p = subprocess.run([sys.executable, "-m", module, "run", str(ROOT / "scenarios" / f"{name}.yaml"),
                                "--seed", str(seed), "--out", str(out), "--quiet"], capture_output=True, text=True)
            if not (out / "metrics.json").exists():
                sys.exit(f"{name} seed {seed}: bench run failed (exit {p.returncode}): {p.stderr.strip()[-500:]}")
            metrics = _flatten(json.loads((out / "metrics.json").read_text()))
            files = {f: hashlib.sha256((out / f).read_bytes()).hexdigest() for f in PRODUCTS if (out / f).exists()}
            res[f"{name}@{seed}"] = {"metrics": metrics, "files": files}
            print(f"{name} seed {seed}: {len(metrics)} metrics, {len(files)} files, "
                  f"{time.perf_counter() - t0:.0f} s", flush=True)
    return res


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def compare(before: dict, after: dict) -> list[str]:
    diffs = []
    for run, b in before.items():
        a = after.get(run)
        if a is None:
            diffs.append(f"{run}: missing")
            continue
        for kind in ("metrics", "files"):
            for k in sorted(set(b[kind]) | set(a[kind])):
                if not _same(b[kind].get(k), a[kind].get(k)):
                    diffs.append(f"{run} {kind[:-1]} {k}: {b[kind].get(k)!r} -> {a[kind].get(k)!r}")
    return diffs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", type=Path, help="store this snapshot (JSON)")
    ap.add_argument("--compare", type=Path, help="a stored snapshot to compare against")
    ap.add_argument("--module", default="sim.bench.cli", help="the bench CLI module (default sim.bench.cli)")
    ap.add_argument("--runs", nargs="*", help="NAME@SEED ... (default: the CI scenarios and one per world)")
    ap.add_argument("--snapshot", type=Path, help="compare this stored snapshot instead of running")
    args = ap.parse_args(argv)
    runs = RUNS if not args.runs else [(r.split("@")[0], int(r.split("@")[1])) for r in args.runs]
    if args.snapshot:
        snap = {run: {"metrics": {k: v for k, v in r["metrics"].items() if not _is_timing(k)}, "files": r["files"]}
                for run, r in json.loads(args.snapshot.read_text()).items()}
    else:
        snap = snapshot(args.module, runs)
    if args.write:
        args.write.write_text(json.dumps(snap, indent=1, sort_keys=True))
    if args.compare:
        before = {run: {"metrics": {k: v for k, v in r["metrics"].items() if not _is_timing(k)}, "files": r["files"]}
                  for run, r in json.loads(args.compare.read_text()).items()}
        diffs = compare(before, snap)
        n = sum(len(v["metrics"]) + len(v["files"]) for v in snap.values())
        print(f"{len(snap)} runs, {n} metrics and files compared: {len(diffs)} differ")
        for d in diffs:
            print("  " + d)
        return 1 if diffs else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
