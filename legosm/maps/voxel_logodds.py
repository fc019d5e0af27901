"""OctoMap's occupancy update, as numba kernels over a sparse brick grid of voxel log-odds.

The same arithmetic as OctoMap 1.10's ``insertPointCloud(cloud, origin, maxrange=-1, lazy_eval=true,
discretize=false)`` followed by ``updateNode`` calls, voxel for voxel and bit for bit, so the ``.bt`` written from
it equals the one pyoctomap writes (``tests/legosm/maps/test_voxel_logodds.py`` checks it against pyoctomap):

* points and the sensor origin are ``float32`` (OctoMap's ``point3d``); a key is
  ``floor(coordinate * (1 / resolution)) + 32768`` (16-bit keys, depth 16);
* a ray's free voxels come from OctoMap's 3-D DDA (``computeRayKeys``: float32 direction, float64 ``tMax``,
  the origin voxel included, the endpoint voxel excluded, stop once the next border lies past the endpoint);
* within one insertion every voxel gets at most one update: a hit if some ray ends in it, else a miss if some
  ray crosses it (OctoMap's disjoint ``KeySet`` s);
* an update adds the float32 log-odds to the voxel (0 when new) and clamps to ``[clamping_min, clamping_max]``.

OctoMap walks its pointer tree and a hash set for every one of those voxel visits (1.3 s per garage keyframe at
0.05 m); here a visit is an array store. Storage: 8 x 8 x 8 voxel bricks (an aligned depth-13 octree node),
allocated on first touch, indexed by a dense brick array over the key box of the map; per voxel, side by side in
one cache line, a float32 log-odds and a float32 stamp (an exact integer < 2**24; 0: never observed) that marks
the insertion which last touched it.
"""
from __future__ import annotations

import numba
import numpy as np

__all__ = ["VoxelLogOdds", "TREE_MAX_KEY", "octomap_keys", "voxel_offset"]

TREE_MAX_KEY = 32768  # OctoMap's tree_max_val at depth 16
_BRICK = 8
_RESERVE_BRICKS = 1 << 20  # 4 GB of virtual address space


@numba.njit(cache=True, nogil=True, inline="always")
def _key(c, rfac):
    """OctoMap's coordToKey of a float32 coordinate (no range check)."""
    return np.int64(np.floor(rfac * np.float64(c))) + TREE_MAX_KEY


@numba.njit(cache=True, nogil=True, inline="always")
def voxel_offset(kx, ky, kz):
    """Voxel offset in its brick: the local Morton code (x the low bit of each 3-bit child digit)."""
    o = 0
    for b in range(2, -1, -1):
        o = (o << 3) | (((kx >> b) & 1) | (((ky >> b) & 1) << 1) | (((kz >> b) & 1) << 2))
    return o


# The kernels below inline every brick lookup and update by hand: a helper taking an array costs numba a
# reference-count increment and decrement per call (atomics), which measured 35 ns per voxel against 4 ns.


@numba.njit(cache=True, nogil=True)
def _insert(pts, origin, stamp, hit, miss, cmin, cmax, res, rfac, kmin, bidx, bkey, cells, nb,
            start_phase, start_i, outside, short, min_seg):
    """One OctoMap insertion of the float32 rays ``pts`` (N, 3) from ``origin`` (3,): endpoints first (a hit per
    voxel, stamp 4k+2), then every ray's free voxels (a miss per voxel not yet touched in this insertion, stamp
    4k+1), ray i's walk stopping ``short[i]`` metres before its endpoint and missing only the voxels it runs
    through for at least ``min_seg`` metres (both 0: OctoMap's walk, exactly). Returns (phase, index) where it stopped: (2, 0) when done, else the brick pool is full there;
    restarting from it is exact (a voxel already updated in this insertion carries its stamp)."""
    s_free, s_occ = np.float32(4 * stamp + 1), np.float32(4 * stamp + 2)
    lim = 2 * TREE_MAX_KEY
    k0, k1, k2 = kmin[0], kmin[1], kmin[2]
    n0, n1, n2 = bidx.shape[0], bidx.shape[1], bidx.shape[2]
    cap = bkey.shape[0]
    ox, oy, oz = origin[0], origin[1], origin[2]
    kox, koy, koz = _key(ox, rfac), _key(oy, rfac), _key(oz, rfac)
    o_ok = 0 <= kox < lim and 0 <= koy < lim and 0 <= koz < lim
    if start_phase == 0:
        for i in range(start_i, len(pts)):
            kx, ky, kz = _key(pts[i, 0], rfac), _key(pts[i, 1], rfac), _key(pts[i, 2], rfac)
            if not (0 <= kx < lim and 0 <= ky < lim and 0 <= kz < lim):
                continue
            bx, by, bz = (kx - k0) >> 3, (ky - k1) >> 3, (kz - k2) >> 3
            if bx < 0 or by < 0 or bz < 0 or bx >= n0 or by >= n1 or bz >= n2:
                outside[0] += 1
                continue
            b = np.int64(bidx[bx, by, bz])
            if b < 0:
                if nb[0] >= cap:
                    return 0, i
                b = nb[0]
                nb[0] += 1
                bidx[bx, by, bz] = b
                bkey[b, 0], bkey[b, 1], bkey[b, 2] = kx & ~7, ky & ~7, kz & ~7
            o = voxel_offset(kx, ky, kz)
            if cells[b, o, 1] != s_occ:
                cells[b, o, 1] = s_occ
                v = np.float32(cells[b, o, 0] + hit)
                cells[b, o, 0] = cmin if v < cmin else (cmax if v > cmax else v)
        start_i = 0
    if not o_ok:
        return 2, 0
    o32 = (ox, oy, oz)
    ko = (kox, koy, koz)
    for i in range(start_i, len(pts)):
        ex, ey, ez = pts[i, 0], pts[i, 1], pts[i, 2]
        kex, key_, kez = _key(ex, rfac), _key(ey, rfac), _key(ez, rfac)
        if not (0 <= kex < lim and 0 <= key_ < lim and 0 <= kez < lim):
            continue
        if kex == kox and key_ == koy and kez == koz:
            continue
        dx, dy, dz = np.float32(ex - ox), np.float32(ey - oy), np.float32(ez - oz)
        length = np.float32(np.sqrt(np.float64(np.float32(np.float32(dx * dx) + np.float32(dy * dy))
                                                + np.float32(dz * dz))))
        d = (np.float32(dx / length), np.float32(dy / length), np.float32(dz / length))
        st = [0, 0, 0]
        tm = [0.0, 0.0, 0.0]
        td = [0.0, 0.0, 0.0]
        for a in range(3):
            st[a] = 1 if d[a] > 0 else (-1 if d[a] < 0 else 0)
            if st[a] != 0:
                border = (np.float64(ko[a] - TREE_MAX_KEY) + 0.5) * res
                border += np.float64(np.float32(st[a] * res * 0.5))
                tm[a] = (border - np.float64(o32[a])) / np.float64(d[a])
                td[a] = res / np.float64(abs(d[a]))
            else:
                tm[a] = 1.7976931348623157e308
                td[a] = 1.7976931348623157e308
        s0, s1, s2 = st[0], st[1], st[2]
        t0, t1, t2 = tm[0], tm[1], tm[2]
        d0, d1, d2 = td[0], td[1], td[2]
        len64 = np.float64(length) - np.float64(short[i])
        # the origin voxel, then every voxel up to (not including) the endpoint's
        kx, ky, kz = kox, koy, koz
        t_in = 0.0
        while True:
            t_out = min(t0, min(t1, t2))
            bx, by, bz = (kx - k0) >> 3, (ky - k1) >> 3, (kz - k2) >> 3
            if min_seg > 0.0 and min(t_out, len64) - t_in < min_seg:
                pass  # a corner clipped: not crossed
            elif bx < 0 or by < 0 or bz < 0 or bx >= n0 or by >= n1 or bz >= n2:
                outside[0] += 1
            else:
                b = np.int64(bidx[bx, by, bz])
                if b < 0:
                    if nb[0] >= cap:
                        return 1, i
                    b = nb[0]
                    nb[0] += 1
                    bidx[bx, by, bz] = b
                    bkey[b, 0], bkey[b, 1], bkey[b, 2] = kx & ~7, ky & ~7, kz & ~7
                o = voxel_offset(kx, ky, kz)
                if cells[b, o, 1] < s_free:
                    cells[b, o, 1] = s_free
                    v = np.float32(cells[b, o, 0] + miss)
                    cells[b, o, 0] = cmin if v < cmin else (cmax if v > cmax else v)
            if t0 < t1:
                if t0 < t2:
                    kx += s0
                    t0 += d0
                else:
                    kz += s2
                    t2 += d2
            elif t1 < t2:
                ky += s1
                t1 += d1
            else:
                kz += s2
                t2 += d2
            t_in = t_out
            if kx == kex and ky == key_ and kz == kez:
                break
            if min(t0, min(t1, t2)) > len64:
                break
    return 2, 0


@numba.njit(cache=True, nogil=True)
def _update_keys(keys, u, stamp, cmin, cmax, kmin, bidx, bkey, cells, nb, start_i, outside):
    """One ``updateNode(key, u)`` per row of ``keys`` (M, 3) int64 (stamp 4k+3: observed); returns where the pool
    filled up, or M."""
    s_upd = np.float32(4 * stamp + 3)
    lim = 2 * TREE_MAX_KEY
    k0, k1, k2 = kmin[0], kmin[1], kmin[2]
    n0, n1, n2 = bidx.shape[0], bidx.shape[1], bidx.shape[2]
    for i in range(start_i, len(keys)):
        kx, ky, kz = keys[i, 0], keys[i, 1], keys[i, 2]
        if not (0 <= kx < lim and 0 <= ky < lim and 0 <= kz < lim):
            continue
        bx, by, bz = (kx - k0) >> 3, (ky - k1) >> 3, (kz - k2) >> 3
        if bx < 0 or by < 0 or bz < 0 or bx >= n0 or by >= n1 or bz >= n2:
            outside[0] += 1
            continue
        b = np.int64(bidx[bx, by, bz])
        if b < 0:
            if nb[0] >= bkey.shape[0]:
                return i
            b = nb[0]
            nb[0] += 1
            bidx[bx, by, bz] = b
            bkey[b, 0], bkey[b, 1], bkey[b, 2] = kx & ~7, ky & ~7, kz & ~7
        o = voxel_offset(kx, ky, kz)
        cells[b, o, 1] = s_upd
        v = np.float32(cells[b, o, 0] + u)
        cells[b, o, 0] = cmin if v < cmin else (cmax if v > cmax else v)
    return len(keys)


def octomap_keys(xyz: np.ndarray, resolution: float) -> np.ndarray:
    """OctoMap keys (N, 3) int64 of points (N, 3) metres, made float32 first as OctoMap's point3d."""
    c = np.asarray(xyz, dtype=np.float32).astype(np.float64)
    return np.floor((1.0 / float(resolution)) * c).astype(np.int64) + TREE_MAX_KEY


@numba.njit(cache=True, nogil=True)
def _lookup(keys, kmin, bidx, cells, out):  # pragma: no cover - compiled
    n0, n1, n2 = bidx.shape[0], bidx.shape[1], bidx.shape[2]
    for i in range(keys.shape[0]):
        kx, ky, kz = keys[i, 0], keys[i, 1], keys[i, 2]
        bx, by, bz = (kx - kmin[0]) >> 3, (ky - kmin[1]) >> 3, (kz - kmin[2]) >> 3
        if bx < 0 or by < 0 or bz < 0 or bx >= n0 or by >= n1 or bz >= n2:
            continue
        b = bidx[bx, by, bz]
        if b < 0:
            continue
        o = voxel_offset(kx, ky, kz)
        if cells[b, o, 1] != 0:
            out[i] = cells[b, o, 0]


@numba.njit(cache=True, nogil=True)
def _occupied_along(pts, origin, near, far, step, thr, rfac, kmin, bidx, cells, out):  # pragma: no cover
    """out[i] = True when the ray from ``origin`` to ``pts[i]`` passes, between ``near[i]`` and ``far[i]`` metres
    from the origin (sampled every ``step``), through a voxel whose log-odds exceed ``thr``."""
    n0, n1, n2 = bidx.shape[0], bidx.shape[1], bidx.shape[2]
    ox, oy, oz = np.float64(origin[0]), np.float64(origin[1]), np.float64(origin[2])
    for i in range(pts.shape[0]):
        dx, dy, dz = pts[i, 0] - ox, pts[i, 1] - oy, pts[i, 2] - oz
        r = np.sqrt(dx * dx + dy * dy + dz * dz)
        if r <= 0.0 or far[i] <= near[i]:
            continue
        ux, uy, uz = dx / r, dy / r, dz / r
        t = far[i]
        last = (-1, -1, -1)
        while t >= near[i]:
            kx = np.int64(np.floor(rfac * (ox + ux * t))) + TREE_MAX_KEY
            ky = np.int64(np.floor(rfac * (oy + uy * t))) + TREE_MAX_KEY
            kz = np.int64(np.floor(rfac * (oz + uz * t))) + TREE_MAX_KEY
            t -= step
            if (kx, ky, kz) == last:
                continue
            last = (kx, ky, kz)
            bx, by, bz = (kx - kmin[0]) >> 3, (ky - kmin[1]) >> 3, (kz - kmin[2]) >> 3
            if bx < 0 or by < 0 or bz < 0 or bx >= n0 or by >= n1 or bz >= n2:
                continue
            b = bidx[bx, by, bz]
            if b < 0:
                continue
            o = voxel_offset(kx, ky, kz)
            if cells[b, o, 1] != 0 and cells[b, o, 0] > thr:
                out[i] = True
                break


class VoxelLogOdds:
    """Sparse voxel log-odds over a fixed key box (OctoMap keys ``lo`` .. ``hi`` inclusive, (3,) int64).

    ``insert(points32, origin32)`` is one OctoMap insertion; ``update(keys, log_odds)`` one ``updateNode`` per key.
    Log-odds constants are float32 as in OctoMap (``hit``/``miss`` from prob_hit/prob_miss, clamping bounds).
    """

    def __init__(self, resolution: float, lo, hi, hit: float, miss: float, clamp_min: float, clamp_max: float,
                 capacity: int | None = None):
        self.resolution = float(resolution)
        self.rfac = 1.0 / self.resolution
        self.kmin = (np.asarray(lo, dtype=np.int64) & ~7) - _BRICK
        span = (np.asarray(hi, dtype=np.int64) - self.kmin) // _BRICK + 2
        if np.prod(span) > 2_000_000_000:
            raise MemoryError(f"voxel box of {span.tolist()} bricks is too large")
        self.bidx = np.full(tuple(int(s) for s in span), -1, dtype=np.int32)
        self.hit, self.miss = np.float32(hit), np.float32(miss)
        self.cmin, self.cmax = np.float32(clamp_min), np.float32(clamp_max)
        self.nb = np.zeros(1, dtype=np.int64)
        self.outside = np.zeros(1, dtype=np.int64)
        # zeroed pages are mapped lazily, so reserving room for every brick of the box (up to 4 GB) costs no
        # memory until a brick is touched, and saves the copies of a growing pool
        self._alloc(int(capacity) if capacity is not None else int(min(self.bidx.size, _RESERVE_BRICKS)))
        self.insertions = 0

    def _alloc(self, cap: int) -> None:
        n = int(self.nb[0])
        cells = np.zeros((cap, 512, 2), dtype=np.float32)  # untouched pages stay unallocated
        bkey = np.zeros((cap, 3), dtype=np.int64)
        if n:
            cells[:n], bkey[:n] = self.cells[:n], self.bkey[:n]
        self.cells, self.bkey = cells, bkey

    def _grow(self) -> None:
        self._alloc(2 * len(self.bkey))

    def insert(self, points: np.ndarray, origin: np.ndarray, short: np.ndarray | None = None,
               min_seg: float = 0.0) -> None:
        """One insertion of the rays ``points`` (N, 3) from ``origin`` (3,), both world metres (made float32).
        ``short`` (N,): metres before its endpoint at which each ray stops clearing; ``min_seg``: a voxel a ray
        runs through for less than this (m, a corner clipped) gets no miss (defaults 0: OctoMap's)."""
        pts = np.ascontiguousarray(points, dtype=np.float32).reshape(-1, 3)
        short = np.zeros(len(pts)) if short is None else np.ascontiguousarray(short, dtype=np.float64).reshape(-1)
        o = np.ascontiguousarray(origin, dtype=np.float32).reshape(3)
        self.insertions += 1
        if 4 * self.insertions + 2 >= 2 ** 24:
            raise ValueError("more than 4 million insertions: the float32 stamps would no longer be exact")
        phase, i = 0, 0
        while True:
            phase, i = _insert(pts, o, self.insertions, self.hit, self.miss, self.cmin, self.cmax, self.resolution,
                               self.rfac, self.kmin, self.bidx, self.bkey, self.cells, self.nb,
                               phase, i, self.outside, short, float(min_seg))
            if phase == 2:
                break
            self._grow()
        self._check()

    def update(self, keys: np.ndarray, log_odds: float) -> None:
        """``updateNode(key, log_odds)`` for every row of ``keys`` (M, 3) OctoMap keys."""
        keys = np.ascontiguousarray(keys, dtype=np.int64).reshape(-1, 3)
        i = 0
        while i < len(keys):
            i = _update_keys(keys, np.float32(log_odds), self.insertions, self.cmin, self.cmax, self.kmin, self.bidx, self.bkey,
                             self.cells, self.nb, i, self.outside)
            if i < len(keys):
                self._grow()
        self._check()

    def _check(self) -> None:
        if self.outside[0]:
            raise AssertionError(f"{int(self.outside[0])} voxel visits outside the key box")

    def keys_of(self, xyz: np.ndarray) -> np.ndarray:
        """OctoMap keys (N, 3) int64 of the points ``xyz`` (see :func:`octomap_keys`)."""
        return octomap_keys(xyz, self.resolution)

    def log_odds(self, xyz: np.ndarray) -> np.ndarray:
        """(N,) float32 log-odds of the voxels holding world points ``xyz`` (N, 3); NaN where never observed."""
        keys = self.keys_of(np.asarray(xyz, dtype=np.float64).reshape(-1, 3))
        out = np.full(len(keys), np.nan, dtype=np.float32)
        if len(keys) and len(self.cells):
            _lookup(np.ascontiguousarray(keys, dtype=np.int64), self.kmin, self.bidx, self.cells, out)
        return out

    def occupied_along(self, points: np.ndarray, origin: np.ndarray, near: np.ndarray, far: np.ndarray,
                       log_odds_min: float, step: float | None = None) -> np.ndarray:
        """(N,) bool: the ray from ``origin`` to each of ``points`` (world, metres) passes, between ``near`` and
        ``far`` metres from the origin (N,), through a voxel of log-odds above ``log_odds_min`` (sampled every
        ``step``, default half a voxel)."""
        pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(len(pts), dtype=np.bool_)
        if len(pts) and len(self.cells):
            _occupied_along(pts, np.asarray(origin, dtype=np.float64).reshape(3),
                            np.ascontiguousarray(near, dtype=np.float64), np.ascontiguousarray(far, dtype=np.float64),
                            float(step if step is not None else 0.5 * self.resolution), float(log_odds_min),
                            self.rfac, self.kmin, self.bidx, self.cells, out)
        return out

    @property
    def bricks(self) -> int:
        return int(self.nb[0])

    def brick_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(base keys (B, 3) int64 of the allocated bricks, their cells (B, 512, 2) float32 in local Morton order:
        [..., 0] the log-odds, [..., 1] the stamp, 0 for a voxel never observed)."""
        n = self.bricks
        return self.bkey[:n], self.cells[:n]

    def release(self) -> None:
        """Free the voxel arrays (the object can no longer be read or updated)."""
        self.cells = np.zeros((0, 512, 2), dtype=np.float32)
        self.bkey = self.bkey[: self.bricks].copy()

    def nbytes(self) -> int:
        return int(self.cells.nbytes + self.bkey.nbytes + self.bidx.nbytes)
