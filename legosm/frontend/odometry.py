"""Two-step scan-to-scan odometry (LeGO-LOAM featureAssociation), in the lidar frame.

The unknown is ``T_prev_cur``: the current scan's frame (at its stamp, deskewed) in the
previous scan's frame. Residuals are point-to-plane (flat ground features against the
previous less-flat cloud) and point-to-line (sharp edges against the previous less-sharp
cloud). Perturbations are on the right, ``T <- T @ Exp(xi)``, ``xi = (rho, phi)`` in the
current lidar frame; step 1 solves (rho_z, phi_x, phi_y) from planes, step 2 (rho_x, rho_y,
phi_z) from edges with step 1 fixed. Gauss-Newton with the degeneracy projection of Zhang et
al. (2016) computed at the first iteration of each step.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from legosm.config import OdometryConfig
from legosm.lie import pose_distance, residual_jacobian, se3_exp

__all__ = ["OdometryResult", "ScanToScanOdometry", "point_to_line", "point_to_plane", "solve_projected",
           "degeneracy_projection"]

STEP1 = np.array([2, 3, 4])  # rho_z, phi_x (roll), phi_y (pitch)
STEP2 = np.array([0, 1, 5])  # rho_x, rho_y, phi_z (yaw)


@dataclass
class OdometryResult:
    """One scan-to-scan registration."""

    T_prev_cur: np.ndarray
    ok: bool = True
    """False when skipped (too few features in the previous scan): T_prev_cur is the guess."""
    degenerate: tuple[bool, bool] = (False, False)
    """Step 1 (planes) / step 2 (edges) had an eigenvalue below the threshold."""
    min_eigen: tuple[float, float] = (np.nan, np.nan)
    iterations: tuple[int, int] = (0, 0)
    correspondences: tuple[int, int] = (0, 0)
    """Plane / edge correspondences at the last iteration."""
    info: dict = field(default_factory=dict)


def point_to_line(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distances (N,) of points q to lines a-b and their gradients (N, 3) w.r.t. q (unit vectors)."""
    u = b - a
    u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-12)
    v = q - a
    w = v - np.sum(v * u, axis=1, keepdims=True) * u
    d = np.linalg.norm(w, axis=1)
    g = w / np.maximum(d, 1e-12)[:, None]
    return d, g


def point_to_plane(q: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray):
    """Signed distances (N,) of q to planes through a, b, c; unit normals (N, 3); validity (N,)."""
    u, v = b - a, c - a
    n = np.cross(u, v)
    norm = np.linalg.norm(n, axis=1)
    # Reject near-collinear triples (sin of the angle at a below 0.1): their normal is noise.
    ok = norm > 0.1 * np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1) + 1e-12
    n = n / np.maximum(norm, 1e-12)[:, None]
    return np.sum(n * (q - a), axis=1), n, ok


def solve_projected(J: np.ndarray, r: np.ndarray, P: np.ndarray | None) -> np.ndarray:
    """Gauss-Newton step ``delta`` of ``J delta = -r``, projected by ``P`` (degeneracy) when given."""
    H = J.T @ J
    g = J.T @ r
    try:
        delta = -np.linalg.solve(H, g)
    except np.linalg.LinAlgError:
        delta = -np.linalg.lstsq(H, g, rcond=None)[0]
    if P is not None:
        delta = P @ delta
    return delta


def degeneracy_projection(H: np.ndarray, threshold: float) -> tuple[np.ndarray, float, bool]:
    """(P, smallest eigenvalue, degenerate) of Zhang et al. (2016) for the normal matrix ``H``.

    Eigen-directions of ``H`` below ``threshold`` are removed from every later step: the
    solver then moves only where the geometry constrains the pose.
    """
    lam, V = np.linalg.eigh(H)  # ascending; columns are eigenvectors
    keep = lam >= threshold
    # LeGO-LOAM zeroes eigen-directions from the smallest upward until the first one >= threshold.
    first_ok = int(np.argmax(keep)) if keep.any() else len(lam)
    mask = np.ones(len(lam))
    mask[:first_ok] = 0.0
    P = V @ np.diag(mask) @ V.T
    return P, float(lam[0]), first_ok > 0


class ScanToScanOdometry:
    """LeGO-LOAM's two-step LM odometry between consecutive deskewed feature clouds.

    ``set_reference`` takes the previous scan's less-sharp and less-flat clouds (frame of
    the previous stamp); ``register`` the current sharp and flat features (frame of the
    current stamp) and returns T_prev_cur.
    """

    def __init__(self, cfg: OdometryConfig | None = None):
        self.cfg = cfg or OdometryConfig()
        self._edge = None
        self._surf = None

    def set_reference(self, less_sharp_xyz, less_sharp_ring, less_flat_xyz, less_flat_ring,
                      less_flat_ground=None) -> None:
        """Previous clouds: (N, 3) metres in the previous frame, with their (N,) ring indices.

        With ``less_flat_ground`` (N,) bool, flat (ground) features match only ground points,
        the label matching of the LeGO-LOAM paper that its code left out: a floor point whose
        plane triple reaches into a wall tilts roll and pitch (0.1 deg per scan measured).
        """
        self._edge = self._index(less_sharp_xyz, less_sharp_ring)
        if less_flat_ground is not None:
            g = np.asarray(less_flat_ground, dtype=bool)
            less_flat_xyz, less_flat_ring = np.asarray(less_flat_xyz)[g], np.asarray(less_flat_ring)[g]
        self._surf = self._index(less_flat_xyz, less_flat_ring)

    @staticmethod
    def _index(xyz, ring):
        xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
        ring = np.asarray(ring, dtype=np.int64).reshape(-1)
        return (xyz, ring, cKDTree(xyz) if len(xyz) else None)

    @property
    def has_reference(self) -> bool:
        return self._edge is not None

    # ------------------------------------------------------------------ correspondences

    def _knn(self, ref, q):
        xyz, ring, tree = ref
        k = min(self.cfg.neighbours, len(xyz))
        d2, idx = tree.query(q, k=k)
        if k == 1:
            d2, idx = d2[:, None], idx[:, None]
        d2 = d2**2
        return d2, idx, ring

    def _edge_corr(self, q: np.ndarray):
        """Indices (valid,) of query points and the line points a, b in the previous cloud."""
        xyz, _, _ = self._edge
        d2, idx, ring = self._knn(self._edge, q)
        lim = self.cfg.nearest_sq_dist_m2
        j = idx[:, 0]
        ok_j = d2[:, 0] < lim
        rj = ring[j]
        rk = ring[idx]
        cand = (rk != rj[:, None]) & (np.abs(rk - rj[:, None]) <= self.cfg.ring_window) & (d2 < lim)
        cand[:, 0] = False
        has_l = cand.any(axis=1)
        l_col = np.argmax(cand, axis=1)  # neighbours are sorted by distance: first hit is the nearest
        sel = np.nonzero(ok_j & has_l)[0]
        return sel, xyz[j[sel]], xyz[idx[sel, l_col[sel]]]

    def _plane_corr(self, q: np.ndarray):
        xyz, _, _ = self._surf
        d2, idx, ring = self._knn(self._surf, q)
        lim = self.cfg.nearest_sq_dist_m2
        j = idx[:, 0]
        rj = ring[j][:, None]
        rk = ring[idx]
        ok = d2 < lim
        same = (rk == rj) & ok
        same[:, 0] = False
        other = (rk != rj) & (np.abs(rk - rj) <= self.cfg.ring_window) & ok
        good = ok[:, 0] & same.any(axis=1) & other.any(axis=1)
        sel = np.nonzero(good)[0]
        l = idx[sel, np.argmax(same[sel], axis=1)]
        m = idx[sel, np.argmax(other[sel], axis=1)]
        return sel, xyz[j[sel]], xyz[l], xyz[m]

    # ------------------------------------------------------------------ solve

    def _step(self, T: np.ndarray, p: np.ndarray, kind: str, params: np.ndarray):
        cfg = self.cfg
        P = None
        min_eig, degenerate, n_corr, it = np.nan, False, 0, 0
        corr = None
        for it in range(cfg.max_iterations):
            R, t = T[:3, :3], T[:3, 3]
            q = p @ R.T + t
            if it % cfg.correspondence_every == 0 or corr is None:
                corr = self._edge_corr(q) if kind == "edge" else self._plane_corr(q)
                P = None  # new correspondences, new conditioning: recompute the projection
            sel = corr[0]
            qs = q[sel]
            if kind == "edge":
                d, g = point_to_line(qs, corr[1], corr[2])
                ok = np.ones(len(sel), bool)
                scale = np.ones(len(sel))
            else:
                d, g, ok = point_to_plane(qs, corr[1], corr[2], corr[3])
                scale = np.sqrt(np.maximum(np.linalg.norm(p[sel], axis=1), 1e-9))
            if it >= cfg.weight_after_iteration:
                s = 1.0 - cfg.weight_slope * np.abs(d) / scale
            else:
                s = np.ones(len(sel))
            ok &= s > cfg.weight_min
            n_corr = int(ok.sum())
            if n_corr < cfg.min_correspondences:
                continue
            J = residual_jacobian(g[ok], R, p[sel][ok])[:, params] * s[ok, None]
            r = d[ok] * s[ok]
            if P is None:
                # LeGO-LOAM computes P once at iteration 0. Correspondences found later can be
                # worse conditioned (a 1 m jump along a corridor was measured), so P follows them.
                P, eig, degen = degeneracy_projection(J.T @ J, cfg.degeneracy_eigen)
                min_eig = eig if np.isnan(min_eig) else min(min_eig, eig)
                degenerate |= degen
            delta = solve_projected(J, r, P)
            if not np.all(np.isfinite(delta)):
                delta = np.zeros(3)
            xi = np.zeros(6)
            xi[params] = delta
            T = T @ se3_exp(xi)
            rot = np.degrees(np.linalg.norm(xi[3:]))
            trans = np.linalg.norm(xi[:3])
            if rot < cfg.converge_rot_deg and trans < cfg.converge_trans_m:
                break
        return T, min_eig, degenerate, n_corr, it + 1

    def register(self, sharp_xyz, flat_xyz, T_guess: np.ndarray) -> OdometryResult:
        """T_prev_cur from the current sharp (edge) and flat (ground) features, metres, current frame."""
        T = np.array(T_guess, dtype=np.float64)
        if not self.has_reference or len(self._edge[0]) < self.cfg.min_prev_corners \
                or len(self._surf[0]) < self.cfg.min_prev_surfs:
            return OdometryResult(T, ok=False)
        flat = np.asarray(flat_xyz, dtype=np.float64).reshape(-1, 3)
        sharp = np.asarray(sharp_xyz, dtype=np.float64).reshape(-1, 3)
        e1 = (np.nan, False, 0, 0)
        if len(flat):
            T, *e1 = self._step(T, flat, "plane", STEP1)
        e2 = (np.nan, False, 0, 0)
        if len(sharp):
            T, *e2 = self._step(T, sharp, "edge", STEP2)
        moved_m, turned_deg = pose_distance(T_guess, T)
        if moved_m > self.cfg.max_step_m or turned_deg > self.cfg.max_step_deg:
            # A jump no crawler makes between two sweeps: a diverged solve, keep the motion model.
            return OdometryResult(np.array(T_guess, dtype=np.float64), ok=False, degenerate=(bool(e1[1]), bool(e2[1])),
                                  min_eigen=(e1[0], e2[0]), iterations=(e1[3], e2[3]),
                                  correspondences=(e1[2], e2[2]), info={"rejected": True})
        return OdometryResult(T, ok=True, degenerate=(bool(e1[1]), bool(e2[1])), min_eigen=(e1[0], e2[0]),
                              iterations=(e1[3], e2[3]), correspondences=(e1[2], e2[2]))
