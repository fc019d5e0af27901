"""Simulation speed: LiDAR sweep cost per world and backend, physics rate, whole-run real-time factor.

Run: ``.venv/bin/python benchmarks/bench_sim.py [--sweeps 40] [--worlds a,b]``. Prints one table.
Sweep time = the LiDAR's own work in one 0.1 s sweep (ray casting, interpolation, noise,
packing), physics excluded, all of it serial (``Simulation.sweep``); "critical path" = the
LiDAR time left on the main thread when the static cast overlaps the next sweep's physics,
as ``legosm-bench simulate`` runs; physics = ``mj_step`` + pedestrian update + kinematics +
route controller per step; RTF = simulated / wall seconds (file writing excluded).
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from rich.console import Console
from rich.table import Table

from sim.bench.scenario import load_scenario, scenario_from_dict
from sim.bench.simulate import Simulation
from sim.physics.world import bundled_world_names, load_world

SCENARIOS = {  # world -> scenario file used for the moving run (else a default route)
    "simple_loop": "scenarios/simple_loop_short.yaml",
}


def scenario_for(world: str, backend: str):
    from pathlib import Path

    candidates = [SCENARIOS.get(world), f"scenarios/{world}_short.yaml", f"scenarios/{world}.yaml"]
    found = [p for p in candidates if p and Path(p).is_file()]
    if found:
        sc = load_scenario(found[0], {"lidar.backend": backend})
    else:
        desc = load_world(world)
        route = next(iter(desc.routes.values()), [desc.start[:2]])
        x, y, yaw = desc.start
        sc = scenario_from_dict({"world": world, "duration_s": 60.0, "lidar": {"backend": backend},
                                 "robot": {"start": {"x": x, "y": y, "yaw_deg": float(np.rad2deg(yaw))},
                                           "route": [list(p) for p in route]}})
    return sc


def measure(world: str, backend: str, sweeps: int):
    """Serial sweeps (LiDAR cost alone), then pipelined sweeps as ``simulate`` runs them."""
    sim = Simulation(scenario_for(world, backend))
    sim.warmup()
    for _ in range(3):
        sim.sweep()
    cast, wall = [], []
    steps0 = sim.physics_steps
    for _ in range(sweeps):
        t = time.perf_counter()
        sim.sweep()
        wall.append(time.perf_counter() - t)
        cast.append(sim.lidar.sweep_cost_s + sim.lidar.record_cost_s)
    steps = sim.physics_steps - steps0
    physics_s = sum(wall) - sum(cast)
    # Pipelined: sweep k's static cast overlaps sweep k+1's physics (what `simulate` does).
    crit, pending = [], None
    t = time.perf_counter()
    for _ in range(sweeps):
        sim._record_sweep()
        rec_s = sim.lidar.record_cost_s
        launched = sim.lidar.launch()
        if pending is not None:
            pending.result()
            crit.append(rec_s + pending.wait_s)
        pending = launched
    pending.result()
    pipe_wall = time.perf_counter() - t
    return {
        "sweep_med_ms": 1e3 * float(np.median(cast)),
        "sweep_p95_ms": 1e3 * float(np.percentile(cast, 95)),
        "crit_med_ms": 1e3 * float(np.median(crit)),
        "steps_per_s": steps / physics_s,
        "rtf_serial": sweeps * sim.lidar.period / sum(wall),
        "rtf": sweeps * sim.lidar.period / pipe_wall,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweeps", type=int, default=40)
    ap.add_argument("--worlds", default=",".join(w for w in bundled_world_names()))
    ap.add_argument("--backends", default="embree,mujoco")
    args = ap.parse_args()
    table = Table(title=f"simulation speed ({args.sweeps} sweeps each, VLP-16, 28 800 rays per sweep)")
    cols = ("world", "backend", "sweep median ms", "sweep p95 ms", "pipelined LiDAR ms on critical path",
            "physics steps/s", "RTF serial", "RTF pipelined")
    for col in cols:
        table.add_column(col, justify="left" if col in ("world", "backend") else "right")
    for world in args.worlds.split(","):
        for backend in args.backends.split(","):
            r = measure(world, backend, args.sweeps)
            table.add_row(world, backend, f"{r['sweep_med_ms']:.1f}", f"{r['sweep_p95_ms']:.1f}",
                          f"{r['crit_med_ms']:.1f}", f"{r['steps_per_s']:.0f}", f"{r['rtf_serial']:.2f}",
                          f"{r['rtf']:.2f}")
    Console(width=200).print(table)


if __name__ == "__main__":
    main()
