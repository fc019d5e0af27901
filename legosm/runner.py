"""Run LegoSM over a whole ScanSource and write the SLAM output folder (ARCHITECTURE §5).

``OUT/`` holds ``trajectory.tum`` (final T_world_lidar per scan, after loop closures),
``odometry.tum`` (front-end odometry), ``loops.csv`` (accepted loops, 0-based scan indices),
``scans.csv`` (per scan: mapped, keyframe, degeneracy, points), ``timing.json`` (per stage
median / p95 ms, scans_per_s, counters, map-product seconds) and ``config.yaml`` (the resolved
config); with ``maps.enabled`` also the map products (``map.pcd``, ``octomap.bt``,
``grid.yaml``/``grid.pgm``) and their input ``map_keyframes.npz`` (:mod:`legosm.maps`). The
folder is written under a temporary name and renamed when complete.
"""
from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from legosm.config import LegoSMConfig
from legosm.ingest import plan_ingest
from legosm.io.atomic import atomic_dir, atomic_write_text
from legosm.io.loops import loops_csv_text
from legosm.io.tum import write_tum
from legosm.progress import ProgressBar
from legosm.sensors import SensorSpec, sensor_preset
from legosm.types import Trajectory

__all__ = ["SlamResult", "run_slam", "write_slam_outputs"]

log = logging.getLogger("legosm")


@dataclass
class SlamResult:
    """What a finished run produced (also written to ``out``)."""

    out: Path | None
    trajectory: Trajectory
    odometry: Trajectory
    loops: list
    timing: dict
    counters: dict
    sensor: SensorSpec
    maps: object | None = None
    """:class:`legosm.maps.MapProducts` when maps are enabled."""
    config: LegoSMConfig | None = None
    """The resolved config the run used."""
    source_index: np.ndarray | None = None
    """(M,) the source index of each trajectory row (the ingest may drop or reorder scans)."""


def _loops_csv(pipe) -> str:
    rows = []
    for _, lc in pipe.loops:
        q, m = pipe.keyframes[lc.query], pipe.keyframes[lc.match]
        rows.append((q.scan_index, m.scan_index, lc.method, lc.score, lc.fitness_m2, pipe.keyframe_time(lc.query),
                     pipe.keyframe_time(lc.match), lc.T_query_match))
    return loops_csv_text(rows)


SCANS_CSV_HEADER = ("scan,stamp,mapped,keyframe,skipped,degenerate_odometry,degenerate_mapping,points,"
                    "dropped_nonfinite,gap_s,sectors_missing,despeckled,relocalised,ingest")
"""``scans.csv``: one row per processed scan, in processing order (the rows of trajectory.tum). ``scan`` is the
scan's index in the source, ``stamp`` the stamp it was processed at; ``gap_s`` the time since the last usable
scan when it exceeded ``ingest.max_gap_s``; ``sectors_missing`` runs of empty columns (lost packets);
``despeckled`` isolated near returns and multipath spikes removed; ``relocalised`` 1 when the pose was re-found
against the map; ``ingest`` what the ingest did to it (``reordered``, ``rebased`` or empty)."""


def _scans_csv(pipe, flags: dict | None = None) -> str:
    flags = flags or {}
    lines = [SCANS_CSV_HEADER]
    for e in pipe.estimates:
        kf = "" if e.keyframe is None else str(e.keyframe)
        lines.append(f"{e.source_index},{e.stamp:.9f},{int(e.mapped)},{kf},{int(e.skipped)},"
                     f"{int(e.degenerate_odometry)},{int(e.degenerate_mapping)},{e.n_points},{e.n_dropped_nonfinite},"
                     f"{e.gap_s:.3f},{e.sectors_missing},{e.despeckled},{int(e.relocalised)},"
                     f"{flags.get(e.source_index, '')}")
    return "\n".join(lines) + "\n"


def write_slam_outputs(pipe, out: Path, extra_config: dict | None = None, maps=None, ingest=None) -> None:
    """Write the outputs of a finished :class:`~legosm.pipeline.LegoSM` (and its map products) into ``out``."""
    import yaml

    from legosm.maps import write_map_products

    out = Path(out)
    write_tum(out / "trajectory.tum", pipe.trajectory())
    write_tum(out / "odometry.tum", pipe.odometry())
    atomic_write_text(out / "loops.csv", _loops_csv(pipe))
    atomic_write_text(out / "scans.csv", _scans_csv(pipe, ingest.flags if ingest is not None else None))
    stages = pipe.timing()
    timing = {"stages": {k: v for k, v in stages.items() if k != "scans_per_s"},
              "scans_per_s": stages.get("scans_per_s", 0.0), "scans": len(pipe.estimates),
              "keyframes": len(pipe.keyframes), "loops": len(pipe.loops), "counters": dict(pipe.counters)}
    if ingest is not None:
        timing["ingest"] = {**ingest.counts, "dropped_scans": sorted(int(i) for i, f in ingest.flags.items()
                                                                       if f in ("late", "duplicate", "bad_stamp"))}
    if maps is not None:
        maps.keyframes.save(out / "map_keyframes.npz")
        timing["maps"] = {**maps.summary(), "bytes": write_map_products(maps, out)}
    atomic_write_text(out / "timing.json", json.dumps(timing, indent=2) + "\n")
    doc = {"sensor": pipe.input_sensor.model_dump(mode="json"), "slam": pipe.config.model_dump(mode="json")}
    doc.update(extra_config or {})
    atomic_write_text(out / "config.yaml", yaml.safe_dump(doc, sort_keys=False))


def run_slam(source, out=None, config: LegoSMConfig | None = None, *, sensor: SensorSpec | None = None,
             progress: bool = True, overwrite: bool = False, limit: int | None = None,
             extra_config: dict | None = None, initial_pose: np.ndarray | None = None) -> SlamResult:
    """Process every scan of ``source`` (a ScanSource) in order; write ``out`` when given.

    The sensor is ``sensor``, else the source's own, else VLP-16 (with a warning). ``initial_pose``
    (T_world_lidar of the first scan) anchors every output in the world frame (default: identity).
    """
    from legosm.pipeline import LegoSM

    sensor = sensor or getattr(source, "sensor", None)
    if sensor is None:
        log.warning("source has no sensor description; assuming vlp16 (pass a preset to override)")
        sensor = sensor_preset("vlp16")
    pipe = LegoSM(config, sensor, initial_pose=initial_pose)
    n = len(source) if limit is None else min(limit, len(source))
    plan = plan_ingest(np.asarray(source.stamps)[:n], pipe.input_sensor.period_s, pipe.config.ingest)
    _warn_ingest(plan.counts)
    with ProgressBar("slam", len(plan), enabled=progress, count="{task.completed:.0f}/{task.total:.0f} scans",
                     fields="{task.fields[kf]} keyframes, {task.fields[loops]} loops, {task.fields[ms]:.0f} ms/scan",
                     kf=0, loops=0, ms=0.0) as bar:
        for k, (i, t) in enumerate(zip(plan.order.tolist(), plan.stamps.tolist())):
            est = pipe.process(source[i], t, source_index=i)
            bar.update(k + 1, kf=len(pipe.keyframes), loops=len(pipe.loops), ms=est.timing_ms.get("total", 0.0))
    c = pipe.counters
    if c["dropped_nonfinite"]:
        log.warning("dropped %d NaN/inf points", c["dropped_nonfinite"])
    if c["time_from_azimuth"] and pipe.config.deskew.enabled:
        log.warning("%d scans had no per-point time: derived from azimuth (%s, %s spin); if the clouds are "
                    "already motion-compensated, turn deskewing off (legosm slam --no-deskew)",
                    c["time_from_azimuth"], sensor.name, sensor.rotation)
    for what in ("odometry", "mapping"):
        if c.get(f"rejected_{what}"):
            log.warning("%d of %d %s estimates rejected by the step gates (guess kept)", c[f"rejected_{what}"], n,
                        what)
    if c["skipped_scans"]:
        log.warning("%d empty scans skipped (poses extrapolated)", c["skipped_scans"])
    if c["gaps"]:
        log.warning("%d gaps (%.1f s without a usable scan): re-localised %d times against the map, %d failed",
                    c["gaps"], c["gap_s"], c["relocalised"], c["relocalise_failed"])
    if c["scans_missing_sectors"]:
        log.warning("%d scans missed azimuth sectors (lost packets?): %d sectors", c["scans_missing_sectors"],
                    c["sectors_missing"])
    maps = None
    if pipe.config.maps.enabled:
        maps = build_maps(pipe.map_keyframes(), pipe.config.maps, progress=progress)
    if out is not None:
        out = Path(out)
        with atomic_dir(out, overwrite=overwrite) as tmp:
            write_slam_outputs(pipe, tmp, extra_config, maps, plan)
    return SlamResult(out=out, trajectory=pipe.trajectory(), odometry=pipe.odometry(), loops=list(pipe.loops),
                      timing=pipe.timing(), counters={**c, **{f"ingest_{k}": v for k, v in plan.counts.items()}},
                      sensor=sensor, maps=maps, config=pipe.config,
                      source_index=np.array([e.source_index for e in pipe.estimates], dtype=np.int64))


def _warn_ingest(counts: dict) -> None:
    """One warning line for a recording whose clock failed."""
    parts = [f"{counts[k]} {k.replace('_', ' ')}" for k in ("clock_resets", "reordered", "dropped_late",
                                                             "dropped_duplicate", "dropped_bad_stamp") if counts[k]]
    if parts:
        log.warning("scan stamps out of order (a clock fault): %s", ", ".join(parts))


def build_maps(keyframes, cfg, progress: bool = True):
    """:func:`legosm.maps.build_map_products` with a progress bar over the OctoMap insertion."""
    from legosm.maps import build_map_products

    if not progress:
        return build_map_products(keyframes, cfg)
    with ProgressBar("maps", len(keyframes), count="{task.completed:.0f}/{task.total:.0f} keyframes into the "
                     "OctoMap") as bar:
        return build_map_products(keyframes, cfg, lambda k, n: bar.update(k))
