"""Range-image checks for faulty sweeps: isolated near returns (dust, spray) and missing sectors (lost packets).

Range image as :class:`legosm.frontend.projection.RangeImage` (rows = rings, columns = azimuth, wrapping);
metres.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

__all__ = ["despeckle", "despike", "missing_sectors", "columns_with_returns"]


def _without(image, drop: np.ndarray):
    """(``image`` with the pixels ``drop`` emptied, how many)."""
    k = int(drop.sum())
    if not k:
        return image, 0
    rng, xyz, tt, idx = image.range_m.copy(), image.xyz.copy(), image.time_s.copy(), image.index.copy()
    rng[drop], xyz[drop], tt[drop], idx[drop] = 0.0, 0.0, 0.0, -1
    return replace(image, range_m=rng, xyz=xyz, time_s=tt, index=idx), k


def despeckle(image, max_range_m: float, tolerance_m: float):
    """(image without isolated near returns, count removed).

    A return nearer than ``max_range_m`` is isolated when none of its 8 neighbours in the range image (columns
    wrap) holds a return within ``max(tolerance_m, 5 % of its range)`` of its range. Airborne dust and spray
    give such single returns in front of the true surface; a surface, even a thin pole or cable seen at a few
    metres, fills neighbouring pixels of one row at nearly the same range.
    """
    r = image.range_m
    near = (r > 0) & (r < max_range_m)
    if not near.any():
        return image, 0
    tol = np.maximum(tolerance_m, 0.05 * r)
    R, C = r.shape
    pad = np.zeros((R + 2, C + 2), dtype=r.dtype)
    pad[1:-1, 1:-1] = r
    pad[1:-1, 0], pad[1:-1, -1] = r[:, -1], r[:, 0]
    supported = np.zeros_like(near)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if dr == 0 and dc == 0:
                continue
            nb = pad[1 + dr:R + 1 + dr, 1 + dc:C + 1 + dc]
            supported |= (nb > 0) & (np.abs(nb - r) <= tol)
    return _without(image, near & ~supported)


def despike(image, jump_m: float, span: int = 2, front_m: float | None = None):
    """(image without range spikes behind a surface, count removed).

    A return lies behind a surface when, on both sides along its ring, some return among the ``span`` nearest
    columns is more than ``jump_m`` nearer (and ``jump_m`` + 5 % of the range): the surface it is embedded in
    is in front of it. Multipath off a wet or glossy wall gives such returns, scattered among the wall's own (the
    beam went on to another surface and back, so its range is too long); a real surface seen through a gap needs
    a gap of at most ``span`` columns (0.4 deg on a VLP-16: 7 cm at 10 m) on both sides of it. With ``front_m``,
    a single return more than ``front_m`` (+ 2 % of its range) *in front of* both its ring neighbours goes too:
    dust just before a wall, which the wall's returns make look supported.
    """
    r = image.range_m
    R, C = r.shape
    valid = r > 0
    if not valid.any():
        return image, 0
    tol = jump_m + 0.05 * r
    front = {}
    for side in (-1, 1):
        f = np.zeros_like(valid)
        for k in range(1, span + 1):
            nb = np.roll(r, side * k, axis=1)  # columns wrap: the sweep is a circle
            f |= (nb > 0) & (r - nb > tol)
        front[side] = f
    drop = valid & front[-1] & front[1]
    if front_m is not None:  # single returns in front of both ring neighbours: dust a wall's return supports
        ahead = valid.copy()
        for side in (-1, 1):
            nb = np.roll(r, side, axis=1)
            ahead &= (nb > 0) & (nb - r > front_m + 0.02 * r)
        drop |= ahead
    return _without(image, drop)


def columns_with_returns(scan, columns: int) -> np.ndarray:
    """(columns,) bool: the azimuth columns (as :func:`legosm.frontend.projection.column_of_azimuth`) holding at
    least one return of the raw ``scan`` (any range: a lost packet takes every return of its columns)."""
    from legosm.frontend.projection import column_of_azimuth

    has = np.zeros(columns, dtype=bool)
    if len(scan):
        has[column_of_azimuth(np.arctan2(scan["y"], scan["x"]), columns)] = True
    return has


def missing_sectors(has: np.ndarray, min_columns: int, shadow: np.ndarray | None = None) -> tuple[int, int]:
    """(sectors, columns): runs of at least ``min_columns`` consecutive columns without a return (``has``
    (C,) bool, columns wrap) between columns with returns, and their total width. ``shadow`` (C,) bool: columns
    that are always empty (the sensor's mount, the vehicle) and never count. A sweep with no return at all
    counts as none."""
    has = np.asarray(has, dtype=bool)
    if not has.any():
        return 0, 0
    if shadow is not None:
        has = has | shadow
    if has.all():
        return 0, 0
    # Rotate so the image starts on a column with returns, then measure the empty runs.
    start = int(np.argmax(has))
    h = np.roll(has, -start)
    edges = np.diff(np.concatenate([[1], h.astype(np.int8), [1]]))
    starts, ends = np.flatnonzero(edges == -1), np.flatnonzero(edges == 1)
    runs = ends - starts
    big = runs >= min_columns
    return int(big.sum()), int(runs[big].sum())
