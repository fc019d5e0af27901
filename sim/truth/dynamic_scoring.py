"""Dynamic-object filtering scored per point of the final map, as the KTH DynamicMap benchmark does.

Truth per stored map point (:func:`map_point_dynamic`): the simulator labels every return with the object it
hit. A map keyframe's points are the pipeline's deskewed, voxelised cloud in the lidar frame at the deskew
reference time; the scan's raw returns are moved into that same frame with the *true* motion (every point
with the true pose at its own firing time), and each stored point takes the label of its nearest raw return.
It is dynamic when that return hit a dynamic object (a person, a vehicle).

Per filter of :mod:`legosm.maps.dynamic_filter` (Zhang et al., "A Dynamic Points Removal Benchmark in Point
Cloud Maps", ITSC 2023):

* ``SA`` static accuracy: static points kept / static points;
* ``DA`` dynamic accuracy: dynamic points removed / dynamic points;
* ``AA`` associated accuracy: sqrt(SA * DA);

and on the filter's 2-D grid, ``ghost_cells`` (:func:`legosm.metrics.maps.dynamic_ghost_cells`) and
``static_obstacle_recall``. Every stored point counts, ground included, as the benchmark counts its ground
truth map's points.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from legosm.maps.dynamic_filter import FILTERS, filter_maps

__all__ = ["map_point_labels", "map_point_dynamic", "score_dynamic_filters", "plot_dynamic_filters", "DYNAMIC_FIELDS"]

DYNAMIC_FIELDS = ("SA", "DA", "AA", "ghost_cells", "static_obstacle_recall", "static_points", "dynamic_points")
_MATCH_M = 0.3  # a stored point further than this from every raw return is left static (none expected)


def _dynamic_ids(sequence) -> np.ndarray:
    return np.array([oid for oid, o in (sequence.objects or {}).items() if o["class"] == "dynamic"], dtype=np.int64)


def map_point_labels(sequence, keyframes, reference: float = 0.5, only=None) -> np.ndarray:
    """(N,) int64 per stored point of ``keyframes``: the object id of its nearest raw return (moved with the true
    motion into the keyframe's frame at ``stamp + reference * period``), -1 when none lies within 0.3 m. With
    ``only`` (object ids), keyframes whose scan hit none of them are skipped (their points stay -1)."""
    from scipy.spatial import cKDTree

    from legosm.types import interpolate_poses

    out = np.full(len(keyframes.points), -1, dtype=np.int64)
    gt = sequence.ground_truth
    if gt is None or not sequence.has_labels:
        return out
    period = sequence.sensor.period_s
    for k in range(len(keyframes)):
        si = int(keyframes.scan_index[k])
        lab = sequence.labels(si)
        if only is not None and not np.isin(lab, only).any():
            continue
        scan = sequence[si]
        p = np.column_stack([scan["x"], scan["y"], scan["z"]]).astype(np.float64)
        ok = np.isfinite(p).all(axis=1)
        p, lab = p[ok], lab[ok]
        t0 = float(sequence.true_stamps[si])
        T = interpolate_poses(gt.stamps, gt.poses, t0 + scan["time"][ok].astype(np.float64))
        T_ref = interpolate_poses(gt.stamps, gt.poses, np.array([t0 + reference * period]))[0]
        w = np.einsum("nij,nj->ni", T[:, :3, :3], p) + T[:, :3, 3]
        local = (w - T_ref[:3, 3]) @ T_ref[:3, :3]
        a, b = keyframes.offsets[k], keyframes.offsets[k + 1]
        d, j = cKDTree(local).query(np.asarray(keyframes.points[a:b], dtype=np.float64), workers=-1)
        out[a:b] = np.where(d <= _MATCH_M, lab[j], -1)
    return out


def map_point_dynamic(sequence, keyframes, reference: float = 0.5) -> np.ndarray:
    """(N,) bool per stored point of ``keyframes``: its nearest raw return hit a dynamic object (module
    docstring)."""
    dyn = _dynamic_ids(sequence)
    if not len(dyn):
        return np.zeros(len(keyframes.points), dtype=bool)
    return np.isin(map_point_labels(sequence, keyframes, reference, only=dyn), dyn)


def score_dynamic_filters(sequence, keyframes, maps_cfg, truth, names=FILTERS, reference: float = 0.5,
                          filtered=None) -> tuple[dict, dict]:
    """(rows, filtered): per filter name the :data:`DYNAMIC_FIELDS`, and the
    :class:`~legosm.maps.dynamic_filter.FilteredMap` s (for :func:`plot_dynamic_filters`). ``truth``: the
    :class:`sim.truth.map_scoring.MapTruth` of the run."""
    from sim.truth.map_scoring import score_grid_against

    dynamic = map_point_dynamic(sequence, keyframes, reference)
    filtered = filtered or filter_maps(keyframes, maps_cfg, names)
    n_dyn, n_sta = int(dynamic.sum()), int((~dynamic).sum())
    rows = {}
    for name, fm in filtered.items():
        sa = float((fm.kept & ~dynamic).sum() / n_sta) if n_sta else float("nan")
        da = float((~fm.kept & dynamic).sum() / n_dyn) if n_dyn else float("nan")
        g = score_grid_against(fm.grid, truth)
        rows[name] = {"SA": sa, "DA": da, "AA": float(np.sqrt(sa * da)) if n_dyn and n_sta else float("nan"),
                      "ghost_cells": g["dynamic_ghost_cells"], "static_obstacle_recall": g["static_obstacle_recall"],
                      "static_points": n_sta, "dynamic_points": n_dyn}
    return rows, {"filtered": filtered, "dynamic": dynamic}


def plot_dynamic_filters(keyframes, art: dict, path: str | Path, max_static: int = 400_000) -> Path:
    """A top view per filter of the stored map points: static kept (grey), static removed (orange), dynamic
    kept (red), dynamic removed (green). Written atomically (PNG)."""
    from sim.bench.report import new_figure, save_png

    world = keyframes.world_points()
    dyn = art["dynamic"]
    filtered = art["filtered"]
    rng = np.random.default_rng(0)
    sta = np.flatnonzero(~dyn)
    if len(sta) > max_static:
        sta = np.sort(rng.choice(sta, max_static, replace=False))
    dyn_i = np.flatnonzero(dyn)
    n = len(filtered)
    span = np.ptp(world[:, :2], axis=0) + 1e-9
    fig = new_figure(12.0, max(2.0, min(4.0, 12 * span[1] / span[0])) * n + 0.5)
    axes = np.atleast_1d(fig.subplots(n, 1, sharex=True))
    for ax, (name, fm) in zip(axes, filtered.items()):
        for idx, keep, colour, label in ((sta, True, "0.7", "static kept"), (sta, False, "tab:orange", "static removed"),
                                         (dyn_i, True, "tab:red", "dynamic kept"),
                                         (dyn_i, False, "tab:green", "dynamic removed")):
            sel = idx[fm.kept[idx] == keep]
            ax.scatter(world[sel, 0], world[sel, 1], s=0.2 if idx is sta else 1.0, c=colour, label=label,
                       rasterized=True, linewidths=0)
        ax.set_title(name, fontsize=9)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
    axes[0].legend(loc="upper right", fontsize=7, markerscale=8)
    axes[-1].set_xlabel("x (m)")
    return save_png(fig, path)
