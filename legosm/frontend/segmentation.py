"""Range-image segmentation by the angle criterion (Bogoslavskyi-Stachniss, LeGO-LOAM, ALGORITHM §2).

Connected components over 4-neighbour pixel pairs (columns wrap, rows don't) whose angle
beta = atan2(d2 sin(phi), d1 - d2 cos(phi)) exceeds theta; d1 / d2 = larger / smaller range,
phi = the column step horizontally and the beam spacing vertically. Lidar frame, metres, radians.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from legosm.config import SegmentationConfig
from legosm.errors import ScanError
from legosm.frontend.projection import RangeImage
from legosm.sensors import SensorSpec

__all__ = ["SegmentedCloud", "segment", "CURVATURE_MARGIN"]

#: Points cut at each end of a ring for the 11-point curvature window (LeGO-LOAM's 5).
CURVATURE_MARGIN = 5
#: Ground pixels in the first / last this-many columns are always kept (LeGO-LOAM's 5).
_EDGE_COLUMNS = 5
#: Vertical beam spacing when neither a sensor nor two populated rows give one (LeGO's ang_res_y).
_DEFAULT_VERTICAL_STEP_RAD = np.deg2rad(2.0)


@dataclass(frozen=True)
class SegmentedCloud:
    """LeGO-LOAM's segmented cloud: ring-major, column order inside a ring (lidar frame, raw)."""

    xyz: np.ndarray  # (N, 3) float64 lidar frame, raw, metres
    range_m: np.ndarray  # (N,) float64 metres
    ring: np.ndarray  # (N,) int32 image row
    col: np.ndarray  # (N,) int32 image column
    time_s: np.ndarray  # (N,) float64 seconds since the scan stamp
    ground: np.ndarray  # (N,) bool
    label: np.ndarray  # (N,) int32 cluster id >= 1, 0 for ground points
    ring_start: np.ndarray  # (R,) int64: curvature/feature range of ring r is [ring_start[r], ring_end[r])
    ring_end: np.ndarray  # (R,) int64:  = [first index of ring r + 5, one past its last index - 5); empty if short
    outlier_xyz: np.ndarray  # (M, 3) float64 outlier pixels with row > ground_rows and col % ground_stride == 0
    outlier_time_s: np.ndarray  # (M,) float64
    outlier_ring: np.ndarray  # (M,) int32
    labels_image: np.ndarray  # (R, C) int32: >= 1 valid cluster id, 0 empty or ground, -1 outlier
    n_clusters: int

    def __len__(self) -> int:
        return int(len(self.range_m))


def _vertical_steps(image: RangeImage, sensor: SensorSpec | None) -> np.ndarray:
    """(R-1,) beam spacing between rows i and i+1, radians (> 0)."""
    R = image.rows
    if sensor is not None:
        return np.abs(np.diff(np.deg2rad(np.asarray(sensor.elevations_deg, dtype=np.float64))))
    # No sensor: the median elevation of each row's points, interpolated over empty rows.
    xyz = image.xyz.astype(np.float64)
    elev = np.arctan2(xyz[..., 2], np.hypot(xyz[..., 0], xyz[..., 1]))
    elev = np.where(image.valid, elev, np.nan)
    have = image.valid.any(axis=1)
    if np.count_nonzero(have) < 2:
        return np.full(max(R - 1, 0), _DEFAULT_VERTICAL_STEP_RAD)
    med = np.nanmedian(elev[have], axis=1)
    rows = np.flatnonzero(have)
    step = np.diff(med) / np.diff(rows)
    per_row = np.interp(np.arange(R), rows, med, left=np.nan, right=np.nan)
    lo, hi = rows[0], rows[-1]
    per_row[:lo] = med[0] - step[0] * (lo - np.arange(lo))
    per_row[hi + 1:] = med[-1] + step[-1] * (np.arange(hi + 1, R) - hi)
    d = np.abs(np.diff(per_row))
    return np.where(d > 0, d, _DEFAULT_VERTICAL_STEP_RAD)


def _joins(ra: np.ndarray, rb: np.ndarray, phi, theta: float) -> np.ndarray:
    """beta > theta for pixel pairs of ranges ra, rb (same shape), without atan2.

    beta is the angle of the vector (d1 - d2 cos phi, d2 sin phi) whose y-part is > 0, so
    beta > theta  <=>  y cos(theta) - x sin(theta) > 0 for theta in (0, pi).
    """
    d1 = np.maximum(ra, rb)
    d2 = np.minimum(ra, rb)
    return d2 * np.sin(phi) * np.cos(theta) - (d1 - d2 * np.cos(phi)) * np.sin(theta) > 0.0


def segment(image: RangeImage, ground: np.ndarray, ground_rows: int, cfg: SegmentationConfig,
            sensor: SensorSpec | None = None) -> SegmentedCloud:
    """Cluster the non-ground pixels of ``image`` and build LeGO-LOAM's segmented cloud.

    ``ground``: (R, C) bool from :func:`mark_ground`; ``ground_rows``: its row count (outliers are
    kept only in rows > ground_rows). ``sensor`` gives the vertical beam spacing (None: estimated
    from the image). A cluster is valid with >= ``min_cluster_points`` pixels, or with
    >= ``min_valid_points`` spanning >= ``min_valid_rows`` rows; invalid ones are outliers (-1).
    Valid ids are 1..n_clusters in the order of each cluster's first pixel (row-major, as LeGO's seeds).
    Output: valid-cluster pixels and ground pixels of every ``ground_stride``-th column (all in the
    first / last 5 columns), ring-major then column order.
    """
    R, C = image.rows, image.cols
    ground = np.asarray(ground, dtype=bool)
    if ground.shape != (R, C):
        raise ScanError(f"segment: ground mask has shape {ground.shape}, image is {(R, C)}")
    if sensor is not None and sensor.rings != R:
        raise ScanError(f"segment: image has {R} rows but sensor {sensor.name!r} has {sensor.rings} rings")
    ground_rows = int(ground_rows)
    valid = image.valid
    ground = ground & valid
    elig = valid & ~ground
    rng = image.range_m.astype(np.float64)
    theta = float(np.deg2rad(cfg.theta_deg))

    # Edges of the pixel graph, as flat row-major pixel indices.
    src_parts, dst_parts = [], []
    if C > 1:
        nxt = np.roll(np.arange(C), -1)
        ok = elig & elig[:, nxt] & _joins(rng, rng[:, nxt], 2.0 * np.pi / C, theta)
        rr, cc = np.nonzero(ok)
        src_parts.append(rr * C + cc)
        dst_parts.append(rr * C + nxt[cc])
    if R > 1:
        phi_v = _vertical_steps(image, sensor)[:, None]
        ok = elig[:-1] & elig[1:] & _joins(rng[:-1], rng[1:], phi_v, theta)
        s = np.flatnonzero(ok)
        src_parts.append(s)
        dst_parts.append(s + C)

    elig_flat = np.flatnonzero(elig)
    m = len(elig_flat)
    labels_flat = np.zeros(R * C, dtype=np.int32)
    n_clusters = 0
    if m:
        node = np.full(R * C, -1, dtype=np.int64)
        node[elig_flat] = np.arange(m)
        src = node[np.concatenate(src_parts)] if src_parts else np.zeros(0, np.int64)
        dst = node[np.concatenate(dst_parts)] if dst_parts else np.zeros(0, np.int64)
        graph = coo_matrix((np.ones(len(src), dtype=np.int8), (src, dst)), shape=(m, m)).tocsr()
        n_comp, lab = connected_components(graph, directed=False)
        size = np.bincount(lab, minlength=n_comp)
        pix_row = elig_flat // C
        present = np.zeros((n_comp, R), dtype=bool)
        present[lab, pix_row] = True
        n_rows = present.sum(axis=1)
        ok_comp = (size >= cfg.min_cluster_points) | ((size >= cfg.min_valid_points) & (n_rows >= cfg.min_valid_rows))
        first = np.full(n_comp, m, dtype=np.int64)
        np.minimum.at(first, lab, np.arange(m))
        good = np.flatnonzero(ok_comp)
        good = good[np.argsort(first[good], kind="stable")]
        new_id = np.full(n_comp, -1, dtype=np.int32)
        new_id[good] = np.arange(1, len(good) + 1, dtype=np.int32)
        labels_flat[elig_flat] = new_id[lab]
        n_clusters = int(len(good))
    labels_image = labels_flat.reshape(R, C)

    cols = np.arange(C)
    stride = int(cfg.ground_stride)
    keep_ground_col = (cols % stride == 0) | (cols < _EDGE_COLUMNS) | (cols >= C - _EDGE_COLUMNS)
    keep = (labels_image > 0) | (ground & keep_ground_col[None, :])
    pix = np.flatnonzero(keep)
    ring = (pix // C).astype(np.int32)
    col = (pix % C).astype(np.int32)
    xyz_flat = image.xyz.reshape(-1, 3)
    counts = np.bincount(ring, minlength=R).astype(np.int64)
    first_idx = np.cumsum(counts) - counts
    start = first_idx + CURVATURE_MARGIN
    end = first_idx + counts - CURVATURE_MARGIN
    short = end <= start
    start[short] = first_idx[short]
    end[short] = first_idx[short]

    out_mask = (labels_image == -1) & (np.arange(R) > ground_rows)[:, None] & (cols % stride == 0)[None, :]
    opix = np.flatnonzero(out_mask)
    return SegmentedCloud(
        xyz=xyz_flat[pix].astype(np.float64),
        range_m=image.range_m.reshape(-1)[pix].astype(np.float64),
        ring=ring,
        col=col,
        time_s=image.time_s.reshape(-1)[pix].astype(np.float64),
        ground=ground.reshape(-1)[pix],
        label=np.maximum(labels_flat[pix], 0).astype(np.int32),
        ring_start=start,
        ring_end=end,
        outlier_xyz=xyz_flat[opix].astype(np.float64),
        outlier_time_s=image.time_s.reshape(-1)[opix].astype(np.float64),
        outlier_ring=(opix // C).astype(np.int32),
        labels_image=labels_image,
        n_clusters=n_clusters,
    )
