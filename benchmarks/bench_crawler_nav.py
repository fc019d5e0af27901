"""Speed of legosm/CrawlerNav-v0 (and GridNav-v0 with the policy's observation), and how far the crawler's path
at the env's physics step drifts from the bench's 2 ms step under the same set-points.

    .venv/bin/python benchmarks/bench_crawler_nav.py [--world calibration_room] [--steps 400]

Prints two tables: env steps per second (steps only, and with a reset every ``--episode`` steps) per physics
step; and, for one fixed set-point sequence (forward, arcs, turns on the spot) from the same start, the base
path's largest and final distance from the 2 ms run and the final yaw difference. One process, one thread.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from sim.nav.crawler_env import CrawlerNavEnv  # noqa: E402
from sim.nav.env import GridNavEnv  # noqa: E402
from sim.nav.rl import FEATURE_KEYS  # noqa: E402
from sim.truth.grid import write_truth  # noqa: E402


def _actions(n: int) -> np.ndarray:
    """A fixed, drivable set-point sequence: forward, left arc, turn on the spot, right arc, slow forward."""
    seq = [(0.8, 0.0), (0.8, 0.4), (0.0, 0.8), (0.6, -0.4), (0.3, 0.0)]
    per = max(n // len(seq), 1)
    return np.array([a for a in seq for _ in range(per)][:n], dtype=np.float32)


def speed(world: str, grid_yaml: Path, timestep: float, steps: int, episode: int) -> tuple[float, float]:
    env = CrawlerNavEnv(world=world, world_seed=0, map_yaml=grid_yaml, truth_yaml=grid_yaml,
                        physics_timestep_s=timestep, observation=FEATURE_KEYS)
    env.reset(seed=0)
    acts = _actions(steps)
    t = time.perf_counter()
    for a in acts:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    only = steps / (time.perf_counter() - t)
    t = time.perf_counter()
    for k, a in enumerate(acts):
        if k % episode == 0:
            env.reset()
        env.step(a)
    with_resets = steps / (time.perf_counter() - t)
    return only, with_resets


def fidelity(world: str, grid_yaml: Path, steps: int, timesteps) -> list[tuple[float, float, float, float]]:
    acts = _actions(steps)
    paths = {}
    for ts in timesteps:
        env = CrawlerNavEnv(world=world, world_seed=0, map_yaml=grid_yaml, truth_yaml=grid_yaml,
                            physics_timestep_s=ts, observation=("goal",), settle_s=0.2)
        env.reset(seed=0)
        poses = [env.pose]
        for a in acts:
            _, _, term, _, info = env.step(a)
            poses.append(env.pose)
            if term:
                break
        paths[ts] = np.array(poses)
    ref = paths[timesteps[0]]
    rows = []
    for ts in timesteps:
        p = paths[ts]
        n = min(len(p), len(ref))
        d = np.linalg.norm(p[:n, :2] - ref[:n, :2], axis=1)
        dyaw = abs(math.remainder(p[n - 1, 2] - ref[n - 1, 2], 2 * math.pi))
        length = float(np.sum(np.linalg.norm(np.diff(ref[:n, :2], axis=0), axis=1)))
        rows.append((ts, float(d.max()), float(d[-1]), math.degrees(dyaw), length))
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="calibration_room")
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--episode", type=int, default=200, help="steps per episode in the with-resets column")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_crawler_nav-"))
    write_truth(args.world, tmp, seed=0)
    grid = tmp / "truth_grid.yaml"
    print(f"CrawlerNav-v0 in {args.world} (the truth grid as the built map), {args.steps} env steps of 0.1 s")
    print(f"{'physics step':>13} | {'steps/s':>8} | {'with resets':>11}")
    for ts in (0.002, 0.005, 0.01):
        a, b = speed(args.world, grid, ts, args.steps, args.episode)
        print(f"{ts * 1e3:>10.0f} ms | {a:>8.0f} | {b:>11.0f}")
    g = GridNavEnv(map_yaml=grid, truth_yaml=grid, observation=FEATURE_KEYS)
    g.reset(seed=0)
    acts = _actions(args.steps * 10)
    t = time.perf_counter()
    for a in acts:
        _, _, term, trunc, _ = g.step(a)
        if term or trunc:
            g.reset()
    print(f"GridNav-v0, the policy's observation ({', '.join(FEATURE_KEYS)}): "
          f"{len(acts) / (time.perf_counter() - t):.0f} steps/s")
    print()
    print("same set-points from the same start, base path vs the 2 ms run")
    print(f"{'physics step':>13} | {'max dev m':>9} | {'final dev m':>11} | {'final yaw deg':>13} | {'path m':>7}")
    for ts, dmax, dfin, dyaw, length in fidelity(args.world, grid, min(args.steps, 150), (0.002, 0.005, 0.01)):
        print(f"{ts * 1e3:>10.0f} ms | {dmax:>9.3f} | {dfin:>11.3f} | {dyaw:>13.2f} | {length:>7.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
