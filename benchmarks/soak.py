"""Long-run soak (issue 23): a 30-minute simulated run with faults on; memory over time and ATE over time.

    python benchmarks/soak.py scenarios/mine_roadway_30min_faults.yaml --out runs/soak [--maps]

Simulates the scenario into ``OUT/sequence`` (reused when already there), then runs the SLAM over it in this
process, as ``legosm slam`` does (ingest plan, LegoSM, optional map products), sampling the process's RSS every
500 scans. Prints and writes ``OUT/soak.md``:

* RSS (MB) and scans/s per 5 simulated minutes, and the peak;
* ATE over time: per 5-minute window, the error of the *online* pose (as estimated at that scan, anchored at the
  true first pose, unaligned) and of the *final* trajectory (after every loop correction, SE(3)-aligned over the
  whole run), RMSE and max; the whole run's ATE RMSE (m and % of the path) and loops true / false.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    import psutil

    from legosm.ingest import plan_ingest
    from legosm.io.sequence import SequenceReader, is_sequence
    from legosm.metrics.trajectory import align_se3
    from legosm.pipeline import LegoSM
    from legosm.runner import build_maps
    from legosm.types import Trajectory
    from sim.bench.scenario import load_scenario
    from sim.bench.simulate import simulate

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--maps", action="store_true", help="also build the map products at the end")
    ap.add_argument("--window-s", type=float, default=300.0)
    ap.add_argument("--max-wall-s", type=float, default=None,
                    help="stop the SLAM after this many wall seconds and report the part it processed")
    a = ap.parse_args()
    sc = load_scenario(a.scenario)
    seq_dir = a.out / "sequence"
    a.out.mkdir(parents=True, exist_ok=True)
    proc = psutil.Process()
    t0 = time.perf_counter()
    if not is_sequence(seq_dir):
        simulate(sc, seq_dir, progress=False)
    sim_s = time.perf_counter() - t0
    seq = SequenceReader(seq_dir)
    cfg = sc.slam_config()
    truth = seq.true_poses()
    pipe = LegoSM(cfg, seq.sensor, initial_pose=truth[0])
    plan = plan_ingest(seq.stamps, seq.sensor.period_s, cfg.ingest)
    samples = []  # (scan k, true time s, rss MB, wall s)
    online = np.empty((len(plan), 4, 4))
    t1 = time.perf_counter()
    done = 0
    for k, (i, t) in enumerate(zip(plan.order.tolist(), plan.stamps.tolist())):
        est = pipe.process(seq[i], t, source_index=i)
        online[k] = pipe.world_pose(est)
        done = k + 1
        last = k == len(plan) - 1 or (a.max_wall_s is not None and time.perf_counter() - t1 > a.max_wall_s)
        if k % 500 == 0 or last:
            samples.append((k, float(seq.true_stamps[i] - seq.true_stamps[0]), proc.memory_info().rss / 2**20,
                            time.perf_counter() - t1))
            print(f"scan {k}/{len(plan)}  t {samples[-1][1]:.0f} s  RSS {samples[-1][2]:.0f} MB  "
                  f"wall {samples[-1][3]:.0f} s  loops {len(pipe.loops)}", flush=True)
        if last:
            break
    slam_s = time.perf_counter() - t1
    online = online[:done]
    plan = type(plan)(plan.order[:done], plan.stamps[:done], plan.counts, plan.flags)
    map_s = None
    if a.maps:
        t2 = time.perf_counter()
        build_maps(pipe.map_keyframes(), cfg.maps, progress=False)
        map_s = time.perf_counter() - t2
        samples.append((len(plan), samples[-1][1], proc.memory_info().rss / 2**20, time.perf_counter() - t1))
    idx = plan.order
    true_t = seq.true_stamps[idx] - seq.true_stamps[0]
    gt = Trajectory(plan.stamps, truth[idx])
    final = pipe.trajectory()
    al = align_se3(gt, final)
    e_final = np.linalg.norm(al.positions_xyz - gt.positions_xyz, axis=1)
    e_online = np.linalg.norm(online[:, :3, 3] - gt.positions_xyz, axis=1)
    path = gt.path_length()
    from legosm.lie import pose_distance
    from legosm.types import se3_inverse

    n_true = 0
    for _, lc in pipe.loops:  # true: the constraint within 0.5 m / 2 deg of the truth (as the bench scores)
        q, m = pipe.keyframes[lc.query].scan_index, pipe.keyframes[lc.match].scan_index
        dm, dd = pose_distance(lc.T_query_match, se3_inverse(truth[q]) @ truth[m])
        n_true += int(dm <= 0.5 and dd <= 2.0)
    lines = [f"# Soak: {sc.name}", "",
             f"{len(seq)} scans, {len(plan)} processed ({true_t[-1] / 60:.1f} simulated minutes, {path:.0f} m); "
             f"simulate {sim_s:.0f} s, SLAM {slam_s:.0f} s ({len(plan) / slam_s:.1f} scans/s)"
             + (f", map products {map_s:.0f} s" if map_s is not None else "") + ".",
             f"Faults: {(seq.faults or {}).get('counts', {})}.",
             f"Counters: gaps {pipe.counters['gaps']} ({pipe.counters['gap_s']:.1f} s), relocalised "
             f"{pipe.counters['relocalised']} (failed {pipe.counters['relocalise_failed']}), skipped "
             f"{pipe.counters['skipped_scans']}, sectors missing {pipe.counters['sectors_missing']}, ingest "
             f"{ {k: v for k, v in plan.counts.items() if v} }, loops {len(pipe.loops)} ({n_true} true, "
             f"{len(pipe.loops) - n_true} false).",
             f"ATE RMSE (final, SE(3)-aligned): {np.sqrt(np.mean(e_final ** 2)):.3f} m = "
             f"{100 * np.sqrt(np.mean(e_final ** 2)) / path:.3f} % of the path; peak RSS "
             f"{max(s[2] for s in samples):.0f} MB.", "",
             "| minutes | scans | RSS MB (end of window) | scans/s in window | online error RMSE / max (m) | "
             "final error RMSE / max (m) |", "|---|---|---|---|---|---|"]
    w = a.window_s
    prev_k, prev_wall = 0, 0.0
    for lo in np.arange(0.0, true_t[-1] + 1e-9, w):
        sel = (true_t >= lo) & (true_t < lo + w)
        if not sel.any():
            continue
        inside = [s for s in samples if lo <= s[1] < lo + w] or [samples[-1]]
        k_end, _, rss, wall = inside[-1]
        rate = (k_end - prev_k) / max(wall - prev_wall, 1e-9)
        prev_k, prev_wall = k_end, wall
        eo, ef = e_online[sel], e_final[sel]
        lines.append(f"| {lo / 60:.0f}-{(lo + w) / 60:.0f} | {sel.sum()} | {rss:.0f} | {rate:.1f} | "
                     f"{np.sqrt(np.mean(eo ** 2)):.3f} / {eo.max():.3f} | {np.sqrt(np.mean(ef ** 2)):.3f} / "
                     f"{ef.max():.3f} |")
    text = "\n".join(lines) + "\n"
    (a.out / "soak.md").write_text(text)
    np.savez(a.out / "soak.npz", samples=np.array(samples), true_t=true_t, e_online=e_online, e_final=e_final)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
