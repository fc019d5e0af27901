"""numba kernels of the grid-navigation env and its planner: footprint test, egocentric patch,
2-D range scan, A* / Dijkstra on an 8-connected grid, line of sight.

Grids are (H, W) arrays in the map_server convention of :mod:`legosm.io.mapserver`: cell (i, j)
has its lower-left corner at ``origin + (j, i) * res`` (world frame, metres). Every kernel takes
the origin ``(ox, oy)`` and ``inv_res = 1 / res`` and treats points off the grid as blocked.
"""
from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit

SQRT2 = math.sqrt(2.0)
_DI = np.array([-1, -1, -1, 0, 0, 1, 1, 1], dtype=np.int64)
_DJ = np.array([-1, 0, 1, -1, 1, -1, 0, 1], dtype=np.int64)
_STEP = np.array([SQRT2, 1.0, SQRT2, 1.0, 1.0, SQRT2, 1.0, SQRT2])


@njit(cache=True, nogil=True)
def footprint_hits(blocked, ox, oy, inv_res, x, y, c, s, px, py):
    """True when any footprint sample (px, py) (base frame, m) at pose (x, y, cos, sin) lies on a
    blocked cell or off the grid."""
    h, w = blocked.shape
    for k in range(px.size):
        wx = x + c * px[k] - s * py[k]
        wy = y + s * px[k] + c * py[k]
        j = int(math.floor((wx - ox) * inv_res))
        i = int(math.floor((wy - oy) * inv_res))
        if i < 0 or j < 0 or i >= h or j >= w or blocked[i, j]:
            return True
    return False


@njit(cache=True, nogil=True)
def sample_patch(values, ox, oy, inv_res, x, y, c, s, px, py, outside, out):
    """``out[k]`` = ``values`` at the base-frame point (px[k], py[k]) of pose (x, y, cos, sin),
    nearest cell; ``outside`` off the grid."""
    h, w = values.shape
    for k in range(px.size):
        wx = x + c * px[k] - s * py[k]
        wy = y + s * px[k] + c * py[k]
        j = int(math.floor((wx - ox) * inv_res))
        i = int(math.floor((wy - oy) * inv_res))
        if i < 0 or j < 0 or i >= h or j >= w:
            out[k] = outside
        else:
            out[k] = values[i, j]


@njit(cache=True, nogil=True)
def cast_scan(blocked, ox, oy, res, x, y, yaw, angles, max_range, out):
    """Ranges (m) from (x, y) along ``yaw + angles`` to the first blocked cell (grid traversal,
    Amanatides-Woo); ``max_range`` when nothing is hit within it. The grid edge counts as a hit."""
    h, w = blocked.shape
    gx = (x - ox) / res
    gy = (y - oy) / res
    for k in range(angles.size):
        a = yaw + angles[k]
        dx = math.cos(a)
        dy = math.sin(a)
        j = int(math.floor(gx))
        i = int(math.floor(gy))
        step_j = 1 if dx > 0 else -1
        step_i = 1 if dy > 0 else -1
        t_dj = abs(1.0 / dx) if dx != 0.0 else 1e30
        t_di = abs(1.0 / dy) if dy != 0.0 else 1e30
        if dx > 0:
            t_j = (j + 1 - gx) * t_dj
        elif dx < 0:
            t_j = (gx - j) * t_dj
        else:
            t_j = 1e30
        if dy > 0:
            t_i = (i + 1 - gy) * t_di
        elif dy < 0:
            t_i = (gy - i) * t_di
        else:
            t_i = 1e30
        t = 0.0
        limit = max_range / res
        hit = max_range
        while t <= limit:
            if i < 0 or j < 0 or i >= h or j >= w or blocked[i, j]:
                hit = t * res
                break
            if t_j < t_i:
                t = t_j
                t_j += t_dj
                j += step_j
            else:
                t = t_i
                t_i += t_di
                i += step_i
        out[k] = min(hit, max_range)


@njit(cache=True, nogil=True, inline="always")
def _can_step(passable, ui, uj, k):
    """Whether the 8-connected move ``k`` from cell (ui, uj) is allowed: onto a passable cell of the
    grid, and for a diagonal move with both side cells passable (no corner cutting)."""
    h, w = passable.shape
    vi = ui + _DI[k]
    vj = uj + _DJ[k]
    if vi < 0 or vj < 0 or vi >= h or vj >= w or not passable[vi, vj]:
        return False
    return _DI[k] == 0 or _DJ[k] == 0 or (passable[ui, vj] and passable[vi, uj])


@njit(cache=True)
def astar(passable, extra, si, sj, gi, gj):
    """Cheapest 8-connected path from (si, sj) to (gi, gj) over ``passable`` cells.

    A step costs its length in cells (1 or sqrt 2) times ``1 + mean(extra)`` of its two cells
    (``extra`` >= 0), the octile heuristic is admissible. Returns (cost in cells, (n, 2) int64
    cells from start to goal); cost -1 and an empty path when the goal is unreachable.
    """
    h, w = passable.shape
    n = h * w
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    s = si * w + sj
    goal = gi * w + gj
    empty = np.zeros((0, 2), dtype=np.int64)
    if not passable[si, sj] or not passable[gi, gj]:
        return -1.0, empty
    g[s] = 0.0
    heap = [(0.0, s)]
    while heap:
        _, u = heapq.heappop(heap)
        if closed[u]:
            continue
        closed[u] = True
        if u == goal:
            break
        ui = u // w
        uj = u - ui * w
        for k in range(8):
            if not _can_step(passable, ui, uj, k):
                continue
            vi = ui + _DI[k]
            vj = uj + _DJ[k]
            v = vi * w + vj
            if closed[v]:
                continue
            cost = g[u] + _STEP[k] * (1.0 + 0.5 * (extra[ui, uj] + extra[vi, vj]))
            if cost < g[v]:
                g[v] = cost
                parent[v] = u
                di = abs(vi - gi)
                dj = abs(vj - gj)
                hcost = (SQRT2 - 1.0) * min(di, dj) + max(di, dj)
                heapq.heappush(heap, (cost + hcost, v))
    if not closed[goal]:
        return -1.0, empty
    count = 1
    v = goal
    while v != s:
        v = parent[v]
        count += 1
    path = np.empty((count, 2), dtype=np.int64)
    v = goal
    for k in range(count - 1, -1, -1):
        path[k, 0] = v // w
        path[k, 1] = v - (v // w) * w
        v = parent[v]
    return g[goal], path


@njit(cache=True)
def dijkstra_field(passable, si, sj):
    """Shortest 8-connected distance (cells) from (si, sj) to every ``passable`` cell; inf elsewhere."""
    return dijkstra_field_weighted(passable, np.zeros(passable.shape), si, sj)


@njit(cache=True)
def dijkstra_field_weighted(passable, extra, si, sj):
    """As :func:`dijkstra_field`, a step into cell v costing its length x (1 + ``extra[v]``)."""
    h, w = passable.shape
    dist = np.full((h, w), np.inf)
    if not passable[si, sj]:
        return dist
    dist[si, sj] = 0.0
    heap = [(0.0, si * w + sj)]
    while heap:
        d, u = heapq.heappop(heap)
        ui = u // w
        uj = u - ui * w
        if d > dist[ui, uj]:
            continue
        for k in range(8):
            if not _can_step(passable, ui, uj, k):
                continue
            vi = ui + _DI[k]
            vj = uj + _DJ[k]
            nd = d + _STEP[k] * (1.0 + extra[vi, vj])
            if nd < dist[vi, vj]:
                dist[vi, vj] = nd
                heapq.heappush(heap, (nd, vi * w + vj))
    return dist


@njit(cache=True, nogil=True)
def descend(field, i, j, max_cells):
    """Follow the steepest descent of ``field`` (8 neighbours) from cell (i, j) for up to ``max_cells``
    of path (cells); returns the cell reached (the start when no neighbour is lower)."""
    h, w = field.shape
    travelled = 0.0
    while travelled < max_cells:
        best = field[i, j]
        bi = -1
        bj = -1
        bs = 0.0
        for k in range(8):
            vi = i + _DI[k]
            vj = j + _DJ[k]
            if 0 <= vi < h and 0 <= vj < w and field[vi, vj] < best:
                best = field[vi, vj]
                bi = vi
                bj = vj
                bs = _STEP[k]
        if bi < 0:
            break
        i = bi
        j = bj
        travelled += bs
    return i, j


@njit(cache=True, nogil=True)
def line_clear(passable, i0, j0, i1, j1):
    """True when the straight segment between the centres of two cells crosses passable cells only
    (sampled every 1/4 cell)."""
    n = int(4.0 * max(abs(i1 - i0), abs(j1 - j0))) + 1
    for k in range(n + 1):
        t = k / n
        fi = i0 + 0.5 + t * (i1 - i0)
        fj = j0 + 0.5 + t * (j1 - j0)
        # the four cells around a sample that sits on a cell edge are all checked
        for ci in (int(math.floor(fi - 1e-6)), int(math.floor(fi + 1e-6))):
            for cj in (int(math.floor(fj - 1e-6)), int(math.floor(fj + 1e-6))):
                if not passable[ci, cj]:
                    return False
    return True


@njit(cache=True)
def shortcut(path, passable):
    """Greedy line-of-sight shortcut of a cell path: indices of the kept vertices (first and last
    always kept); every kept segment satisfies :func:`line_clear`."""
    n = path.shape[0]
    keep = [0]
    a = 0
    while a < n - 1:
        b = a + 1
        while b + 1 < n and line_clear(passable, path[a, 0], path[a, 1], path[b + 1, 0], path[b + 1, 1]):
            b += 1
        keep.append(b)
        a = b
    return np.array(keep, dtype=np.int64)

