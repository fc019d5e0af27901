"""Map accuracy against truth: occupancy-grid agreement, dynamic ghosts, static-obstacle recall, dimensions.

Grids follow :mod:`legosm.io.mapserver` (lattice-aligned origins), so a built grid and a truth
grid of one resolution overlay by an integer shift. Definitions (``tol`` = 1 cell, Chebyshev):

* **visible truth obstacles** ``S``: the caller's ``visible`` mask (truth-occupied cells the sensor
  had in line of sight, e.g. from the true trajectory) or, without one, truth-occupied cells with a
  4-neighbour that is truth-free and known (free or occupied) in the built grid: the obstacle
  surfaces facing space the sensor observed. Wall interiors and rock behind them never count.
* **judged built obstacles** ``B``: built-occupied cells where truth is known (free or occupied).
* ``grid_precision``: share of ``B`` with a truth-occupied cell within ``tol``;
  ``grid_recall``: share of ``S`` with a built-occupied cell within ``tol``; ``grid_f1``;
  ``grid_iou``: strict cell IoU |B ∩ S| / |B ∪ S| (no tolerance).
* ``dynamic_ghost_cells``: built-occupied cells that are truth-free with no truth-occupied cell
  within ``tol``, in cells a pedestrian was seen in during the run.
* ``static_obstacle_recall``: share of the visible cells of the named static obstacles with a
  built-occupied cell within ``tol``.

**Dimensions** (Table 4, :func:`rectangle_dimensions`): a rectangle (a solid obstacle, or the
free space of a corridor) is measured from map points, not by counting cells. In the
rectangle's nominal frame (u along its length, v along its width), each of its four sides is
located from the points near it (within ``search_m``, excluding ``corner_m`` at the ends):
start at their median, then 3 times take the mean of the points within ``slab_m`` of the
current estimate: a trimmed line fit of that face, noise averaged, far outliers ignored. A
side with fewer than ``min_points`` points (a face the sensor never saw, e.g. against a
wall) is placed at the 99.5 % quantile of all the rectangle's points along that axis
instead and flagged ``extreme``. Length = u+ - u-, width = v+ - v-.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from legosm.io.mapserver import FREE, OCCUPIED, UNKNOWN, OccupancyGrid

__all__ = ["overlay", "GridCells", "grid_cells", "score_grid", "dynamic_ghost_cells", "static_obstacle_recall",
           "rectangle_dimensions"]


def overlay(built: OccupancyGrid, truth: OccupancyGrid) -> np.ndarray:
    """``built``'s cells in ``truth``'s frame: (H_t, W_t) int8, UNKNOWN where ``built`` has no cell."""
    di, dj = truth.cell_offset(built)  # truth (i, j) is built (i + di, j + dj)
    out = np.full(truth.shape, UNKNOWN, dtype=np.int8)
    hb, wb = built.shape
    ht, wt = truth.shape
    i0, j0 = max(0, -di), max(0, -dj)
    i1, j1 = min(ht, hb - di), min(wt, wb - dj)
    if i1 > i0 and j1 > j0:
        out[i0:i1, j0:j1] = built.data[i0 + di:i1 + di, j0 + dj:j1 + dj]
    return out


def _dilate(mask: np.ndarray, cells: int) -> np.ndarray:
    from scipy import ndimage

    if cells <= 0:
        return mask
    return ndimage.binary_dilation(mask, structure=np.ones((2 * cells + 1,) * 2, dtype=bool))


def _visible_truth(b: np.ndarray, t: np.ndarray, visible: np.ndarray | None = None) -> np.ndarray:
    from scipy import ndimage

    if visible is not None:
        return np.asarray(visible, dtype=bool) & (t == OCCUPIED)
    seen_free = (t == FREE) & (b != UNKNOWN)
    touch = ndimage.binary_dilation(seen_free, structure=ndimage.generate_binary_structure(2, 1))
    return (t == OCCUPIED) & touch


@dataclass(frozen=True)
class GridCells:
    """Per-cell masks of a built grid judged against truth, all (H_t, W_t) in the truth grid's frame.

    ``built``: the built grid overlaid (:func:`overlay`); ``judged``: built-occupied where truth is known
    (``B``); ``visible``: the visible truth obstacles (``S``); ``near_built`` / ``near_truth``: within
    ``tol`` cells of a built- / truth-occupied cell.
    """

    built: np.ndarray
    judged: np.ndarray
    visible: np.ndarray
    near_built: np.ndarray
    near_truth: np.ndarray


def grid_cells(built: OccupancyGrid, truth: OccupancyGrid, tol_cells: int = 1,
               visible: np.ndarray | None = None) -> GridCells:
    """The masks every grid score here is counted from (module docstring)."""
    b, t = overlay(built, truth), truth.data
    return GridCells(built=b, judged=(b == OCCUPIED) & (t != UNKNOWN), visible=_visible_truth(b, t, visible),
                     near_built=_dilate(b == OCCUPIED, tol_cells), near_truth=_dilate(t == OCCUPIED, tol_cells))


def score_grid(built: OccupancyGrid, truth: OccupancyGrid, tol_cells: int = 1,
               visible: np.ndarray | None = None) -> dict:
    """``grid_iou grid_precision grid_recall grid_f1`` and the cell counts behind them (module docstring)."""
    c = grid_cells(built, truth, tol_cells, visible)
    B, S = c.judged, c.visible
    tp_b = int((B & c.near_truth).sum())
    tp_s = int((S & c.near_built).sum())
    p = tp_b / B.sum() if B.any() else float("nan")
    r = tp_s / S.sum() if S.any() else float("nan")
    f1 = 2 * p * r / (p + r) if (p + r) > 0 else float("nan")
    union = int((B | S).sum())
    return {"grid_iou": int((B & S).sum()) / union if union else float("nan"), "grid_precision": p,
            "grid_recall": r, "grid_f1": f1, "cells_built_occupied": int(B.sum()), "cells_truth_visible": int(S.sum()),
            "cells_built_outside_truth": int(((c.built == OCCUPIED) & (truth.data == UNKNOWN)).sum())}


def dynamic_ghost_cells(built: OccupancyGrid, truth: OccupancyGrid, dynamic: np.ndarray, tol_cells: int = 1) -> int:
    """Built-occupied cells, truth-free beyond ``tol_cells`` of any obstacle, where ``dynamic`` (truth frame,
    bool: a pedestrian was seen there) holds."""
    c = grid_cells(built, truth, tol_cells)
    return int((c.judged & ~c.near_truth & np.asarray(dynamic, dtype=bool)).sum())


def static_obstacle_recall(built: OccupancyGrid, truth: OccupancyGrid, obstacle: np.ndarray,
                           tol_cells: int = 1, visible: np.ndarray | None = None) -> float:
    """Share of the visible cells of ``obstacle`` (truth frame, bool) with a built-occupied cell within tol."""
    c = grid_cells(built, truth, tol_cells, visible)
    vis = c.visible & np.asarray(obstacle, dtype=bool)
    if not vis.any():
        return float("nan")
    return float((vis & c.near_built).sum() / vis.sum())


def _face(x: np.ndarray, start: float, slab_m: float) -> float:
    c = start
    for _ in range(3):
        near = np.abs(x - c) <= slab_m
        if not near.any():
            break
        c = float(x[near].mean())
    return c


def rectangle_dimensions(points_xy: np.ndarray, center_xy, yaw: float, length: float, width: float, *,
                         kind: str = "solid", heights: np.ndarray | None = None, top_m: float | None = None,
                         search_m: float = 0.1, corner_m: float = 0.05, slab_m: float = 0.03,
                         min_points: int = 10) -> dict:
    """Estimated ``length_m`` and ``width_m`` of a rectangle from map points (N, 2) (module docstring).

    ``kind``: ``solid`` (an obstacle: its outer faces) or ``cavity`` (a corridor: the inner faces of the walls
    around its free space). ``center_xy``, ``yaw``, ``length``, ``width`` give the nominal rectangle that says
    which points belong to which face. With ``heights`` (N,) above the floor and a solid's ``top_m``, points
    within 5 cm of the top are top-face points: they never locate a side face (only an unseen side's extreme).
    Returns also each side's position, point count and method.
    """
    p = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2) - np.asarray(center_xy, dtype=np.float64)
    side_pt = np.ones(len(p), dtype=bool)
    if heights is not None and top_m is not None:
        side_pt = np.asarray(heights, dtype=np.float64) < top_m - 0.05
    c, s = np.cos(yaw), np.sin(yaw)
    u, v = p @ np.array([c, s]), p @ np.array([-s, c])
    hl, hw = 0.5 * length, 0.5 * width
    sides = {}
    for name, x, y, half, other in (("u-", u, v, -hl, hw), ("u+", u, v, hl, hw), ("v-", v, u, -hw, hl),
                                    ("v+", v, u, hw, hl)):
        along = np.abs(y) <= other - corner_m
        near = along & side_pt & (np.abs(x - half) <= search_m)
        if near.sum() >= min_points:
            sides[name] = {"position_m": _face(x[near], float(np.median(x[near])), slab_m),
                           "points": int(near.sum()), "method": "face"}
            continue
        pool = x[(np.abs(u) <= hl + search_m) & (np.abs(v) <= hw + search_m)] if kind == "solid" else x[:0]
        if len(pool) < min_points:
            sides[name] = {"position_m": float("nan"), "points": int(len(pool)), "method": "unseen"}
        else:
            sides[name] = {"position_m": float(np.quantile(pool, 0.995 if half > 0 else 0.005)),
                           "points": int(len(pool)), "method": "extreme"}
    est_l = sides["u+"]["position_m"] - sides["u-"]["position_m"]
    est_w = sides["v+"]["position_m"] - sides["v-"]["position_m"]
    return {"length_m": float(est_l), "width_m": float(est_w), "sides": sides}
