"""Per-stage wall-clock timing of the pipeline: one scan's stage times (ms) and the run's medians and p95."""
from __future__ import annotations

import time
from contextlib import contextmanager

import numpy as np

__all__ = ["StageTimer", "ScanTimes"]


class ScanTimes:
    """The stage times of one scan: ``with times.stage("odometry"): ...`` adds to that stage (seconds)."""

    def __init__(self):
        self.seconds: dict[str, float] = {}
        self._t0 = time.perf_counter()

    @contextmanager
    def stage(self, name: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t0

    def close(self) -> dict[str, float]:
        """Set the scan's ``total`` and return every stage in ms."""
        self.seconds["total"] = time.perf_counter() - self._t0
        return {k: v * 1e3 for k, v in self.seconds.items()}


class StageTimer:
    """The run's stage times: :meth:`scan` starts one scan, :meth:`record` keeps it, :meth:`summary` reports."""

    def __init__(self, stages: tuple[str, ...]):
        self._ms: dict[str, list[float]] = {s: [] for s in stages}

    def scan(self) -> ScanTimes:
        return ScanTimes()

    def record(self, times: ScanTimes) -> dict[str, float]:
        """Close ``times``, keep it and return its stage times (ms)."""
        ms = times.close()
        for k, v in ms.items():
            self._ms[k].append(v)
        return ms

    def summary(self) -> dict:
        """Per stage median and p95 ms over the scans, and scans per second (total time)."""
        out = {}
        for k, v in self._ms.items():
            if v:
                out[k] = {"median_ms": float(np.median(v)), "p95_ms": float(np.percentile(v, 95)), "count": len(v)}
        total = self._ms["total"]
        out["scans_per_s"] = float(len(total) / (np.sum(total) / 1e3)) if total else 0.0
        return out
