"""legosm beside KISS-ICP on the same cached sequences: scans/s, latency, stages, map products, SegMatch, peak RSS.

Run: ``.venv/bin/python benchmarks/bench_speed.py [--scenarios a,b] [--seed 0] [--no-peer] [--no-maps]``.
Each scenario runs in its own child process (so its peak RSS is its own), on one core (OMP / BLAS threads 1):
the sequence is simulated once into ``runs/seq/<scenario>_s<seed>`` (shared with accuracy_seeds.py), then
``legosm slam --loop both`` (mapping included), then the map products of its keyframes, then KISS-ICP
(``pip install kiss-icp``) on the same scans in the same process. Prints per world: scans/s and the per-scan
latency (median, p95, p99 ms), the ratio legosm / KISS-ICP, the per-stage medians, the map products' seconds,
SegMatch ms per keyframe and the peak RSS. Timings are measured here, never asserted in tests.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ("narrow_corridor_short,loop_corridor_short,simple_loop_short,parking_garage_short,mine_roadway_short,"
           "loop_corridor_return_short")
def measure(name: str, seed: int, peer: bool, maps: bool) -> dict:
    """Every figure of one scenario, in this process."""
    import resource

    from accuracy_seeds import sequence  # benchmarks/ is this script's directory: its simulated-sequence cache

    from legosm.config import LegoSMConfig
    from legosm.io.sequence import SequenceReader
    from legosm.pipeline import STAGES, LegoSM

    seq = SequenceReader(sequence(name, seed))
    scans = [seq[i] for i in range(len(seq))]  # read before timing
    stamps = np.asarray(seq.stamps, dtype=np.float64)
    pipe = LegoSM(LegoSMConfig().with_overrides({"loop": {"method": "both"}}), seq.sensor)
    lat = []
    t0 = time.perf_counter()
    for s, t in zip(scans, stamps):
        t1 = time.perf_counter()
        pipe.process(s, float(t))
        lat.append(1e3 * (time.perf_counter() - t1))
    wall = time.perf_counter() - t0
    timing = pipe.timing()
    row = {
        "scenario": name, "seed": seed, "scans": len(scans), "duration_s": float(stamps[-1] - stamps[0]),
        "scans_per_s": len(scans) / wall, "median_ms": float(np.median(lat)),
        "p95_ms": float(np.percentile(lat, 95)), "p99_ms": float(np.percentile(lat, 99)),
        "stages_ms": {k: timing[k]["median_ms"] for k in STAGES if k in timing and k != "total"},
        "keyframes": len(pipe.keyframes),
        "segmatch_ms_per_keyframe": pipe.counters.get("segmatch_ms", 0.0) / max(len(pipe.keyframes), 1),
    }
    if maps:
        from legosm.maps.products import build_map_products

        kf = pipe.map_keyframes()
        t1 = time.perf_counter()
        products = build_map_products(kf, pipe.config.maps)
        row["maps_s"] = time.perf_counter() - t1
        row["maps_stages_s"] = {k: float(v) for k, v in products.timing_s.items()}
    if peer:
        from legosm.errors import LegosmError
        from sim.bench.peers import run_peer

        try:
            _, sps = run_peer("kiss-icp", seq)
            row["kiss_scans_per_s"] = sps
        except LegosmError as exc:
            row["kiss_error"] = str(exc)
    row["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default=DEFAULT)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-peer", action="store_true", help="skip KISS-ICP")
    ap.add_argument("--no-maps", action="store_true", help="skip the map products")
    ap.add_argument("--json", type=Path, default=None, help="also write the rows here")
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)  # child: one scenario, JSON on stdout
    args = ap.parse_args()
    if args.one:
        print(json.dumps(measure(args.one, args.seed, not args.no_peer, not args.no_maps)))
        return 0
    rows = []
    for name in args.scenarios.split(","):
        cmd = [sys.executable, __file__, "--one", name, "--seed", str(args.seed)]
        cmd += ["--no-peer"] * args.no_peer + ["--no-maps"] * args.no_maps
        out = subprocess.run(cmd, capture_output=True, text=True)
        if out.returncode != 0:
            print(f"{name}: failed\n{out.stderr.strip().splitlines()[-1] if out.stderr.strip() else ''}")
            continue
        rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
        _print_row(rows[-1], header=len(rows) == 1)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


def _print_row(r: dict, header: bool) -> None:
    if header:
        print(f"{'scenario':28s} {'scans':>5s} {'sc/s':>6s} {'med':>6s} {'p95':>6s} {'p99':>6s} {'kiss':>6s} "
              f"{'ratio':>5s} {'maps s':>7s} {'SM ms/kf':>8s} {'RSS MB':>7s}  stage medians ms")
    kiss = r.get("kiss_scans_per_s")
    ratio = "-" if kiss is None else f"{r['scans_per_s'] / kiss:.2f}"
    print(f"{r['scenario']:28s} {r['scans']:5d} {r['scans_per_s']:6.1f} {r['median_ms']:6.1f} {r['p95_ms']:6.1f} "
          f"{r['p99_ms']:6.1f} {kiss if kiss is None else round(kiss, 1)!s:>6s} "
          f"{ratio:>5s} "
          f"{r.get('maps_s', float('nan')):7.1f} {r['segmatch_ms_per_keyframe']:8.1f} {r['peak_rss_mb']:7.0f}  "
          + " ".join(f"{k[:5]} {v:.1f}" for k, v in r["stages_ms"].items()))


if __name__ == "__main__":
    sys.exit(main())
