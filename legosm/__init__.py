"""legosm: LeGO-LOAM-SM LiDAR SLAM (LeGO-LOAM + SegMatch loop closure) for underground mines.

Public vocabulary: the Scan dtype and Trajectory (:mod:`legosm.types`), sensor presets
(:mod:`legosm.sensors`), errors (:mod:`legosm.errors`) and data I/O (:mod:`legosm.io`).
"""
from legosm.errors import LegosmError
from legosm.sensors import SENSOR_PRESETS, SensorSpec, sensor_preset
from legosm.types import SCAN_DTYPE, Trajectory, make_scan, validate_scan

__version__ = "0.1.0"

__all__ = ["__version__", "LegosmError", "SCAN_DTYPE", "Trajectory", "make_scan", "validate_scan",
           "SensorSpec", "SENSOR_PRESETS", "sensor_preset"]
