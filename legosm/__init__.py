"""legosm: LeGO-LOAM-SM LiDAR SLAM (LeGO-LOAM + SegMatch loop closure) for underground mines.

Public vocabulary: the Scan dtype and Trajectory (:mod:`legosm.types`), sensor presets
(:mod:`legosm.sensors`), errors (:mod:`legosm.errors`) and data I/O (:mod:`legosm.io`).

The library in four names (see ``examples/slam_on_a_recording.py``)::

    from legosm import LegoSM, evaluate, open_source, run_slam
    source = open_source("run.bag")                  # any sequence folder, ROS 1/2 bag, KITTI folder, pcap
    result = run_slam(source, out="slam-out")        # trajectory, loops, maps; LegoSM for scan-by-scan use
    print(evaluate(source.ground_truth, result.trajectory)["ate_rmse_m"])

``LegoSM`` (the pipeline), ``LegoSMConfig``/``load_config``, ``run_slam``, ``open_source`` and ``evaluate``
load on first use, so ``import legosm`` stays light (no numba, gtsam or open3d). It never needs MuJoCo.
"""
from legosm.errors import LegosmError
from legosm.sensors import SENSOR_PRESETS, SensorSpec, sensor_preset
from legosm.types import SCAN_DTYPE, Trajectory, make_scan, validate_scan

__version__ = "0.1.0"

__all__ = ["__version__", "LegosmError", "SCAN_DTYPE", "Trajectory", "make_scan", "validate_scan",
           "SensorSpec", "SENSOR_PRESETS", "sensor_preset", "LegoSM", "LegoSMConfig", "load_config",
           "open_source", "run_slam", "evaluate"]

# name -> (module, attribute), imported on first access
_LAZY = {"LegoSM": ("legosm.pipeline", "LegoSM"), "LegoSMConfig": ("legosm.config", "LegoSMConfig"),
         "load_config": ("legosm.config", "load_config"), "open_source": ("legosm.io.open", "open_source"),
         "run_slam": ("legosm.runner", "run_slam"), "evaluate": ("legosm.metrics.trajectory", "trajectory_metrics")}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'legosm' has no attribute {name!r}")
