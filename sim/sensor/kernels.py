"""Numba kernels of the LiDAR emulator (private to :mod:`sim.sensor.lidar`).

Each kernel fuses what would be a dozen numpy passes over the 28 800 rays of a sweep into one
loop, and releases the GIL (``nogil``), so a sweep processed on a worker thread runs beside
the physics. Frames and units as in :mod:`sim.sensor.lidar`: world frame, metres, radians.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

SPHERE, CAPSULE, ELLIPSOID, BOX = 2, 3, 4, 6  # mujoco.mjtGeom values


@njit(cache=True, nogil=True)
def column_rays(times, P, R, stamp, col_t, dirs_local, offset):
    """Per column: sensor pose at its firing time and physics window; per ray: world direction.

    ``times`` (S,) recorded physics-step times, ``P`` (S, 3) and ``R`` (S, 3, 3) sensor poses;
    poses are interpolated linearly between steps (rotation matrices too: < 1e-6 rad from slerp
    within a 2 ms step). With one sample (no distortion) every column takes the stamp pose.
    Returns pos (C, 3), rot (C, 3, 3), dirs (C*R, 3) float64, origins32 and dirs32 (C*R, 3)
    float32 relative to ``offset`` for Embree, and win (C,) the index of the state after the
    physics step during which each column fired.
    """
    C, NR = dirs_local.shape[0], dirs_local.shape[1]
    S = times.shape[0]
    pos = np.empty((C, 3))
    rot = np.empty((C, 3, 3))
    dirs = np.empty((C * NR, 3))
    org32 = np.empty((C * NR, 3), dtype=np.float32)
    dir32 = np.empty((C * NR, 3), dtype=np.float32)
    win = np.zeros(C, dtype=np.int64)
    seg = 0
    for c in range(C):
        if S == 1:
            u = 0.0
            s0 = 0
            s1 = 0
        else:
            tq = min(max(stamp + col_t[c], times[0]), times[S - 1])
            while seg < S - 2 and times[seg + 1] <= tq:
                seg += 1
            s0, s1 = seg, seg + 1
            u = (tq - times[s0]) / (times[s1] - times[s0])
            w = s0 if times[s0] >= stamp + col_t[c] - 1e-12 else s1
            win[c] = w
        for i in range(3):
            pos[c, i] = P[s0, i] + u * (P[s1, i] - P[s0, i])
            for j in range(3):
                rot[c, i, j] = R[s0, i, j] + u * (R[s1, i, j] - R[s0, i, j])
        for r in range(NR):
            k = c * NR + r
            for i in range(3):
                v = rot[c, i, 0] * dirs_local[c, r, 0] + rot[c, i, 1] * dirs_local[c, r, 1] \
                    + rot[c, i, 2] * dirs_local[c, r, 2]
                dirs[k, i] = v
                dir32[k, i] = v
                org32[k, i] = pos[c, i] - offset[i]
    return pos, rot, dirs, org32, dir32, win


@njit(cache=True, nogil=True)
def lookup_hits(tfar, prim, tri_geom, tri_normal, max_range):
    """Embree output -> distance (-1 = miss), geom id and unit normal per ray."""
    n = tfar.shape[0]
    dist = np.empty(n)
    gid = np.empty(n, dtype=np.int32)
    nrm = np.zeros((n, 3))
    for i in range(n):
        p = prim[i]
        if p >= 0 and tfar[i] <= max_range:
            dist[i] = tfar[i]
            gid[i] = tri_geom[p]
            nrm[i, 0] = tri_normal[p, 0]
            nrm[i, 1] = tri_normal[p, 1]
            nrm[i, 2] = tri_normal[p, 2]
        else:
            dist[i] = -1.0
            gid[i] = -1
    return dist, gid, nrm


@njit(cache=True, nogil=True)
def _first_root(a, b, c):
    """Smallest non-negative root of a t^2 + 2 b t + c = 0, or inf."""
    if a <= 0.0:
        return np.inf
    disc = b * b - a * c
    if disc < 0.0:
        return np.inf
    sq = math.sqrt(disc)
    t = (-b - sq) / a
    if t >= 0.0:
        return t
    t = (-b + sq) / a
    return t if t >= 0.0 else np.inf


@njit(cache=True, nogil=True)
def primitive_distance(o, d, gtype, size):
    """Distance along unit ray (o, d), both in the geom frame, to a sphere / ellipsoid / capsule / box."""
    if gtype == SPHERE:
        r = size[0]
        return _first_root(d[0] * d[0] + d[1] * d[1] + d[2] * d[2], o[0] * d[0] + o[1] * d[1] + o[2] * d[2],
                           o[0] * o[0] + o[1] * o[1] + o[2] * o[2] - r * r)
    if gtype == ELLIPSOID:
        a = b = c = 0.0
        for i in range(3):
            oi, di = o[i] / size[i], d[i] / size[i]
            a += di * di
            b += oi * di
            c += oi * oi
        return _first_root(a, b, c - 1.0)
    if gtype == CAPSULE:
        r, h = size[0], size[1]
        t = _first_root(d[0] * d[0] + d[1] * d[1], o[0] * d[0] + o[1] * d[1], o[0] * o[0] + o[1] * o[1] - r * r)
        if t < np.inf and abs(o[2] + t * d[2]) > h:
            t = np.inf
        a = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        for sgn in (-1.0, 1.0):
            oz = o[2] - sgn * h
            ts = _first_root(a, o[0] * d[0] + o[1] * d[1] + oz * d[2], o[0] * o[0] + o[1] * o[1] + oz * oz - r * r)
            if ts < t:
                t = ts
        return t
    if gtype == BOX:  # slab test; half sizes size[0..2]
        t0, t1 = -np.inf, np.inf
        for i in range(3):
            if abs(d[i]) < 1e-12:
                if abs(o[i]) > size[i]:
                    return np.inf
                continue
            a, b = (-size[i] - o[i]) / d[i], (size[i] - o[i]) / d[i]
            if a > b:
                a, b = b, a
            t0, t1 = max(t0, a), min(t1, b)
        if t0 > t1 or t1 < 0.0:
            return np.inf
        return t0 if t0 >= 0.0 else np.inf  # rays start outside
    return np.inf


@njit(cache=True, nogil=True)
def primitive_normal(p, gtype, size):
    """Unit outward normal (geom frame) at surface point p of a sphere / ellipsoid / capsule / box."""
    n = p.copy()
    if gtype == BOX:  # the face whose slab p is deepest in
        k, best = 0, -np.inf
        for i in range(3):
            v = abs(p[i]) / size[i]
            if v > best:
                k, best = i, v
        n[:] = 0.0
        n[k] = 1.0 if p[k] >= 0 else -1.0
        return n
    if gtype == ELLIPSOID:
        for i in range(3):
            n[i] = p[i] / (size[i] * size[i])
    elif gtype == CAPSULE:
        n[2] = p[2] - min(max(p[2], -size[1]), size[1])
    norm = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
    if norm > 1e-12:
        n /= norm
    return n


@njit(cache=True, nogil=True)
def primitive_distances(origins, dirs, types, sizes, centers, mats):
    """Distance along each unit ray to its paired primitive (world-frame inputs, mats geom->world); inf on a miss."""
    n = origins.shape[0]
    out = np.empty(n)
    o = np.empty(3)
    d = np.empty(3)
    for k in range(n):
        for i in range(3):
            o[i] = 0.0
            d[i] = 0.0
            for j in range(3):
                o[i] += mats[k, j, i] * (origins[k, j] - centers[k, j])
                d[i] += mats[k, j, i] * dirs[k, j]
        out[k] = primitive_distance(o, d, types[k], sizes[k])
    return out


@njit(cache=True, nogil=True)
def cast_dynamic(cand, win, pos, rot, dirs, ring_el, col_az, col_step, max_range,
                 DP, DM, types, sizes, rbound, geom_ids, dist, gid, nrm):
    """Intersect the candidate columns' rays with the dynamic geoms as recorded in each column's window.

    A geom is tested on a ray only if its bounding sphere spans the column's azimuth and the
    ring's elevation. Where a dynamic hit is nearer than ``dist`` (or ``dist`` < 0), ``dist``,
    ``gid`` and ``nrm`` (world) are overwritten in place.
    """
    NR = ring_el.shape[0]
    G = types.shape[0]
    rel = np.empty(3)
    o = np.empty(3)
    dg = np.empty(3)
    for c in cand:
        w = win[c]
        for g in range(G):
            for i in range(3):  # rel = rot^T (center - pos): the geom centre in the lidar frame
                acc = 0.0
                for j in range(3):
                    acc += rot[c, j, i] * (DP[w, g, j] - pos[c, j])
                rel[i] = acc
            dxy = math.sqrt(rel[0] * rel[0] + rel[1] * rel[1])
            rb = rbound[g]
            if dxy - rb > max_range:
                continue
            if dxy > rb:
                half = math.asin(min(rb / dxy, 1.0)) + col_step
                daz = abs((col_az[c] - math.atan2(rel[1], rel[0]) + math.pi) % (2.0 * math.pi) - math.pi)
                if daz > half:
                    continue
            d3 = math.sqrt(dxy * dxy + rel[2] * rel[2])
            el_c = math.asin(min(max(rel[2] / max(d3, 1e-9), -1.0), 1.0))
            el_half = math.asin(min(rb / d3, 1.0)) + 0.01 if d3 > rb else math.pi
            M = DM[w, g]  # row-major 3x3, geom -> world
            for i in range(3):
                o[i] = (pos[c, 0] - DP[w, g, 0]) * M[0 * 3 + i] + (pos[c, 1] - DP[w, g, 1]) * M[1 * 3 + i] \
                    + (pos[c, 2] - DP[w, g, 2]) * M[2 * 3 + i]
            for r in range(NR):
                if abs(ring_el[r] - el_c) > el_half:
                    continue
                k = c * NR + r
                for i in range(3):
                    dg[i] = dirs[k, 0] * M[0 * 3 + i] + dirs[k, 1] * M[1 * 3 + i] + dirs[k, 2] * M[2 * 3 + i]
                t = primitive_distance(o, dg, types[g], sizes[g])
                if t < np.inf and (dist[k] < 0.0 or t < dist[k]):
                    dist[k] = t
                    gid[k] = geom_ids[g]
                    nl = primitive_normal(o + t * dg, types[g], sizes[g])
                    for i in range(3):
                        nrm[k, i] = M[i * 3 + 0] * nl[0] + M[i * 3 + 1] * nl[1] + M[i * 3 + 2] * nl[2]


@njit(cache=True, nogil=True)
def select_returns(dist, gid, nrm, dirs, min_range, max_range, cos_grazing, keep):
    """Indices of the rays that return (range limits, incidence below the grazing limit, ``keep``) and their cos(incidence)."""
    n = dist.shape[0]
    idx = np.empty(n, dtype=np.int64)
    cos = np.empty(n)
    m = 0
    for i in range(n):
        if gid[i] < 0 or dist[i] < min_range or dist[i] > max_range or not keep[i]:
            continue
        ci = abs(nrm[i, 0] * dirs[i, 0] + nrm[i, 1] * dirs[i, 1] + nrm[i, 2] * dirs[i, 2])
        if ci < cos_grazing:
            continue
        idx[m] = i
        cos[m] = ci
        m += 1
    return idx[:m], cos[:m]


@njit(cache=True, nogil=True)
def pack_points(idx, dist, noise, cos, gid, dirs_local_flat, refl, col_t, n_rings):
    """x, y, z (float32, lidar frame), intensity, ring, time and geom id of the returned rays."""
    m = idx.shape[0]
    x = np.empty(m, dtype=np.float32)
    y = np.empty(m, dtype=np.float32)
    z = np.empty(m, dtype=np.float32)
    inten = np.empty(m, dtype=np.float32)
    ring = np.empty(m, dtype=np.uint16)
    tt = np.empty(m, dtype=np.float32)
    g = np.empty(m, dtype=np.int32)
    for j in range(m):
        i = idx[j]
        r = dist[i] + noise[j]
        x[j] = dirs_local_flat[i, 0] * r
        y[j] = dirs_local_flat[i, 1] * r
        z[j] = dirs_local_flat[i, 2] * r
        gj = gid[i]
        g[j] = gj
        inten[j] = min(max(refl[gj] * cos[j], 0.0), 1.0)
        ring[j] = i % n_rings
        tt[j] = col_t[i // n_rings]
    return x, y, z, inten, ring, tt, g
