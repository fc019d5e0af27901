"""The ``legosm`` command line: ``legosm info``, ``legosm convert``, ``legosm slam``, ``legosm map``, ``legosm eval``.

Each subcommand is one function decorated with :func:`_command` that adds its parser and
returns the handler; handlers import what they need lazily so ``legosm --help`` is fast.
Every :class:`~legosm.errors.LegosmError` ends the program with one line
``legosm: error: <message>`` on stderr and exit status 1.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from legosm.errors import LegosmError, SequenceError
from legosm.io.open import DEFAULT_POINTS_TOPIC, open_source, source_kind

__all__ = ["main", "build_parser"]

_COMMANDS = []


def _command(fn):
    """Register ``fn(subparsers)``: it adds one subparser and sets ``handler`` on it."""
    _COMMANDS.append(fn)
    return fn


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("legosm")
    except Exception:  # not installed (running from a source tree)
        return "unknown"


# ------------------------------------------------------------------ sources

def _open_source(path: Path, args, nonfinite: str = "error"):
    """(kind, ScanSource) for any supported input; ``nonfinite="keep"`` lets NaN/inf points through.

    ``--sensor auto`` infers the geometry from the first scans (:func:`legosm.sensors.infer_sensor`), says what
    it chose on stderr and gives it to the source; ``args.sensor_spec`` holds the spec used (None: the
    source's own)."""
    kind = source_kind(path)
    auto = (getattr(args, "sensor", None) or "").lower() == "auto"
    sensor = None if auto else _sensor(args)
    src = open_source(path, sensor=sensor, topic=getattr(args, "topic", None) or DEFAULT_POINTS_TOPIC,
                      odom_topic=getattr(args, "odom_topic", None), nonfinite=nonfinite, kind=kind)
    if auto and (kind == "sequence" or (kind.startswith("rosbag") and src.sensor is not None)):
        print(f"legosm: --sensor auto: the {kind} describes its sensor: {_describe_sensor(src.sensor)}",
              file=sys.stderr)
        auto, sensor = False, src.sensor
    if auto:
        from legosm.sensors import infer_sensor

        n = min(len(src), 3)
        if n == 0:
            raise SequenceError(f"{path}: --sensor auto: the source has no scans")
        scans = [src[i] for i in range(n)]
        if kind == "kitti":  # the reader's rings come from its default HDL-64E model, not from the data
            for s in scans:
                s["ring"] = 0
        sensor, why = infer_sensor(scans, src.stamps[:n] if n > 1 else None)
        print(f"legosm: --sensor auto: {why}", file=sys.stderr)
        src.sensor = sensor  # every reader looks its sensor up per scan: no second pass over the file
    args.sensor_spec = sensor
    return kind, src


def _close(src) -> None:
    """Release a source that holds files open (ROS bags)."""
    close = getattr(src, "close", None)
    if close:
        close()


def _sensor(args):
    """The ``--sensor`` choice: the spec ``_open_source`` settled on (auto), a preset, or None."""
    if getattr(args, "sensor_spec", None) is not None:
        return args.sensor_spec
    name = getattr(args, "sensor", None)
    if not name or name.lower() == "auto":
        return None
    from legosm.sensors import sensor_preset

    return sensor_preset(name)


def _add_source_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--topic", default=DEFAULT_POINTS_TOPIC,
                   help="scan topic of a bag: sensor_msgs/PointCloud2 or raw velodyne_msgs/VelodyneScan packets "
                        "(default: %(default)s)")
    p.add_argument("--odom-topic", default=None,
                   help="nav_msgs/Odometry topic of the true pose: read from bags (default: the one a legosm "
                        "bag names) and written to bags (default: /ground_truth)")
    p.add_argument("--sensor", default=None, metavar="PRESET",
                   help="LiDAR for sources without one: a preset (vlp16, vlp32c, hdl32e, hdl64e, os1-32, os1-64, "
                        "os1-128, pandar-xt32) or auto (inferred from the first scans' ring field or elevations)")


# ------------------------------------------------------------------ info

def _describe_sensor(s) -> str:
    return (f"{s.name}: {s.rings} rings {s.elevations_deg[0]:g}..{s.elevations_deg[-1]:g} deg, "
            f"{s.columns} columns, {s.rate_hz:g} Hz, {s.min_range_m:g}-{s.max_range_m:g} m")


@_command
def _info_parser(sub):
    p = sub.add_parser("info", help="summarise a sequence folder, ROS bag or KITTI folder",
                       description="Print scan count, duration, sensor and whether ground truth and labels exist.")
    p.add_argument("path", type=Path, metavar="SEQ_OR_BAG")
    _add_source_options(p)
    p.set_defaults(handler=_info)


def _info(args) -> int:
    import numpy as np

    kind, src = _open_source(args.path, args)
    n = len(src)
    rows = [("path", str(args.path)), ("kind", kind), ("scans", str(n))]
    unordered = int(np.count_nonzero(np.diff(np.asarray(src.stamps)) <= 0)) if n > 1 else 0
    if unordered:
        rows.append(("clock", f"{unordered} stamps not after the previous (slam orders, drops and counts them)"))
    if n:
        t0, t1 = float(np.min(src.stamps)), float(np.max(src.stamps))
        rate = f", {(n - 1) / (t1 - t0):.2f} Hz" if n > 1 and t1 > t0 else ""
        rows.append(("duration", f"{t1 - t0:.3f} s ({t0:.3f} .. {t1:.3f}){rate}"))
        rows.append(("points (scan 0)", str(len(src[0]))))
    rows.append(("sensor", _describe_sensor(src.sensor) if src.sensor is not None else "unknown"))
    gt = src.ground_truth
    rows.append(("ground truth", f"yes ({len(gt)} poses, {gt.path_length():.2f} m path)" if gt is not None else "no"))
    if kind == "sequence":
        rows.append(("labels", "yes" if src.has_labels else "no"))
        rows.append(("objects", str(len(src.objects)) if src.objects is not None else "none"))
        if src.source:
            rows.append(("source", ", ".join(f"{k}={v}" for k, v in src.source.items())))
        if src.faults is not None:
            counts = src.faults.get("counts") or {}
            rows.append(("faults", ", ".join(f"{k} {v}" for k, v in counts.items()) or "none hit a scan"))
    else:
        rows.append(("labels", "no"))
    if kind.startswith("rosbag"):
        from legosm.io.rosbag import bag_topics

        for t, (typ, count) in sorted(bag_topics(args.path).items()):
            rows.append(("topic", f"{t} ({typ}, {count} msgs)"))
    _close(src)
    width = max(len(k) for k, _ in rows) + 1
    for k, v in rows:
        print(f"{k + ':':<{width}} {v}")
    return 0


# ------------------------------------------------------------------ convert

@_command
def _convert_parser(sub):
    p = sub.add_parser("convert", help="convert between sequence folders, ROS 1/2 bags and KITTI folders",
                       description="Sequence -> ROS bag (rosbag1 if OUT ends in .bag, else rosbag2); "
                                   "ROS bag or KITTI folder -> sequence.")
    p.add_argument("src", type=Path, metavar="SRC")
    p.add_argument("--out", type=Path, required=True, metavar="DST")
    p.add_argument("--to", choices=("rosbag1", "rosbag2", "sequence"), default=None,
                   help="output format (default: sequence for bags and KITTI, a bag for sequences)")
    p.add_argument("--overwrite", action="store_true", help="replace DST if it exists")
    _add_source_options(p)
    p.set_defaults(handler=_convert)


def _convert(args) -> int:
    kind, src = _open_source(args.src, args)
    to = args.to
    if to is None:
        to = ("rosbag1" if args.out.suffix == ".bag" else "rosbag2") if kind == "sequence" else "sequence"
    try:
        if to == "sequence":
            from legosm.io.sequence import write_sequence

            info = dict(getattr(src, "source", None) or {})
            info.setdefault("converted_from", str(args.src))
            write_sequence(src, args.out, sensor=_sensor(args), overwrite=args.overwrite, info=info)
        else:
            from legosm.io.rosbag import write_rosbag

            write_rosbag(src, args.out, version=1 if to == "rosbag1" else 2, points_topic=args.topic,
                         odom_topic=args.odom_topic or "/ground_truth", overwrite=args.overwrite)
    finally:
        _close(src)
    print(f"wrote {to} {args.out} ({len(src)} scans)")
    return 0


# ------------------------------------------------------------------ slam

@_command
def _slam_parser(sub):
    p = sub.add_parser("slam", help="run LeGO-LOAM(-SM) SLAM on a sequence folder, KITTI folder or ROS bag",
                       description="Writes OUT/trajectory.tum, odometry.tum, loops.csv, scans.csv, timing.json, "
                                   "config.yaml and the map products (map.pcd, octomap.bt, grid.yaml/.pgm, "
                                   "map_keyframes.npz). Example: legosm slam runs/demo/sequence --out runs/demo/slam")
    p.add_argument("source", type=Path, metavar="SOURCE")
    p.add_argument("--out", type=Path, required=True, metavar="OUT")
    p.add_argument("--config", type=Path, default=None, metavar="CFG.yaml",
                   help="YAML overrides of the SLAM config (any subset; unknown keys are errors)")
    p.add_argument("--preset", choices=("default", "lego-loam", "lego-loam-sm"), default=None,
                   help="named SLAM config under --config: default (ours), lego-loam (LeGO-LOAM's own rules), "
                        "lego-loam-sm (the paper's method); fields and their LeGO-LOAM sources: legosm/presets.py")
    p.add_argument("--loop", choices=("none", "euclidean", "segmatch", "both"), default=None,
                   help="loop closure method (default: the config's, both = LeGO-LOAM-SM)")
    p.add_argument("--limit", type=int, default=None, metavar="N", help="process only the first N scans")
    p.add_argument("--initial-pose", default=None, metavar="POSE",
                   help="T_world_lidar of the first scan, anchoring every output in the world frame: 'gt' (the "
                        "source's first ground-truth pose) or 'x y z qx qy qz qw' (default: identity)")
    p.add_argument("--no-maps", action="store_true", help="skip the map products (maps.enabled: false)")
    p.add_argument("--no-deskew", action="store_true",
                   help="the clouds are already motion-compensated (e.g. KITTI): no deskewing (deskew.enabled: false)")
    p.add_argument("--force", action="store_true", help="replace an existing OUT folder")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_source_options(p)
    p.set_defaults(handler=_slam)


def _initial_pose(text: str | None, src):
    """4x4 from ``--initial-pose``: None, 'gt' or 7 numbers (TUM order)."""
    import numpy as np

    from legosm.types import matrix_from_quat_wxyz, se3

    if text is None:
        return None
    if text.strip().lower() == "gt":
        gt = getattr(src, "ground_truth", None)
        if gt is None or len(gt) == 0:
            raise LegosmError("--initial-pose gt: the source has no ground truth")
        return np.asarray(gt.poses[0], dtype=np.float64)
    try:
        v = [float(x) for x in text.replace(",", " ").split()]
    except ValueError:
        v = []
    if len(v) != 7 or not np.all(np.isfinite(v)) or np.linalg.norm(v[3:]) < 1e-9:
        raise LegosmError(f"--initial-pose {text!r}: expected 'gt' or 7 finite numbers 'x y z qx qy qz qw'")
    q = np.array([v[6], v[3], v[4], v[5]]) / np.linalg.norm(v[3:])
    return se3(matrix_from_quat_wxyz(q), v[:3])


def _slam(args) -> int:
    import logging


    log = logging.getLogger("legosm")
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("legosm: warning: %(message)s"))
    log.addHandler(handler)
    log.setLevel(logging.WARNING)
    log.propagate = False
    try:
        return _slam_run(args)
    finally:
        log.removeHandler(handler)


def _slam_run(args) -> int:
    from legosm.config import LegoSMConfig, load_config
    from legosm.presets import preset_config
    from legosm.runner import run_slam

    cfg = preset_config(args.preset) if args.preset else LegoSMConfig()
    if args.config:
        cfg = load_config(args.config, base=cfg)
    if args.loop:
        cfg = cfg.with_overrides({"loop": {"method": args.loop}}, source="--loop")
    if args.no_maps:
        cfg = cfg.with_overrides({"maps": {"enabled": False}}, source="--no-maps")
    if args.no_deskew:
        cfg = cfg.with_overrides({"deskew": {"enabled": False}}, source="--no-deskew")
    if args.out.exists() and not args.force:
        raise LegosmError(f"output folder exists: {args.out} (use --force to replace it)")
    kind, src = _open_source(args.source, args, nonfinite="keep")
    try:
        T0 = _initial_pose(args.initial_pose, src)
        res = run_slam(src, args.out, cfg, sensor=_sensor(args), progress=not args.quiet, overwrite=args.force,
                       limit=args.limit, initial_pose=T0,
                       extra_config={"source": {"path": str(args.source), "kind": kind}})
    finally:
        _close(src)
    t = res.timing
    print(f"wrote {args.out}: {len(res.trajectory)} poses, {len(res.loops)} loops, "
          f"path {res.trajectory.path_length():.2f} m, {t.get('scans_per_s', 0.0):.1f} scans/s")
    return 0


# ------------------------------------------------------------------ map

@_command
def _map_parser(sub):
    p = sub.add_parser("map", help="rebuild the map products of a finished `legosm slam` run with other parameters",
                       description="Reads OUT/map_keyframes.npz and OUT/config.yaml, rewrites OUT/map.pcd, "
                                   "octomap.bt, grid.yaml/.pgm (each atomically) without rerunning SLAM. Example: "
                                   "legosm map runs/demo-slam --config maps.yaml")
    p.add_argument("out", type=Path, metavar="OUT")
    p.add_argument("--config", type=Path, default=None, metavar="CFG.yaml",
                   help="YAML overrides on top of the run's config (e.g. maps: {octomap: {resolution_m: 0.1}, "
                        "grid: {resolution_m: 0.1}})")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(handler=_map)


def _map(args) -> int:
    import json

    import yaml

    from legosm.config import LegoSMConfig, read_overrides
    from legosm.errors import FormatError
    from legosm.io.atomic import atomic_write_text
    from legosm.maps import MapKeyframes, write_map_products
    from legosm.runner import build_maps

    out = args.out
    if not out.is_dir():
        raise LegosmError(f"{out}: no such run folder")
    cfg_path = out / "config.yaml"
    try:
        doc = yaml.safe_load(cfg_path.read_text()) or {}
    except OSError as e:
        raise FormatError(f"{cfg_path}: cannot read the run's config: {e.strerror or e}") from None
    except yaml.YAMLError as e:
        raise FormatError(f"{cfg_path}: not valid YAML: {e}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("slam"), dict):
        raise FormatError(f"{cfg_path}: field 'slam' missing: not a legosm run folder")
    cfg = LegoSMConfig().with_overrides(doc["slam"], source=str(cfg_path))
    if args.config:
        cfg = cfg.with_overrides(read_overrides(args.config), source=str(args.config))
    cfg = cfg.with_overrides({"maps": {"enabled": True}}, source="legosm map")
    kf = MapKeyframes.load(out / "map_keyframes.npz")
    products = build_maps(kf, cfg.maps, progress=not args.quiet)
    sizes = write_map_products(products, out)
    doc["slam"] = cfg.model_dump(mode="json")
    atomic_write_text(cfg_path, yaml.safe_dump(doc, sort_keys=False))
    timing_path = out / "timing.json"
    if timing_path.is_file():
        try:
            timing = json.loads(timing_path.read_text())
        except ValueError:
            timing = {}
        timing["maps"] = {**products.summary(), "bytes": sizes}
        atomic_write_text(timing_path, json.dumps(timing, indent=2) + "\n")
    g = products.grid
    print(f"wrote {out}: map.pcd {sizes['map.pcd']} B, octomap.bt {sizes['octomap.bt']} B, grid {g.shape[1]} x "
          f"{g.shape[0]} cells at {g.resolution:g} m, {sum(products.timing_s.values()):.1f} s")
    return 0


# ------------------------------------------------------------------ eval

_ALIGNMENT = {"se3": "SE(3) Umeyama (as evo_ape -a)", "none": "none"}


@_command
def _eval_parser(sub):
    p = sub.add_parser("eval", help="score an estimated trajectory against a reference (ATE, RPE, drift, KITTI)",
                       description="GT and EST may each be a TUM file (t x y z qx qy qz qw), a KITTI poses file "
                                   "(12 values a line; stamps from --gt-times/--est-times, else the times.txt next "
                                   "to it or at KITTI's sequences/NN/times.txt for poses/NN.txt), a KITTI odometry "
                                   "folder (poses.txt, times.txt; calib.txt Tr turns cam0 poses into lidar poses) "
                                   "or a ROS 1 .bag / ROS 2 bag folder (nav_msgs/Odometry, --gt-topic/--est-topic). "
                                   "The kind is detected per path and printed. Stamped trajectories are associated "
                                   "by stamp (as evo, --max-diff); KITTI poses without stamps are matched by index "
                                   "and need equal counts. Examples: legosm eval --gt runs/demo/ground_truth.tum "
                                   "--est runs/demo-slam/trajectory.tum --json runs/demo-slam/eval.json; "
                                   "legosm eval --gt kitti/poses/07.txt --gt-times kitti/sequences/07/times.txt "
                                   "--est out/trajectory.tum")
    p.add_argument("--gt", type=Path, required=True, metavar="GT",
                   help="reference: TUM or KITTI poses file, KITTI odometry folder or ROS bag")
    p.add_argument("--est", type=Path, required=True, metavar="EST",
                   help="estimate: TUM or KITTI poses file, KITTI odometry folder or ROS bag")
    p.add_argument("--gt-times", type=Path, default=None, metavar="TIMES",
                   help="KITTI times.txt of GT (seconds, one per pose; default: the times.txt next to GT)")
    p.add_argument("--est-times", type=Path, default=None, metavar="TIMES",
                   help="KITTI times.txt of EST (seconds, one per pose; default: the times.txt next to EST)")
    p.add_argument("--gt-topic", default=None, metavar="TOPIC",
                   help="nav_msgs/Odometry topic when GT is a bag (default: the bag's only one)")
    p.add_argument("--est-topic", default=None, metavar="TOPIC",
                   help="nav_msgs/Odometry topic when EST is a bag (default: the bag's only one)")
    p.add_argument("--format", choices=("auto", "tum", "kitti"), default="auto",
                   help="auto: detect each path's kind (8 values a line: TUM, 12: KITTI); tum or kitti: read both "
                        "as that format (default: %(default)s)")
    p.add_argument("--align", choices=tuple(_ALIGNMENT), default="se3",
                   help="ATE alignment: se3 (Umeyama, as evo_ape -a) or none (default: %(default)s)")
    p.add_argument("--delta", type=float, default=1.0, metavar="N", help="RPE delta (default: 1)")
    p.add_argument("--delta-unit", choices=("scans", "m"), default="scans",
                   help="RPE delta unit: scans (all pairs) or m of path (consecutive pairs, as evo_rpe) "
                        "(default: %(default)s)")
    p.add_argument("--kitti-lengths", default=None, metavar="L1,L2,...",
                   help="KITTI segment lengths in metres (default: 100,200,...,800)")
    p.add_argument("--max-diff", type=float, default=0.01, metavar="S",
                   help="association by stamp: max stamp difference in seconds (default: %(default)s)")
    p.add_argument("--json", type=Path, default=None, metavar="OUT", help="also write the metrics as flat JSON")
    p.set_defaults(handler=_eval)


def _read_pair(args):
    """(gt, est, notes) matched pose by pose, and lines saying how each path was read and how they were matched.

    Both stamped: associated by stamp. Else by index, which needs equal counts and the other side to be KITTI
    too (a KITTI file without stamps cannot be matched by time to a TUM file or a bag).
    """
    from legosm.errors import TrajectoryError
    from legosm.io.trajectory_file import TrajectoryKind, read_trajectory
    from legosm.metrics.trajectory import associate
    from legosm.types import Trajectory

    g = read_trajectory(args.gt, times=args.gt_times, topic=args.gt_topic, kind=args.format)
    e = read_trajectory(args.est, times=args.est_times, topic=args.est_topic, kind=args.format)
    notes = [f"gt:  {g.path} read as {g.description}, {len(g.trajectory)} poses",
             f"est: {e.path} read as {e.description}, {len(e.trajectory)} poses"]
    if g.stamped and e.stamped:
        gt, est = associate(g.trajectory, e.trajectory, args.max_diff)
        return gt, est, notes + [f"matched: {len(gt)} poses by stamp (within {args.max_diff:g} s)"]
    kitti = (TrajectoryKind.KITTI_POSES, TrajectoryKind.KITTI_FOLDER)
    side, bare, other = ("est", e, g) if not e.stamped else ("gt", g, e)
    if other.kind not in kitti:
        raise TrajectoryError(f"{bare.path}: KITTI poses without stamps cannot be matched by time to {other.path} "
                              f"({other.kind.label}): pass --{side}-times (a KITTI times.txt, one stamp per pose)")
    if len(g.trajectory) != len(e.trajectory):
        hint = "" if not other.stamped else f", or pass --{side}-times"
        raise TrajectoryError(f"{bare.path}: {len(bare.trajectory)} poses but {other.path} has "
                              f"{len(other.trajectory)}: KITTI poses without stamps are matched by index and need "
                              f"equal counts{hint}")
    stamps = other.trajectory.stamps  # the stamped side's, or 0, 1, 2, ... on both
    gt, est = Trajectory(stamps, g.trajectory.poses), Trajectory(stamps, e.trajectory.poses)
    return gt, est, notes + [f"matched: {len(gt)} poses by index (KITTI poses without stamps)"]


def _kitti_lengths(text: str | None):
    if text is None:
        return None
    try:
        lengths = tuple(float(v) for v in text.replace(",", " ").split())
    except ValueError:
        lengths = ()
    if not lengths or not all(v > 0 and v < float("inf") for v in lengths):
        raise LegosmError(f"--kitti-lengths {text!r}: expected comma-separated lengths > 0 in metres")
    return lengths


def _eval(args) -> int:
    import json
    import math

    from rich.console import Console
    from rich.table import Table

    from legosm.io.atomic import atomic_write_text
    from legosm.metrics.trajectory import KITTI_LENGTHS_M, trajectory_metrics

    lengths = _kitti_lengths(args.kitti_lengths)
    gt, est, notes = _read_pair(args)
    unit = args.delta_unit
    delta = int(args.delta) if unit == "scans" and float(args.delta).is_integer() else args.delta
    m = trajectory_metrics(gt, est, rpe_delta=delta, rpe_unit=unit, kitti_lengths=lengths,
                           align=args.align == "se3")
    for line in notes:
        print(line)
    print(f"alignment: {_ALIGNMENT[args.align]}")
    stats = ("rmse", "mean", "median", "std", "min", "max")
    t = Table(title=f"{args.est} vs {args.gt} ({len(gt)} poses)")
    t.add_column("error")
    for s in stats:
        t.add_column(s, justify="right")
    pairs = "all pairs" if unit == "scans" else "consecutive pairs"
    t.add_row("ATE (m), " + ("SE(3)-aligned" if args.align == "se3" else "unaligned"),
              *(f"{m[f'ate_{s}_m']:.4f}" for s in stats))
    t.add_row(f"RPE trans (m), delta {delta:g} {unit}, {pairs}", *(f"{m[f'rpe_trans_{s}_m']:.4f}" for s in stats))
    t.add_row(f"RPE rot (deg), delta {delta:g} {unit}, {pairs}", *(f"{m[f'rpe_rot_{s}_deg']:.4f}" for s in stats))
    console = Console(width=None if sys.stdout.isatty() else 120)
    console.print(t)
    d = Table(show_header=False)
    shortest = min(lengths or KITTI_LENGTHS_M)
    kitti = (f"{m['kitti_trans_pct']:.3f} %, {m['kitti_rot_deg_per_100m']:.4f} deg/100 m "
             f"({m['kitti_segments']} segments)" if m["kitti_segments"] else f"n/a (path shorter than {shortest:g} m)")
    rows = [("length est / gt", f"{m['length_est_m']:.3f} m / {m['length_gt_m']:.3f} m"),
            ("length deviation", f"{m['length_deviation_m']:+.3f} m"),
            ("ATE unaligned rmse / mean / max",
             " / ".join(f"{m[f'ate_{s}_unaligned_m']:.4f}" for s in ("rmse", "mean", "max")) + " m"),
            ("end drift", f"{m['end_drift_m']:.4f} m, {m['end_drift_deg']:.4f} deg"),
            ("return x / y / z", " / ".join(f"{m[f'return_{a}_m']:+.4f}" for a in "xyz") + " m"),
            ("return roll / pitch / yaw",
             " / ".join(f"{m[f'return_{a}_deg']:+.4f}" for a in ("roll", "pitch", "yaw")) + " deg"),
            ("KITTI", kitti)]
    for k, v in rows:
        d.add_row(k, v)
    console.print(d)
    if args.json is not None:
        doc = {"alignment": _ALIGNMENT[args.align],
               **{k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in m.items()}}
        atomic_write_text(args.json, json.dumps(doc, indent=1) + "\n")
        print(f"wrote {args.json}")
    return 0


# ------------------------------------------------------------------ main

def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="legosm", description="LeGO-LOAM-SM LiDAR SLAM: tools for sequences and bags.")
    parser.add_argument("--version", action="version", version=f"legosm {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for add in _COMMANDS:
        add(sub)
    return parser


def _one_line(msg: str) -> str:
    return " ".join(str(msg).split())


def main(argv=None) -> int:
    """Entry point of the ``legosm`` console script; returns the exit status."""
    from legosm import signals

    args = build_parser().parse_args(argv)
    signals.install()
    try:
        return int(args.handler(args) or 0)
    except LegosmError as e:
        print(f"legosm: error: {_one_line(e)}", file=sys.stderr)
        return 1
    except OSError as e:  # permission denied, disk full, ...: still one line, no traceback
        print(f"legosm: error: {_one_line(e)}", file=sys.stderr)
        return 1
    except (KeyboardInterrupt, SystemError) as e:
        ki = signals.interruption(e)
        if ki is None:
            raise
        print(signals.message("legosm", ki, "run the same command again to start over (a SLAM run restarts from "
                                            "its first scan)"), file=sys.stderr)
        return signals.exit_code(ki)


if __name__ == "__main__":
    sys.exit(main())
