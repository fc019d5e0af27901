"""The maximum-likelihood, pruned octree of a :class:`~legosm.maps.voxel_logodds.VoxelLogOdds`, and its ``.bt``.

What OctoMap 1.10's ``writeBinary`` does to a tree, rebuilt from the voxel arrays without a pointer tree:

* maximum likelihood: a voxel is occupied when its log-odds >= 0 (occupancy threshold 0.5), else free;
* pruning: a node whose 8 children all exist, are leaves and agree becomes a leaf (bottom-up, depth 15 .. 1;
  the root is never pruned). OctoMap stops at the first depth that prunes nothing; no shallower depth could
  prune then anyway (its children would have to be pruned leaves), so the rule needs no test here;
* ``.bt``: the ASCII header, then every inner node depth-first (children in index order, index =
  x bit + 2 y bit + 4 z bit): 2 bytes of 2 bits per child (00 unknown, 01 free leaf, 10 occupied leaf,
  11 inner; child 0 in the low bits of the first byte). Depth-first order is the Morton order of a node's base
  key with the parent before its first child.

``leaves(boxes)`` returns what pyoctomap's ``begin_leafs_bbx`` iterates, with OctoMap's overlap test (a node of
``s`` keys from base key ``b`` overlaps the key box [lo, hi] when ``lo <= b + s`` and ``hi >= b``; a voxel when
``lo <= k <= hi``) and its float32 box corners. Tests compare all of it with pyoctomap.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np

from legosm.maps.voxel_logodds import TREE_MAX_KEY, VoxelLogOdds

__all__ = ["PrunedOctree", "prune_octree", "BT_HEADER"]

BT_HEADER = "# Octomap OcTree binary file\n# (feel free to add / change comments, but leave the first line as it is!)\n#\n"
_FREE, _OCC, _INNER, _NONE = 0, 1, 2, -1
_CODE = np.array([1, 2, 3], dtype=np.uint8)  # 2-bit child code of free leaf, occupied leaf, inner node


@numba.njit(cache=True, nogil=True)
def _morton(kx, ky, kz):
    m = np.int64(0)
    for b in range(15, -1, -1):
        m = (m << 3) | (((kx >> b) & 1) | (((ky >> b) & 1) << 1) | (((kz >> b) & 1) << 2))
    return m


@numba.njit(cache=True, nogil=True)
def _local(o):
    """Local key offsets (x, y, z) of local Morton index ``o`` (9 bits) at the voxel level."""
    x = y = z = 0
    for b in range(3):
        d = (o >> (3 * b)) & 7
        x |= (d & 1) << b
        y |= ((d >> 1) & 1) << b
        z |= ((d >> 2) & 1) << b
    return x, y, z


@numba.njit(cache=True, nogil=True)
def _prune_bricks(bkey, cells, fill, inner_key, inner_code, leaf_key, leaf_depth, leaf_occ, root_type):
    """Depths 16 -> 13 inside every brick. With ``fill`` False only counts (inner nodes, leaves)."""
    n_inner, n_leaf = 0, 0
    t = np.empty(512 + 64 + 8 + 1, np.int8)  # levels 16 | 15 | 14 | 13, local Morton order
    base = (0, 512, 576, 584)
    for b in range(len(bkey)):
        for o in range(512):
            t[o] = _NONE if cells[b, o, 1] == 0 else (_OCC if cells[b, o, 0] >= np.float32(0.0) else _FREE)
        for lv in range(1, 4):  # parent depth 16 - lv
            cb, pb, npar = base[lv - 1], base[lv], 512 >> (3 * lv)
            for j in range(npar):
                present, leafs, same = False, True, True
                first = _NONE
                for c in range(8):
                    tc = t[cb + 8 * j + c]
                    if tc == _NONE:
                        leafs = False
                        continue
                    if not present:
                        present, first = True, tc
                    if tc == _INNER:
                        leafs = False
                    elif tc != first:
                        same = False
                if not present:
                    t[pb + j] = _NONE
                    continue
                full = True
                for c in range(8):
                    if t[cb + 8 * j + c] == _NONE:
                        full = False
                if full and leafs and same:
                    t[pb + j] = first
                    continue
                t[pb + j] = _INNER
                if fill:
                    # this node's base key: local Morton index j at depth 16 - lv
                    lx, ly, lz = _local(j << (3 * lv))
                    kx, ky, kz = bkey[b, 0] + lx, bkey[b, 1] + ly, bkey[b, 2] + lz
                    inner_key[n_inner] = (_morton(kx, ky, kz) << 5) | (16 - lv)
                    lo, hi = 0, 0
                    for c in range(8):
                        tc = t[cb + 8 * j + c]
                        if tc == _NONE:
                            continue
                        code = 1 if tc == _FREE else (2 if tc == _OCC else 3)
                        if c < 4:
                            lo |= code << (2 * c)
                        else:
                            hi |= code << (2 * (c - 4))
                        if tc != _INNER:
                            cx, cy, cz = _local((8 * j + c) << (3 * (lv - 1)))
                            leaf_key[n_leaf, 0] = bkey[b, 0] + cx
                            leaf_key[n_leaf, 1] = bkey[b, 1] + cy
                            leaf_key[n_leaf, 2] = bkey[b, 2] + cz
                            leaf_depth[n_leaf] = 17 - lv
                            leaf_occ[n_leaf] = tc == _OCC
                            n_leaf += 1
                    inner_code[n_inner, 0] = lo
                    inner_code[n_inner, 1] = hi
                    n_inner += 1
                else:
                    n_inner += 1
                    for c in range(8):
                        tc = t[cb + 8 * j + c]
                        if tc == _FREE or tc == _OCC:
                            n_leaf += 1
        root_type[b] = t[584]
    return n_inner, n_leaf


@numba.njit(cache=True, nogil=True)
def _in_boxes(keys, size, lo, hi, order, sorted_x, group, out):
    """``out[i]`` True when leaf i (base key ``keys[i]``, ``size[i]`` keys) overlaps a key box [lo, hi] (OctoMap's
    test). ``order`` sorts the leaves by (size, base x), ``sorted_x`` is that x column, ``group`` (G+1,) the
    starts of its runs of one size."""
    for bi in range(len(lo)):
        for g in range(len(group) - 1):
            a0, e0 = group[g], group[g + 1]
            if e0 <= a0:
                continue
            s = size[order[a0]]
            a = a0 + np.searchsorted(sorted_x[a0:e0], lo[bi, 0] - s, side="left")
            e = a0 + np.searchsorted(sorted_x[a0:e0], hi[bi, 0], side="right")
            for r in range(a, e):
                i = order[r]
                if out[i]:
                    continue
                ok = True
                for ax in range(3):
                    k = keys[i, ax]
                    if s == 1:
                        if not (lo[bi, ax] <= k <= hi[bi, ax]):
                            ok = False
                            break
                    elif not (lo[bi, ax] <= k + s and hi[bi, ax] >= k):
                        ok = False
                        break
                if ok:
                    out[i] = True


@dataclass
class PrunedOctree:
    """The pruned maximum-likelihood octree: its leaves (base keys (L, 3) int32, depth (L,) int8 1..16,
    occupied (L,) bool), inner nodes in depth-first order (``inner_code`` (I, 2) uint8), resolution (m)."""

    resolution: float
    leaf_key: np.ndarray
    leaf_depth: np.ndarray
    leaf_occ: np.ndarray
    inner_code: np.ndarray

    @property
    def num_leaves(self) -> int:
        return int(len(self.leaf_depth))

    @property
    def num_nodes(self) -> int:
        return int(len(self.inner_code) + len(self.leaf_depth))

    def to_bt(self) -> bytes:
        """The OctoMap ``.bt`` bytes (as ``OcTree::writeBinary`` writes this tree)."""
        head = f"{BT_HEADER}id OcTree\nsize {self.num_nodes}\nres {self.resolution:g}\ndata\n".encode()
        return head + np.ascontiguousarray(self.inner_code).tobytes()

    def leaf_size_keys(self) -> np.ndarray:
        return np.left_shift(np.int32(1), 16 - self.leaf_depth.astype(np.int32))

    def centres(self, sel: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(leaf centres (L, 3) world m, edge lengths (L,) m) of all leaves or ``sel`` (bool or index): OctoMap's
        keyToCoord at each leaf's depth, rounded to float32 as its iterators' ``getCoordinate`` (a point3d)."""
        key, depth = (self.leaf_key, self.leaf_depth) if sel is None else (self.leaf_key[sel], self.leaf_depth[sel])
        shift = (16 - depth.astype(np.int32))[:, None]
        q = (key - TREE_MAX_KEY) >> shift  # floor division by the power-of-two node size
        size = self.resolution * np.left_shift(1, shift[:, 0]).astype(np.float64)
        return ((q + 0.5) * size[:, None]).astype(np.float32).astype(np.float64), size

    def select(self, boxes: np.ndarray | None = None, z_range: tuple[float, float] | None = None) -> np.ndarray:
        """(L,) bool: leaves overlapping any box (B, 6) [x0 y0 z0 x1 y1 z1] (world m), or the z slab, or all."""
        if boxes is None and z_range is None:
            return np.ones(self.num_leaves, dtype=bool)
        rfac = 1.0 / self.resolution
        key = lambda c: np.floor(rfac * np.asarray(c, np.float32).astype(np.float64)).astype(np.int64) + TREE_MAX_KEY  # noqa: E731
        if boxes is None:  # the slab over the whole tree
            lo = np.array([[0, 0, key(z_range[0])]], dtype=np.int64)
            hi = np.array([[2 * TREE_MAX_KEY - 1, 2 * TREE_MAX_KEY - 1, key(z_range[1])]], dtype=np.int64)
        else:
            boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
            boxes = boxes[boxes[:, 2] <= boxes[:, 5]]
            lo, hi = key(boxes[:, :3]), key(boxes[:, 3:])
        inside = np.all((lo >= 0) & (lo < 2 * TREE_MAX_KEY) & (hi >= 0) & (hi < 2 * TREE_MAX_KEY), axis=1)
        lo, hi = lo[inside], hi[inside]
        out = np.zeros(self.num_leaves, dtype=bool)
        if len(lo) and self.num_leaves:
            size = self.leaf_size_keys()
            # only leaves overlapping the boxes' common bounding box can overlap a box
            cand = np.flatnonzero(np.all((self.leaf_key + size[:, None] >= lo.min(axis=0))
                                         & (self.leaf_key <= hi.max(axis=0)), axis=1))
            if len(cand) == 0:
                return out
            order = cand[np.lexsort((self.leaf_key[cand, 0], size[cand]))]
            ss = size[order]
            group = np.concatenate([[0], np.flatnonzero(np.diff(ss)) + 1, [len(ss)]]).astype(np.int64)
            _in_boxes(self.leaf_key, size, lo, hi, order, np.ascontiguousarray(self.leaf_key[order, 0]), group, out)
        return out

    def write_bt(self, path: str | Path) -> None:
        from legosm.io.atomic import atomic_write_bytes

        atomic_write_bytes(Path(path), self.to_bt())


def prune_octree(voxels: VoxelLogOdds, release: bool = False) -> PrunedOctree:
    """The maximum-likelihood pruned octree of every observed voxel of ``voxels``; ``release`` frees their log-odds
    as soon as the bricks are pruned (the tree is then the only copy)."""
    bkey, cells = voxels.brick_arrays()
    nb = len(bkey)
    root_type = np.zeros(nb, np.int8)
    e2, e1 = np.zeros((0, 2), np.uint8), np.zeros(0, np.int64)
    n_inner, n_leaf = _prune_bricks(bkey, cells, False, e1, e2, np.zeros((0, 3), np.int64), np.zeros(0, np.int8),
                                    np.zeros(0, np.bool_), root_type)
    inner_key, inner_code = np.zeros(n_inner, np.int64), np.zeros((n_inner, 2), np.uint8)
    leaf_key, leaf_depth = np.zeros((n_leaf, 3), np.int32), np.zeros(n_leaf, np.int8)
    leaf_occ = np.zeros(n_leaf, np.bool_)
    _prune_bricks(bkey, cells, True, inner_key, inner_code, leaf_key, leaf_depth, leaf_occ, root_type)
    del cells
    if release:
        voxels.release()
    ik, ic, lk, ld, lo = [inner_key], [inner_code], [leaf_key], [leaf_depth], [leaf_occ]
    # depth-13 nodes (the bricks) upward to the root, vectorised per depth
    keys, types = bkey.copy(), root_type.astype(np.int8)
    for p in range(12, -1, -1):  # parent depth
        if len(keys) == 0:
            break
        shift = 16 - p
        pk = keys >> shift
        packed = (pk[:, 0] << 34) | (pk[:, 1] << 17) | pk[:, 2]
        uniq, inv = np.unique(packed, return_inverse=True)
        child = (((keys[:, 0] >> (shift - 1)) & 1) | (((keys[:, 1] >> (shift - 1)) & 1) << 1)
                 | (((keys[:, 2] >> (shift - 1)) & 1) << 2))
        n = len(uniq)
        count = np.bincount(inv, minlength=n)
        is_leaf = types != _INNER
        all_leaf = np.bincount(inv, weights=is_leaf, minlength=n) == count
        occ_n = np.bincount(inv, weights=types == _OCC, minlength=n)
        same = (occ_n == 0) | (occ_n == count)
        collapse = (count == 8) & all_leaf & same & (p >= 1)
        parent_base = np.stack([(uniq >> 34) & 0x1FFFF, (uniq >> 17) & 0x1FFFF, uniq & 0x1FFFF], axis=1) << shift
        # children of inner (non-collapsed) parents: leaves are final, all get a code in their parent's word
        keep = ~collapse[inv]
        fin = keep & is_leaf
        lk.append(keys[fin].astype(np.int32)), ld.append(np.full(int(fin.sum()), p + 1, np.int8)), lo.append(types[fin] == _OCC)
        inner = ~collapse
        codes = np.zeros((n, 8), np.uint8)
        codes[inv[keep], child[keep]] = _CODE[types[keep]]
        word = codes.astype(np.uint16) << (2 * (np.arange(8) % 4)).astype(np.uint16)
        lo_b, hi_b = word[:, :4].sum(axis=1), word[:, 4:].sum(axis=1)
        ik.append((_mortons(np.ascontiguousarray(parent_base[inner])) << 5) | p)
        ic.append(np.stack([lo_b[inner], hi_b[inner]], axis=1).astype(np.uint8))
        occ_parent = occ_n == count
        keys = parent_base
        types = np.where(collapse, np.where(occ_parent, _OCC, _FREE), _INNER).astype(np.int8)
    inner_key, inner_code = np.concatenate(ik), np.concatenate(ic)
    order = np.argsort(inner_key, kind="stable")
    return PrunedOctree(voxels.resolution, np.concatenate(lk), np.concatenate(ld), np.concatenate(lo),
                        inner_code[order])


@numba.njit(cache=True, nogil=True)
def _mortons(keys):
    """(N,) Morton codes of (N, 3) keys."""
    out = np.empty(len(keys), np.int64)
    for i in range(len(keys)):
        out[i] = _morton(keys[i, 0], keys[i, 1], keys[i, 2])
    return out
