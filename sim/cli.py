"""``legosm-bench``: the simulation bench's command line.

Commands: ``simulate`` (scenario -> sequence folder [+ ROS bag]), ``worlds`` (list bundled
worlds). Every known error is printed as one line ``legosm-bench: error: ...`` and exits 1.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from legosm.errors import LegosmError

PROG = "legosm-bench"


def _cmd_simulate(args) -> int:
    from sim.scenario import load_scenario
    from sim.simulator import simulate

    overrides = {}
    if args.seed is not None:
        overrides["seed"] = args.seed
    if args.duration is not None:
        overrides["duration_s"] = args.duration
    scenario = load_scenario(args.scenario, overrides or None)
    out = Path(args.out)
    if out.exists() and not args.force:
        raise LegosmError(f"output folder exists: {out} (use --force to replace it)")
    summary = simulate(scenario, out, distortion=False if args.no_distortion else None,
                       rosbag=args.rosbag, rosbag_version=args.rosbag_version, overwrite=args.force,
                       progress=not args.quiet)
    _print_summary(scenario, summary, args.rosbag)
    return 0


def _print_summary(scenario, s, rosbag):
    import numpy as np
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"simulate {scenario.name}", show_header=False)
    ms = np.asarray(s.sweep_wall_ms) if s.sweep_wall_ms else np.zeros(1)
    rows = [
        ("sequence", str(s.out)),
        ("scans", str(s.n_scans)),
        ("simulated", f"{s.sim_seconds:.1f} s"),
        ("wall", f"{s.wall_seconds:.1f} s"),
        ("real-time factor", f"{s.realtime_factor:.2f}"),
        ("per sweep (physics + cast)", f"median {np.median(ms):.1f} ms, p95 {np.percentile(ms, 95):.1f} ms"),
        ("route", "done" if s.route_done else "not finished"),
    ]
    if rosbag:
        rows.append(("ROS bag", str(rosbag)))
    for k, v in rows:
        t.add_row(k, v)
    Console().print(t)


def _cmd_worlds(args) -> int:
    from sim.world import bundled_world_names, load_world

    for name in bundled_world_names():
        desc = load_world(name)
        routes = ", ".join(desc.routes) or "-"
        print(f"{name:24s} routes: {routes}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from legosm import __version__

    p = argparse.ArgumentParser(prog=PROG, description="MuJoCo simulation bench for legosm (LeGO-LOAM-SM).")
    p.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("simulate", help="simulate a scenario into a sequence folder with ground truth",
                       description="Simulate SCENARIO and write a sequence folder (scans, stamps, ground truth, "
                                   "labels, objects). Example: legosm-bench simulate scenarios/simple_loop_short.yaml "
                                   "--out runs/demo")
    s.add_argument("scenario", help="scenario YAML file")
    s.add_argument("--out", required=True, help="output sequence folder (written atomically)")
    s.add_argument("--duration", type=float, help="recorded seconds (overrides duration_s)")
    s.add_argument("--seed", type=int, help="seed (overrides the scenario's)")
    s.add_argument("--no-distortion", action="store_true", help="cast every column from the stamp pose")
    s.add_argument("--rosbag", help="also write a ROS bag here (PointCloud2 + Odometry)")
    s.add_argument("--rosbag-version", type=int, choices=(1, 2), default=2, help="ROS 1 .bag or ROS 2 folder")
    s.add_argument("--force", action="store_true", help="replace an existing output folder")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=_cmd_simulate)

    w = sub.add_parser("worlds", help="list the bundled worlds")
    w.set_defaults(func=_cmd_worlds)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except LegosmError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
