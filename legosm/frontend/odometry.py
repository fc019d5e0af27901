"""Two-step scan-to-scan odometry (LeGO-LOAM featureAssociation), in the lidar frame.

The unknown is ``T_prev_cur``: the current scan's frame (at its stamp, deskewed) in the
previous scan's frame. Residuals are point-to-plane (flat ground features against the
previous less-flat cloud) and point-to-line (sharp edges against the previous less-sharp
cloud). Perturbations are on the right, ``T <- T @ Exp(xi)``, ``xi = (rho, phi)`` in the
current lidar frame; step 1 solves (rho_z, phi_x, phi_y) from planes, step 2 (rho_x, rho_y,
phi_z) from edges with step 1 fixed. Gauss-Newton with the degeneracy projection of Zhang et
al. (2016) computed at the first iteration of each step.

Where LeGO-LOAM's rules fail in corridors this module departs from them (each switchable in
:class:`~legosm.config.OdometryConfig`, the original kept as an option):

* ``wall_planes``: step 2 also matches the non-ground planar points (walls, end walls, doors) point-to-plane
  against the previous non-ground less-flat cloud, normals from a PCA of each reference point's neighbours.
  LeGO-LOAM's step 2 sees edges only, so in a smooth corridor nothing observes the travel but a few corners
  and the odometry under-counted 5-10 % of every step.
* The reference-count rule skips each step on its own: with fewer than ``min_prev_surfs`` ground points only
  step 1 keeps its guess (LeGO-LOAM skips the whole scan, and a 1.8 m corridor's floor gives < 100 points).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from legosm.config import OdometryConfig
from legosm.knn import KnnIndex
from legosm.lie import pose_distance, residual_jacobian, se3_exp
from legosm.pca import neighbourhood_pca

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


def solve_projected(J: np.ndarray, r: np.ndarray, P: np.ndarray | None, prior_weight: float = 0.0,
                    offset: np.ndarray | None = None) -> np.ndarray:
    """Gauss-Newton step ``delta`` of ``J delta = -r``, projected by ``P`` (degeneracy) when given.

    ``prior_weight`` > 0 adds ``prior_weight * |offset + delta|^2`` (a pull back to the initial guess, which
    the estimate is ``offset`` away from): directions the data constrain much more than ``prior_weight``
    follow the data, weaker ones stay near the guess (a soft form of the degeneracy projection)."""
    H = J.T @ J
    g = J.T @ r
    if prior_weight > 0:
        H = H + prior_weight * np.eye(len(H))
        if offset is not None:
            g = g + prior_weight * offset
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
        self._wall = None
        self._edge_ok = True

    def set_reference(self, less_sharp_xyz, less_sharp_ring, less_flat_xyz, less_flat_ring,
                      less_flat_ground=None) -> None:
        """Previous clouds: (N, 3) metres in the previous frame, with their (N,) ring indices.

        With ``less_flat_ground`` (N,) bool, flat (ground) features match only ground points,
        the label matching of the LeGO-LOAM paper that its code left out: a floor point whose
        plane triple reaches into a wall tilts roll and pitch (0.1 deg per scan measured).
        """
        self._edge = self._index(less_sharp_xyz, less_sharp_ring)
        self._wall = None
        if less_flat_ground is not None:
            g = np.asarray(less_flat_ground, dtype=bool)
            if self.cfg.wall_planes:
                self._wall = self._planes_of(np.asarray(less_flat_xyz, dtype=np.float64).reshape(-1, 3)[~g])
            less_flat_xyz, less_flat_ring = np.asarray(less_flat_xyz)[g], np.asarray(less_flat_ring)[g]
        self._surf = self._index(less_flat_xyz, less_flat_ring)

    def _planes_of(self, xyz: np.ndarray):
        """(points, unit normals, tree) of the reference points whose ``wall_knn`` neighbours form a plane:
        PCA normal, every neighbour within ``wall_plane_tolerance_m`` of it and spread in two directions."""
        c = self.cfg
        if len(xyz) < c.wall_knn:
            return None
        d, idx = KnnIndex(xyz).query(xyz, c.wall_knn)
        _, lam, n, _, resid = neighbourhood_pca(xyz[idx])
        # Spread in two directions, in absolute terms: near a wall the nearest neighbours are often one column
        # of ring points (a vertical line whose jitter is the voxel lattice, fixed to the sensor); a normal fitted
        # to that is random about the line, and those random normals pulled every step towards zero motion.
        ok = (d[:, -1] < c.wall_knn_radius_m) & (resid <= c.wall_plane_tolerance_m) \
            & (lam[:, 1] > 9.0 * lam[:, 0]) & (lam[:, 1] >= c.wall_knn * c.wall_min_spread_m ** 2)
        if np.count_nonzero(ok) < c.min_correspondences:
            return None
        p, n = xyz[ok], n[ok]
        return p, n, KnnIndex(p)

    @staticmethod
    def _index(xyz, ring):
        xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
        ring = np.asarray(ring, dtype=np.int64).reshape(-1)
        return (xyz, ring, KnnIndex(xyz) if len(xyz) else None)

    @property
    def has_reference(self) -> bool:
        return self._edge is not None

    # ------------------------------------------------------------------ correspondences

    def _knn(self, ref, q):
        xyz, ring, tree = ref
        d, idx = tree.query(q, self.cfg.neighbours)
        return d**2, idx, ring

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

    def _wall_corr(self, q: np.ndarray):
        """Query indices, reference points and normals of the nearest planar reference point (within 1 m)."""
        p, n, tree = self._wall
        d, j = tree.query(q, 1, max_distance=self.cfg.wall_max_distance_m)
        d, j = d[:, 0], j[:, 0]
        sel = np.nonzero(np.isfinite(d))[0]
        return sel, p[j[sel]], n[j[sel]]

    # ------------------------------------------------------------------ solve

    def _step(self, T: np.ndarray, p: np.ndarray, kind: str, params: np.ndarray, walls: np.ndarray | None = None,
              prior_weight: float = 0.0):
        cfg = self.cfg
        P = None
        min_eig, degenerate, n_corr, it = np.nan, False, 0, 0
        corr = wcorr = None
        use_edges = len(p) > 0 and (kind == "plane" or self._edge_ok)
        offset = np.zeros(len(params))  # accumulated update from the guess (small-angle sum)
        for it in range(cfg.max_iterations):
            R, t = T[:3, :3], T[:3, 3]
            q = p @ R.T + t
            qw = walls @ R.T + t if walls is not None else None
            if it % cfg.correspondence_every == 0 or corr is None:
                corr = (self._edge_corr(q) if kind == "edge" else self._plane_corr(q)) if use_edges \
                    else (np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)))
                wcorr = self._wall_corr(qw) if qw is not None else None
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
            src = p[sel]
            if it >= cfg.weight_after_iteration:
                s = 1.0 - cfg.weight_slope * np.abs(d) / scale
            else:
                s = np.ones(len(d))
            if wcorr is not None and len(wcorr[0]):
                # Wall terms are weighted robustly from the first iteration (Cauchy, scale wall_robust_m):
                # a plain least-squares start lets the few points matched to another surface (0.7 m off at
                # 13 m range) decide the weak along-corridor direction.
                ws = wcorr[0]
                dw = np.sum(wcorr[2] * (qw[ws] - wcorr[1]), axis=1)
                d, g = np.concatenate([d, dw]), np.concatenate([g, wcorr[2]])
                ok = np.concatenate([ok, np.ones(len(ws), bool)])
                s = np.concatenate([s, np.sqrt(1.0 / (1.0 + (dw / cfg.wall_robust_m) ** 2))])
                src = np.concatenate([src, walls[ws]])
            ok &= s > cfg.weight_min
            n_corr = int(ok.sum())
            if n_corr < cfg.min_correspondences:
                continue
            J = residual_jacobian(g[ok], R, src[ok])[:, params] * s[ok, None]
            r = d[ok] * s[ok]
            if P is None:
                # LeGO-LOAM computes P once at iteration 0. Correspondences found later can be
                # worse conditioned (a 1 m jump along a corridor was measured), so P follows them.
                P, eig, degen = degeneracy_projection(J.T @ J, cfg.degeneracy_eigen)
                min_eig = eig if np.isnan(min_eig) else min(min_eig, eig)
                degenerate |= degen
            delta = solve_projected(J, r, P, prior_weight, offset)
            if cfg.step_scale != 1.0:
                delta = cfg.step_scale * delta
            if not np.all(np.isfinite(delta)):
                delta = np.zeros(3)
            offset += delta
            xi = np.zeros(6)
            xi[params] = delta
            T = T @ se3_exp(xi)
            rot = np.degrees(np.linalg.norm(xi[3:]))
            trans = np.linalg.norm(xi[:3])
            if rot < cfg.converge_rot_deg and trans < cfg.converge_trans_m:
                break
        return T, min_eig, degenerate, n_corr, it + 1

    def _solve(self, T, flat, sharp, walls, run1, run2, prior, passes: int):
        """Step 1 then step 2 from ``T``; repeated from the result until it settles, at most ``passes`` times.

        Without a prediction the guess may be metres off: the robust weights then drop the far matches after
        ``weight_after_iteration`` iterations, so the solve restarts from its own result."""
        e1 = e2 = (np.nan, False, 0, 0)
        for _ in range(passes):
            T_pass = T
            if run1:
                T, *e1 = self._step(T, flat, "plane", STEP1, prior_weight=prior)
            if run2:
                T, *e2 = self._step(T, sharp if self._edge_ok else np.zeros((0, 3)), "edge", STEP2, walls,
                                    prior_weight=prior)
            if pose_distance(T_pass, T)[0] < 10 * self.cfg.converge_trans_m:
                break
        return T, e1, e2

    def _inliers(self, T, flat, sharp, walls) -> int:
        """How many current features lie within ``start_inlier_m`` of their reference line / plane at ``T``."""
        tol = self.cfg.start_inlier_m
        R, t = T[:3, :3], T[:3, 3]
        n = 0
        if len(flat) and len(self._surf[0]) >= 3:
            q = flat @ R.T + t
            sel, a, b, cc = self._plane_corr(q)
            d, _, ok = point_to_plane(q[sel], a, b, cc)
            n += int(np.count_nonzero(ok & (np.abs(d) < tol)))
        if self._edge_ok and len(sharp):
            q = sharp @ R.T + t
            sel, a, b = self._edge_corr(q)
            n += int(np.count_nonzero(np.abs(point_to_line(q[sel], a, b)[0]) < tol))
        if walls is not None and self._wall is not None:
            q = walls @ R.T + t
            sel, pw, nw = self._wall_corr(q)
            n += int(np.count_nonzero(np.abs(np.sum(nw * (q[sel] - pw), axis=1)) < tol))
        return n

    def register(self, sharp_xyz, flat_xyz, T_guess: np.ndarray, wall_xyz=None, gate: bool = True) -> OdometryResult:
        """T_prev_cur from the current sharp (edge) and flat (ground) features, metres, current frame;
        ``wall_xyz``: the current non-ground planar points for step 2 (``wall_planes``). ``gate=False`` (no
        velocity known yet: the guess is no prediction) skips the step gate and the prior."""
        T = np.array(T_guess, dtype=np.float64)
        if not self.has_reference:
            return OdometryResult(T, ok=False)
        c = self.cfg
        prior = c.prior_weight if gate else 0.0  # an unpredicted guess is no prior either
        flat = np.asarray(flat_xyz, dtype=np.float64).reshape(-1, 3)
        sharp = np.asarray(sharp_xyz, dtype=np.float64).reshape(-1, 3)
        walls = None
        if self._wall is not None and wall_xyz is not None and len(wall_xyz):
            walls = np.asarray(wall_xyz, dtype=np.float64).reshape(-1, 3)
        self._edge_ok = len(self._edge[0]) >= c.min_prev_corners and len(self._edge[0]) > 0
        plane_ok = len(self._surf[0]) >= c.min_prev_surfs and len(self._surf[0]) > 0
        if c.skip_steps_separately:
            run1, run2 = plane_ok and len(flat) > 0, (self._edge_ok and len(sharp) > 0) or walls is not None
        else:  # LeGO-LOAM: too few corners or ground points in the reference skips the whole scan
            run1 = run2 = plane_ok and self._edge_ok
            run1, run2 = run1 and len(flat) > 0, run2 and (len(sharp) > 0 or walls is not None)
        if not (run1 or run2):
            return OdometryResult(T, ok=False)
        if gate:
            T, e1, e2 = self._solve(T, flat, sharp, walls, run1, run2, prior, passes=1)
        else:
            # No velocity known (the first registration, or after a reset): the sensor may already move metres
            # per sweep, and along a corridor the local solve from a zero guess stays near zero (loop corridor
            # at 10 m/s: 0.04 m found for a 1.0 m step). Solve from the guess and from every start offset and
            # keep the result that explains the most points. A start that lands in the basin already found
            # (within 0.1 m) is not a new answer: the first one found, the guess's, stays.
            best = None
            for off in ((0.0, 0.0), *c.start_offsets_m):
                T0 = T.copy()
                T0[:3, 3] += T0[:3, :2] @ np.asarray(off, dtype=np.float64)
                cand = self._solve(T0, flat, sharp, walls, run1, run2, prior, passes=c.unpredicted_passes)
                if best is not None and pose_distance(best[1][0], cand[0])[0] < 0.1:
                    continue
                score = self._inliers(cand[0], flat, sharp, walls)
                if best is None or score > best[0]:
                    best = (score, cand)
            T, e1, e2 = best[1]
        moved_m, turned_deg = pose_distance(T_guess, T)
        pred_m, pred_deg = pose_distance(np.eye(4), T_guess)
        if gate and (moved_m > c.max_step_m + c.max_step_fraction * pred_m
                     or turned_deg > c.max_step_deg + c.max_step_fraction * pred_deg):
            # Far more change of velocity in one sweep than the motion allows: a diverged solve, keep the model.
            return OdometryResult(np.array(T_guess, dtype=np.float64), ok=False, degenerate=(bool(e1[1]), bool(e2[1])),
                                  min_eigen=(e1[0], e2[0]), iterations=(e1[3], e2[3]),
                                  correspondences=(e1[2], e2[2]), info={"rejected": True})
        return OdometryResult(T, ok=True, degenerate=(bool(e1[1]), bool(e2[1])), min_eigen=(e1[0], e2[0]),
                              iterations=(e1[3], e2[3]), correspondences=(e1[2], e2[2]))
