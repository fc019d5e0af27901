"""Speed of the grid-navigation env (issue 8 goal: >= 5,000 single-env steps/s) and its vector forms.

Run: ``.venv/bin/python benchmarks/bench_nav.py [--run RUN_DIR] [--steps 20000]``.

``--run``: a bench run folder (its ``grid.yaml`` and ``truth_grid.yaml``); without it the synthetic
loop maps of :mod:`sim.nav.demo_maps` (16 x 10 m). Prints one table:

* single env, ``gymnasium.make`` (with its TimeLimit / order / passive-checker wrappers) and raw, for
  the default observation, with the 64-beam ``scan`` added, and the discrete id. The policy turns
  on the spot (omega 0.5 rad/s): a start has room to turn, so episodes end only at the time limit
  (1000 steps; raw env: ``max_episode_steps=1000``) and the step cost is what is timed (a step
  costs the same whatever the action). ``reset`` gives the reset's own time (start/goal draw and the
  goal's Dijkstra field), and the last column the rate with a reset every 200 steps (a 15 m
  episode at 0.8 m/s);
* ``gymnasium.make_vec`` sync and async (processes) with N envs: env-steps/s (N x vector steps/s);
* the reference planner: A* on the built grid, the truth optimum, and baseline episodes/s.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import sim.nav  # noqa: F401


def _single(make, steps: int) -> tuple[float, int]:
    env = make()
    a = np.array([0.0, 0.5], dtype=np.float32) if isinstance(env.action_space, gym.spaces.Box) else 4
    env.reset(seed=0)
    resets = 0
    t = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
            resets += 1
    return steps / (time.perf_counter() - t), resets


def _vector(env_id, kwargs, n: int, mode: str, steps: int) -> float:
    envs = gym.make_vec(env_id, num_envs=n, vectorization_mode=mode, **kwargs)
    envs.reset(seed=0)
    a = np.tile(np.array([0.0, 0.5], dtype=np.float32), (n, 1))
    for _ in range(20):
        envs.step(a)
    t = time.perf_counter()
    for _ in range(steps):
        envs.step(a)
    rate = n * steps / (time.perf_counter() - t)
    envs.close()
    return rate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", help="bench run folder (grid.yaml + truth_grid.yaml)")
    ap.add_argument("--steps", type=int, default=20000)
    args = ap.parse_args()
    if args.run:
        grid, truth = Path(args.run) / "grid.yaml", Path(args.run) / "truth_grid.yaml"
        label = args.run
    else:
        from sim.nav.demo_maps import write_loop_maps

        grid, truth = write_loop_maps(Path(tempfile.mkdtemp()) / "demo")
        label = "demo loop maps (16 x 10 m)"
    kw = {"map_yaml": str(grid), "truth_yaml": str(truth)}
    rows = []

    from sim.nav.env import GridNavEnv

    env = GridNavEnv(**kw)
    env.reset(seed=0)  # numba compile / cache load outside the timings
    t = time.perf_counter()
    for _ in range(100):
        env.reset()
    reset_s = (time.perf_counter() - t) / 100
    for name, make in (
            ("GridNav-v0, gym.make", lambda: gym.make("legosm/GridNav-v0", **kw)),
            ("GridNav-v0, raw env", lambda: GridNavEnv(max_episode_steps=1000, **kw)),
            ("GridNav-v0 + scan (64 beams), gym.make",
             lambda: gym.make("legosm/GridNav-v0", observation=("patch", "goal", "velocity", "scan"), **kw)),
            ("GridNavDiscrete-v0, gym.make", lambda: gym.make("legosm/GridNavDiscrete-v0", **kw))):
        rate, resets = _single(make, args.steps)
        with_resets = 1.0 / (1.0 / rate + reset_s / 200)
        rows.append((name, f"{rate:,.0f} steps/s", f"{resets} resets; {with_resets:,.0f} steps/s with a reset "
                                                   "every 200"))
    rows.append(("reset (start/goal draw + Dijkstra field)", f"{reset_s * 1e3:.2f} ms", ""))
    vsteps = max(args.steps // 8, 500)
    for mode, n in (("sync", 4), ("async", 2), ("async", 4)):
        rate = _vector("legosm/GridNav-v0", kw, n, mode, vsteps)
        rows.append((f"make_vec {mode}, {n} envs", f"{rate:,.0f} env-steps/s", f"{vsteps} vector steps"))

    from sim.nav.evaluate import evaluate_baseline
    from sim.nav.planner import clearance_cost, plan_path, truth_optimum_m

    maps = env.maps
    extra = clearance_cost(maps)
    pairs = []
    for _ in range(20):
        _, info = env.reset()
        pairs.append((info["pose"][:2], info["goal_xy"]))
    t = time.perf_counter()
    for s, g in pairs:
        plan_path(maps, s, g, extra=extra)
    rows.append(("A* on the built grid (+ smoothing)", f"{(time.perf_counter() - t) / len(pairs) * 1e3:.1f} ms",
                 f"{maps.shape[0]} x {maps.shape[1]} cells"))
    t = time.perf_counter()
    for s, g in pairs:
        truth_optimum_m(maps, s, g)
    rows.append(("truth optimum (A* + shortcut)", f"{(time.perf_counter() - t) / len(pairs) * 1e3:.1f} ms", ""))
    rep = evaluate_baseline(grid, truth, episodes=20, seed=0)
    rows.append(("baseline (A* + pure pursuit)", f"{20 / rep.wall_s:.1f} episodes/s",
                 f"success {rep.success_rate:.0%}"))

    w = max(len(r[0]) for r in rows)
    print(f"grid-nav env on {label}")
    for r in rows:
        print(f"  {r[0]:<{w}}  {r[1]:>22}  {r[2]}")


if __name__ == "__main__":
    main()
