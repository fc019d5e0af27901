"""The ScanSource protocol: anything that yields scans by index (folder, bag, simulator).

Also the helper that derives ring indices from point elevations, for sources whose
files carry no ring field (KITTI ``.bin``, PointCloud2 without ``ring``).
"""
from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from legosm.sensors import SensorSpec
from legosm.types import Trajectory

__all__ = ["ScanSource", "nonfinite_allowed", "poses_at"]


@runtime_checkable
class ScanSource(Protocol):
    """Scans by index, in arrival order.

    ``stamps``: (N,) float64 seconds, one per scan, as recorded: increasing, except on a clock fault (repeats,
    backward steps, late scans), which the SLAM's ingest (:mod:`legosm.ingest`) orders, drops and counts.
    ``sensor``: the LiDAR geometry, or None when the source does not know it.
    ``ground_truth``: T_world_lidar as a Trajectory, or None.
    ``source[i]`` returns a Scan (:data:`legosm.types.SCAN_DTYPE`), lidar frame.
    """

    stamps: np.ndarray
    sensor: SensorSpec | None
    ground_truth: Trajectory | None

    def __len__(self) -> int: ...

    def __getitem__(self, i: int) -> np.ndarray: ...


def nonfinite_allowed(nonfinite: str) -> bool:
    """A reader's ``nonfinite`` option: "error" (raise on NaN/inf points) or "keep" (pass them on)."""
    if nonfinite not in ("error", "keep"):
        raise ValueError(f"nonfinite must be 'error' or 'keep', got {nonfinite!r}")
    return nonfinite == "keep"


def poses_at(gt: Trajectory, stamps: np.ndarray, what: str, atol: float = 1e-6) -> np.ndarray:
    """(N, 4, 4) poses of ``gt`` at ``stamps``: its own poses when the stamps match, else
    interpolated; raises when the stamps leave the trajectory's time span."""
    from legosm.errors import SequenceError

    stamps = np.asarray(stamps, dtype=np.float64)
    if len(gt) == len(stamps) and np.allclose(gt.stamps, stamps, rtol=0, atol=atol):
        return gt.poses
    if len(stamps) == 0:
        return np.zeros((0, 4, 4))
    if len(gt) and gt.stamps[0] - atol <= stamps[0] and stamps[-1] <= gt.stamps[-1] + atol:
        return gt.interpolate(stamps)
    span = f"[{gt.stamps[0]:.3f}, {gt.stamps[-1]:.3f}] s" if len(gt) else "no time (0 poses)"
    raise SequenceError(f"{what}: ground truth covers {span} but the scans span "
                        f"[{stamps[0]:.3f}, {stamps[-1]:.3f}] s; write without ground truth")
