"""Principal axes of many small point neighbourhoods at once (plane normals, line directions).

The plane and line fits of the odometry's wall planes and of scan-to-map matching take the PCA of
thousands of k-point neighbourhoods per scan. ``numpy.linalg.eigh`` on (N, 3, 3) costs ~1 us per
matrix plus the covariance einsum; this numba kernel forms each covariance and solves it in closed
form (the trigonometric solution of the characteristic cubic, eigenvectors from cross products of
the rows of A - lambda I) in one pass, ~10x faster. Units are the points' (metres); frame-free.
"""
from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["neighbourhood_pca", "smallest_eigenpairs"]


def neighbourhood_pca(nb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """PCA of every neighbourhood in ``nb`` (N, k, 3).

    Returns ``mu`` (N, 3) the centroids, ``lam`` (N, 3) the eigenvalues of the scatter matrix
    sum_k (p - mu)(p - mu)^T in ascending order, ``normal`` (N, 3) the unit eigenvector of the
    smallest (a plane's normal), ``direction`` (N, 3) the unit eigenvector of the largest (a line's
    direction) and ``max_resid`` (N,) the largest |(p - mu) . normal| over the neighbourhood.
    Eigenvector signs are arbitrary, as LAPACK's.
    """
    nb = np.ascontiguousarray(nb, dtype=np.float64)
    if nb.ndim != 3 or nb.shape[2] != 3:
        raise ValueError(f"neighbourhoods must be (N, k, 3), got shape {nb.shape}")
    n = nb.shape[0]
    mu, lam = np.empty((n, 3)), np.empty((n, 3))
    normal, direction, resid = np.empty((n, 3)), np.empty((n, 3)), np.empty(n)
    if n:
        _pca(nb, mu, lam, normal, direction, resid)
    return mu, lam, normal, direction, resid


def smallest_eigenpairs(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For many symmetric 3x3 matrices ``cov`` (N, 3, 3): (smallest eigenvalue clamped at 0 (N,), its unit
    eigenvector (N, 3), trace (N,)), in closed form."""
    cov = np.ascontiguousarray(cov, dtype=np.float64)
    if cov.ndim != 3 or cov.shape[1:] != (3, 3):
        raise ValueError(f"matrices must be (N, 3, 3), got shape {cov.shape}")
    n = len(cov)
    lam, vec, tr = np.empty(n), np.empty((n, 3)), np.empty(n)
    if n:
        _smallest(cov, lam, vec, tr)
    return lam, vec, tr


@numba.njit(cache=True, nogil=True)
def _eigenvalues(a00, a01, a02, a11, a12, a22):
    """(smallest, middle, largest) eigenvalue of the symmetric 3x3 A: the trigonometric solution of its
    characteristic cubic (q, q, q when A = q I)."""
    q = (a00 + a11 + a22) / 3.0
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    p = math.sqrt(max((a00 - q) ** 2 + (a11 - q) ** 2 + (a22 - q) ** 2 + 2.0 * p1, 0.0) / 6.0)
    if p <= 1e-18:
        return q, q, q
    b00, b11, b22 = (a00 - q) / p, (a11 - q) / p, (a22 - q) / p
    b01, b02, b12 = a01 / p, a02 / p, a12 / p
    r = 0.5 * (b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02))
    phi = math.acos(min(max(r, -1.0), 1.0)) / 3.0
    e0 = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    e2 = q + 2.0 * p * math.cos(phi)
    return e0, 3.0 * q - e0 - e2, e2


@numba.njit(cache=True, nogil=True)
def _smallest(cov, lam, vec, tr):
    for i in range(cov.shape[0]):
        a00, a01, a02 = cov[i, 0, 0], cov[i, 0, 1], cov[i, 0, 2]
        a11, a12, a22 = cov[i, 1, 1], cov[i, 1, 2], cov[i, 2, 2]
        e0 = _eigenvalues(a00, a01, a02, a11, a12, a22)[0]
        tr[i] = a00 + a11 + a22
        lam[i] = max(e0, 0.0)
        _eigvec(a00, a01, a02, a11, a12, a22, e0, vec[i])


@numba.njit(cache=True, nogil=True)
def _eigvec(a00, a01, a02, a11, a12, a22, lam, out):
    """Unit eigenvector of the symmetric 3x3 A for the simple eigenvalue ``lam`` (the largest row cross product)."""
    r0 = (a00 - lam, a01, a02)
    r1 = (a01, a11 - lam, a12)
    r2 = (a02, a12, a22 - lam)
    c01 = (r0[1] * r1[2] - r0[2] * r1[1], r0[2] * r1[0] - r0[0] * r1[2], r0[0] * r1[1] - r0[1] * r1[0])
    c02 = (r0[1] * r2[2] - r0[2] * r2[1], r0[2] * r2[0] - r0[0] * r2[2], r0[0] * r2[1] - r0[1] * r2[0])
    c12 = (r1[1] * r2[2] - r1[2] * r2[1], r1[2] * r2[0] - r1[0] * r2[2], r1[0] * r2[1] - r1[1] * r2[0])
    n01 = c01[0] ** 2 + c01[1] ** 2 + c01[2] ** 2
    n02 = c02[0] ** 2 + c02[1] ** 2 + c02[2] ** 2
    n12 = c12[0] ** 2 + c12[1] ** 2 + c12[2] ** 2
    if n01 >= n02 and n01 >= n12:
        best, nn = c01, n01
    elif n02 >= n12:
        best, nn = c02, n02
    else:
        best, nn = c12, n12
    m0 = r0[0] ** 2 + r0[1] ** 2 + r0[2] ** 2
    m1 = r1[0] ** 2 + r1[1] ** 2 + r1[2] ** 2
    m2 = r2[0] ** 2 + r2[1] ** 2 + r2[2] ** 2
    big = max(m0, m1, m2)
    if nn <= 1e-18 * big * big:
        # A - lam I has rank <= 1 (lam is a double eigenvalue): any unit vector orthogonal to its largest row.
        if big <= 0.0:  # A = lam I: any direction
            out[0], out[1], out[2] = 1.0, 0.0, 0.0
            return
        r = r0 if m0 == big else (r1 if m1 == big else r2)
        ax, ay, az = abs(r[0]), abs(r[1]), abs(r[2])
        e = (1.0, 0.0, 0.0) if ax <= ay and ax <= az else ((0.0, 1.0, 0.0) if ay <= az else (0.0, 0.0, 1.0))
        best = (r[1] * e[2] - r[2] * e[1], r[2] * e[0] - r[0] * e[2], r[0] * e[1] - r[1] * e[0])
        nn = best[0] ** 2 + best[1] ** 2 + best[2] ** 2
    s = 1.0 / math.sqrt(nn)
    out[0], out[1], out[2] = best[0] * s, best[1] * s, best[2] * s


@numba.njit(cache=True, nogil=True)
def _pca(nb, mu, lam, normal, direction, resid):
    n, k = nb.shape[0], nb.shape[1]
    for i in range(n):
        mx = my = mz = 0.0
        for j in range(k):
            mx += nb[i, j, 0]
            my += nb[i, j, 1]
            mz += nb[i, j, 2]
        mx /= k
        my /= k
        mz /= k
        a00 = a01 = a02 = a11 = a12 = a22 = 0.0
        for j in range(k):
            x, y, z = nb[i, j, 0] - mx, nb[i, j, 1] - my, nb[i, j, 2] - mz
            a00 += x * x
            a01 += x * y
            a02 += x * z
            a11 += y * y
            a12 += y * z
            a22 += z * z
        mu[i, 0], mu[i, 1], mu[i, 2] = mx, my, mz
        e0, e1, e2 = _eigenvalues(a00, a01, a02, a11, a12, a22)
        lam[i, 0], lam[i, 1], lam[i, 2] = max(e0, 0.0), e1, e2
        _eigvec(a00, a01, a02, a11, a12, a22, e0, normal[i])
        _eigvec(a00, a01, a02, a11, a12, a22, e2, direction[i])
        nx, ny, nz = normal[i, 0], normal[i, 1], normal[i, 2]
        worst = 0.0
        for j in range(k):
            d = abs((nb[i, j, 0] - mx) * nx + (nb[i, j, 1] - my) * ny + (nb[i, j, 2] - mz) * nz)
            if d > worst:
                worst = d
        resid[i] = worst
