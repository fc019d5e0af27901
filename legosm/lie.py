"""SO(3) / SE(3) exponential and logarithm, batched over leading axes.

Tangent vectors are ``xi = (rho, phi)``: translation part first (metres), then rotation
(radians, axis-angle). Perturbations are applied on the right, ``T <- T @ se3_exp(xi)``, so
``xi`` is expressed in the body (lidar) frame.
"""
from __future__ import annotations

import numpy as np

__all__ = ["skew", "so3_exp", "so3_log", "se3_exp", "se3_log", "interpolate_motion", "residual_jacobian",
           "orthonormalize", "pose_distance"]


def skew(v: np.ndarray) -> np.ndarray:
    """(..., 3, 3) cross-product matrices [v]x of (..., 3) vectors."""
    v = np.asarray(v, dtype=np.float64)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def so3_exp(phi: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices of (..., 3) rotation vectors (Rodrigues)."""
    phi = np.asarray(phi, dtype=np.float64)
    theta = np.linalg.norm(phi, axis=-1)[..., None, None]
    K = skew(phi)
    small = theta < 1e-8
    th = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(th) / th)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(th)) / th**2)
    return np.eye(3) + a * K + b * (K @ K)


def so3_log(R: np.ndarray) -> np.ndarray:
    """(3,) rotation vector of a rotation matrix."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(np.asarray(R, dtype=np.float64)).as_rotvec()


def _v_matrix(phi: np.ndarray) -> np.ndarray:
    theta = float(np.linalg.norm(phi))
    K = skew(phi)
    if theta < 1e-8:
        return np.eye(3) + 0.5 * K + K @ K / 6.0
    return (np.eye(3) + (1.0 - np.cos(theta)) / theta**2 * K
            + (theta - np.sin(theta)) / theta**3 * (K @ K))


def se3_exp(xi: np.ndarray) -> np.ndarray:
    """(4, 4) pose of a (6,) tangent vector (rho, phi)."""
    xi = np.asarray(xi, dtype=np.float64)
    T = np.eye(4)
    T[:3, :3] = so3_exp(xi[3:])
    T[:3, 3] = _v_matrix(xi[3:]) @ xi[:3]
    return T


def se3_log(T: np.ndarray) -> np.ndarray:
    """(6,) tangent vector (rho, phi) of a (4, 4) pose."""
    phi = so3_log(T[:3, :3])
    rho = np.linalg.solve(_v_matrix(phi), T[:3, 3])
    return np.concatenate([rho, phi])


def residual_jacobian(grad_q: np.ndarray, R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(N, 6) d r / d xi of residuals r(q), q = R p + t, under a right perturbation T <- T Exp(xi).

    ``grad_q`` (N, 3) is d r / d q; the rows are g^T [R, -R [p]x] (translation part first).
    """
    gR = grad_q @ R  # (N, 3): R^T g per row
    return np.concatenate([gR, -np.einsum("ni,nij->nj", gR, skew(p))], axis=1)


def interpolate_motion(T_motion: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotations (N, 3, 3) and translations (N, 3) of ``T(s) = (Exp(s Log R), s t)`` for (N,) fractions ``s``.

    This is LOAM's constant-velocity interpolation of the motion ``T_motion`` within a sweep.
    """
    s = np.asarray(s, dtype=np.float64)
    phi = so3_log(T_motion[:3, :3])
    return so3_exp(s[:, None] * phi[None, :]), s[:, None] * T_motion[:3, 3][None, :]


def orthonormalize(T: np.ndarray) -> np.ndarray:
    """The nearest proper rigid transform to a (4, 4) pose (SVD of the rotation block).

    Chained products drift off SO(3) by ~1e-16 per step; where poses feed back into their
    own update (motion model from consecutive poses) the error compounds, so the pipeline
    re-projects them every scan.
    """
    U, _, Vt = np.linalg.svd(T[:3, :3])
    R = U @ Vt
    if np.linalg.det(R) < 0:
        U[:, -1] *= -1.0
        R = U @ Vt
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = R, T[:3, 3]
    return out


def pose_distance(T_a: np.ndarray, T_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Translation (metres) and rotation angle (degrees) of T_a^-1 T_b, for (4, 4) or (N, 4, 4) poses."""
    from legosm.types import se3_inverse

    E = se3_inverse(np.asarray(T_a, dtype=np.float64)) @ np.asarray(T_b, dtype=np.float64)
    cos = np.clip((np.trace(E[..., :3, :3], axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    return np.linalg.norm(E[..., :3, 3], axis=-1), np.degrees(np.arccos(cos))
