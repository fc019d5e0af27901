"""Loop-closure scoring against ground truth: accepted, true, false, precision, recall.

An accepted loop is **true** when its measured constraint T_query_match agrees with the truth
relative pose T_gt(query)^-1 T_gt(match) (truth interpolated at the times the two keyframe poses
hold) within ``max_error_m`` (0.5 m) and ``max_error_deg`` (2 deg); otherwise it is **false**. A
wrong constraint is false even between real revisits, and a right one is true whatever the places'
distance, because the constraint is what the pose graph believes.

**Recall** is counted per revisit window, not per scan: loop detection runs at most once a second
and one closure per revisit is what corrects the drift. The scans that have a truth loop partner
(``revisit_scans``, e.g. ``sim.truth.loops`` loop pairs: < 3 m and > 30 s apart) are cut into windows of
``window_m`` metres of truth travel (a new window also starts at every gap in the revisit); recall
is the share of windows in which at least one true loop has its query scan.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from legosm.io.loops import LoopRecords
from legosm.lie import pose_distance
from legosm.polyline import arc_length
from legosm.types import Trajectory, se3_inverse

__all__ = ["LoopScore", "loop_errors", "revisit_windows", "score_loops"]


@dataclass(frozen=True)
class LoopScore:
    """Loop-closure scores of one run (``per_loop_*`` have one entry per accepted loop)."""

    accepted: int
    true: int
    false: int
    precision: float  # true / accepted (1.0 when nothing was accepted)
    recall: float  # share of revisit windows with a true loop (nan when there is no revisit)
    windows: int  # revisit windows
    windows_closed: int
    per_loop_error_m: np.ndarray
    per_loop_error_deg: np.ndarray
    per_loop_true: np.ndarray

    def as_dict(self, prefix: str = "loop") -> dict:
        """Flat metrics: loops_accepted, loops_true, loops_false, loop_precision, loop_recall, ..."""
        return {"loops_accepted": self.accepted, "loops_true": self.true, "loops_false": self.false,
                f"{prefix}_precision": self.precision, f"{prefix}_recall": self.recall,
                f"{prefix}_windows": self.windows, f"{prefix}_windows_closed": self.windows_closed,
                f"{prefix}_error_max_m": float(self.per_loop_error_m.max()) if self.accepted else 0.0,
                f"{prefix}_error_max_deg": float(self.per_loop_error_deg.max()) if self.accepted else 0.0}


def loop_errors(loops: LoopRecords, truth: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """Per accepted loop: translation (m) and rotation (deg) error of T_query_match against truth."""
    if len(loops) == 0:
        return np.zeros(0), np.zeros(0)
    Tq = truth.interpolate(loops.query_time)
    Tm = truth.interpolate(loops.match_time)
    T_true = se3_inverse(Tq) @ Tm
    return pose_distance(loops.T_query_match, T_true)


def revisit_windows(revisit_scans: np.ndarray, truth_positions: np.ndarray, window_m: float = 10.0) -> np.ndarray:
    """(len(revisit_scans),) window id of each revisit scan (sorted scan indices, truth (N, 3) per scan)."""
    s = np.unique(np.asarray(revisit_scans, dtype=np.int64))
    if len(s) == 0:
        return np.zeros(0, dtype=np.int64)
    p = np.asarray(truth_positions, dtype=np.float64)
    travel = arc_length(p)
    gap = np.concatenate([[True], np.diff(s) > 1])
    run = np.cumsum(gap) - 1
    run_start = travel[s[gap]][run]
    within = np.floor((travel[s] - run_start) / window_m).astype(np.int64)
    key = run * (int(within.max()) + 1) + within
    return np.unique(key, return_inverse=True)[1]


def score_loops(loops: LoopRecords, truth: Trajectory, revisit_scans: np.ndarray, *, max_error_m: float = 0.5,
                max_error_deg: float = 2.0, window_m: float = 10.0) -> LoopScore:
    """Score the accepted ``loops`` of a run against the ``truth`` trajectory (one pose per scan).

    ``revisit_scans``: scan indices that have a truth loop partner (defines recall).
    """
    err_m, err_deg = loop_errors(loops, truth)
    ok = (err_m <= max_error_m) & (err_deg <= max_error_deg)
    revisit = np.unique(np.asarray(revisit_scans, dtype=np.int64))
    win = revisit_windows(revisit, truth.positions_xyz, window_m)
    n_win = int(win.max()) + 1 if len(win) else 0
    if n_win:
        pos = np.searchsorted(revisit, loops.query_scan[ok])
        hit = (pos < len(revisit)) & (revisit[np.minimum(pos, len(revisit) - 1)] == loops.query_scan[ok])
        closed = len(np.unique(win[pos[hit]]))
        recall = closed / n_win
    else:
        closed, recall = 0, float("nan")
    n = len(loops)
    return LoopScore(accepted=n, true=int(ok.sum()), false=int(n - ok.sum()),
                     precision=float(ok.mean()) if n else 1.0, recall=float(recall), windows=n_win,
                     windows_closed=int(closed), per_loop_error_m=err_m, per_loop_error_deg=err_deg, per_loop_true=ok)
