"""LegoSM: the LeGO-LOAM(-SM) pipeline, one scan in, one pose estimate out.

Per scan: validate -> range image -> ground -> segmentation -> features -> deskew ->
two-step odometry -> (every ``mapping.interval_s``) scan-to-map refinement, keyframes,
iSAM2 and loop closure. Poses are 4x4 transforms, metres. The outputs' world frame
(``trajectory()``, ``odometry()``, ``map_keyframes()``, ``world_pose(est)``) is the lidar frame of the first
scan at its stamp (or ``initial_pose``); internally (``Estimate.T_slam_lidar``, keyframes, loops) the *SLAM
frame* is that scan's frame at the deskew reference time, ``T_out`` apart. Scans are processed
deterministically in call order.

Parts: :class:`legosm.stage_timer.StageTimer` (stage times), :class:`legosm.keyframes.KeyframeStore`
(keyframes and poses anchored to them), :class:`legosm.map_recorder.MapKeyframeRecorder` (clouds for the map
products), :class:`ScanTrack` (the per-scan history).
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from legosm.config import LegoSMConfig
from legosm.errors import ScanError
from legosm.frontend.deskew import deskew_points, motion_per_period, point_times, reference_to_stamp
from legosm.frontend.features import extract_features
from legosm.frontend.ground import ground_rows_for, mark_ground
from legosm.frontend.odometry import ScanToScanOdometry
from legosm.frontend.projection import decimated, project, rows_of
from legosm.frontend.segmentation import segment
from legosm.frontend.spurious import columns_with_returns, despeckle, despike, missing_sectors
from legosm.keyframes import Anchor, KeyframeStore
from legosm.lie import orthonormalize, pose_distance
from legosm.map_recorder import MapKeyframeRecorder
from legosm.mapping import LocalMap, ScanToMapMatcher, VoxelLocalMap, keyframe_due
from legosm.sensors import SensorSpec, sensor_preset
from legosm.stage_timer import ScanTimes, StageTimer
from legosm.types import SCAN_DTYPE, Keyframe, Trajectory, se3_inverse
from legosm.voxel import voxel_downsample

__all__ = ["Estimate", "LegoSM", "STAGES", "MAX_REJECTIONS", "POINTS_RELEASE_WINDOWS", "ScanTrack"]

log = logging.getLogger("legosm")

MAX_REJECTIONS = 2
"""After this many odometry steps in a row rejected by the step gate, the next one is accepted ungated."""

POINTS_RELEASE_WINDOWS = 3.0
"""A keyframe's detector cloud is freed this many detector windows (of travel) behind the newest keyframe. A
window (``loop.segmatch.window_m``) is counted back along the keyframes under their current poses, so a loop
correction can lengthen or shorten it by the drift it removes, a few per cent, never by a factor of 3."""

STAGES = ("projection", "ground", "segmentation", "features", "deskew", "odometry", "mapping",
          "backend", "loop", "total")


@dataclass
class Estimate:
    """What :meth:`LegoSM.process` returns for one scan. Poses are at the scan's stamp, in the pipeline's
    internal frames (see the module doc); :meth:`LegoSM.world_pose` gives the output world frame."""

    index: int
    stamp: float
    T_slam_lidar: np.ndarray
    """Best current pose (mapping-corrected odometry) in the SLAM frame: the first scan's lidar frame at the
    deskew reference time. Not yet loop-corrected by later loops (``trajectory()`` is)."""
    T_odom_lidar: np.ndarray
    """Front-end scan-to-scan odometry, integrated from the first scan (odometry frame = SLAM frame origin)."""
    mapped: bool = False
    keyframe: int | None = None
    """Id of the keyframe this scan started, if any."""
    loop: object | None = None
    """The LoopClosure accepted at this scan, if any."""
    skipped: bool = False
    """True when the scan had no usable points: the pose is extrapolated."""
    degenerate_odometry: bool = False
    degenerate_mapping: bool = False
    n_points: int = 0
    n_dropped_nonfinite: int = 0
    time_from_azimuth: bool = False
    source_index: int = -1
    """Index of the scan in its source (``index`` counts the processed scans; they differ when the ingest
    dropped or reordered scans)."""
    gap_s: float = 0.0
    """Seconds since the last scan with usable points, when over ``ingest.max_gap_s`` (else 0)."""
    sectors_missing: int = 0
    despeckled: int = 0
    relocalised: bool = False
    timing_ms: dict = field(default_factory=dict)


@dataclass
class ScanTrack:
    """The per-scan history: stamps (s), anchors (keyframe id, T_keyframe_lidar at the stamp), odometry poses
    at the stamp, SLAM-frame poses at the deskew reference time, and the estimates."""

    stamps: list[float] = field(default_factory=list)
    anchors: list[Anchor] = field(default_factory=list)
    odom: list[np.ndarray] = field(default_factory=list)
    ref_world: list[np.ndarray] = field(default_factory=list)
    estimates: list[Estimate] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.estimates)


@dataclass
class _ScanInput:
    """What the mapping step takes from one scan: deskewed clouds (lidar frame, metres) and, for the
    keyframe's non-ground cloud, the range image, its ground mask and the deskew motion."""

    less_sharp: np.ndarray
    less_flat: np.ndarray
    outliers: np.ndarray
    image: object
    ground: np.ndarray
    motion: np.ndarray | None


class LegoSM:
    """LeGO-LOAM-SM. ``LegoSM(config, sensor).process(scan, stamp) -> Estimate``.

    ``keyframe_points_leaf_m`` makes every keyframe keep its non-ground cloud (``Keyframe.points``) at that
    voxel size even without SegMatch (training data).

    ``initial_pose`` (4x4 T_world_lidar of the first scan, default identity) anchors the outputs
    (``trajectory()``, ``odometry()``, ``map_keyframes()``) in the world frame, e.g. a mine's survey
    frame; internally (keyframes, ``Estimate`` poses, loops) the frame is the first scan's lidar frame at the
    deskew reference time (``T_out`` maps it to the outputs' frame).

    ``trajectory()`` gives the final per-scan poses after all loop corrections (each scan is
    attached to the latest keyframe at its time and moves with it); ``odometry()`` the
    front-end odometry alone. ``loops`` lists the accepted LoopClosures.
    """

    def __init__(self, config: LegoSMConfig | None = None, sensor: SensorSpec | str = "vlp16", *,
                 keyframe_points_leaf_m: float | None = None, initial_pose: np.ndarray | None = None):
        from legosm.backend import PoseGraph
        from legosm.loops import make_detectors

        self.config = config or LegoSMConfig()
        self.T_world_slam = np.eye(4) if initial_pose is None else orthonormalize(np.asarray(initial_pose, float))
        self.T_out = self.T_world_slam
        """Output world <- internal frame: ``T_world_slam`` times the inverse of scan 0's stamp pose."""
        self.input_sensor = sensor_preset(sensor) if isinstance(sensor, str) else sensor
        c = self.config
        # A dense sensor runs on a ring/column subset (projection.max_rings / max_columns): self.sensor is what the
        # pipeline processes, self.input_sensor what the scans come from.
        self.sensor, self._ring_stride, _ = decimated(self.input_sensor, c.projection)
        self.ground_rows = ground_rows_for(self.sensor, c.ground)
        self._odometry = ScanToScanOdometry(c.odometry)
        self._matcher = ScanToMapMatcher(c.mapping)
        self._detectors = make_detectors(c.loop)
        # Keyframes keep their non-ground cloud when a detector needs it (SegMatch) or when asked to.
        leaves = [d.points_leaf_m for d in self._detectors if getattr(d, "points_leaf_m", None)]
        leaves += [keyframe_points_leaf_m] if keyframe_points_leaf_m else []
        self._points_leaf = min(leaves, default=None)
        # Kept only for the detectors (not asked for): a keyframe's non-ground cloud is freed once it is
        # POINTS_RELEASE_WINDOWS windows of travel behind the newest keyframe, where no detector window reaches.
        windows = [d.cfg.window_m for d in self._detectors if getattr(d, "points_leaf_m", None)]
        self._points_release_m = (POINTS_RELEASE_WINDOWS * max(windows)
                                  if windows and not keyframe_points_leaf_m else None)
        if c.mapping.local_map == "voxel":
            self._local_map = VoxelLocalMap(c.mapping)
        else:
            recent = c.mapping.local_map == "recent" or (c.mapping.local_map == "lego" and bool(self._detectors))
            self._local_map = LocalMap(c.mapping, recent=recent)
        self._graph = PoseGraph(c.backend)
        self._store = KeyframeStore()
        self.keyframes: list[Keyframe] = self._store.keyframes
        self.loops: list = []
        self.track = ScanTrack()
        self.estimates: list[Estimate] = self.track.estimates
        self._map_recorder = MapKeyframeRecorder(c.maps)
        self._T_odom = np.eye(4)
        self._T_odom_ref = np.eye(4)   # odometry pose of the odometry's reference (the last usable scan)
        self._ref_stamp = None         # its stamp
        self._motion = np.eye(4)       # last scan-to-scan motion T_prev_cur
        self._motion_dt = 0.0
        self._T_aft = np.eye(4)        # last mapped pose, world frame
        self._T_odom_at_map = np.eye(4)
        self._T_ref_stamp = np.eye(4)  # pose at the stamp in the frame at the deskew reference time
        self._last_map_stamp = -np.inf
        self._last_loop_stamp = -np.inf
        self._rejections = 0  # consecutive rejected odometry steps
        self._gap_scans: list[int] = []  # track indices of the empty scans since the last usable one
        self._col_empty = None  # per range-image column: running share of sweeps without a return there
        self._motion_since = 0  # track index from which the deskew velocity is measured (reset by a bump)
        self._prev_motion = (np.eye(4), 0.0)
        self._timer = StageTimer(STAGES)
        self.counters = {"points_in": 0, "dropped_nonfinite": 0, "skipped_scans": 0, "time_from_azimuth": 0,
                         "degenerate_odometry": 0, "degenerate_mapping": 0, "mapped": 0,
                         "rejected_odometry": 0, "rejected_mapping": 0, "gaps": 0, "gap_s": 0.0,
                         "relocalised": 0, "relocalise_failed": 0, "relocalise_search_won": 0,
                         "sectors_missing": 0, "scans_missing_sectors": 0, "despeckled_points": 0,
                         "despiked_points": 0, "bumps_detected": 0}

    # ------------------------------------------------------------------ input

    def _clean(self, scan) -> tuple[np.ndarray, int]:
        if not isinstance(scan, np.ndarray) or scan.dtype.names is None:
            raise ScanError(f"scan {len(self.estimates)}: expected a Scan structured array, got {type(scan).__name__}")
        missing = [f for f in ("x", "y", "z") if f not in scan.dtype.names]
        if missing:
            raise ScanError(f"scan {len(self.estimates)}: missing field(s) {missing}")
        out = np.zeros(len(scan), dtype=SCAN_DTYPE)
        for f in SCAN_DTYPE.names:
            if f in scan.dtype.names:
                out[f] = scan[f]
        finite = np.isfinite(out["x"]) & np.isfinite(out["y"]) & np.isfinite(out["z"])
        finite &= np.isfinite(out["time"]) & np.isfinite(out["intensity"])
        dropped = int(len(out) - np.count_nonzero(finite))
        return (out[finite] if dropped else out), dropped

    # ------------------------------------------------------------------ main

    def process(self, scan: np.ndarray, stamp: float, source_index: int | None = None) -> Estimate:
        """Register one scan (lidar frame, raw, stamp = sweep start in seconds; stamps must increase, see
        :mod:`legosm.ingest` for recordings whose clock failed). ``source_index``: the scan's index in its
        source (default: the count of scans processed so far)."""
        c = self.config
        track = self.track
        idx = len(track)
        src = idx if source_index is None else int(source_index)
        stamp = float(stamp)
        if track.stamps and stamp <= track.stamps[-1]:
            raise ScanError(f"scan {idx}: stamp {stamp:.6f} is not after the previous one ({track.stamps[-1]:.6f})")
        tm = self._timer.scan()
        scan, dropped = self._clean(scan)
        self.counters["dropped_nonfinite"] += dropped
        self.counters["points_in"] += len(scan)
        # The odometry registers against the last usable scan, however many empty ones came between.
        dt = stamp - self._ref_stamp if self._ref_stamp is not None else 0.0
        period = self.sensor.period_s
        gap = dt > c.ingest.max_gap_s

        times, derived = point_times(scan, self.sensor, c.deskew)
        if derived:
            scan["time"] = times
            self.counters["time_from_azimuth"] += 1
        if self._ring_stride > 1:
            rows = rows_of(scan, self.input_sensor, c.projection)
            keep = rows % self._ring_stride == 0
            scan = scan[keep]
            scan["ring"] = rows[keep] // self._ring_stride

        with tm.stage("projection"):
            image = project(scan, self.sensor, c.projection)
            n_speckle = 0
            if c.ingest.despeckle:
                image, n_speckle = despeckle(image, c.ingest.despeckle_range_m, c.ingest.despeckle_tolerance_m)
                self.counters["despeckled_points"] += n_speckle
            if c.ingest.despike:
                image, n_spike = despike(image, c.ingest.despike_jump_m, c.ingest.despike_span,
                                         c.ingest.despike_front_m)
                self.counters["despiked_points"] += n_spike
                n_speckle += n_spike
            # Lost packets: azimuth runs without any return in the raw sweep; columns empty in most recent
            # sweeps are the mount's shadow (or open sky), not lost packets.
            empty = ~columns_with_returns(scan, self.sensor.columns)
            self._col_empty = empty.astype(np.float32) if self._col_empty is None else \
                0.9 * self._col_empty + 0.1 * empty
            n_sectors, _ = missing_sectors(~empty, c.ingest.min_sector_gap_columns, self._col_empty > 0.5)
            if n_sectors:
                self.counters["sectors_missing"] += n_sectors
                self.counters["scans_missing_sectors"] += 1
        with tm.stage("ground"):
            ground = mark_ground(image, self.sensor, c.ground)
        with tm.stage("segmentation"):
            cloud = segment(image, ground, self.ground_rows, c.segmentation, self.sensor)
        if len(cloud.xyz) < 20:
            return self._skip(Estimate(index=idx, stamp=stamp, T_slam_lidar=np.eye(4), T_odom_lidar=np.eye(4),
                                       skipped=True, n_points=len(scan), n_dropped_nonfinite=dropped,
                                       time_from_azimuth=derived, source_index=src, sectors_missing=n_sectors,
                                       despeckled=n_speckle), dt, tm)
        if gap:
            self.counters["gaps"] += 1
            self.counters["gap_s"] += dt
            # The deskew velocity restarts here: the poses of the gap are extrapolations, not measurements.
            self._motion_since = len(track.ref_world)
        with tm.stage("features"):
            feats = extract_features(cloud, c.features)

        # Deskew the features for odometry with the recent mean velocity (constant velocity model).
        with tm.stage("deskew"):
            prior = self._deskew_motion() if c.deskew.enabled else None
            sharp, flat = self._deskew_idx(cloud, feats.sharp, prior), self._deskew_idx(cloud, feats.flat, prior)
            walls = None
            if c.odometry.wall_planes:
                ng = ~feats.less_flat_ground
                walls = self._deskew(feats.less_flat_xyz[ng], feats.less_flat_time_s[ng], prior)

        with tm.stage("odometry"):
            degenerate_odom = False
            if self._odometry.has_reference:
                guess = motion_per_period(self._motion, self._motion_dt, dt)
                # No gate while the motion is unknown (first registration: the guess is zero motion, whatever the
                # speed) or after MAX_REJECTIONS in a row (the velocity estimate is stale, not every solve wrong).
                gate = self._motion_dt > 0 and self._rejections < MAX_REJECTIONS and not gap
                res = self._odometry.register(sharp, flat, guess, walls, gate=gate)
                T_prev_cur = res.T_prev_cur
                degenerate_odom = any(res.degenerate)
                if res.info.get("rejected"):
                    self._rejections += 1
                    self._reject("odometry", idx, stamp, "odometry step far from the constant-velocity guess")
                else:
                    self._rejections = 0
            else:
                T_prev_cur = np.eye(4)
            self._T_odom = orthonormalize(self._T_odom_ref @ T_prev_cur)
            self._T_odom_ref = self._T_odom
            if self._ref_stamp is not None:
                self._prev_motion = (self._motion, self._motion_dt)
                self._motion, self._motion_dt = T_prev_cur, dt
            self._ref_stamp = stamp

        # The clouds that are kept (next odometry reference, mapping) use the same motion, except
        # while there is no map-corrected history yet: then this scan's odometry is the best guess.
        with tm.stage("deskew"):
            motion = prior
            if c.deskew.enabled and len(track.ref_world) < 2:
                motion = motion_per_period(self._motion, self._motion_dt, period)
            kept = _ScanInput(less_sharp=self._deskew_idx(cloud, feats.less_sharp, motion),
                              less_flat=self._deskew(feats.less_flat_xyz, feats.less_flat_time_s, motion),
                              outliers=self._deskew(cloud.outlier_xyz, cloud.outlier_time_s, motion),
                              image=image, ground=ground, motion=motion)
            self._odometry.set_reference(kept.less_sharp, cloud.ring[feats.less_sharp], kept.less_flat,
                                         feats.less_flat_ring, feats.less_flat_ground)

        # Internal poses are at the deskew reference time; outputs at the stamp.
        self._T_ref_stamp = reference_to_stamp(motion, c.deskew.reference) if motion is not None else np.eye(4)
        if idx == 1:
            self._fix_first_stamp()
        est = Estimate(index=idx, stamp=stamp, T_slam_lidar=np.eye(4), T_odom_lidar=self._T_odom @ self._T_ref_stamp,
                       degenerate_odometry=degenerate_odom, n_points=len(scan), n_dropped_nonfinite=dropped,
                       time_from_azimuth=derived, source_index=src, gap_s=dt if gap else 0.0,
                       sectors_missing=n_sectors, despeckled=n_speckle)
        # The first scan has no motion estimate to deskew it, so mapping (and keyframe 0) starts
        # with the second: a crawler moving 0.6 m/s smears the first sweep by 6 cm.
        if track.stamps and (gap or stamp - self._last_map_stamp >= c.mapping.interval_s - 1e-6):
            self._map(est, kept, tm, after_gap=gap)
        T_ref = orthonormalize(self._T_aft @ se3_inverse(self._T_odom_at_map) @ self._T_odom)
        if track.ref_world and not gap and est.loop is None:  # a loop's correction is no bump
            self._check_jump(idx, stamp, T_ref, dt)
        track.ref_world.append(T_ref)
        if c.maps.enabled and est.mapped:
            keep = image.valid & (image.range_m <= c.maps.max_range_m)
            self._map_recorder.offer(src, stamp, T_ref, lambda: self._deskew(image.xyz[keep], image.time_s[keep],
                                                                              motion), self._store)
        est.T_slam_lidar = T_ref @ self._T_ref_stamp
        if self._gap_scans:
            self._fill_gap(est)
        return self._finish(est, tm)

    def _check_jump(self, idx: int, stamp: float, T_ref: np.ndarray, dt: float) -> None:
        """A step of the mapped pose ``ingest.bump_correction_m`` off the recent velocity is a jump no motion model
        saw (a bump, a slip): the velocity estimates (constant-velocity guess, deskew motion) restart after it
        instead of carrying it on for ``deskew.motion_window`` scans."""
        ref = self.track.ref_world
        v = self._recent_motion(dt)
        if v is None:
            return
        step = se3_inverse(ref[-1]) @ T_ref
        d = step[:3, 3] - v[:3, 3]
        # Sideways (a slip), and beyond half the expected step too: a vehicle's braking and cornering at 1.4 m per
        # sweep change its step by more than a crawler's whole step.
        u = v[:3, 3] / max(float(np.linalg.norm(v[:3, 3])), 1e-9)
        off = float(np.linalg.norm(d - (d @ u) * u))
        if off > self.config.ingest.bump_correction_m + 0.5 * float(np.linalg.norm(v[:3, 3])):
            self.counters["bumps_detected"] += 1
            self._motion, self._motion_dt = self._prev_motion
            self._motion_since = len(ref) + 1
            log.info("scan %d at %.3f s: a %.2f m jump off the motion (a bump?); velocity estimates restarted",
                     idx, stamp, off)

    def _fill_gap(self, est: Estimate) -> None:
        """Once a scan is registered after empty ones (a blackout): their extrapolated poses become the
        interpolation between the last usable scan's pose and this one's, by stamp."""
        from legosm.types import interpolate_poses

        gap, self._gap_scans = self._gap_scans, []
        a = gap[0] - 1  # the empty scans are consecutive: the one before them was usable (if any)
        if a < 0:
            return
        T_a = self._store.resolve([self.track.anchors[a]])[0]
        t = np.array([self.track.stamps[a], est.stamp])
        poses = interpolate_poses(t, np.stack([T_a, est.T_slam_lidar]), np.array([self.track.stamps[j] for j in gap]))
        for j, T in zip(gap, poses):
            self.track.estimates[j].T_slam_lidar = T
            self.track.anchors[j] = self._store.anchor_of(T)

    def _thinned(self, surf: np.ndarray) -> np.ndarray:
        """The scan's surf cloud for matching, at most about ``mapping.max_scan_surfs`` points: a coarser voxel leaf
        (surfaces: count ~ 1 / leaf^2) in large spaces, where 0.2 m leaves 8000 points of a VLP-16 sweep in a 14 m
        street (a 2 m corridor: 1800). The keyframe keeps the full cloud for the map."""
        cap = self.config.mapping.max_scan_surfs
        if cap is None or len(surf) <= cap:
            return surf
        return voxel_downsample(surf, self.config.mapping.surf_leaf_m * float(np.sqrt(len(surf) / cap)))

    def _fix_first_stamp(self) -> None:
        """Once the first motion is known (scan 1): give scan 0 its pose at its stamp and make that the output
        origin. The internal world frame is scan 0's lidar frame at the deskew reference time (mid-sweep), but
        scan 0 had no motion to go from there to its stamp; a sensor already moving (a drive recorded from
        14 m/s) put every output half a sweep of travel (0.7 m) off."""
        E = self._T_ref_stamp  # this scan's motion model is the best estimate of scan 0's
        self.T_out = self.T_world_slam @ se3_inverse(E)
        e0 = self.track.estimates[0]
        e0.T_slam_lidar, e0.T_odom_lidar = E.copy(), E.copy()
        self.track.odom[0] = E.copy()
        self.track.anchors[0] = self._store.anchor_of(E)

    def _reject(self, what: str, idx: int, stamp: float, why: str) -> None:
        """Count a rejected estimate; warn on the first of each kind and every 100th."""
        key = f"rejected_{what}"
        self.counters[key] += 1
        n = self.counters[key]
        if n == 1 or n % 100 == 0:
            log.warning("scan %d at %.3f s: %s, kept the guess (%d %s estimates rejected so far)",
                        idx, stamp, why, n, what)

    def _deskew_motion(self) -> np.ndarray:
        """Lidar motion over one period for deskewing: the mean velocity of the last
        ``deskew.motion_window`` map-corrected poses (identity before the second scan).

        Not the scan-to-scan estimate of the scan itself: re-deskewing a reference cloud with its
        own noisy motion feeds the error back with gain about -1 (a period-2 oscillation of 2 cm
        lateral / 0.3 deg yaw per scan was measured on loop_corridor_short).
        """
        v = self._recent_motion(self.sensor.period_s)
        return motion_per_period(self._motion, self._motion_dt, self.sensor.period_s) if v is None else v

    def _recent_motion(self, dt: float) -> np.ndarray | None:
        """Lidar motion over ``dt`` seconds at the mean velocity of the last ``deskew.motion_window`` map-corrected
        poses since ``_motion_since`` (a gap or a bump restarts it); None before two such poses."""
        ref, stamps = self.track.ref_world, self.track.stamps
        w = min(self.config.deskew.motion_window, len(ref) - 1 - self._motion_since)
        if w < 1:
            return None
        return motion_per_period(orthonormalize(se3_inverse(ref[-1 - w]) @ ref[-1]), stamps[-1] - stamps[-1 - w], dt)

    def _deskew_idx(self, cloud, idx, motion):
        return self._deskew(cloud.xyz[idx], cloud.time_s[idx], motion)

    def _deskew(self, xyz, time_s, motion):
        if motion is None:
            return np.asarray(xyz, dtype=np.float64)
        return deskew_points(xyz, time_s, motion, self.sensor.period_s, self.config.deskew.reference)

    def _nonground(self, kept: _ScanInput) -> np.ndarray:
        """Every non-ground point of the range image, deskewed, voxelised at the detectors' leaf (float32)."""
        keep = kept.image.valid & ~kept.ground
        xyz = self._deskew(kept.image.xyz[keep], kept.image.time_s[keep], kept.motion)
        return voxel_downsample(xyz, self._points_leaf).astype(np.float32)

    def map_keyframes(self):
        """The map keyframes under their current (loop-corrected) poses, output world frame
        (:class:`legosm.maps.MapKeyframes`)."""
        return self._map_recorder.map_keyframes(self._store, self.T_out)

    def world_pose(self, est: Estimate) -> np.ndarray:
        """``est``'s pose T_world_lidar in the output world frame (``initial_pose`` applied), as estimated at its
        scan (``trajectory()`` has the loop-corrected ones)."""
        return self.T_out @ est.T_slam_lidar

    def _map(self, est: Estimate, kept: _ScanInput, tm: ScanTimes, after_gap: bool = False) -> None:
        c = self.config
        idx, stamp = est.index, est.stamp
        with tm.stage("mapping"):
            guess = self._T_aft @ se3_inverse(self._T_odom_at_map) @ self._T_odom
            corner = voxel_downsample(kept.less_sharp, c.mapping.corner_leaf_m)
            surf = voxel_downsample(np.concatenate([voxel_downsample(kept.less_flat, c.mapping.surf_leaf_m),
                                                    voxel_downsample(kept.outliers, c.mapping.surf_leaf_m)]),
                                    c.mapping.surf_leaf_m)
            T = guess
            if self.keyframes:
                cm, sm, changed = self._local_map.build(self.keyframes, guess[:3, 3])
                if changed:
                    self._matcher.set_map(cm, sm)
                thin = self._thinned(surf)
                res = self._matcher.refine(corner, thin, guess, pose_distance(self._T_odom_at_map, self._T_odom))
                T = res.T_world_lidar
                est.degenerate_mapping = res.degenerate
                if res.rejected:
                    self._reject("mapping", idx, stamp, "scan-to-map correction beyond the gate")
                if (after_gap or res.rejected) and c.ingest.relocalise and self._matcher.map_ready:
                    found, search_won = self._matcher.relocalise(corner, thin, guess, c.ingest)
                    if found is not None:
                        T = found
                        est.relocalised = True
                        self.counters["relocalised"] += 1
                        self.counters["relocalise_search_won"] += int(search_won)
                        log.info("scan %d at %.3f s: re-localised against the map", idx, stamp)
                    else:
                        self.counters["relocalise_failed"] += 1
            self._T_aft, self._T_odom_at_map, self._last_map_stamp = orthonormalize(T), self._T_odom.copy(), stamp
            T = self._T_aft
            est.mapped = True

        with tm.stage("backend"):
            last = self._store.last.T_world_lidar if self.keyframes else None
            if keyframe_due(last, T, c.mapping):
                k = len(self.keyframes)
                self._graph.add_keyframe(k, T)
                self._graph.update()
                T = self._graph.pose(k)
                points = self._nonground(kept) if self._points_leaf else None
                self._add_keyframe(Keyframe(id=k, scan_index=est.source_index, stamp=stamp, T_world_lidar=T,
                                            corner=corner.astype(np.float32), surf=surf.astype(np.float32),
                                            points=points))
                self._T_aft = T
                est.keyframe = k

        if est.keyframe is not None and self._detectors and stamp - self._last_loop_stamp >= c.loop.interval_s:
            with tm.stage("loop"):
                self._detect_loops(est)

    def _add_keyframe(self, kf: Keyframe) -> None:
        """Store ``kf``; free the detector clouds of keyframes far behind (bounded memory on long surveys, see
        :data:`POINTS_RELEASE_WINDOWS`)."""
        self._store.add(kf)
        if self._points_release_m is not None:
            self._store.release_points(self._points_release_m)

    def _detect_loops(self, est: Estimate) -> None:
        """Run every detector on the keyframes (independent sources: each may add its closure); correct the
        poses when one is accepted."""
        self._last_loop_stamp = est.stamp
        for det in self._detectors:
            t_det = time.perf_counter()
            loop = det.detect(self.keyframes)
            self.counters[f"{det.method}_ms"] = (self.counters.get(f"{det.method}_ms", 0.0)
                                                 + 1e3 * (time.perf_counter() - t_det))
            if loop is not None:
                self._graph.add_loop(loop.query, loop.match, loop.T_query_match, loop.fitness_m2,
                                     robust=getattr(det, "robust", None))
                self.loops.append((est.index, loop))
                est.loop = est.loop or loop
        if est.loop is not None:
            self._graph.update()
            self._correct_poses()

    def _correct_poses(self) -> None:
        """After a loop: every keyframe takes its new estimate; the local map is rebuilt."""
        poses = self._graph.poses()
        self._store.set_poses(poses)
        self._local_map.clear()
        self._matcher.set_map(np.zeros((0, 3)), np.zeros((0, 3)))
        self._T_aft = poses[-1]
        self._T_odom_at_map = self._T_odom.copy()

    def _skip(self, est: Estimate, dt: float, tm: ScanTimes) -> Estimate:
        """A scan without usable points: its pose is extrapolated with the last motion."""
        log.warning("scan %d at %.3f s: no usable points; pose extrapolated", est.index, est.stamp)
        self.counters["skipped_scans"] += 1
        step = motion_per_period(self._motion, self._motion_dt, dt) if self._ref_stamp is not None else np.eye(4)
        self._T_odom = self._T_odom_ref @ step
        T_ref = self._T_aft @ se3_inverse(self._T_odom_at_map) @ self._T_odom
        self.track.ref_world.append(T_ref)
        est.T_slam_lidar = T_ref @ self._T_ref_stamp
        est.T_odom_lidar = self._T_odom @ self._T_ref_stamp
        self._gap_scans.append(est.index)
        return self._finish(est, tm)

    def _finish(self, est: Estimate, tm: ScanTimes) -> Estimate:
        est.timing_ms = self._timer.record(tm)
        self.counters["degenerate_odometry"] += int(est.degenerate_odometry)
        self.counters["degenerate_mapping"] += int(est.degenerate_mapping)
        self.counters["mapped"] += int(est.mapped)
        track = self.track
        track.anchors.append(self._store.anchor_of(est.T_slam_lidar))
        track.stamps.append(est.stamp)
        track.odom.append(est.T_odom_lidar)
        track.estimates.append(est)
        return est

    # ------------------------------------------------------------------ results

    def trajectory(self) -> Trajectory:
        """Final T_world_lidar of every processed scan, after all loop corrections."""
        return Trajectory(np.array(self.track.stamps), self.T_out @ self._store.resolve(self.track.anchors))

    def keyframe_time(self, k: int) -> float:
        """Time (s) at which keyframe ``k``'s pose holds: its stamp plus the deskew reference offset."""
        kf = self.keyframes[k]
        ref = self.config.deskew.reference if self.config.deskew.enabled else 0.0
        return kf.stamp + ref * self.sensor.period_s

    def odometry(self) -> Trajectory:
        """Front-end odometry T_odom_lidar of every processed scan."""
        return Trajectory(np.array(self.track.stamps), self.T_out @ np.array(self.track.odom).reshape(-1, 4, 4))

    def timing(self) -> dict:
        """Per stage median and p95 ms over the processed scans, and scans per second."""
        return self._timer.summary()
