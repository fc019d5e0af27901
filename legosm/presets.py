"""Named SLAM configurations: ``default`` (ours), ``lego-loam`` (LeGO-LOAM's own rules) and ``lego-loam-sm``
(the seed paper's method: LeGO-LOAM with SegMatch added to its loop closure).

A preset is a set of overrides on :class:`legosm.config.LegoSMConfig`, merged *under* a config file and
``--set`` (so either can still change one field of a preset). Each entry of :data:`LEGO_LOAM` names the
LeGO-LOAM source it follows (RobustFieldAutonomyLab/LeGO-LOAM at 896a7a9: ``utility.h``,
``featureAssociation.cpp`` = fa, ``mapOptmization.cpp`` = mo) and what our default does instead, so the
comparison in ``legosm-bench paper`` is between two documented rule sets, not between two tunings.

Fields not listed are the same in LeGO-LOAM and in our default (range-image projection, the 60 deg
segmentation angle, 2 / 20 sharp and 4 flat features per sector in 6 sectors, the 0.1 curvature thresholds,
25 odometry iterations, 10 mapping iterations with 0.05 deg / 0.5 mm convergence, 0.3 m keyframes,
50-keyframe local map, 7 m / 30 s / 25-keyframe loop search, 0.3 m^2 fitness, 100 m / 100-iteration
point-to-point ICP at a 0.4 m leaf, loop attempts at 1 Hz, Gaussian loop factor with variance = fitness).
The map products (map.pcd, octomap.bt, grid) are the same for every preset: they are the paper's chain.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from legosm.config import LegoSMConfig
from legosm.errors import ConfigError

__all__ = ["PresetField", "LEGO_LOAM", "PRESETS", "preset_names", "preset_overrides", "preset_config",
           "nested_overrides"]

#: A value that switches off a gate LeGO-LOAM does not have (metres or degrees no motion reaches).
_OFF = 1.0e6


@dataclass(frozen=True)
class PresetField:
    """One field of a preset: dotted config key, value, where LeGO-LOAM sets it, and why ours differs."""

    key: str
    value: Any
    source: str
    ours: str


LEGO_LOAM: tuple[PresetField, ...] = (
    PresetField("features.parallel_ratio", 0.02, "fa:675 `diff > 0.02 * range`",
                "0.008: grazing-wall points are no features (narrow corridor ATE 1.19 -> 0.041 m)"),
    PresetField("deskew.reference", 0.0, "fa TransformToStart: points moved to the sweep start",
                "0.5: registered mid-sweep"),
    PresetField("odometry.degeneracy_eigen", 10.0, "fa:1338 `eignThre = {10, 10, 10}`",
                "0: no projection (corridor travel is weak but informative)"),
    PresetField("odometry.step_scale", 0.05, "fa:1321,1422,1541 `matB = -0.05 * d2`: 5 % of each step",
                "1: the full Gauss-Newton step"),
    PresetField("odometry.prior_weight", 0.0, "fa: no pull towards the constant-velocity guess",
                "10: a soft prior on the guess"),
    PresetField("odometry.skip_steps_separately", False, "fa:1668 `CornerLastNum < 10 || SurfLastNum < 100` "
                "skips the scan", "True: each step skipped on its own"),
    PresetField("odometry.wall_planes", False, "fa: step 2 matches edges only", "True: walls point-to-plane too"),
    PresetField("odometry.start_offsets_m", (), "fa: the first registration from zero motion",
                "six start offsets, the best by inliers"),
    PresetField("odometry.unpredicted_passes", 1, "fa: one solve per scan", "8 passes for the first scan"),
    PresetField("odometry.max_step_m", _OFF, "fa: no step gate", "0.3 m + 0.5 x predicted"),
    PresetField("odometry.max_step_deg", _OFF, "fa: no step gate", "5 deg + 0.5 x predicted"),
    PresetField("mapping.interval_s", 0.3, "utility.h:105 `mappingProcessInterval = 0.3`",
                "0: every scan is mapped"),
    PresetField("mapping.local_map", "lego", "mo extractSurroundingKeyFrames: the last 50 keyframes with loop "
                "closure on, else those within 50 m", "'voxel': first-come world voxels"),
    PresetField("mapping.surf_leaf_m", 0.4, "mo:250 `downSizeFilterSurf.setLeafSize(0.4, ...)`", "0.2 m"),
    PresetField("mapping.max_scan_surfs", None, "mo: every downsampled surf point", "at most ~3000"),
    PresetField("mapping.knn", 5, "mo:1099,1181 `nearestKSearch(pointSel, 5, ...)`", "8 neighbours"),
    PresetField("mapping.plane_tolerance_m", 0.2, "mo:1203 plane residual `> 0.2`", "0.05 m"),
    PresetField("mapping.degeneracy_eigen", 100.0, "mo:1289 `eignThre = {100, ...}`", "0: no projection"),
    PresetField("mapping.max_correction_m", _OFF, "mo: no refinement gate", "1 m + 0.5 x motion"),
    PresetField("mapping.max_correction_deg", _OFF, "mo: no refinement gate", "10 deg + 0.5 x motion"),
    PresetField("loop.method", "euclidean", "mo performLoopClosure: radius search + ICP only",
                "'both': SegMatch and the radius search"),
    PresetField("loop.euclidean.refine_correspondence_m", (), "mo:893 point-to-point ICP only",
                "point-to-plane stages at 1.0 and 0.3 m"),
    PresetField("loop.euclidean.min_observability", 0.0, "mo: fitness is the only check",
                "0.045: degenerate corridor alignments rejected"),
    PresetField("loop.euclidean.max_correction_m", _OFF, "mo: no drift budget", "2 m + 0.1 m per m travelled"),
    PresetField("loop.euclidean.max_correction_deg", _OFF, "mo: no drift budget", "10 deg + 0.1 deg per m"),
)

#: The paper's method: LeGO-LOAM's rules with SegMatch candidates added to its radius search (both run; every
#: candidate passes LeGO-LOAM's ICP check, seeded with SegMatch's transform). SegMatch's factor is LeGO-LOAM's
#: Gaussian (variance = fitness): the paper adds the ICP constraint to GTSAM as LeGO-LOAM does.
LEGO_LOAM_SM: tuple[PresetField, ...] = (
    *(f for f in LEGO_LOAM if f.key != "loop.method"),
    PresetField("loop.method", "both", "paper §2: SegMatch beside LeGO-LOAM's Euclidean search",
                "'both'"),
    PresetField("loop.segmatch.robust", False, "paper §2: the ICP constraint goes to GTSAM as in LeGO-LOAM",
                "True: Cauchy on SegMatch factors"),
)

PRESETS: dict[str, tuple[PresetField, ...]] = {"default": (), "lego-loam": LEGO_LOAM, "lego-loam-sm": LEGO_LOAM_SM}


def preset_names() -> list[str]:
    """The preset names, ``default`` first."""
    return list(PRESETS)


def nested_overrides(flat: dict[str, Any]) -> dict:
    """``{"a.b": v}`` -> ``{"a": {"b": v}}`` (tuples become lists, as YAML would give them); ConfigError when a
    key uses a name as a section that another key set to a value."""
    out: dict = {}
    for key, value in flat.items():
        node = out
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ConfigError(f"{key}: {p} is set to a value and used as a section")
        node[leaf] = list(value) if isinstance(value, tuple) else value
    return out


def preset_overrides(name: str) -> dict:
    """The nested override dict of preset ``name``; ConfigError naming the valid presets otherwise."""
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}; valid: {', '.join(PRESETS)}")
    return nested_overrides({f.key: f.value for f in PRESETS[name]})


def preset_config(name: str) -> LegoSMConfig:
    """The full config of preset ``name`` (defaults + its overrides)."""
    return LegoSMConfig().with_overrides(preset_overrides(name), source=f"preset {name}")
