"""Geometry helpers for the mine_roadway world (not a world itself: the leading underscore hides it).

Everything here is vectorised numpy and deterministic. Meshes are (V, 3) float64 vertices and
(F, 3) int32 faces, counter-clockwise seen from the side the normal points to; closed solids
(boxes, cylinders) point their normals outward, the rock surface points them into the tunnel.

- :class:`LatticeNoise`: smooth value noise (random coefficients of a cubic B-spline on a
  regular lattice), 2-D or 3-D, unit standard deviation on average.
- :func:`surface_nets`: the iso-surface F = 0 of a sampled field (naive surface nets: one
  vertex per sign-changing cell, one quad per sign-changing grid edge), normals towards F > 0.
- :func:`boxes`, :func:`cylinders`, :func:`tube`, :func:`sweep_section`: primitive builders.
- :func:`complement_boxes`: axis-aligned boxes filling a rectangle minus a union of rectangles.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage

# Mean variance of a cubic B-spline with unit-variance iid coefficients, per axis: the squared
# L2 norm of the cubic B-spline, 151/315.
_BSPLINE_VAR_1D = 151.0 / 315.0


class LatticeNoise:
    """Smooth noise of unit mean variance: a cubic B-spline with N(0, 1) coefficients every ``spacing`` m."""

    def __init__(self, rng: np.random.Generator, lo, hi, spacing: float):
        self.lo = np.asarray(lo, dtype=np.float64) - 2.0 * spacing
        hi = np.asarray(hi, dtype=np.float64) + 2.0 * spacing
        self.spacing = float(spacing)
        shape = tuple(int(np.ceil(n)) + 1 for n in (hi - self.lo) / self.spacing)
        self.coef = rng.standard_normal(shape).astype(np.float32)
        self.scale = 1.0 / np.sqrt(_BSPLINE_VAR_1D ** len(shape))

    def __call__(self, *coords) -> np.ndarray:
        """Noise at points given as one array per axis (any equal shapes)."""
        shape = np.shape(coords[0])
        c = np.stack([(np.ravel(np.asarray(x, dtype=np.float64)) - lo) / self.spacing
                      for x, lo in zip(coords, self.lo)])
        out = ndimage.map_coordinates(self.coef, c, order=3, prefilter=False, mode="nearest", output=np.float32)
        return (out * np.float32(self.scale)).reshape(shape)


# --------------------------------------------------------------------------- iso-surface

def surface_nets(F: np.ndarray, origin, h: float):
    """Mesh of the surface F = 0 of a field sampled at ``origin + h * (i, j, k)``.

    Naive surface nets: each cell whose corners change sign gets one vertex (the mean of the
    edge crossings), each sign-changing edge inside the grid one quad joining its four cells,
    split along its shorter diagonal. Faces are counter-clockwise seen from F > 0. Where the
    field is positive on the grid's boundary the surface is simply open.
    """
    inside = F > 0
    cshape = tuple(n - 1 for n in F.shape)
    cell_ids, points, quads = [], [], []
    for axis in range(3):
        b, c = (axis + 1) % 3, (axis + 2) % 3
        lo = [slice(None)] * 3
        hi = [slice(None)] * 3
        lo[axis], hi[axis] = slice(0, -1), slice(1, None)
        idx = np.nonzero(inside[tuple(lo)] != inside[tuple(hi)])
        nodes = np.stack(idx, axis=1)
        nxt = list(idx)
        nxt[axis] = nxt[axis] + 1
        f0 = F[idx].astype(np.float64)
        f1 = F[tuple(nxt)].astype(np.float64)
        p = nodes.astype(np.float64)
        p[:, axis] += f0 / (f0 - f1)
        corner = []
        valid_all = np.ones(len(nodes), dtype=bool)
        # the four cells around the edge, counter-clockwise about +axis: (b-,c-) (b+,c-) (b+,c+) (b-,c+)
        for db, dc in ((1, 1), (0, 1), (0, 0), (1, 0)):
            ci = nodes.copy()
            ci[:, b] -= db
            ci[:, c] -= dc
            ok = (ci[:, b] >= 0) & (ci[:, b] < cshape[b]) & (ci[:, c] >= 0) & (ci[:, c] < cshape[c])
            ci[~ok] = 0
            flat = np.ravel_multi_index(ci.T, cshape)
            cell_ids.append(flat[ok])
            points.append(p[ok])
            corner.append(flat)
            valid_all &= ok
        q = np.stack(corner, axis=1)[valid_all]
        flip = inside[idx][valid_all]  # free at the low end: the normal must point to -axis
        q[flip] = q[flip][:, ::-1]
        quads.append(q)
    cells = np.concatenate(cell_ids)
    pts = np.concatenate(points)
    uniq, inv = np.unique(cells, return_inverse=True)
    cnt = np.bincount(inv).astype(np.float64)
    V = np.stack([np.bincount(inv, weights=pts[:, d]) / cnt for d in range(3)], axis=1)
    V = np.asarray(origin, dtype=np.float64) + h * V
    Q = np.searchsorted(uniq, np.concatenate(quads))
    d02 = np.linalg.norm(V[Q[:, 0]] - V[Q[:, 2]], axis=1)
    d13 = np.linalg.norm(V[Q[:, 1]] - V[Q[:, 3]], axis=1)
    a = d02 <= d13
    tri = np.concatenate([
        np.where(a[:, None], Q[:, [0, 1, 2]], Q[:, [0, 1, 3]]),
        np.where(a[:, None], Q[:, [0, 2, 3]], Q[:, [1, 2, 3]]),
    ])
    return V, tri.astype(np.int32)


def split_by_x(V: np.ndarray, T: np.ndarray, edges) -> list[tuple[np.ndarray, np.ndarray]]:
    """Split a mesh into pieces by face-centroid x between consecutive ``edges`` (vertices re-indexed)."""
    cx = V[T, 0].mean(axis=1)
    tile = np.clip(np.searchsorted(edges, cx, side="right") - 1, 0, len(edges) - 2)
    out = []
    for k in range(len(edges) - 1):
        f = T[tile == k]
        used, inv = np.unique(f, return_inverse=True)
        out.append((V[used], inv.reshape(-1, 3).astype(np.int32)))
    return out


# --------------------------------------------------------------------------- primitives

_BOX_FACES = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                       [3, 7, 6], [3, 6, 2], [0, 4, 7], [0, 7, 3], [1, 2, 6], [1, 6, 5]])
_BOX_BITS = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
                     dtype=np.float64)


def boxes(lo, hi):
    """Closed axis-aligned boxes with corners ``lo`` and ``hi`` (N, 3)."""
    lo = np.atleast_2d(np.asarray(lo, dtype=np.float64))
    hi = np.atleast_2d(np.asarray(hi, dtype=np.float64))
    V = lo[:, None, :] + _BOX_BITS[None] * (hi - lo)[:, None, :]
    F = _BOX_FACES[None] + 8 * np.arange(len(lo))[:, None, None]
    return V.reshape(-1, 3), F.reshape(-1, 3).astype(np.int32)


def _frame(t: np.ndarray):
    """Unit vectors u, w with (t, u, w) right-handed, for unit directions t (N, 3)."""
    ref = np.where(np.abs(t[:, 2:3]) < 0.9, np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]))
    u = np.cross(t, ref)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    w = np.cross(t, u)
    return u, w


def cylinders(p0, p1, radius, sides: int = 8):
    """Closed cylinders from p0 to p1 (N, 3), radius scalar or (N,), as ``sides``-gon prisms."""
    p0 = np.atleast_2d(np.asarray(p0, dtype=np.float64))
    p1 = np.atleast_2d(np.asarray(p1, dtype=np.float64))
    n = len(p0)
    r = np.broadcast_to(np.asarray(radius, dtype=np.float64), (n,))
    t = p1 - p0
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    u, w = _frame(t)
    phi = 2.0 * np.pi * np.arange(sides) / sides
    ring = (np.cos(phi)[None, :, None] * u[:, None, :] + np.sin(phi)[None, :, None] * w[:, None, :]) * r[:, None, None]
    V = np.concatenate([p0[:, None] + ring, p1[:, None] + ring, p0[:, None], p1[:, None]], axis=1)  # (n, 2s+2, 3)
    j = np.arange(sides)
    j1 = (j + 1) % sides
    a0, a1, b0, b1 = j, j1, sides + j, sides + j1
    c0, c1 = 2 * sides, 2 * sides + 1
    f = np.concatenate([np.stack([a0, a1, b1], 1), np.stack([a0, b1, b0], 1),
                        np.stack([np.full(sides, c0), a1, a0], 1), np.stack([np.full(sides, c1), b0, b1], 1)])
    F = f[None] + (2 * sides + 2) * np.arange(n)[:, None, None]
    return V.reshape(-1, 3), F.reshape(-1, 3).astype(np.int32)


def tube(path, radius: float, sides: int = 8, caps: bool = True):
    """A tube of ``radius`` along the polyline ``path`` (N, 3), closed at both ends if ``caps``."""
    path = np.asarray(path, dtype=np.float64)
    n = len(path)
    t = np.gradient(path, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    u, w = _frame(t)
    phi = 2.0 * np.pi * np.arange(sides) / sides
    ring = radius * (np.cos(phi)[None, :, None] * u[:, None, :] + np.sin(phi)[None, :, None] * w[:, None, :])
    V = (path[:, None, :] + ring).reshape(-1, 3)
    i = np.arange(n - 1)[:, None]
    j = np.arange(sides)[None, :]
    j1 = (j + 1) % sides
    a0, a1, b0, b1 = i * sides + j, i * sides + j1, (i + 1) * sides + j, (i + 1) * sides + j1
    F = [np.stack([a0, a1, b1], -1).reshape(-1, 3), np.stack([a0, b1, b0], -1).reshape(-1, 3)]
    if caps:
        c0, c1 = n * sides, n * sides + 1
        V = np.vstack([V, path[0], path[-1]])
        jj = np.arange(sides)
        F.append(np.stack([np.full(sides, c0), (jj + 1) % sides, jj], 1))
        F.append(np.stack([np.full(sides, c1), (n - 1) * sides + jj, (n - 1) * sides + (jj + 1) % sides], 1))
    return V, np.concatenate(F).astype(np.int32)


def sweep_section(points, normals, axis, section):
    """Sweep a closed 2-D ``section`` (P, 2) of (a, rho) along profile polylines.

    ``points`` (K, M, 3): K profile polylines of M points; ``normals`` (K, M, 3) their outward
    unit normals (towards the rock); ``axis`` (K, 3) the tunnel direction at each. A section
    vertex (a, rho) sits at ``point + a * axis - rho * normal`` (rho = depth into the tunnel).
    Faces point out of the swept solid; the two ends are left open (they are buried).
    """
    P = np.asarray(points, dtype=np.float64)
    N = np.asarray(normals, dtype=np.float64)
    A = np.asarray(axis, dtype=np.float64)
    S = np.asarray(section, dtype=np.float64)
    K, M, _ = P.shape
    ns = len(S)
    V = (P[:, :, None, :] + S[None, None, :, 0, None] * A[:, None, None, :]
         - S[None, None, :, 1, None] * N[:, :, None, :])  # (K, M, ns, 3)
    i = np.arange(M - 1)[:, None]
    j = np.arange(ns)[None, :]
    j1 = (j + 1) % ns
    a0, a1, b0, b1 = i * ns + j, i * ns + j1, (i + 1) * ns + j, (i + 1) * ns + j1
    f = np.concatenate([np.stack([a0, a1, b1], -1).reshape(-1, 3), np.stack([a0, b1, b0], -1).reshape(-1, 3)])
    # Orientation: the face of section edge 0 at profile segment 0 must face the rock (+normal)
    # when section edge 0 runs along rho = 0 with the solid on its rho > 0 side.
    v = V[0].reshape(-1, 3)
    n0 = np.cross(v[f[0, 1]] - v[f[0, 0]], v[f[0, 2]] - v[f[0, 0]])
    if np.dot(n0, N[0, 0] + N[0, 1]) < 0:
        f = f[:, ::-1]
    F = f[None] + (M * ns) * np.arange(K)[:, None, None]
    return V.reshape(-1, 3), F.reshape(-1, 3).astype(np.int32)


def merge(parts):
    """Concatenate meshes [(V, F), ...] into one."""
    parts = [p for p in parts if len(p[1])]
    if not parts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int32)
    offs = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
    V = np.concatenate([v for v, _ in parts])
    F = np.concatenate([f + o for (_, f), o in zip(parts, offs)])
    return V, F.astype(np.int32)


# --------------------------------------------------------------------------- plan

def complement_boxes(rects, bbox):
    """Axis-aligned rectangles (x0, x1, y0, y1) filling ``bbox`` minus the union of ``rects``.

    Cells of the grid of all rectangle edges are merged into runs along x, then identical
    runs of consecutive rows are merged along y.
    """
    xs = np.unique(np.concatenate([[bbox[0], bbox[1]], [r[0] for r in rects], [r[1] for r in rects]]))
    ys = np.unique(np.concatenate([[bbox[2], bbox[3]], [r[2] for r in rects], [r[3] for r in rects]]))
    xs = xs[(xs >= bbox[0]) & (xs <= bbox[1])]
    ys = ys[(ys >= bbox[2]) & (ys <= bbox[3])]
    cx = 0.5 * (xs[:-1] + xs[1:])
    cy = 0.5 * (ys[:-1] + ys[1:])
    X, Y = np.meshgrid(cx, cy, indexing="ij")
    free = np.zeros(X.shape, dtype=bool)
    for x0, x1, y0, y1 in rects:
        free |= (X > x0) & (X < x1) & (Y > y0) & (Y < y1)
    solid = ~free
    out, open_runs = [], {}
    for j in range(len(cy)):
        runs, i = [], 0
        col = solid[:, j]
        while i < len(cx):
            if col[i]:
                k = i
                while k + 1 < len(cx) and col[k + 1]:
                    k += 1
                runs.append((i, k))
                i = k + 1
            else:
                i += 1
        new_open = {}
        for run in runs:
            y_start = open_runs.pop(run, ys[j])
            new_open[run] = y_start
        for (i0, i1), y_start in open_runs.items():
            out.append((xs[i0], xs[i1 + 1], y_start, ys[j]))
        open_runs = new_open
    for (i0, i1), y_start in open_runs.items():
        out.append((xs[i0], xs[i1 + 1], y_start, ys[-1]))
    return [tuple(float(v) for v in r) for r in out]
