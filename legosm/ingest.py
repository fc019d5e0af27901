"""Scan ingest: which scans of a source the SLAM processes, in which order, at which stamps (clock faults).

A recording's stamps come from a host or sensor clock that can fail: a scan arrives late (out of order), a
stamp repeats, the clock steps backwards (reset) or forwards, or jitters. :func:`plan_ingest` turns the
recorded stamps (arrival order) into a processing plan, the way an online driver with a small reorder buffer
would:

1. a stamp more than ``ingest.clock_reset_s`` (and more than the reorder window) before the latest one is a
   clock reset: it and every later stamp are rebased to continue one period after the latest (counted
   ``clock_resets``);
2. scans are put in stamp order; a scan that arrived after more than ``ingest.reorder_window`` scans with
   later stamps is too late for the buffer and dropped (``dropped_late``), the others are ``reordered``;
3. a stamp equal to the previous one (within 1 us) is a duplicate: the later scan is dropped
   (``dropped_duplicate``);
4. a lone stamp far off both its neighbours (which agree) is a glitch: that scan is dropped
   (``dropped_bad_stamp``);
5. gaps (a step over ``ingest.max_gap_s``: lost scans, a forward clock jump) are counted (``stamp_gaps``);
   the pipeline re-localises after them. Jitter (the step's distance from a whole number of sensor periods)
   is measured (``stamp_jitter_ms_p95``), not corrected: 5 ms on a 0.1 s sweep moves the constant-velocity
   guess by 5 %, well inside the registration's basin.

Stamps in seconds. The plan keeps the source's scan indices, so outputs name the scans of the source.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["IngestPlan", "plan_ingest"]

_DUPLICATE_S = 1e-6


@dataclass
class IngestPlan:
    """``order``: source scan indices to process, in order; ``stamps``: the stamp each is processed at (s,
    strictly increasing); ``counts``: what was found; ``flags``: per source index, why it was dropped or moved
    (``bad_stamp``, ``late``, ``duplicate``, ``reordered``, ``rebased``)."""

    order: np.ndarray
    stamps: np.ndarray
    counts: dict = field(default_factory=dict)
    flags: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.order)


def plan_ingest(stamps, period_s: float, cfg) -> IngestPlan:
    """The processing plan of scans with recorded ``stamps`` (arrival order) from a sensor of period
    ``period_s``; ``cfg`` is :class:`legosm.config.IngestConfig`."""
    raw = np.asarray(stamps, dtype=np.float64).reshape(-1)
    n = len(raw)
    counts = {"dropped_bad_stamp": 0, "clock_resets": 0, "reordered": 0, "dropped_late": 0, "dropped_duplicate": 0,
              "stamp_gaps": 0, "stamp_jitter_ms_p95": 0.0}
    flags: dict[int, str] = {}
    if n == 0:
        return IngestPlan(np.zeros(0, dtype=np.int64), np.zeros(0), counts, flags)
    back_tol = max(cfg.clock_reset_s, (cfg.reorder_window + 1) * period_s)
    # A lone stamp far off both neighbours (which agree) is a glitch, not a clock step: that scan's time is
    # unknown, so it is dropped.
    spike = np.zeros(n, dtype=bool)
    if n >= 3:
        a, b, c = raw[:-2], raw[1:-1], raw[2:]
        spike[1:-1] = (np.abs(b - a) > back_tol) & (np.abs(c - b) > back_tol) & (np.abs(c - a) <= back_tol)
    counts["dropped_bad_stamp"] = int(spike.sum())
    for i in np.flatnonzero(spike):
        flags[int(i)] = "bad_stamp"
    used = np.empty(n)
    offset, latest = 0.0, -np.inf
    for i in range(n):  # per scan, not per point
        if spike[i]:
            used[i] = np.nan
            continue
        t = raw[i] + offset
        if t < latest - back_tol:
            offset += latest + period_s - t
            t = latest + period_s
            counts["clock_resets"] += 1
            flags[i] = "rebased"
        used[i] = t
        latest = max(latest, t)
    good = np.flatnonzero(~spike)
    order = good[np.argsort(used[good], kind="stable")]
    pos = np.full(n, -1, dtype=np.int64)
    pos[order] = np.arange(len(order))
    arrival = np.full(n, -1, dtype=np.int64)
    arrival[good] = np.arange(len(good))
    # A scan is late by the number of scans that arrived before it with a later stamp.
    later_before = np.where(spike, 0, arrival - pos)  # > 0: arrived after scans that sort after it
    late = later_before > cfg.reorder_window
    moved = (later_before > 0) & ~late
    counts["dropped_late"] = int(late.sum())
    counts["reordered"] = int(moved.sum())
    for i in np.flatnonzero(late):
        flags[int(i)] = "late"
    for i in np.flatnonzero(moved):
        flags.setdefault(int(i), "reordered")
    order = order[~late[order]]
    t = used[order]
    dup = np.zeros(len(order), dtype=bool)
    if len(order) > 1:
        dup[1:] = np.diff(t) < _DUPLICATE_S  # a run of equal stamps keeps its first scan only
    counts["dropped_duplicate"] = int(dup.sum())
    for i in order[dup]:
        flags[int(i)] = "duplicate"
    order, t = order[~dup], t[~dup]
    if len(t) > 1:
        dt = np.diff(t)
        counts["stamp_gaps"] = int(np.count_nonzero(dt > cfg.max_gap_s))
        reg = dt[(dt > 0.5 * period_s) & (dt < 10.0 * period_s)]
        if len(reg):
            resid = np.abs(reg - np.round(reg / period_s) * period_s)
            counts["stamp_jitter_ms_p95"] = float(1e3 * np.percentile(resid, 95))
    return IngestPlan(order.astype(np.int64), t, counts, flags)
