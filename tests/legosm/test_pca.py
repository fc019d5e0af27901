"""neighbourhood_pca against numpy.linalg.eigh (the brute-force reference) on planes, lines, blobs and degenerate cases."""
from __future__ import annotations

import numpy as np
import pytest

from legosm.pca import neighbourhood_pca


def _reference(nb):
    mu = nb.mean(axis=1)
    X = nb - mu[:, None]
    lam, V = np.linalg.eigh(np.einsum("nki,nkj->nij", X, X))
    resid = np.abs(np.einsum("nkj,nj->nk", X, V[:, :, 0])).max(axis=1)
    return mu, lam, V[:, :, 0], V[:, :, 2], resid


def _neighbourhoods(rng, n=3000, k=8):
    """Noisy planes (1 cm), lines (1 cm), isotropic blobs, at random poses and scales (0.1-5 m), far from the origin."""
    out = []
    for kind in ("plane", "line", "blob"):
        base = rng.normal(size=(n, k, 3))
        if kind == "plane":
            base[..., 2] *= 0.01
        elif kind == "line":
            base[..., 1:] *= 0.01
        scale = rng.uniform(0.1, 5.0, size=(n, 1, 1))
        q, _ = np.linalg.qr(rng.normal(size=(n, 3, 3)))
        out.append(np.einsum("nij,nkj->nki", q, base * scale) + rng.uniform(-200, 200, size=(n, 1, 3)))
    return np.concatenate(out)


def test_equals_eigh_on_planes_lines_and_blobs():
    nb = _neighbourhoods(np.random.default_rng(0))
    mu, lam, normal, direction, resid = neighbourhood_pca(nb)
    rmu, rlam, rnormal, rdirection, rresid = _reference(nb)
    np.testing.assert_allclose(mu, rmu, rtol=0, atol=1e-9)
    scale = rlam[:, 2:3]
    np.testing.assert_allclose(lam / scale, rlam / scale, rtol=0, atol=1e-9)
    n = len(nb) // 3
    planes, lines = slice(0, n), slice(n, 2 * n)
    # Simple eigenvalues: the same axes up to sign.
    assert np.all(np.abs(np.abs(np.sum(normal[planes] * rnormal[planes], axis=1)) - 1.0) < 1e-6)
    assert np.all(np.abs(np.abs(np.sum(direction[lines] * rdirection[lines], axis=1)) - 1.0) < 1e-6)
    np.testing.assert_allclose(resid[planes], rresid[planes], rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(normal, axis=1), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(direction, axis=1), 1.0, atol=1e-9)


def test_degenerate_neighbourhoods():
    same = np.ones((1, 4, 3))  # one point four times: zero scatter
    axis = np.zeros((1, 4, 3))
    axis[0, :, 0] = [0.0, 1.0, 2.0, 3.0]  # an exact line along x: a diagonal scatter matrix
    mu, lam, normal, direction, resid = neighbourhood_pca(np.concatenate([same, axis]))
    np.testing.assert_allclose(lam[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(lam[1], [0.0, 0.0, 5.0], atol=1e-12)
    np.testing.assert_allclose(np.abs(direction[1]), [1.0, 0.0, 0.0], atol=1e-12)
    assert abs(normal[1] @ [1.0, 0.0, 0.0]) < 1e-12 and resid[1] < 1e-12
    assert neighbourhood_pca(np.zeros((0, 5, 3)))[0].shape == (0, 3)
    with pytest.raises(ValueError, match=r"\(N, k, 3\)"):
        neighbourhood_pca(np.zeros((4, 3)))


def test_smallest_eigenpairs_equals_eigh():
    from legosm.pca import smallest_eigenpairs

    nb = _neighbourhoods(np.random.default_rng(2), n=1000)
    X = nb - nb.mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", X, X)
    lam, vec, tr = smallest_eigenpairs(cov)
    rlam, rvec = np.linalg.eigh(cov)
    np.testing.assert_allclose(lam / rlam[:, 2], np.maximum(rlam[:, 0], 0) / rlam[:, 2], rtol=0, atol=1e-9)
    np.testing.assert_allclose(tr, np.trace(cov, axis1=1, axis2=2), rtol=1e-12)
    planes = slice(0, 1000)
    assert np.all(np.abs(np.abs(np.sum(vec[planes] * rvec[planes, :, 0], axis=1)) - 1.0) < 1e-6)
