"""Rerun recordings of a bench run (``run.rrd``) and a launcher for the rerun viewer.

Everything is logged in the world frame (REP-103: x forward, y left, z up; metres) under ``world/``;
timelines ``scan`` (sequence index) and ``time`` (scan stamp, seconds). Entity paths:

* per scan: ``world/scan`` (the scan in the world frame at the estimated pose, voxel-downsampled, coloured by
  height), ``world/lidar`` (estimated pose: Transform3D + axes), ``world/estimate/so_far`` and
  ``world/truth/so_far`` (the paths up to this scan);
* static: ``world/truth/path``, ``world/estimate/path``, ``world/odometry/path``, ``world/loops`` (green
  true, red false, violet unscored), ``world/map`` (global map points, coloured by height), ``world/grid/built``
  and ``world/grid/truth`` (occupied cell centres at z = 0), ``grids/built`` and ``grids/truth`` (the grids as
  images, max y at the top: black occupied, white free, grey unknown; one pixel per cell).
"""
from __future__ import annotations

import os
import secrets
import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np

from legosm.errors import LegosmError
from legosm.io.mapserver import FREE, OCCUPIED, OccupancyGrid
from legosm.types import Trajectory, scan_xyz

__all__ = ["write_recording", "open_viewer", "resolve_rrd", "entity_paths", "RRD_NAME"]

RRD_NAME = "run.rrd"
_TRUTH_RGB, _EST_RGB, _ODOM_RGB = (235, 235, 235), (40, 130, 255), (150, 150, 150)
_TRUE_RGB, _FALSE_RGB, _UNSCORED_RGB = (40, 200, 60), (235, 40, 40), (170, 90, 220)
_BUILT_CELL_RGB, _TRUTH_CELL_RGB = (255, 150, 30), (110, 110, 110)
_MAX_SO_FAR = 400  # vertices of the per-scan "path so far" strips (keeps the file linear in the scan count)


def _turbo_lut() -> np.ndarray:
    """(256, 3) uint8 turbo colour map."""
    from matplotlib import colormaps

    return (colormaps["turbo"](np.linspace(0.0, 1.0, 256))[:, :3] * 255).round().astype(np.uint8)


def _height_colours(z: np.ndarray, z_range: tuple[float, float], lut: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 colours of heights ``z`` (m, world) over ``z_range`` (clipped)."""
    lo, hi = z_range
    k = np.clip((np.asarray(z, dtype=np.float64) - lo) / max(hi - lo, 1e-6), 0.0, 1.0)
    return lut[(k * 255).astype(np.int64)]


def _pose_index(stamps: np.ndarray, traj: Trajectory, atol_s: float = 1e-6) -> np.ndarray:
    """(N,) index into ``traj`` of the pose at each of ``stamps`` (s), -1 where it has none."""
    if len(traj) == 0:
        return np.full(len(stamps), -1, dtype=np.int64)
    j = np.clip(np.searchsorted(traj.stamps, stamps), 1, max(len(traj) - 1, 1))
    cand = np.stack([j - 1, np.minimum(j, len(traj) - 1)])
    best = cand[np.argmin(np.abs(traj.stamps[cand] - stamps), axis=0), np.arange(len(stamps))]
    return np.where(np.abs(traj.stamps[best] - stamps) <= atol_s, best, -1)


def _cells_xyz(grid: OccupancyGrid, z: float = 0.0) -> np.ndarray:
    """(M, 3) float32 world centres of the occupied cells of ``grid`` at height ``z`` (m)."""
    i, j = np.nonzero(grid.data == OCCUPIED)
    x = grid.origin_xy[0] + (j + 0.5) * grid.resolution
    y = grid.origin_xy[1] + (i + 0.5) * grid.resolution
    return np.column_stack([x, y, np.full(len(x), z)]).astype(np.float32)


def _grid_image(grid: OccupancyGrid) -> np.ndarray:
    """(H, W) uint8 grey image of ``grid``, top row = max y: 0 occupied, 255 free, 128 unknown."""
    img = np.full(grid.shape, 128, dtype=np.uint8)
    img[grid.data == OCCUPIED] = 0
    img[grid.data == FREE] = 255
    return np.ascontiguousarray(img[::-1])


def _blueprint(has_grids: list[str]):
    import rerun.blueprint as rrb

    view3d = rrb.Spatial3DView(origin="world", name="world (3-D)")
    if not has_grids:
        return rrb.Blueprint(view3d, collapse_panels=False)
    grids = rrb.Vertical(*[rrb.Spatial2DView(origin=f"grids/{g}", name=f"{g} grid") for g in has_grids])
    return rrb.Blueprint(rrb.Horizontal(view3d, grids, column_shares=[3, 1]), collapse_panels=False)


def write_recording(path, sequence, trajectory: Trajectory, odometry: Trajectory | None = None, loops=None,
                    loop_true=None, map_xyz: np.ndarray | None = None, grid: OccupancyGrid | None = None,
                    truth_grid: OccupancyGrid | None = None, *, scan_stride: int = 1, voxel_m: float = 0.1,
                    progress=None) -> Path:
    """Write a rerun recording of a run to ``path`` (``.rrd``, atomically: a temporary name, then a rename).

    ``sequence``: a SequenceReader (or its folder); ``trajectory``: the estimate T_world_lidar, matched to the
    scans by stamp (scans without a pose are skipped). Every ``scan_stride``-th scan is logged in the world
    frame at its estimated pose, voxel-downsampled at ``voxel_m`` metres. ``loops`` (LoopRecords) are drawn
    between the estimate's poses at query and match scan, coloured by ``loop_true`` when given. ``map_xyz``
    (N, 3) world points; ``grid``/``truth_grid`` OccupancyGrids. ``progress(i, n)`` is called after each logged
    scan (i = 1..n). Returns the path. Entity paths: see the module docstring.
    """
    import rerun as rr

    from legosm.io.sequence import SequenceReader
    from legosm.voxel import voxel_downsample

    if not hasattr(sequence, "stamps"):
        sequence = SequenceReader(sequence)
    if scan_stride < 1:
        raise ValueError(f"scan_stride must be >= 1, got {scan_stride}")
    path = Path(path)
    stamps = np.asarray(sequence.stamps, dtype=np.float64)
    est_idx = _pose_index(stamps, trajectory)
    scans = np.flatnonzero(est_idx >= 0)[::scan_stride]
    gt = sequence.ground_truth
    est_xyz = trajectory.positions_xyz.astype(np.float32)
    gt_xyz = None if gt is None else gt.positions_xyz.astype(np.float32)
    lut = _turbo_lut()
    if map_xyz is not None and len(map_xyz):
        map_xyz = np.asarray(map_xyz, dtype=np.float32).reshape(-1, 3)
        z_range = tuple(float(v) for v in np.percentile(map_xyz[:, 2], (2.0, 98.0)))
    else:
        z0 = trajectory.poses[:, 2, 3]
        z_range = (float(z0.min()) - 1.0, float(z0.max()) + 2.0)  # about floor to ceiling around the sensor

    rec = rr.RecordingStream("legosm", recording_id=uuid.uuid4())
    rec.set_log_time_enabled(False)
    grids = [n for n, g in (("built", grid), ("truth", truth_grid)) if g is not None]
    tmp = path.parent / f".{path.name}.tmp-{secrets.token_hex(4)}.rrd"
    try:
        rec.save(tmp, default_blueprint=_blueprint(grids))
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        thin, thick = rr.Radius.ui_points(1.5), rr.Radius.ui_points(2.5)
        if gt is not None and len(gt):
            rec.log("world/truth/path", rr.LineStrips3D([gt.positions_xyz.astype(np.float32)], colors=[_TRUTH_RGB],
                                                        radii=thin), static=True)
        rec.log("world/estimate/path", rr.LineStrips3D([est_xyz], colors=[_EST_RGB], radii=thin), static=True)
        if odometry is not None and len(odometry):
            rec.log("world/odometry/path", rr.LineStrips3D([odometry.positions_xyz.astype(np.float32)],
                                                           colors=[_ODOM_RGB], radii=thin), static=True)
        if loops is not None and len(loops):
            loop_idx = _loop_pose_index(loops, est_idx)
            ok = loop_idx.min(axis=1) >= 0
            segs = np.stack([est_xyz[loop_idx[ok, 0]], est_xyz[loop_idx[ok, 1]]], axis=1)
            if loop_true is None:
                colours = np.tile(np.array(_UNSCORED_RGB, dtype=np.uint8), (len(segs), 1))
            else:
                true = np.asarray(loop_true, dtype=bool)[ok]
                colours = np.where(true[:, None], np.array(_TRUE_RGB), np.array(_FALSE_RGB)).astype(np.uint8)
            rec.log("world/loops", rr.LineStrips3D(segs, colors=colours, radii=thick), static=True)
        if map_xyz is not None and len(map_xyz):
            rec.log("world/map", rr.Points3D(map_xyz, colors=_height_colours(map_xyz[:, 2], z_range, lut),
                                             radii=rr.Radius.ui_points(1.0)), static=True)
        for name, g, rgb, z in (("built", grid, _BUILT_CELL_RGB, 0.0), ("truth", truth_grid, _TRUTH_CELL_RGB, -0.01)):
            if g is None:
                continue
            rec.log(f"world/grid/{name}", rr.Points3D(_cells_xyz(g, z), colors=[rgb],
                                                       radii=[0.5 * g.resolution]), static=True)
            rec.log(f"grids/{name}", rr.Image(_grid_image(g), color_model="L"), static=True)

        axes = rr.TransformAxes3D(0.8)
        for k, i in enumerate(scans):
            j = int(est_idx[i])
            rec.set_time("scan", sequence=int(i))
            rec.set_time("time", duration=float(stamps[i]))
            T = trajectory.poses[j]
            xyz = scan_xyz(sequence[int(i)]) @ T[:3, :3].T + T[:3, 3]
            if len(xyz):
                xyz = voxel_downsample(xyz, voxel_m).astype(np.float32)
            rec.log("world/scan", rr.Points3D(xyz, colors=_height_colours(xyz[:, 2], z_range, lut),
                                              radii=rr.Radius.ui_points(1.5)))
            rec.log("world/lidar", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]), axes)
            rec.log("world/estimate/so_far", rr.LineStrips3D([_upto(est_xyz, j)], colors=[_EST_RGB], radii=thick))
            if gt is not None:
                rec.log("world/truth/so_far", rr.LineStrips3D([_upto(gt_xyz, int(i))], colors=[_TRUTH_RGB],
                                                              radii=thick))
            if progress is not None:
                progress(k + 1, len(scans))
        rec.flush()
        rec.disconnect()  # closes the file sink and writes the footer
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)
    return path


def _upto(xyz: np.ndarray, j: int, max_vertices: int = _MAX_SO_FAR) -> np.ndarray:
    """The path ``xyz[:j + 1]`` thinned to at most about ``max_vertices`` vertices, always ending at ``xyz[j]``."""
    step = -(-(j + 1) // max_vertices)
    if step <= 1:
        return xyz[:j + 1]
    return np.concatenate([xyz[:j + 1:step], xyz[j:j + 1]])


def _loop_pose_index(loops, est_idx: np.ndarray) -> np.ndarray:
    """(L, 2) estimate pose index of each loop's query and match scan, -1 where unknown."""
    qm = np.column_stack([np.asarray(loops.query_scan), np.asarray(loops.match_scan)]).astype(np.int64)
    inside = (qm >= 0) & (qm < len(est_idx))
    return np.where(inside, est_idx[np.clip(qm, 0, max(len(est_idx) - 1, 0))], -1)


def resolve_rrd(run_dir_or_rrd) -> Path:
    """``OUT/run.rrd`` for a run folder, or the given ``.rrd`` path; LegosmError naming the path when missing."""
    p = Path(run_dir_or_rrd)
    rrd = p if p.suffix == ".rrd" or p.is_file() else p / RRD_NAME
    if not rrd.is_file():
        raise LegosmError(f"{rrd}: no such rerun recording (write one with sim.bench.recording.write_recording)")
    return rrd


def open_viewer(run_dir_or_rrd, *, dry_run: bool = False, wait: bool = False):
    """Launch the rerun viewer on a run's recording (see :func:`resolve_rrd`).

    Uses the ``rerun`` executable next to ``sys.executable``, else ``python -m rerun``. Returns the command
    list with ``dry_run``, the exit code with ``wait``, otherwise the running ``subprocess.Popen``.
    """
    rrd = resolve_rrd(run_dir_or_rrd)
    exe = Path(sys.executable).parent / "rerun"
    cmd = [str(exe), str(rrd)] if exe.is_file() and os.access(exe, os.X_OK) else [sys.executable, "-m", "rerun",
                                                                                   str(rrd)]
    if dry_run:
        return cmd
    proc = subprocess.Popen(cmd)
    return proc.wait() if wait else proc


def entity_paths(rrd) -> list[str]:
    """Sorted entity paths logged in the recording ``rrd`` (read back with ``rerun.chunk.RrdReader``)."""
    from rerun.chunk import RrdReader

    return sorted({chunk.entity_path for chunk in RrdReader(rrd).stream()})
