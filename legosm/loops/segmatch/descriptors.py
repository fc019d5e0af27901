"""Segment descriptors: eigenvalue-based shape features plus size and orientation (ALGORITHM §5.5).

With the covariance of a segment's points (divided by N) and its eigenvalues normalised to sum to
1, e1 >= e2 >= e3 >= 0 (the correct definitions; the original sorts ascending, scales by fixed
maxima and drops the entropy's minus sign):

==================  ==========================  =========================
linearity           (e1 - e2) / e1              1 for a line, 0 for a ball
planarity           (e2 - e3) / e1              1 for a plane
scattering          e3 / e1                     1 for a ball
omnivariance        (e1 e2 e3)^(1/3)            max 1/3 for a ball
anisotropy          (e1 - e3) / e1              0 for a ball
eigenentropy        -sum e_i ln e_i             max ln 3 for a ball
change of curvature e3 / (e1 + e2 + e3) = e3    max 1/3 for a ball
==================  ==========================  =========================

Size and orientation (metres, frame-free except for the world's z up): the extents along the
three principal axes (max - min of the projections), the vertical extent, the principal axis'
and the normal's verticality |v1_z| and |v3_z|, and log10 of the point count (at a fixed voxel
size a surface-area proxy). ``FEATURE_NAMES`` lists the 14 columns in order; the first 7 are the
eigenvalue features.
"""
from __future__ import annotations

import numpy as np

__all__ = ["FEATURE_NAMES", "N_EIGEN", "describe_segments"]

FEATURE_NAMES = ("linearity", "planarity", "scattering", "omnivariance", "anisotropy", "eigenentropy",
                 "change_of_curvature", "extent_1_m", "extent_2_m", "extent_3_m", "extent_z_m",
                 "verticality_axis", "verticality_normal", "log10_points")
N_EIGEN = 7


def describe_segments(xyz: np.ndarray, labels: np.ndarray, n_segments: int) -> tuple[np.ndarray, np.ndarray]:
    """Features of every segment at once.

    ``xyz`` (N, 3) points (any frame with z up), ``labels`` (N,) segment index in
    [0, n_segments) or -1 (ignored). Returns ``(features (S, 14) float64, centroids (S, 3))``.
    A segment needs >= 3 points; fewer give NaN features.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    keep = labels >= 0
    p, lab = xyz[keep], labels[keep]
    n = np.bincount(lab, minlength=n_segments).astype(np.float64)
    safe = np.maximum(n, 1.0)
    centroid = np.stack([np.bincount(lab, p[:, i], n_segments) for i in range(3)], axis=1) / safe[:, None]
    d = p - centroid[lab]
    cov = np.empty((n_segments, 3, 3))
    for i in range(3):
        for j in range(i, 3):
            cov[:, i, j] = cov[:, j, i] = np.bincount(lab, d[:, i] * d[:, j], n_segments) / safe
    lam, vec = np.linalg.eigh(cov)  # ascending
    lam, vec = np.clip(lam[:, ::-1], 0.0, None), vec[:, :, ::-1]  # e1 >= e2 >= e3, columns v1 v2 v3
    total = lam.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        e = lam / total[:, None]
        e1, e2, e3 = e[:, 0], e[:, 1], e[:, 2]
        ent = -np.sum(np.where(e > 0, e * np.log(np.where(e > 0, e, 1.0)), 0.0), axis=1)
        feats = np.stack([(e1 - e2) / e1, (e2 - e3) / e1, e3 / e1, np.cbrt(e1 * e2 * e3), (e1 - e3) / e1, ent, e3],
                         axis=1)
    # Extents along the principal axes and z: max - min of the projections, per segment.
    proj = np.einsum("nj,njk->nk", d, vec[lab])
    ext = np.empty((n_segments, 4))
    for k, col in enumerate((proj[:, 0], proj[:, 1], proj[:, 2], p[:, 2])):
        hi = np.full(n_segments, -np.inf)
        lo = np.full(n_segments, np.inf)
        np.maximum.at(hi, lab, col)
        np.minimum.at(lo, lab, col)
        ext[:, k] = hi - lo
    vert = np.abs(vec[:, 2, [0, 2]])
    out = np.concatenate([feats, ext, vert, np.log10(safe)[:, None]], axis=1)
    out[n < 3] = np.nan
    return out, centroid
