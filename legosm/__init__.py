"""legosm: LeGO-LOAM-SM LiDAR SLAM (LeGO-LOAM + SegMatch loop closure) for underground mines.

Public vocabulary: the Scan dtype and Trajectory (:mod:`legosm.types`), sensor presets
(:mod:`legosm.sensors`), errors (:mod:`legosm.errors`) and data I/O (:mod:`legosm.io`).
``legosm.LegoSM`` (the pipeline) and ``legosm.LegoSMConfig`` load on first use, so
``import legosm`` stays light (no numba, gtsam or open3d).
"""
from legosm.errors import LegosmError
from legosm.sensors import SENSOR_PRESETS, SensorSpec, sensor_preset
from legosm.types import SCAN_DTYPE, Trajectory, make_scan, validate_scan

__version__ = "0.1.0"

__all__ = ["__version__", "LegosmError", "SCAN_DTYPE", "Trajectory", "make_scan", "validate_scan",
           "SensorSpec", "SENSOR_PRESETS", "sensor_preset", "LegoSM", "LegoSMConfig"]


def __getattr__(name):
    if name == "LegoSM":
        from legosm.pipeline import LegoSM

        return LegoSM
    if name == "LegoSMConfig":
        from legosm.config import LegoSMConfig

        return LegoSMConfig
    raise AttributeError(f"module 'legosm' has no attribute {name!r}")
