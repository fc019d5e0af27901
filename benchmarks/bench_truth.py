"""Ground-truth cost per world: world build (warm cache), static compile, truth grid, object boxes.

Run: ``.venv/bin/python benchmarks/bench_truth.py [--worlds a,b] [--resolution 0.05]``. Prints one table.
"""
from __future__ import annotations

import argparse
import time

from rich.console import Console
from rich.table import Table

from sim.physics.world import bundled_world_names, compile_static, load_world
from sim.truth.grid import object_boxes, truth_grid


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", default=",".join(bundled_world_names()))
    ap.add_argument("--resolution", type=float, default=0.05)
    args = ap.parse_args()
    t = Table(title=f"ground truth at {args.resolution} m")
    for col in ("world", "load (s)", "compile (s)", "grid (s)", "cells", "occupied", "free", "objects (s)"):
        t.add_column(col, justify="left" if col == "world" else "right")
    for name in args.worlds.split(","):
        load_world(name)  # warm the mesh cache
        t0 = time.perf_counter()
        desc = load_world(name)
        t1 = time.perf_counter()
        world = compile_static(desc)
        t2 = time.perf_counter()
        g = truth_grid(world, args.resolution)
        t3 = time.perf_counter()
        object_boxes(world)
        t4 = time.perf_counter()
        c = g.counts()
        t.add_row(name, f"{t1 - t0:.2f}", f"{t2 - t1:.2f}", f"{t3 - t2:.2f}", f"{g.data.size:,}", f"{c['occupied']:,}",
                  f"{c['free']:,}", f"{t4 - t3:.2f}")
    Console(width=140).print(t)


if __name__ == "__main__":
    main()
