"""GTSAM iSAM2 pose graph over the mapping keyframes (ALGORITHM §4 "Keyframes & graph").

Variables are the keyframe poses T_world_lidar, keyed ``X(k) = gtsam.symbol('x', k)`` for the
0-based keyframe id k. Keyframe 0 gets a prior, each later keyframe an odometry
``BetweenFactorPose3(k-1, k)``, and accepted loop closures a ``BetweenFactorPose3(from, to)``.
Only the factors and values added since the last :meth:`PoseGraph.update` are sent to iSAM2
(GTSAM's VisualISAM2Example pattern). Variances are in GTSAM's Pose3 tangent order
(rot x, y, z in rad^2, then trans x, y, z in m^2).

gtsam is imported when a :class:`PoseGraph` is built, so ``import legosm`` stays light.
"""
from __future__ import annotations

import numpy as np

from legosm.config import BackendConfig
from legosm.errors import GraphError
from legosm.types import is_se3, se3_inverse

__all__ = ["PoseGraph"]


def _check_pose(T, name: str) -> np.ndarray:
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise GraphError(f"{name} must be a (4, 4) pose, got shape {T.shape}")
    if not is_se3(T, atol=1e-5):
        raise GraphError(f"{name} is not a proper SE(3) transform (finite, R^T R = I, det R = 1, last row 0 0 0 1)")
    return T


class PoseGraph:
    """iSAM2 over keyframe poses X(k) (gtsam.symbol('x', k)); sends only new factors and values to each update.

    Usage per keyframe: ``add_keyframe(k, T_world_k)``, optionally ``add_loop(...)``, then ``update()``;
    read back ``pose(k)`` / ``poses()`` (T_world_lidar, 4x4 float64).
    """

    def __init__(self, cfg: BackendConfig | None = None):
        import gtsam

        self._gtsam = gtsam
        self.cfg = cfg if cfg is not None else BackendConfig()
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(self.cfg.relinearize_threshold)
        params.relinearizeSkip = self.cfg.relinearize_skip
        # QR, not GTSAM's default Cholesky: with LeGO-LOAM's odometry variances (1e-8 m^2 on trans x, y) the
        # marginal of the newest pose gets so ill-conditioned that Cholesky raises IndeterminantLinearSystem
        # on a plain 54 m straight chain (~180 keyframes 0.3 m apart; GTSAM 4.3). QR is as fast per keyframe.
        params.setFactorization(self.cfg.factorization)
        self._isam = gtsam.ISAM2(params)
        diag = gtsam.noiseModel.Diagonal
        self._prior_noise = diag.Variances(np.asarray(self.cfg.prior_variances, dtype=np.float64))
        self._odom_noise = diag.Variances(np.asarray(self.cfg.odometry_variances, dtype=np.float64))
        self._new_factors = gtsam.NonlinearFactorGraph()
        self._new_values = gtsam.Values()
        self._pending_T: list[np.ndarray] = []  # initial values of keys not yet sent to iSAM2
        self._n_keys = 0  # keyframes added
        self._n_sent = 0  # keyframes already inside iSAM2
        self._n_factors = 0
        self._n_loops = 0
        self._loop_pending = False
        self._T_last: np.ndarray | None = None  # latest pose of key n_keys - 1 (passed, or optimised)
        self._estimate: np.ndarray | None = None  # (n_sent, 4, 4) cache of the current estimate

    # ------------------------------------------------------------------ building

    def add_keyframe(self, k: int, T_world_k: np.ndarray) -> None:
        """Add keyframe ``k`` (must be ``len(self)``) at pose T_world_k (T_world_lidar, 4x4).

        k == 0 gets a prior at T_world_0; later keys get BetweenFactor(k-1, k, T_last^-1 T_world_k), where T_last
        is the latest pose of k-1 (its iSAM2 estimate after the last update, else the pose passed for it),
        as LeGO-LOAM's T_last^-1 T_aft. T_world_k is also the initial value of X(k).
        """
        g = self._gtsam
        k = int(k)
        if k != self._n_keys:
            raise GraphError(f"keyframe keys must be consecutive: expected key {self._n_keys}, got {k}")
        T = _check_pose(T_world_k, "T_world_k")
        pose = g.Pose3(T)
        key = g.symbol("x", k)
        if k == 0:
            self._new_factors.add(g.PriorFactorPose3(key, pose, self._prior_noise))
        else:
            T_rel = se3_inverse(self._T_last) @ T
            self._new_factors.add(g.BetweenFactorPose3(g.symbol("x", k - 1), key, g.Pose3(T_rel), self._odom_noise))
        self._new_values.insert(key, pose)
        self._pending_T.append(T.copy())
        self._T_last = T.copy()
        self._n_keys += 1
        self._n_factors += 1

    def add_loop(self, k_from: int, k_to: int, T_from_to: np.ndarray, variance: float,
                 robust: bool | None = None) -> None:
        """Queue a loop factor BetweenFactor(k_from, k_to, T_from_to) for the next :meth:`update`.

        T_from_to = T_world_from^-1 T_world_to (measured); ``variance`` (> 0) is used on all 6 axes
        (LeGO-LOAM passes the ICP fitness, m^2), wrapped in Cauchy(cfg.cauchy_k) when ``robust`` is True
        (None: when cfg.loop_robust == 'cauchy').
        """
        g = self._gtsam
        k_from, k_to = int(k_from), int(k_to)
        for name, k in (("k_from", k_from), ("k_to", k_to)):
            if not 0 <= k < self._n_keys:
                raise GraphError(f"{name}={k} is not a keyframe of the graph (keys 0..{self._n_keys - 1})")
        if k_from == k_to:
            raise GraphError(f"a loop needs two different keyframes, got k_from = k_to = {k_from}")
        variance = float(variance)
        if not (np.isfinite(variance) and variance > 0):
            raise GraphError(f"loop variance must be finite and > 0, got {variance!r}")
        T = _check_pose(T_from_to, "T_from_to")
        noise = g.noiseModel.Diagonal.Variances(np.full(6, variance))
        if robust is None:
            robust = self.cfg.loop_robust == "cauchy"
        if robust:
            noise = g.noiseModel.Robust.Create(g.noiseModel.mEstimator.Cauchy.Create(self.cfg.cauchy_k), noise)
        self._new_factors.add(g.BetweenFactorPose3(g.symbol("x", k_from), g.symbol("x", k_to), g.Pose3(T), noise))
        self._n_factors += 1
        self._n_loops += 1
        self._loop_pending = True

    def update(self) -> bool:
        """Send the queued factors and values to iSAM2 and optimise.

        One ``isam.update(new_factors, new_values)`` plus one extra ``isam.update()``, and
        cfg.loop_extra_updates more when the batch holds a loop factor; then the batch is cleared.
        Returns True when a loop factor was in the batch (the caller should then correct its poses).
        Does nothing and returns False when nothing is queued.
        """
        if self._new_factors.size() == 0 and self._new_values.size() == 0:
            return False
        g = self._gtsam
        self._isam.update(self._new_factors, self._new_values)
        self._isam.update()
        loop = self._loop_pending
        if loop:
            for _ in range(self.cfg.loop_extra_updates):
                self._isam.update()
        self._new_factors = g.NonlinearFactorGraph()
        self._new_values = g.Values()
        self._pending_T.clear()
        self._n_sent = self._n_keys
        self._loop_pending = False
        self._estimate = None
        if self._n_keys:
            self._T_last = self._isam.calculateEstimatePose3(g.symbol("x", self._n_keys - 1)).matrix()
        return loop

    # ------------------------------------------------------------------ reading

    def pose(self, k: int) -> np.ndarray:
        """(4, 4) current estimate of T_world_lidar of keyframe k (its initial value until the next update)."""
        k = int(k)
        if not 0 <= k < self._n_keys:
            raise IndexError(f"keyframe {k} is not in the graph (keys 0..{self._n_keys - 1})")
        if k >= self._n_sent:
            return self._pending_T[k - self._n_sent].copy()
        if self._estimate is not None:
            return self._estimate[k].copy()
        return self._isam.calculateEstimatePose3(self._gtsam.symbol("x", k)).matrix()

    def poses(self) -> np.ndarray:
        """(K, 4, 4) current estimates T_world_lidar of all keyframes in key order (queued ones: initial values)."""
        if self._estimate is None:
            # One calculateEstimate() and a loop of .matrix(): ~1.5 us per key, and independent of the
            # row layout of gtsam.utilities.extractPose3, which is not documented across versions.
            values = self._isam.calculateEstimate()
            X = self._gtsam.symbol
            est = np.empty((self._n_sent, 4, 4))
            for k in range(self._n_sent):
                est[k] = values.atPose3(X("x", k)).matrix()
            self._estimate = est
        out = np.empty((self._n_keys, 4, 4))
        out[: self._n_sent] = self._estimate
        if self._pending_T:
            out[self._n_sent:] = self._pending_T
        return out

    def __len__(self) -> int:
        """Keyframes in the graph (including those queued for the next update)."""
        return self._n_keys

    @property
    def n_factors(self) -> int:
        """Factors added so far (prior + odometry + loops), sent or queued."""
        return self._n_factors

    @property
    def n_loops(self) -> int:
        """Loop factors added so far, sent or queued."""
        return self._n_loops

    @property
    def isam(self):
        """The underlying ``gtsam.ISAM2`` (for inspection; do not update it directly)."""
        return self._isam
