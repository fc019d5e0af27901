"""Strict, frozen configuration of every LeGO-LOAM-SM stage (defaults of ALGORITHM.md).

Every model forbids unknown keys at every level and never changes values on its own;
cross-field problems raise :class:`~legosm.errors.ConfigError`. Units are in the names
(``_m`` metres, ``_deg`` degrees, ``_s`` seconds, ``_m2`` square metres).

``LegoSMConfig.from_yaml(path)`` reads a YAML file of overrides (any subset of the tree);
``LegoSMConfig().model_dump()`` is the fully resolved tree written to ``config.yaml``.
"""
from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from legosm.errors import ConfigError
from legosm.strict_yaml import StrictModel, merge_into, read_yaml_file, validate_model

__all__ = [
    "IngestConfig", "ProjectionConfig", "GroundConfig", "SegmentationConfig", "FeatureConfig", "DeskewConfig",
    "OdometryConfig", "MappingConfig", "BackendConfig", "EuclideanLoopConfig", "LoopConfig",
    "GroundPlaneConfig", "OutlierConfig", "OctoMapConfig", "GridConfig", "MapsConfig",
    "LegoSMConfig", "load_config", "read_overrides",
]


_Strict = StrictModel


class IngestConfig(_Strict):
    """Scan ingest and fault handling (:mod:`legosm.ingest`, :mod:`legosm.frontend.spurious`,
    re-localisation in :mod:`legosm.pipeline`)."""

    reorder_window: int = Field(default=5, ge=0)
    """A scan that arrives after at most this many scans with later stamps is put back in order; later, dropped."""
    clock_reset_s: float = Field(default=1.0, gt=0)
    """A stamp this far before the latest (and beyond the reorder window) is a clock reset: rebased."""
    max_gap_s: float = Field(default=0.35, gt=0)
    """After this long without a usable scan (lost or empty scans, a clock jump) the pose is re-localised
    against the map instead of extrapolated."""
    relocalise: bool = True
    """Re-localise against the local map after a gap, and when mapping rejects a correction. (Not on an odometry
    rejection: mapping corrects those as before; re-localising them moved loop_corridor_short_vehicle's length error
    0.44 -> 0.61 %.)"""
    bump_correction_m: float = Field(default=0.15, gt=0)
    """A mapped step further than this plus half the expected step off the recent velocity (a bump, a slip the
    odometry missed) resets the velocity estimates (the constant-velocity guess and the deskew motion), which would
    otherwise carry the jump on. The half-step term keeps a 14 m/s vehicle's braking from counting (with 0.15 m
    alone: loop_corridor_short_vehicle's length error 0.44 -> 0.70 %)."""
    relocalise_search_m: float = Field(default=1.5, gt=0)
    """Half-width of the square of start positions tried around the extrapolated pose (0.5 m apart)."""
    relocalise_yaw_deg: float = Field(default=10.0, ge=0)
    """Start headings tried: the extrapolated one and +-this."""
    relocalise_min_inliers: float = Field(default=0.6, gt=0, le=1)
    """A re-localised pose is taken when at least this share of the scan's surf points lie within 0.2 m of the
    map and more than at the extrapolated pose."""
    min_sector_gap_columns: int = Field(default=8, ge=1)
    """A run of at least this many empty columns between returning ones is a missing sector (lost packets)."""
    despeckle: bool = True
    """Drop isolated near returns (dust, spray) before projection (:mod:`legosm.frontend.spurious`)."""
    despike: bool = False
    """Drop returns behind the surface around them, on both sides along the ring (multipath off wet walls), and
    single returns just in front of both ring neighbours (dust before a wall) (:func:`legosm.frontend.spurious.
    despike`). Off by default: it also drops wall returns seen through the gaps between people, whose rays then
    no longer clear them (narrow_corridor_crowd_short seed 0: DA 0.953 -> 0.938, ghost cells 131 -> 171; the one
    walker of narrow_corridor_short: 61 -> 74 ghost cells). Turn it on for wet, dusty roadways without crowds
    (``--set ingest.despike=true``): the fault table of issue 23 was measured with it on."""
    despike_jump_m: float = Field(default=0.3, gt=0)
    despike_front_m: float | None = Field(default=0.04, gt=0)
    """Also drop single returns more than this (+ 2 % of the range) in front of both ring neighbours: dust a
    nearby wall's returns support (so :func:`despeckle` keeps it). Loop corridor in dust and wet walls: 23 % of
    the spurious returns the other two checks leave; seed 4's ATE 0.365 -> 0.079 m, seed 1's 0.141 -> 0.041 m;
    real returns removed in a clean narrow corridor: 1 of 382 k. None: off."""
    despike_span: int = Field(default=3, ge=1)
    """Columns looked at on each side. Measured (loop corridor, wet walls 10 % x 30 %, seed 0): span 2 removes
    72 % of the phantom returns, 3: 80 %, 4: 82 %; real returns removed in a clean narrow corridor 68 / 109 / 136
    of 382 k."""
    despeckle_range_m: float = Field(default=6.0, gt=0)
    despeckle_tolerance_m: float = Field(default=0.1, gt=0)
    """A near return is isolated when none of its 8 range-image neighbours is within this (or 5 % of its
    range) of it. Measured (loop corridor, dust 0.03 / m, seed 0): 0.2 m removes 80 % of the dust returns, 0.1 m
    88 %, 0.05 m 90 %; real returns removed in a clean narrow corridor 338 of 382 k at all three. At 0.2 m the
    dust and wet-wall run of seed 1 let the first (ungated) odometry step slide 0.5 m along the corridor."""


class ProjectionConfig(_Strict):
    """Range-image projection (ALGORITHM §2)."""

    ring_source: Literal["auto", "field", "elevation"] = "auto"
    """Row of a point: the ``ring`` field, the nearest beam elevation, or ``auto`` (the field,
    unless every point has ring 0 on a multi-beam sensor)."""
    min_range_m: float = Field(default=1.0, ge=0)
    max_range_m: float | None = Field(default=None, gt=0)
    """None: the sensor's own maximum range."""
    max_rings: int | None = Field(default=32, ge=1)
    max_columns: int | None = Field(default=2048, ge=16)
    """A denser sensor is processed on every k-th ring (and every m-th column) so that the range image stays within
    these (:func:`legosm.frontend.projection.decimated`; None: all). A 64-beam sensor on 32 rings: 2.7 -> see the
    README's dense-sensor table for scans/s and accuracy."""


class GroundConfig(_Strict):
    """Ground marking between adjacent rings (ALGORITHM §2)."""

    ground_rows: int | None = Field(default=None, ge=1)
    """Pairs (i, i+1) with i < ground_rows are tested (LeGO-LOAM's groundScanInd). None: the
    sensor preset's value (vlp16 7, hdl32e 20, os1-64 15), else the count of beams below 0 deg - 1."""
    mount_angle_deg: float = 0.0
    tolerance_deg: float = Field(default=10.0, gt=0, le=45)
    upper_check: bool = False
    """The upper pixel of a passing pair, when the pair above it is steep, is ground only if its own pair
    rises at most ``upper_max_rise_m`` (else it is a wall's foot: 15 cm up, 1 m on, passes the 10 deg test
    from 7 m away). False (default): LeGO-LOAM's rule, both pixels of every passing pair. Measured (issue 18):
    the wall feet tilt the first steps of a 10 m/s rig by up to 1 deg of roll each, yet the mapped path's tilt
    and ATE did not improve with the check (0.3 deg better or worse per seed), and with it dropping every floor
    pixel under a wall (rise 0) the crawler's ATE grew 0.034 -> 0.040 % (narrow corridor mean of 5 seeds)."""
    upper_max_rise_m: float = Field(default=0.05, gt=0)


class SegmentationConfig(_Strict):
    """Range-image segmentation by the angle criterion (Bogoslavskyi-Stachniss)."""

    theta_deg: float = Field(default=60.0, gt=0, lt=90)
    min_cluster_points: int = Field(default=30, ge=1)
    """A cluster this big is always valid."""
    min_valid_points: int = Field(default=5, ge=1)
    min_valid_rows: int = Field(default=3, ge=1)
    """...or at least ``min_valid_points`` spanning ``min_valid_rows`` rows."""
    ground_stride: int = Field(default=5, ge=1)
    """Keep every n-th ground column (and every n-th outlier column) in the segmented cloud."""


class FeatureConfig(_Strict):
    """Curvature features per ring and sector (ALGORITHM §3)."""

    sectors: int = Field(default=6, ge=1)
    edge_threshold: float = Field(default=0.1, ge=0)
    surf_threshold: float = Field(default=0.1, ge=0)
    sharp_per_sector: int = Field(default=2, ge=0)
    less_sharp_per_sector: int = Field(default=20, ge=0)
    flat_per_sector: int = Field(default=4, ge=0)
    less_flat_leaf_m: float = Field(default=0.2, gt=0)
    occlusion_m: float = Field(default=0.3, gt=0)
    occlusion_max_column_gap: int = Field(default=10, ge=1)
    parallel_ratio: float = Field(default=0.008, gt=0)
    """A point whose range differs from both ring neighbours' by more than this share of its range lies on a
    surface nearly parallel to the beam and is never a feature. LeGO-LOAM: 0.02 (about 80 deg incidence at the
    VLP-16's 0.2 deg columns); 0.008 (about 66 deg). On grazing walls the range curvature alone exceeds the edge
    threshold, and those fake edges move with the sensor, pulling every estimate towards zero motion: in the
    1.8 m narrow corridor (with no degeneracy projection) ATE 1.19 m at 0.02 -> 0.041 m at 0.008."""

    @model_validator(mode="after")
    def _check(self):
        if self.less_sharp_per_sector < self.sharp_per_sector:
            raise ValueError("less_sharp_per_sector must be >= sharp_per_sector (sharp points are also less-sharp)")
        return self


class DeskewConfig(_Strict):
    """Motion compensation from the per-point ``time`` field (constant velocity)."""

    enabled: bool = True
    time_source: Literal["auto", "field", "azimuth"] = "auto"
    """``auto``: the ``time`` field, unless every point has time 0 (then derived from azimuth)."""
    motion_window: int = Field(default=5, ge=1)
    """Scans over which the deskew velocity is averaged (map-corrected poses)."""
    reference: float = Field(default=0.5, ge=0, le=1)
    """Fraction of the sweep whose lidar frame the pipeline registers in: 0 = the stamp (LOAM),
    0.5 = mid-sweep (default; see :mod:`legosm.frontend.deskew` for why). Output poses are
    always at the stamp."""


class OdometryConfig(_Strict):
    """Two-step scan-to-scan odometry (ALGORITHM §3)."""

    nearest_sq_dist_m2: float = Field(default=25.0, gt=0)
    ring_window: int = Field(default=2, ge=1)
    neighbours: int = Field(default=10, ge=3)
    """k of the kd-tree query from which the second/third correspondence points are picked."""
    weight_slope: float = Field(default=1.8, ge=0)
    weight_min: float = Field(default=0.1, ge=0, lt=1)
    weight_after_iteration: int = Field(default=5, ge=0)
    correspondence_every: int = Field(default=5, ge=1)
    max_iterations: int = Field(default=25, ge=1)
    step_scale: float = Field(default=1.0, gt=0, le=1)
    """Fraction of each Gauss-Newton step taken (1: the full step). LeGO-LOAM and LOAM take 0.05 of it
    (featureAssociation.cpp: ``matB = -0.05 * d2``), a damped descent that ends where 5 % of the step is below
    the convergence thresholds."""
    min_correspondences: int = Field(default=10, ge=3)
    converge_rot_deg: float = Field(default=0.1, gt=0)
    converge_trans_m: float = Field(default=0.001, gt=0)
    degeneracy_eigen: float = Field(default=0.0, ge=0)
    """Zhang et al.'s degeneracy projection drops update directions whose eigenvalue is below this (LeGO-LOAM
    10). Off by default: in corridors the along-axis direction is weak but informative (obstacles, doors, end
    walls) and projecting it out lets the distance travelled drift freely. Measured with parallel_ratio 0.008
    (odometry / mapping thresholds): narrow corridor short ATE 0.041 m at 0 / 0, 0.228 m at 1 / 5, 1.19 m at
    10 / 100; the step gates below catch a diverging solve instead."""
    prior_weight: float = Field(default=10.0, ge=0)
    """Weight of a pull towards the constant-velocity guess in each step's normal equations (0: none, as
    LeGO-LOAM). Directions whose information eigenvalue is far above it follow the scans; weaker ones stay
    near the guess instead of wandering: a soft degeneracy projection, on the scale of LeGO-LOAM's eigenvalue
    threshold 10. Measured (narrow corridor seed 0, odometry alone): at 0 one diverged step (-0.7 m) became
    the constant-velocity guess that the step gate then kept for 60 scans (odometry path +115 %)."""
    min_prev_corners: int = Field(default=10, ge=0)
    min_prev_surfs: int = Field(default=100, ge=0)
    skip_steps_separately: bool = True
    """Fewer than ``min_prev_surfs`` ground points in the reference skip step 1 only (its three parameters keep
    the guess), fewer than ``min_prev_corners`` edges drop the edge terms of step 2 only. LeGO-LOAM (False)
    skips the whole scan: the 1.8 m narrow corridor's floor gives < 100 ground points on its first 22 scans,
    so the odometry kept its zero-motion guess while the crawler accelerated (1.0 m lost)."""
    wall_planes: bool = True
    """Step 2 (x, y, yaw) also matches the current non-ground less-flat points point-to-plane against the
    previous scan's (PCA normals of ``wall_knn`` neighbours). LeGO-LOAM (False) uses edges only, which leaves
    the travel along a smooth corridor to a few corners: odometry length error -5.5 .. -10.3 % on the narrow
    corridor (seeds 0-4)."""
    wall_knn: int = Field(default=20, ge=3)
    """Neighbours of a reference point for its plane normal. On a wall parallel to the motion every beam hits
    the same sensor-relative spot each sweep, so any along-track tilt of a normal pulls the step towards zero
    motion; 20 neighbours (about 1 m of wall) make that bias vanish on the narrow corridor where 5 measured
    -1.5 cm per 8 cm step."""
    wall_knn_radius_m: float = Field(default=1.0, gt=0)
    """A reference point is a plane only when its ``wall_knn``-th neighbour is within this."""
    wall_plane_tolerance_m: float = Field(default=0.05, gt=0)
    wall_min_spread_m: float = Field(default=0.05, ge=0)
    """The neighbours' spread (std) along their second principal direction is at least this, or the point is
    no plane: a line of ring points gives a random normal about the line (measured: with only a relative
    test, odometry length -26 % on narrow corridor seed 4)."""
    wall_robust_m: float = Field(default=0.1, gt=0)
    """Scale of the Cauchy weight of the wall terms (applied from the first iteration)."""
    wall_max_distance_m: float = Field(default=1.0, gt=0)
    """A current point matches the nearest planar reference point within this distance."""
    max_step_m: float = Field(default=0.3, gt=0)
    max_step_deg: float = Field(default=5.0, gt=0)
    unpredicted_passes: int = Field(default=8, ge=1)
    """The first registration (no velocity known) is solved up to this many times, each from the last result."""
    start_offsets_m: tuple[tuple[float, float], ...] = ((1.0, 0.0), (2.0, 0.0), (3.0, 0.0), (-1.0, 0.0),
                                                       (0.0, 1.0), (0.0, -1.0))
    """The first registration is also solved from the guess moved by each of these (x, y) offsets, metres in
    the sensor frame (a sweep at up to 30 m/s on a 10 Hz sensor, reversing, sideways), and the result with the
    most inliers (``start_inlier_m``) is kept. () solves from the guess only: a zero guess found 0.04 m for a
    1.0 m step along the loop corridor at 10 m/s (seed 3)."""
    start_inlier_m: float = Field(default=0.05, gt=0)
    max_step_fraction: float = Field(default=0.5, ge=0)
    """Step gate: a result further than ``max_step_m + max_step_fraction * |guess|`` (and the same in degrees)
    from the constant-velocity guess is rejected and the guess kept (counted in ``rejected_odometry``, logged).
    The gate grows with the predicted motion, so it means the same for a 0.3 m/s crawler and a 30 m/s car
    (a fixed 0.3 m rejected every step of a KITTI drive that started at 14 m/s); the first registration, with
    no velocity known yet, is not gated. Not in LeGO-LOAM: its solve can diverge in featureless corridors."""


class MappingConfig(_Strict):
    """Scan-to-map refinement, local map and keyframes (ALGORITHM §4)."""

    interval_s: float = Field(default=0.0, ge=0)
    """Map a scan only when at least this long after the last mapped one (0: every scan).
    LeGO-LOAM uses 0.3 s; measured on loop_corridor_short, 0.3 s lets the scan-to-scan
    odometry carry the robot through the turns and ATE grows from 0.16 m to 0.97 m."""
    keyframe_distance_m: float = Field(default=0.3, gt=0)
    keyframe_angle_deg: float | None = Field(default=None, gt=0)
    """Also start a keyframe after this much rotation (None: distance only, as LeGO-LOAM)."""
    local_map: Literal["voxel", "radius", "recent", "lego"] = "voxel"
    """Which map the scan is matched against. 'voxel' (default): world-frame voxel maps (corner / surf leaf)
    of every keyframe's features where each voxel keeps the first keyframe's points, cropped to
    ``local_map_radius_m`` (:class:`legosm.mapping.VoxelLocalMap`); a place is then fixed by its first view.
    'radius' = the keyframes within ``local_map_radius_m``, newest per ``keypose_leaf_m`` voxel, as before
    issue 17: with keyframes every 0.3 m in 1 m cells the cell under the robot kept switching to the newest,
    drifting keyframe (narrow corridor ATE 0.04-2.75 m over seeds 0-4). 'recent' = the last
    ``local_map_keyframes``; 'lego' = LeGO-LOAM's rule, 'recent' when loop closure is on and 'radius'
    otherwise (two-lap loop corridor, euclidean: 0.6 m lost on a 23 m straight, 8 of 140 loops false)."""
    voxel_keyframes: int = Field(default=3, ge=1)
    """'voxel': a voxel holds the mean of the first N keyframes that reached it (1: the first keyframe only, as
    issue 17 first built it). One sweep's voxel centroid carries its range noise (sigma 1 cm); the first 3
    keyframes span 0.6 m of travel, too little to drift. With knn 8, seeds 0-4: simple_loop_short path length
    +0.49..+0.57 % (1) -> +0.40..+0.44 % (3), loop_corridor_short +0.24..+0.43 % -> +0.25..+0.29 %."""
    local_map_recrop_m: float = Field(default=2.0, gt=0)
    """'voxel': crop the map again around the robot after this much travel (also after every new keyframe)."""
    local_map_radius_m: float = Field(default=50.0, gt=0)
    local_map_keyframes: int = Field(default=50, ge=1)
    """With loop closure on, the local map is the last N keyframes; off, those within the radius."""
    keypose_leaf_m: float = Field(default=1.0, gt=0)
    corner_leaf_m: float = Field(default=0.2, gt=0)
    surf_leaf_m: float = Field(default=0.2, gt=0)
    """LeGO-LOAM: 0.4 m. In a 2 m corridor 0.4 m voxel centroids at floor-wall junctions tilt the
    fitted floor planes (10 % of floor matches off by > 15 deg), a 2 cm z / 0.2 deg bias per scan."""
    max_scan_surfs: int | None = Field(default=3000, ge=100)
    """Scan-to-map matches at most about this many surf points per scan (a coarser leaf when more; None: all)."""
    knn: int = Field(default=8, ge=3)
    """Map neighbours per edge line / plane fit. LeGO-LOAM: 5. Five noisy voxel centroids give a plane whose
    offset jitters: the z of the mapped pose jittered 6 mm per scan (simple_loop_short seed 2) and added
    +0.85 % to the path length; 8 neighbours: 3.5 mm, +0.55 %, and loop_corridor_short seed 4 (ATE 0.27 m with 5:
    a plane fit across the wall corner in a turn) 0.011 m. Costs about 10 % of the scan rate."""
    max_sq_dist_m2: float = Field(default=1.0, gt=0)
    line_ratio: float = Field(default=3.0, gt=1)
    plane_tolerance_m: float = Field(default=0.05, gt=0)
    """LeGO-LOAM: 0.2 m, which accepts neighbour sets spanning a floor and a wall."""
    weight_slope: float = Field(default=0.9, ge=0)
    weight_min: float = Field(default=0.1, ge=0, lt=1)
    min_correspondences: int = Field(default=50, ge=6)
    min_map_corners: int = Field(default=10, ge=0)
    min_map_surfs: int = Field(default=100, ge=0)
    max_iterations: int = Field(default=10, ge=1)
    converge_rot_deg: float = Field(default=0.05, gt=0)
    converge_trans_m: float = Field(default=0.0005, gt=0)
    degeneracy_eigen: float = Field(default=0.0, ge=0)
    """LeGO-LOAM 100; off by default (see OdometryConfig.degeneracy_eigen for the measurements)."""
    max_correction_m: float = Field(default=1.0, gt=0)
    max_correction_deg: float = Field(default=10.0, gt=0)
    max_correction_fraction: float = Field(default=0.5, ge=0)
    """A refinement that moves the guess further than ``max_correction_m + max_correction_fraction * |motion|``
    (``|motion|`` = the odometry's travel since the last mapped scan; the same in degrees) is rejected, the guess
    kept and counted in ``rejected_mapping``."""


class BackendConfig(_Strict):
    """iSAM2 pose graph (GTSAM); variances in GTSAM's Pose3 order (rot x y z, trans x y z)."""

    prior_variances: tuple[float, float, float, float, float, float] = (1e-6, 1e-6, 1e-6, 1e-8, 1e-8, 1e-6)
    odometry_variances: tuple[float, float, float, float, float, float] = (1e-6, 1e-6, 1e-6, 1e-8, 1e-8, 1e-6)
    relinearize_threshold: float = Field(default=0.01, gt=0)
    relinearize_skip: int = Field(default=1, ge=1)
    factorization: Literal["QR", "CHOLESKY"] = "QR"
    """GTSAM's default Cholesky fails (IndeterminantLinearSystem) on long chains with these
    stiff odometry variances; QR solves them at the same cost."""
    loop_extra_updates: int = Field(default=5, ge=0)
    loop_robust: Literal["none", "cauchy"] = "none"
    """LeGO-LOAM's loop factor is Gaussian with variance = ICP fitness. With the stiff odometry
    noise a Cauchy(1) kernel treats any correction above ~2 sqrt(fitness) as an outlier."""
    cauchy_k: float = Field(default=1.0, gt=0)

    @model_validator(mode="after")
    def _check(self):
        for name in ("prior_variances", "odometry_variances"):
            if any(v <= 0 for v in getattr(self, name)):
                raise ValueError(f"{name} must all be > 0")
        return self


class EuclideanLoopConfig(_Strict):
    """LeGO-LOAM's own loop closure: radius search over keyframes + ICP (ALGORITHM §4). Its ICP settings are
    the check every candidate passes, SegMatch's too (:func:`legosm.loops.icp.icp_verify`)."""

    search_radius_m: float = Field(default=7.0, gt=0)
    min_time_gap_s: float = Field(default=30.0, ge=0)
    submap_keyframes: int = Field(default=25, ge=0)
    """The candidate's submap spans keyframes cand - N .. cand + N."""
    leaf_m: float = Field(default=0.4, gt=0)
    icp_max_correspondence_m: float = Field(default=100.0, gt=0)
    icp_max_iterations: int = Field(default=100, ge=1)
    max_fitness_m2: float = Field(default=0.3, gt=0)
    """PCL fitness: mean squared nearest-neighbour distance of the aligned source, m^2."""
    refine_correspondence_m: tuple[float, ...] = (1.0, 0.3)
    """Point-to-plane ICP stages after LeGO-LOAM's point-to-point ICP (max correspondence distance each, m);
    () = LeGO-LOAM exactly. With 100 m correspondences point-to-point ICP stops early in a corridor: on the
    two-lap loop corridor it left a 4 deg yaw drift at 2.2 deg."""
    max_correction_m: float = Field(default=2.0, ge=0)
    max_correction_per_m: float = Field(default=0.1, ge=0)
    max_correction_deg: float = Field(default=10.0, ge=0)
    max_correction_deg_per_m: float = Field(default=0.1, ge=0)
    """Drift budget: a loop is rejected when it would move the query keyframe by more than
    ``max_correction_m + max_correction_per_m * travel`` (m) or ``max_correction_deg + max_correction_deg_per_m
    * travel`` (deg), travel = metres along the keyframes since the match. The loop corridor's 2-fold symmetry
    let SegMatch + ICP accept two 180-deg flips 40 m away (fitness 0.03-0.04 m^2, as good as true loops)."""
    min_observability: float = Field(default=0.045, ge=0)
    """Reject a loop whose refined ICP leaves a translation direction weakly constrained: the smallest eigenvalue
    of the point-to-plane translation information per correspondence (0..1/3) below this. Measured: the 7 false
    loops (3.5-7.2 m off along the corridor) of loop_corridor_lap_degraded had 0.015-0.041; the true loops of the
    same lap with a clean LiDAR 0.050-0.10 (0 = LeGO-LOAM, no such check)."""
    max_seed_change_m: float = Field(default=1.0, ge=0)
    max_seed_change_deg: float = Field(default=5.0, ge=0)
    """A seeded (SegMatch) ICP that ends farther than this from its seed found another alignment: rejected."""


class SegMatchConfig(_Strict):
    """SegMatch place recognition (ALGORITHM §5, §8): segments of the recent non-ground local map, matched
    against the segments of places seen long ago, verified geometrically and then by the same ICP check
    as the Euclidean detector (seeded with the SegMatch transform)."""

    points_leaf_m: float = Field(default=0.1, gt=0)
    """Voxel of the non-ground keyframe clouds and of the local map (SegMatch HEAD: 0.10 m)."""
    window_m: float = Field(default=30.0, gt=0)
    """The local map is made of the keyframes of the last ``window_m`` metres of travel. SegMatch's map is a
    50 m cylinder of recent points; a travel window keeps a revisit out of the source map even where the
    whole world fits in the cylinder (the loop corridor ring is 40 x 25 m)."""
    window_spacing_m: float = Field(default=0.9, ge=0)
    """Keyframes of the window are taken at least this far apart (0: all of them)."""
    radius_m: float = Field(default=50.0, gt=0)
    """Horizontal crop of the local map around the newest keyframe (the SegMatch cylinder)."""
    boundary_margin_m: float = Field(default=1.0, ge=0)
    """Segments with a point beyond ``radius_m - boundary_margin_m`` are dropped (cut by the cylinder)."""
    segmentation_interval_m: float = Field(default=2.0, ge=0)
    """Segment the local map again after this much travel (0: at every detection attempt)."""
    segmenter: Literal["euclidean", "smoothness"] = "smoothness"
    """'smoothness' (default): the walls, roofs and fittings of a corridor all touch, so Euclidean clustering
    leaves a median of 4 valid segments per local map on the loop corridor; the smoothness segmenter splits
    them at creases into 23 (measured on the two-lap run)."""
    tolerance_m: float = Field(default=0.2, gt=0)
    min_points: int = Field(default=100, ge=3)
    max_points: int = Field(default=15000, ge=3)
    max_normal_angle_deg: float = Field(default=10.0, gt=0, le=90)
    max_curvature: float = Field(default=0.1, gt=0)
    duplicate_distance_m: float = Field(default=1.0, ge=0)
    """A new segment whose centroid lies within this of a segment seen in the last ``min_time_between_s``
    replaces it (the more complete view is kept). HEAD uses 2.5 m; that merges neighbouring steel arches
    1.2 m apart."""
    min_time_between_s: float = Field(default=60.0, ge=0)
    """Target segments were last seen at least this long ago (SegMatch: 60 s)."""
    min_target_segments: int = Field(default=20, ge=1)
    knn: int = Field(default=25, ge=1)
    """Candidates per source segment, nearest in standardised feature space."""
    model: str | None = "default"
    """Random-forest matcher: 'default' = the model shipped in the package, a path to an .npz from
    ``legosm-bench train-segmatch``, or null for the descriptor-distance fallback."""
    min_match_probability: float = Field(default=0.5, ge=0, le=1)
    """Random-forest acceptance (SegMatch 2017: 0.65). The shipped forest keeps 80 % of the true pairs of the
    held-out loop corridor at 0.5 (precision 0.06 among retrieval candidates) and 27 % at 0.65."""
    max_feature_distance: float = Field(default=1.5, gt=0)
    """Fallback without a model: accept a candidate when its standardised feature distance is below this."""
    consistency_m: float = Field(default=0.4, gt=0)
    """Two matches are consistent when their source and target centroid distances differ by at most this."""
    min_cluster_size: int = Field(default=6, ge=3)
    """Smallest consistent set (maximum clique) that makes a loop candidate (HEAD: 6)."""
    max_alignment_rmse_m: float = Field(default=0.5, gt=0)
    """Centroid residual of the consistent set after the 4-DoF fit above which the candidate is dropped."""
    max_candidates: int = Field(default=400, ge=10)
    """At most this many candidate matches (the most probable) enter the consistency graph."""
    robust: bool = True
    """SegMatch loop factors use Cauchy(backend.cauchy_k) on top of variance = ICP fitness (ALGORITHM §8)."""

    @model_validator(mode="after")
    def _check(self):
        if self.max_points < self.min_points:
            raise ValueError("max_points must be >= min_points")
        if self.boundary_margin_m >= self.radius_m:
            raise ValueError("boundary_margin_m must be < radius_m")
        return self


class LoopConfig(_Strict):
    """Loop closure: which candidate sources run, and how often.

    ``method``: 'none'; 'euclidean' (LeGO-LOAM's radius search + ICP); 'segmatch' (SegMatch candidates +
    the same ICP check); 'both' (LeGO-LOAM-SM: both sources, run independently).
    """

    method: Literal["none", "euclidean", "segmatch", "both"] = "both"
    interval_s: float = Field(default=1.0, ge=0)
    """Attempt a loop closure at most this often (scan time; LeGO-LOAM runs at 1 Hz)."""
    euclidean: EuclideanLoopConfig = EuclideanLoopConfig()
    segmatch: SegMatchConfig = SegMatchConfig()


class GroundPlaneConfig(_Strict):
    """Ground-plane fitting (GPF, Zermas et al. 2017) on the global map, piecewise along the route (seed paper §5)."""

    distance_m: float = Field(default=0.12, gt=0)
    """Th_dist: a point within this distance of its segment's plane is ground (the paper's 0.12 m)."""
    seed_height_m: float = Field(default=0.4, gt=0)
    """Th_seeds: seeds are the points less than this above the mean of the lowest points (LPR)."""
    lpr_points: int = Field(default=20, ge=1)
    """N_LPR: how many of the lowest points make the LPR."""
    iterations: int = Field(default=3, ge=1)
    max_tilt_deg: float = Field(default=30.0, gt=0, le=90)
    """A fitted plane tilted more than this is not a floor (the piece borrows its neighbour's)."""
    fit_radius_m: float | None = Field(default=6.0, gt=0)
    """A piece's plane is fitted to its points within this distance (xy) of the route; None: all its points."""
    step_m: float | None = Field(default=0.06, gt=0)
    """Drivable floor (:mod:`legosm.maps.drivable_floor`): GPF ground is floor only where it joins the fitted floor
    in steps of at most this (a speed bump's flank: 0.04 m per 5 cm cell); the tops of wheel stops, kerbs and
    walkways (0.12-0.15 m, inside GPF's 0.12 m) become obstacles. None: GPF's ground as it is (the paper's)."""
    segment_m: float = Field(default=2.0, gt=0)
    """Route length covered by one plane: points belong to the nearest map keyframe; keyframes are grouped in
    pieces of this much travel, so a sloped or stepped roadway gets one plane per piece."""


class OutlierConfig(_Strict):
    """Statistical outlier removal (SOR) of the non-ground map, the seed paper §5.1's (k 15, eps 0.2) made range-aware
    (:mod:`legosm.maps.outliers`)."""

    enabled: bool = True
    neighbours: int = Field(default=15, ge=1)
    std_ratio: float = Field(default=2.0, gt=0)
    """A point goes when its statistic exceeds the global mean + std_ratio * std. The paper's 0.2 is for the plain
    statistic; on the range-normalised one, 2.0 keeps 97 % of a garage's structure (0.2 keeps 74 %)."""
    range_normalised: bool = True
    """Judge each point's neighbour distance against the spacing expected at its range from the nearest map
    keyframe (True), or against one global density as open3d's SOR does (False, the paper's)."""


class OctoMapConfig(_Strict):
    """The 3-D OctoMap (pyoctomap): map keyframes inserted as rays from their sensor origins."""

    resolution_m: float = Field(default=0.05, gt=0)
    clearing: bool = True
    """Free-space clearing: rays mark the voxels they cross free (floor rays too, their floor voxel included),
    so a pedestrian is erased by later rays through where they stood. False: endpoints only."""
    prob_hit: float = Field(default=0.6, gt=0.5, lt=1)
    """OctoMap's default is 0.7 (log-odds +0.85 against a miss's -0.41: a voxel hit once needs 2.1 crossing rays
    to be free again). 0.6 (+0.41) makes a hit weigh one miss. Narrow corridor crowd (10 people, seed 0, rays
    stopped before grazing endpoints): 0.55 leaves no ghost cell but erodes obstacle edges (static-obstacle recall
    0.94); 0.6: 4 ghost cells, recall 0.98, SA/DA 0.991/0.991; 0.7: 44 ghost cells, DA 0.94."""
    prob_miss: float = Field(default=0.4, gt=0, lt=0.5)
    grazing_margin_m: float = Field(default=0.03, ge=0)
    """A ray stops clearing this / sin(incidence) before its endpoint, so grazing rays do not wear away the surface
    they end on (:mod:`legosm.maps.octomap`); 0: OctoMap's insertion exactly."""
    grazing_max_m: float = Field(default=3.0, gt=0)
    """The longest such stop (m)."""
    min_crossing_m: float = Field(default=0.0125, ge=0)
    """A voxel a ray runs through for less than this (a corner clipped) gets no miss; 0: OctoMap's walk."""
    see_through: bool = False
    """Drop map points seen *through* the map's own surfaces: a return whose ray crossed, between
    ``see_through_depth_m`` and ``see_through_margin_m`` (or its grazing stop) before its endpoint, a voxel that
    holds the endpoints of at least ``see_through_views`` keyframes is a multipath phantom (a wet wall mirroring
    the beam) or a return through a surface (:func:`legosm.maps.octomap.see_through_points`); it is dropped before
    the OctoMap, so its ray does not clear the wall it passed through. Off by default: measured (issue 23, loop
    corridor 36 s, seed 0, wet walls 10 % x 30 %) it finds 84 % of the phantoms behind the walls, yet grid
    precision only rises 0.355 -> 0.381 (the rest of a wet patch's phantoms still fill its cells), while on clean
    and dusty runs it costs a little (narrow corridor IoU 0.774 -> 0.768, dusty precision 0.970 -> 0.962: dust
    seen in the same voxel from 3 keyframes becomes a "surface")."""
    see_through_depth_m: float = Field(default=3.0, gt=0)
    see_through_margin_m: float = Field(default=0.15, ge=0)
    see_through_views: int = Field(default=3, ge=1)
    clamping_min: float = Field(default=0.1192, gt=0, lt=0.5)
    clamping_max: float = Field(default=0.971, gt=0.5, lt=1)
    """OctoMap's clamping thresholds (its defaults): how much free / occupied evidence a voxel remembers."""


class GridConfig(_Strict):
    """The 2-D occupancy grid projected from the OctoMap (ROS map_server format, truth-grid origin convention)."""

    resolution_m: float = Field(default=0.05, gt=0)
    """Must equal the OctoMap resolution (voxel columns become cells one to one)."""
    band_m: tuple[float, float] = (0.1, 1.0)
    """Height band above the local fitted floor whose voxels make a cell occupied or free: 0.1 m clears the
    floor's noise, 1.0 m is the crawler with its LiDAR (0.78 m) plus a 0.22 m margin."""


class MapsConfig(_Strict):
    """Map products (ARCHITECTURE §5): map.pcd, octomap.bt, grid.yaml/pgm, from map keyframes under final poses."""

    enabled: bool = True
    keyframe_spacing_m: float = Field(default=1.0, ge=0)
    """A mapped scan becomes a map keyframe (keeps its whole deskewed cloud) this far from the previous one..."""
    keyframe_interval_s: float = Field(default=2.0, gt=0)
    """... or this long after it, so people walking past a stopped robot are seen again and cleared."""
    keyframe_max_tilt_rate_dps: float | None = Field(default=5.0, gt=0)
    """No map keyframe while roll/pitch change faster than this (deg/s; a bump under a crawler: up to 58), where
    the constant-velocity deskew bends the sweep; None: no such check (:mod:`legosm.map_recorder`)."""
    keyframe_leaf_m: float = Field(default=0.05, gt=0)
    """Voxel (centroid) size of a map keyframe's cloud, lidar frame."""
    max_range_m: float = Field(default=25.0, gt=0)
    """Map keyframe clouds drop points farther than this from the sensor (ray cost grows with range)."""
    pcd_leaf_m: float = Field(default=0.05, gt=0)
    """map.pcd voxel size (one centroid per voxel, world frame)."""
    ground: GroundPlaneConfig = GroundPlaneConfig()
    outliers: OutlierConfig = OutlierConfig()
    octomap: OctoMapConfig = OctoMapConfig()
    grid: GridConfig = GridConfig()

    @model_validator(mode="after")
    def _check(self):
        lo, hi = self.grid.band_m
        if not 0 <= lo < hi:
            raise ValueError(f"maps.grid.band_m must satisfy 0 <= low < high, got {self.grid.band_m}")
        if abs(self.grid.resolution_m - self.octomap.resolution_m) > 1e-9:
            raise ValueError("maps.grid.resolution_m must equal maps.octomap.resolution_m")
        return self


class LegoSMConfig(_Strict):
    """The whole pipeline. ``LegoSMConfig.from_yaml(p)`` / ``.with_overrides(dict)``."""

    ingest: IngestConfig = IngestConfig()
    projection: ProjectionConfig = ProjectionConfig()
    ground: GroundConfig = GroundConfig()
    segmentation: SegmentationConfig = SegmentationConfig()
    features: FeatureConfig = FeatureConfig()
    deskew: DeskewConfig = DeskewConfig()
    odometry: OdometryConfig = OdometryConfig()
    mapping: MappingConfig = MappingConfig()
    backend: BackendConfig = BackendConfig()
    loop: LoopConfig = LoopConfig()
    maps: MapsConfig = MapsConfig()

    def with_overrides(self, overrides: dict | None, source: str = "config") -> "LegoSMConfig":
        """A new config with ``overrides`` (a nested dict, any subset) merged in."""
        if not overrides:
            return self
        if not isinstance(overrides, dict):
            raise ConfigError(f"{source}: expected a mapping of config sections, got {type(overrides).__name__}")
        return _overridden(self, overrides, source)

    @classmethod
    def from_yaml(cls, path) -> "LegoSMConfig":
        return load_config(path)


def _overridden(base: LegoSMConfig, overrides: dict, source: str, root=None) -> LegoSMConfig:
    """``base`` with ``overrides`` merged in and validated; ``root`` (the YAML node tree) puts line numbers in
    the error."""
    merged = base.model_dump()
    merge_into(merged, overrides)
    return validate_model(LegoSMConfig, merged, source, ConfigError, root=root)


def read_overrides(path) -> dict:
    """The mapping of config overrides in the YAML file at ``path`` ({} when empty); one-line ConfigError."""
    return read_yaml_file(path, ConfigError, what="config file")[1]


def load_config(path, base: LegoSMConfig | None = None) -> LegoSMConfig:
    """``base`` (default: the defaults) overridden by the YAML file at ``path``; one-line ConfigError
    ``<file>:<line>: <key>: <problem>`` on any problem."""
    base = base if base is not None else LegoSMConfig()
    root, data = read_yaml_file(path, ConfigError, what="config file")
    return _overridden(base, data, str(path), root) if data else base
