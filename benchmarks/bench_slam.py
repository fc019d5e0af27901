"""LeGO-LOAM speed per stage and accuracy per world, for loop methods none / euclidean, beside KISS-ICP.

Run: ``.venv/bin/python benchmarks/bench_slam.py [--scenarios a,b] [--loops none,euclidean] [--no-peer]``.
Sequences are simulated once into ``runs/bench/<scenario>/sequence`` (seeded: identical scans every
time) and reused. Prints a speed table (median / p95 ms per stage, scans/s on one core) and an
accuracy table (ATE RMSE after SE(3) alignment, RPE over 1 scan, estimated vs true path length,
end drift). KISS-ICP (``pip install kiss-icp``) is an optional peer on the same scans.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from legosm.config import LegoSMConfig  # noqa: E402
from legosm.io.sequence import SequenceReader  # noqa: E402
from legosm.metrics.trajectory import ate, end_drift, rpe  # noqa: E402
from legosm.pipeline import STAGES  # noqa: E402
from legosm.runner import run_slam  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = "loop_corridor_short,mine_roadway_short,parking_garage_short,narrow_corridor_short"


def sequence_for(name: str, out: Path) -> SequenceReader:
    from sim.bench.scenario import load_scenario
    from sim.bench.simulate import simulate_once

    return SequenceReader(simulate_once(load_scenario(ROOT / "scenarios" / f"{name}.yaml"), out / name / "sequence",
                                        progress=True))


def accuracy_row(name, method, gt, est, sps):
    a = ate(gt, est)
    rt, rr = rpe(gt, est, 1)
    d_m, d_deg = end_drift(gt, est)
    L, Lg = est.path_length(), gt.path_length()
    return [name, method, f"{a.rmse:.3f}", f"{100 * a.rmse / Lg:.2f}", f"{rt.rmse * 1000:.1f}", f"{rr.rmse:.3f}",
            f"{L:.1f} / {Lg:.1f}", f"{100 * (L - Lg) / Lg:+.1f}", f"{d_m:.3f} / {d_deg:.2f}", f"{sps:.1f}"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default=DEFAULT)
    ap.add_argument("--loops", default="none,euclidean")
    ap.add_argument("--no-peer", action="store_true", help="skip KISS-ICP")
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "bench")
    args = ap.parse_args()
    console = Console()
    speed = Table(title="LeGO-LOAM per stage, median / p95 ms (one core)")
    speed.add_column("scenario")
    speed.add_column("loop")
    for s in STAGES:
        speed.add_column(s, justify="right")
    speed.add_column("scans/s", justify="right")
    acc = Table(title="accuracy against ground truth")
    for c in ("scenario", "method", "ATE m", "ATE %", "RPE mm", "RPE deg", "length est / true m", "length %",
              "end drift m / deg", "scans/s"):
        acc.add_column(c, justify="left" if c in ("scenario", "method") else "right")
    for name in args.scenarios.split(","):
        seq = sequence_for(name, args.out)
        gt = seq.ground_truth
        for loop in args.loops.split(","):
            cfg = LegoSMConfig().with_overrides({"loop": {"method": loop}})
            res = run_slam(seq, None, cfg, progress=False)
            t = res.timing
            speed.add_row(name, loop, *[f"{t[s]['median_ms']:.1f} / {t[s]['p95_ms']:.1f}" if s in t else "-"
                                        for s in STAGES], f"{t['scans_per_s']:.1f}")
            acc.add_row(*accuracy_row(name, f"legosm {loop} ({len(res.loops)} loops)", gt, res.trajectory,
                                      t["scans_per_s"]))
            if loop == args.loops.split(",")[0]:
                acc.add_row(*accuracy_row(name, "legosm odometry only", gt, res.odometry, t["scans_per_s"]))
        if not args.no_peer:
            from legosm.errors import LegosmError
            from sim.bench.peers import run_peer

            try:
                traj, sps = run_peer("kiss-icp", seq)
            except LegosmError as exc:
                console.print(f"{exc}: peer column skipped")
                args.no_peer = True
            else:
                acc.add_row(*accuracy_row(name, "KISS-ICP", gt, traj, sps))
    console.print(speed)
    console.print(acc)


if __name__ == "__main__":
    main()
