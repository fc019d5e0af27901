"""Report figures of a bench run: trajectory top view, translation error, built grid against truth.

Everything is in the world frame (REP-103, metres; top views: x to the right, y up). Figures are
drawn on a ``matplotlib.figure.Figure`` with its own Agg canvas (no pyplot, so the global backend of a
pyplot user is left alone) and written as PNG atomically: ``<name>.tmp.png`` then ``os.replace``.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from legosm.io.mapserver import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from legosm.polyline import arc_length
from legosm.types import Trajectory

__all__ = ["plot_trajectory", "plot_errors", "plot_grid", "grid_categories", "CATEGORIES", "new_figure", "save_png"]

DPI = 110
_MAX_PIXELS = 1100  # longest side of a raster layer before priority pooling (about the axes pixel width)

#: Grid comparison categories, in increasing priority: (code, key, legend label, RGB 0..1).
CATEGORIES = (
    (0, "unknown", "unknown in built", (0.85, 0.85, 0.85)),
    (1, "free", "built free", (1.0, 1.0, 1.0)),
    (2, "truth_occupied", "truth occupied (not judged)", (0.45, 0.45, 0.45)),
    (3, "agreement", "agreement", (0.10, 0.70, 0.20)),
    (4, "miss", "miss (visible, not built)", (1.0, 0.55, 0.0)),
    (5, "ghost", "ghost (no truth near)", (0.90, 0.05, 0.05)),
    (6, "dynamic_ghost", "dynamic ghost (pedestrian)", (0.90, 0.0, 0.90)),
)
_CODE = {key: code for code, key, _, _ in CATEGORIES}
_PALETTE = (np.array([rgb for *_, rgb in CATEGORIES]) * 255).round().astype(np.uint8)
_PEER_COLOURS = ("tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")


# ----------------------------------------------------------------------------------------------- helpers

def new_figure(width_in: float, height_in: float) -> Figure:
    fig = Figure(figsize=(width_in, height_in), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def save_png(fig: Figure, path) -> Path:
    """Write ``fig`` to ``path`` (PNG) atomically; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.png")
    try:
        fig.savefig(tmp, dpi=DPI, format="png")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _fig_size(span_x: float, span_y: float, width_in: float = 10.0, extra_in: float = 1.6) -> tuple[float, float]:
    """Figure (width, height) in inches for an equal-aspect plot of span_x by span_y metres."""
    ratio = span_y / max(span_x, 1e-9)
    return width_in, float(np.clip(width_in * 0.85 * ratio + extra_in, 3.8, 11.0))


def _pool_max(codes: np.ndarray, max_pixels: int = _MAX_PIXELS) -> tuple[np.ndarray, int]:
    """Block-maximum of an (H, W) integer/bool raster so its longest side is <= ``max_pixels``.

    Higher codes win, so a one-cell wall or miss stays visible when the image is shrunk. Returns (raster, k).
    """
    h, w = codes.shape
    k = int(np.ceil(max(h, w) / max_pixels))
    if k <= 1:
        return codes, 1
    hp, wp = -(-h // k) * k, -(-w // k) * k
    pad = np.zeros((hp, wp), dtype=codes.dtype)
    pad[:h, :w] = codes
    return pad.reshape(hp // k, k, wp // k, k).max(axis=(1, 3)), k


def _occupied_layer(ax, grid: OccupancyGrid, rgba=(0.78, 0.78, 0.78, 1.0)) -> None:
    """Draw the occupied cells of ``grid`` as a flat-coloured background (cropped to them, world metres)."""
    occ = grid.data == OCCUPIED
    if not occ.any():
        return
    rows, cols = np.flatnonzero(occ.any(axis=1)), np.flatnonzero(occ.any(axis=0))
    i0, i1, j0, j1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    pooled, k = _pool_max(occ[i0:i1, j0:j1])
    img = np.zeros(pooled.shape + (4,), dtype=np.uint8)
    img[pooled] = (np.asarray(rgba) * 255).round().astype(np.uint8)
    r = grid.resolution
    x0, y0 = grid.origin_xy + np.array([j0, i0]) * r
    ax.imshow(img, origin="lower", interpolation="nearest", zorder=0,  # pooled blocks: k cells a pixel
              extent=(x0, x0 + pooled.shape[1] * k * r, y0, y0 + pooled.shape[0] * k * r))


# ------------------------------------------------------------------------------------------ trajectory

def plot_trajectory(path, gt: Trajectory, est: Trajectory, odom: Trajectory | None = None, loops=None,
                    loop_true=None, peers: dict | None = None, truth_grid: OccupancyGrid | None = None) -> Path:
    """Top view (world x, y in metres, equal aspect) of truth, estimate, odometry, peers and accepted loops.

    ``loops`` (LoopRecords) are drawn between the estimate's positions at ``query_scan`` and ``match_scan``
    (estimate poses indexed by scan), green where ``loop_true[i]``, red otherwise (grey-violet when unscored).
    ``truth_grid`` occupied cells form a light-grey background.
    """
    peers = peers or {}
    tracks = [gt.positions_xyz, est.positions_xyz] + [t.positions_xyz for t in ([odom] if odom else [])]
    tracks += [t.positions_xyz for t in peers.values()]
    xy = np.concatenate([p[:, :2] for p in tracks if len(p)]) if any(len(p) for p in tracks) else np.zeros((1, 2))
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    pad = max(1.0, 0.05 * float(np.max(hi - lo)))
    lo, hi = lo - pad, hi + pad
    fig = new_figure(*_fig_size(*(hi - lo)))
    ax = fig.add_subplot()
    if truth_grid is not None:
        _occupied_layer(ax, truth_grid)
    g, e = gt.positions_xyz, est.positions_xyz
    ax.plot(g[:, 0], g[:, 1], color="black", lw=1.6, label="truth", zorder=3)
    ax.plot(e[:, 0], e[:, 1], color="tab:blue", lw=1.4, label="estimate", zorder=4)
    if odom is not None and len(odom):
        o = odom.positions_xyz
        ax.plot(o[:, 0], o[:, 1], color="0.45", lw=1.1, ls="--", label="odometry", zorder=2)
    for (name, tr), colour in zip(peers.items(), _PEER_COLOURS * 4):
        p = tr.positions_xyz
        ax.plot(p[:, 0], p[:, 1], color=colour, lw=1.1, label=str(name), zorder=2)
    title = "Trajectories (top view)"
    if loops is not None and len(loops):
        q, m = np.asarray(loops.query_scan), np.asarray(loops.match_scan)
        inside = (q >= 0) & (q < len(e)) & (m >= 0) & (m < len(e))
        segs = np.stack([e[q[inside], :2], e[m[inside], :2]], axis=1)
        if loop_true is None:
            ax.add_collection(LineCollection(segs, colors="tab:purple", lw=1.0, alpha=0.8, zorder=5,
                                             label=f"loops: {len(segs)} (unscored)"))
            title += f" - loops: {len(loops)} accepted"
        else:
            ok = np.asarray(loop_true, dtype=bool)[inside]
            n_true, n_false = int(ok.sum()), int((~ok).sum())
            for sel, colour, label in ((ok, "tab:green", f"loops: {n_true} true"),
                                       (~ok, "tab:red", f"loops: {n_false} false")):
                ax.add_collection(LineCollection(segs[sel], colors=colour, lw=1.2, alpha=0.85, zorder=5,
                                                 label=label))
            title += f" - loops: {n_true} true, {n_false} false"
    if len(g):
        ax.plot(*g[-1, :2], marker="s", ms=7, mfc="black", mec="black", ls="", label="end (truth)", zorder=6)
    if len(e):
        ax.plot(*e[-1, :2], marker="s", ms=7, mfc="tab:blue", mec="black", ls="", label="end (estimate)", zorder=6)
    if len(g):
        ax.plot(*g[0, :2], marker="o", ms=12, mfc="none", mec="tab:green", mew=2.2, ls="", label="start",
                zorder=7)
    # View the tracks (not the whole background grid); "datalim" then widens the short side to fill the axes.
    ax.ignore_existing_data_limits = True
    ax.update_datalim([lo, hi])
    ax.autoscale_view(tight=True)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m, world)")
    ax.set_ylabel("y (m, world)")
    ax.set_title(title)
    ax.grid(True, lw=0.4, alpha=0.5)
    handles, labels = ax.get_legend_handles_labels()
    if truth_grid is not None:
        handles.append(Patch(color=(0.78, 0.78, 0.78), label="truth occupied"))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 5), fontsize=9, frameon=False)
    fig.tight_layout(rect=(0, (0.75 if len(handles) > 5 else 0.5) / fig.get_figheight(), 1, 1))
    return save_png(fig, path)


# --------------------------------------------------------------------------------------------- errors

def plot_errors(path, gt: Trajectory, est: Trajectory) -> Path:
    """Translation error (m) per pose against distance travelled along the truth (m).

    Two lines: after SE(3) Umeyama alignment (as ATE) with its RMSE as a horizontal line, and unaligned
    (the estimate as given, anchored at the start pose). Poses are matched by stamp.
    """
    from legosm.metrics.trajectory import associate, ate

    gt, est = associate(gt, est, max_diff_s=1e-6)
    aligned = ate(gt, est, align=True)
    raw = ate(gt, est, align=False)
    g = gt.positions_xyz
    dist = arc_length(g)
    fig = new_figure(10.0, 4.8)
    ax = fig.add_subplot()
    ax.plot(dist, raw.errors, color="0.4", lw=1.2, label=f"unaligned (start-anchored), rmse {raw.rmse:.3f} m")
    ax.plot(dist, aligned.errors, color="tab:blue", lw=1.4, label="SE(3)-aligned")
    ax.axhline(aligned.rmse, color="tab:red", ls="--", lw=1.1, label=f"ATE rmse {aligned.rmse:.3f} m")
    ax.set_xlabel("distance travelled along truth (m)")
    ax.set_ylabel("translation error (m)")
    ax.set_title(f"Translation error - ATE rmse {aligned.rmse:.3f} m (max {aligned.max:.3f} m, "
                 f"{len(gt)} poses, {dist[-1]:.1f} m path)")
    ax.set_xlim(0.0, max(float(dist[-1]), 1e-6))
    ax.set_ylim(bottom=0.0)
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.legend(loc="upper left", fontsize=9)
    fig.tight_layout()
    return save_png(fig, path)


# ----------------------------------------------------------------------------------------------- grid

def grid_categories(built: OccupancyGrid, truth: OccupancyGrid, visible: np.ndarray | None = None,
                    dynamic: np.ndarray | None = None, tol_cells: int = 1) -> tuple[np.ndarray, dict[str, int]]:
    """(H, W) uint8 category codes (:data:`CATEGORIES`) in the truth grid's frame, and cells per category key.

    ``b`` = built overlaid on truth. Agreement: truth-occupied with built-occupied within ``tol_cells``
    (Chebyshev), or built-occupied with truth-occupied within tol. Miss: ``visible`` truth-occupied with no
    built-occupied within tol (without ``visible``: truth-occupied cells touching built-known truth-free
    cells, as :func:`legosm.metrics.maps.score_grid`). Ghost: built-occupied with no truth-occupied within
    tol, where truth is known (free or occupied, as ``score_grid`` judges); dynamic ghost: a ghost in a
    ``dynamic`` (pedestrian) cell. Remaining truth-occupied cells: not judged.
    Masks are bool in the truth grid's shape.
    """
    from legosm.metrics.maps import grid_cells

    c = grid_cells(built, truth, tol_cells, visible)  # the masks score_grid counts
    b, occ_t = c.built, truth.data == OCCUPIED
    codes = np.full(occ_t.shape, _CODE["unknown"], dtype=np.uint8)
    codes[b == FREE] = _CODE["free"]
    codes[occ_t] = _CODE["truth_occupied"]
    codes[(occ_t & c.near_built) | ((b == OCCUPIED) & c.near_truth)] = _CODE["agreement"]
    codes[c.visible & ~c.near_built] = _CODE["miss"]
    ghost = c.judged & ~c.near_truth  # built cells where truth is unknown are not judged
    codes[ghost] = _CODE["ghost"]
    if dynamic is not None:
        codes[ghost & np.asarray(dynamic, dtype=bool)] = _CODE["dynamic_ghost"]
    hist = np.bincount(codes.ravel(), minlength=len(CATEGORIES))
    return codes, {key: int(hist[code]) for code, key, _, _ in CATEGORIES}


def _panels(i0: int, i1: int, j0: int, j1: int, max_ratio: float = 4.5) -> tuple[list[tuple], bool]:
    """Split a long crop (cell bounds) into up to 4 equal pieces along its long side; (pieces, stacked)."""
    h, w = i1 - i0, j1 - j0
    n = int(min(4, max(1, np.ceil(max(h, w) / max(min(h, w), 1) / max_ratio))))
    if w >= h:
        cuts = np.linspace(j0, j1, n + 1).round().astype(int)
        return [(i0, i1, a, b) for a, b in zip(cuts[:-1], cuts[1:])], True
    cuts = np.linspace(i0, i1, n + 1).round().astype(int)[::-1]  # top panel first: max y
    return [(b, a, j0, j1) for a, b in zip(cuts[:-1], cuts[1:])], False


def plot_grid(path, built: OccupancyGrid, truth: OccupancyGrid, visible: np.ndarray | None = None,
              dynamic: np.ndarray | None = None, tol_cells: int = 1) -> Path:
    """The built grid over the truth grid (truth frame, world metres), coloured by :func:`grid_categories`.

    Cropped to the cells known in the built grid (plus misses) + 1 m; a long map is cut into up to 4 panels
    along its long side. Legend with per-category cell counts.
    """
    from legosm.metrics.maps import overlay

    codes, counts = grid_categories(built, truth, visible, dynamic, tol_cells)
    known = (overlay(built, truth) != UNKNOWN) | (codes == _CODE["miss"])
    res, (ox, oy) = truth.resolution, truth.origin_xy
    h, w = codes.shape
    if known.any():
        rows, cols = np.flatnonzero(known.any(axis=1)), np.flatnonzero(known.any(axis=0))
        m = int(np.ceil(1.0 / res))
        i0, i1 = max(0, rows[0] - m), min(h, rows[-1] + 1 + m)
        j0, j1 = max(0, cols[0] - m), min(w, cols[-1] + 1 + m)
    else:
        i0, i1, j0, j1 = 0, h, 0, w
    panels, stacked = _panels(i0, i1, j0, j1)
    n = len(panels)
    pi0, pi1, pj0, pj1 = panels[0]
    ratio = (pi1 - pi0) / max(pj1 - pj0, 1)  # height / width of one panel
    width_in = 11.0
    axes_w = (width_in - 1.3) / (1 if stacked else n)
    height_in = float(np.clip((n if stacked else 1) * (axes_w * ratio + 0.55) + 1.7, 3.5, 14.0))
    fig = new_figure(width_in, height_in)
    axes = fig.subplots(n, 1, squeeze=False)[:, 0] if stacked else fig.subplots(1, n, squeeze=False)[0]
    shown_k = 1
    for ax, (a0, a1, b0, b1) in zip(axes, panels):
        pooled, k = _pool_max(codes[a0:a1, b0:b1])
        shown_k = max(shown_k, k)
        x0, y0 = ox + b0 * res, oy + a0 * res
        # Pooled blocks may stick out past the piece by < k cells: the extent covers the padded image.
        ax.imshow(_PALETTE[pooled], origin="lower", interpolation="nearest",
                  extent=(x0, x0 + pooled.shape[1] * k * res, y0, y0 + pooled.shape[0] * k * res))
        ax.set_xlim(x0, ox + b1 * res)
        ax.set_ylim(y0, oy + a1 * res)
        ax.set_aspect("equal")
        ax.set_ylabel("y (m, world)")
        ax.tick_params(labelsize=9)
    for ax in (axes[-1:] if stacked else axes):
        ax.set_xlabel("x (m, world)")
    judged = counts["agreement"] + counts["ghost"] + counts["dynamic_ghost"] + counts["miss"]
    fig.suptitle(f"Built grid vs truth ({res * 100:.0f} cm cells, tolerance {tol_cells} cell): "
                 f"{counts['agreement']} agree, {counts['miss']} missed, "
                 f"{counts['ghost'] + counts['dynamic_ghost']} ghost of {judged} judged"
                 + ("" if shown_k == 1 else f" [{shown_k}x{shown_k} cells per pixel]"), fontsize=11)
    handles = [Patch(facecolor=rgb, edgecolor="0.3", lw=0.5, label=f"{label}: {counts[key]}")
               for _, key, label, rgb in CATEGORIES]
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=9, frameon=False)
    fig.tight_layout(rect=(0, 0.75 / height_in + 0.02, 1, 1))
    return save_png(fig, path)
