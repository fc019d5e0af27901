"""The metric registry: every number a SLAM evaluation or a bench run (``metrics.json``) reports, with its unit,
which direction is better, and what it means. The one source for scenarios (which keys ``expect`` may bound),
the bench report (sections and rows), regressions (worst over seeds, noise margins, what is a timing), the
CLI summary table and the docs.

``better``: ``lower`` (an error, a count of mistakes), ``higher`` (a rate of success, a recall), ``zero``
(a signed error: its magnitude is what counts) or ``none`` (a description of the run, never judged).
Frames and units: world frame (REP-103), metres, degrees, seconds, bytes; ``_pct`` is percent.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable

__all__ = ["Metric", "METRICS", "REPORT_SECTIONS", "metric", "expect_keys", "summary_keys", "timing_keys",
           "higher_is_better", "section_keys", "badness", "worst"]

#: Report sections, in order (title of each ``report.md`` table), by metric group.
REPORT_SECTIONS = {
    "trajectory": "Trajectory (Tables 1-2)",
    "return": "Return to start (Table 3)",
    "loops": "Loop closure",
    "map": "Map (SE(3)-aligned / as built)",
    "dynamic": "Dynamic-object filtering (per map point, KTH DynamicMap metrics)",
    "nav": "Navigation on the built grid (A* + pure pursuit, collisions on truth)",
    "faults": "Sensor faults: what was injected, what the SLAM detected and did",
    "storage": "Storage (Table 5) and speed",
}


@dataclass(frozen=True)
class Metric:
    """One metric of ``metrics.json``."""

    name: str
    unit: str
    better: str  # 'lower' | 'higher' | 'zero' | 'none'
    doc: str
    group: str  # a REPORT_SECTIONS key; 'map_as_built' / 'dimensions' / 'peers' are shown elsewhere in the
    # report, 'unlisted' / 'run' only in metrics.json
    expect: bool = True  # a scenario's expect may bound it
    summary: bool = False  # in the CLI summary table and the regression summary
    timing: bool = False  # measures the machine, not the SLAM: never compared against a baseline
    noise: tuple[float, float] = (0.0, 0.05)  # (absolute, relative) run-to-run noise for baseline comparisons


_COUNTS = ("dynamic_ghost_cells", "objects_missing")


def _m(name, unit, better, group, doc, **kw) -> Metric:
    return Metric(name, unit, better, doc, group, **kw)


_ROWS = [
    # --- trajectory (Tables 1-2)
    _m("ate_rmse_m", "m", "lower", "trajectory", "ATE RMSE after SE(3) Umeyama alignment (evo_ape -a)",
       summary=True, noise=(0.002, 0.10)),
    _m("ate_mean_m", "m", "lower", "trajectory", "ATE mean, aligned"),
    _m("ate_median_m", "m", "lower", "trajectory", "ATE median, aligned"),
    _m("ate_std_m", "m", "lower", "trajectory", "ATE standard deviation, aligned"),
    _m("ate_min_m", "m", "lower", "trajectory", "ATE minimum, aligned"),
    _m("ate_max_m", "m", "lower", "trajectory", "ATE maximum, aligned", summary=True, noise=(0.005, 0.10)),
    _m("ate_rmse_unaligned_m", "m", "lower", "trajectory", "ATE RMSE of the estimate as given (anchored at the "
       "true start)", summary=True),
    _m("ate_mean_unaligned_m", "m", "lower", "unlisted", "ATE mean of the estimate as given"),
    _m("ate_max_unaligned_m", "m", "lower", "unlisted", "ATE maximum of the estimate as given"),
    _m("ate_rmse_pct", "%", "lower", "trajectory", "ATE RMSE in percent of the true path length", summary=True),
    _m("odometry_ate_rmse_m", "m", "lower", "trajectory", "ATE RMSE of the odometry alone (no mapping, no loops)"),
    _m("odometry_length_error_pct", "%", "lower", "trajectory", "odometry path length error, percent of the true",
       summary=True),
    _m("rpe_trans_rmse_m", "m", "lower", "trajectory", "RPE translation RMSE between consecutive scans",
       summary=True, noise=(0.0005, 0.10)),
    _m("rpe_rot_rmse_deg", "deg", "lower", "trajectory", "RPE rotation RMSE between consecutive scans",
       summary=True),
    *(_m(f"rpe_trans_{s}_m", "m", "lower", "unlisted", f"RPE translation {s} between consecutive scans")
      for s in ("mean", "median", "std", "min", "max")),
    *(_m(f"rpe_rot_{s}_deg", "deg", "lower", "unlisted", f"RPE rotation {s} between consecutive scans")
      for s in ("mean", "median", "std", "min", "max")),
    _m("length_gt_m", "m", "none", "trajectory", "true path length"),
    _m("length_est_m", "m", "none", "trajectory", "estimated path length"),
    _m("length_deviation_m", "m", "zero", "trajectory", "estimated minus true path length", summary=True,
       noise=(0.01, 0.10)),
    _m("length_error_pct", "%", "lower", "trajectory", "|length deviation| in percent of the true path (Table 1)",
       summary=True),
    _m("kitti_trans_pct", "%", "lower", "trajectory", "KITTI odometry translation error over 100-800 m segments"),
    _m("kitti_rot_deg_per_100m", "deg/100m", "lower", "trajectory", "KITTI odometry rotation error"),
    _m("kitti_segments", "count", "none", "trajectory", "segments the KITTI errors average over", expect=False),
    # --- return to start (Table 3)
    _m("end_drift_m", "m", "lower", "return", "distance between the estimated and true final positions",
       summary=True, noise=(0.005, 0.10)),
    _m("end_drift_deg", "deg", "lower", "return", "rotation between the estimated and true final poses"),
    *(_m(f"return_{a}_m", "m", "zero", "return", f"final-pose error along {a}") for a in "xyz"),
    *(_m(f"return_{a}_deg", "deg", "zero", "return", f"final-pose {a} error") for a in ("roll", "pitch", "yaw")),
    # --- loops
    _m("loops_accepted", "count", "none", "loops", "loop closures accepted", summary=True, noise=(2, 0.10)),
    _m("loops_true", "count", "higher", "loops", "accepted loops between truly nearby places", summary=True),
    _m("loops_false", "count", "lower", "loops", "accepted loops between places truly apart", summary=True,
       noise=(0, 0.0)),
    _m("loop_precision", "ratio", "higher", "loops", "loops_true / loops_accepted"),
    _m("loop_recall", "ratio", "higher", "loops", "true revisit windows with an accepted loop", summary=True,
       noise=(0.0, 0.0)),
    _m("loop_windows", "count", "none", "loops", "true revisit windows", expect=False),
    _m("loop_error_max_m", "m", "lower", "loops", "largest true distance between a loop's two poses"),
    _m("loop_error_max_deg", "deg", "lower", "unlisted", "largest error of an accepted loop's relative rotation"),
    _m("loop_windows_closed", "count", "higher", "unlisted", "true revisit windows with an accepted loop"),
    _m("truth_loop_pairs", "count", "none", "loops", "true loop scan pairs", expect=False),
    # --- map
    *(_m(k, "ratio", "higher", "map", doc, summary=s, noise=(0.01, 0.0)) for k, doc, s in (
        ("grid_iou", "occupied-cell IoU of the SE(3)-aligned grid against the truth grid", True),
        ("grid_precision", "built occupied cells that are truly occupied", True),
        ("grid_recall", "truly occupied cells the grid finds", True),
        ("grid_f1", "harmonic mean of grid precision and recall", False))),
    _m("dynamic_ghost_cells", "count", "lower", "map", "occupied cells left by moving pedestrians", summary=True,
       noise=(1, 0.0)),
    _m("static_obstacle_recall", "ratio", "higher", "map", "cells of static obstacles the grid finds",
       summary=True, noise=(0.02, 0.0)),
    _m("objects_missing", "count", "lower", "map",
       "named static objects the sensor could see in the band with no built-occupied cell on them", noise=(0, 0.0)),
    # --- dynamic-object filtering (per stored map point; sim.truth.dynamic_scoring)
    _m("dynamic_sa", "ratio", "higher", "dynamic", "static accuracy: static map points the run's filter keeps",
       summary=True, noise=(0.005, 0.0)),
    _m("dynamic_da", "ratio", "higher", "dynamic", "dynamic accuracy: dynamic map points the run's filter removes",
       summary=True, noise=(0.02, 0.0)),
    _m("dynamic_aa", "ratio", "higher", "dynamic", "associated accuracy sqrt(SA * DA) of the run's filter",
       noise=(0.01, 0.0)),
    _m("dufomap_aa", "ratio", "higher", "dynamic", "associated accuracy of DUFOMap (the peer) on the same map",
       noise=(0.01, 0.0)),
    # --- sensor faults (sim.sensor.faults) and their handling (legosm.ingest, the pipeline's counters)
    _m("ate_vs_clean", "ratio", "lower", "faults", "ATE RMSE over that of the same scenario and seed without faults",
       summary=True, noise=(0.05, 0.10)),
    _m("clean_ate_rmse_m", "m", "lower", "faults", "ATE RMSE of the same scenario and seed without faults"),
    _m("fault_scans_lost", "count", "none", "faults", "scans the faults lost before the SLAM (drops, bursts)",
       expect=False),
    _m("fault_bumps", "count", "none", "faults", "bumps (sideways slips) injected", expect=False),
    _m("ingest_reordered", "count", "none", "faults", "late scans the ingest put back in stamp order"),
    _m("ingest_dropped", "count", "lower", "faults", "scans the ingest dropped (duplicate, too late, glitched stamp)"),
    _m("ingest_clock_resets", "count", "none", "faults", "backward clock steps the ingest rebased"),
    _m("stamp_gaps", "count", "none", "faults", "steps between processed stamps over ingest.max_gap_s"),
    _m("stamp_jitter_ms_p95", "ms", "none", "faults", "95th percentile of stamp steps' distance from whole periods"),
    _m("scans_skipped", "count", "none", "faults", "scans without usable points (blackouts), pose extrapolated"),
    _m("gap_s", "s", "none", "faults", "seconds without a usable scan over the gaps longer than ingest.max_gap_s"),
    _m("sectors_missing", "count", "none", "faults", "runs of empty azimuth columns found (lost packets)"),
    _m("despeckled_points", "count", "none", "faults", "isolated near returns removed (dust, spray)"),
    _m("despiked_points", "count", "none", "faults", "returns behind the surface around them removed (multipath)"),
    _m("relocalised", "count", "none", "faults", "poses re-found against the map after a gap or a rejected step"),
    _m("relocalise_failed", "count", "lower", "faults", "re-localisations that found no pose"),
    _m("relocalise_search_won", "count", "none", "faults",
       "re-localisations where a start pose of the grid search beat the plain refinement from the extrapolation"),
    _m("bumps_detected", "count", "none", "faults", "mapped steps far off the recent velocity (bumps, slips)"),
    # --- navigation
    _m("nav_episodes", "count", "none", "nav", "navigation episodes run", expect=False),
    _m("nav_success_rate", "ratio", "higher", "nav", "goals reached without a truth collision", summary=True,
       noise=(0.04, 0.0)),
    _m("nav_collision_rate", "ratio", "lower", "nav", "episodes ending in a truth collision", summary=True,
       noise=(0.04, 0.0)),
    _m("nav_timeout_rate", "ratio", "lower", "nav", "episodes out of time"),
    _m("nav_path_ratio_median", "ratio", "lower", "nav", "driven path over the truth optimum, median"),
    # --- storage and speed
    _m("bytes_raw_cloud", "B", "lower", "storage",
       "raw accumulated cloud: binary PCD of every valid return of every scan (Table 5, as the paper measured)"),
    _m("bytes_pcd", "B", "lower", "storage", "map.pcd size: the voxel map (Table 5)"),
    _m("bytes_octomap", "B", "lower", "storage", "octomap.bt size (Table 5)"),
    _m("bytes_grid", "B", "lower", "storage", "grid.pgm + grid.yaml size (Table 5)", summary=True),
    _m("scans", "count", "none", "storage", "scans processed", expect=False),
    _m("scans_per_s", "1/s", "higher", "storage", "SLAM throughput, one core", summary=True, timing=True),
    _m("sim_realtime_factor", "ratio", "higher", "storage", "simulated over wall seconds", summary=True,
       timing=True),
    _m("map_build_s", "s", "lower", "storage", "map products build time", timing=True),
    # --- shown elsewhere in the report
    *(_m(f"{k}_as_built", "count" if k in _COUNTS else "ratio", "lower" if k in _COUNTS else "higher",
         "map_as_built", f"{k} of the grid as built")
      for k in ("grid_iou", "grid_precision", "grid_recall", "grid_f1", "dynamic_ghost_cells",
                "static_obstacle_recall", "objects_missing")),
    _m("dimension_error_max_m", "m", "lower", "dimensions",
       "largest Table 4 length/width error; null unless every length and width was measured", summary=True),
    _m("dimensions_unmeasured", "count", "lower", "dimensions",
       "Table 4 lengths/widths the map could not measure (a side never seen)", summary=True),
    *(_m(f"peer_{p}_ate_rmse_m", "m", "lower", "peers", f"ATE RMSE of the {p} peer on the same scans")
      for p in ("kiss-icp", "genz-icp")),
    # --- not in the report tables
    _m("seed", "", "none", "run", "the scenario seed of the run", expect=False),
    _m("sim_seconds", "s", "none", "run", "simulated seconds", expect=False),
    _m("wall_s", "s", "none", "run", "bench run wall time", expect=False, timing=True),
    _m("map_score_s", "s", "none", "run", "map scoring wall time", expect=False, timing=True),
    _m("dynamic_score_s", "s", "none", "run", "dynamic-filter evaluation wall time", expect=False, timing=True),
]

#: name -> Metric, in report order.
METRICS: dict[str, Metric] = {m.name: m for m in _ROWS}
assert len(METRICS) == len(_ROWS), "duplicate metric names"


def metric(name: str) -> Metric | None:
    """The registered metric ``name``, or None."""
    return METRICS.get(name)


def expect_keys() -> tuple[str, ...]:
    """Metrics a scenario's ``expect`` may bound."""
    return tuple(k for k, m in METRICS.items() if m.expect)


def summary_keys() -> tuple[str, ...]:
    """Metrics of the CLI summary table and of the regression summary."""
    return tuple(k for k, m in METRICS.items() if m.summary)


def timing_keys() -> frozenset[str]:
    """Metrics that measure the machine (never compared against a baseline)."""
    return frozenset(k for k, m in METRICS.items() if m.timing)


def higher_is_better() -> frozenset[str]:
    return frozenset(k for k, m in METRICS.items() if m.better == "higher")


def section_keys(group: str) -> list[str]:
    """Metrics of one report section, in order."""
    return [k for k, m in METRICS.items() if m.group == group]


def badness(name: str, value: float) -> float:
    """``value`` on a scale where larger is worse (unregistered metrics: lower is better)."""
    m = METRICS.get(name)
    better = m.better if m else "lower"
    if better == "higher":
        return -value
    if better == "zero":
        return abs(value)
    return value


def worst(name: str, values: Iterable[float]) -> float:
    """The worst of ``values`` of metric ``name`` by its direction (NaN when any is NaN or there is none)."""
    vals = [float(v) for v in values]
    if not vals or any(math.isnan(v) for v in vals):
        return math.nan
    return max(vals, key=lambda v: badness(name, v))
