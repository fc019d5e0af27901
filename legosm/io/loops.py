"""``loops.csv``: the accepted loop closures of a SLAM run.

One row per accepted loop, header::

    query_scan,match_scan,method,score,fitness,query_time,match_time,x,y,z,qx,qy,qz,qw

* ``query_scan`` / ``match_scan``: 0-based scan indices of the source (the newest keyframe and the
  older place);
* ``method``: ``euclidean`` or ``segmatch``; ``score``: the method's own score (euclidean: the
  candidate's distance before ICP, m; segmatch: the size of the consistent segment set);
* ``fitness``: PCL-style ICP fitness, mean squared nearest-neighbour distance, m^2;
* ``query_time`` / ``match_time``: the times (s, source clock) at which the two keyframe poses
  hold; the pipeline's keyframe poses are at the deskew reference time inside the sweep;
* ``x..qw``: the measured constraint T_query_match (the match keyframe in the query keyframe's
  lidar frame): translation in metres, unit quaternion (Hamilton, scalar last).
"""
from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from legosm.errors import FormatError

__all__ = ["LOOPS_HEADER", "LoopRecords", "read_loops_csv", "loops_csv_text"]

LOOPS_HEADER = ("query_scan", "match_scan", "method", "score", "fitness", "query_time", "match_time",
                "x", "y", "z", "qx", "qy", "qz", "qw")


@dataclass(frozen=True)
class LoopRecords:
    """Accepted loops as arrays (one entry per loop)."""

    query_scan: np.ndarray  # (L,) int64
    match_scan: np.ndarray  # (L,) int64
    method: np.ndarray  # (L,) str
    score: np.ndarray  # (L,) float64
    fitness_m2: np.ndarray  # (L,) float64
    query_time: np.ndarray  # (L,) float64 s
    match_time: np.ndarray  # (L,) float64 s
    T_query_match: np.ndarray  # (L, 4, 4) float64

    def __len__(self) -> int:
        return len(self.query_scan)

    @classmethod
    def empty(cls) -> "LoopRecords":
        z = np.zeros(0)
        return cls(z.astype(np.int64), z.astype(np.int64), np.zeros(0, dtype=str), z, z, z, z, np.zeros((0, 4, 4)))


def loops_csv_text(rows) -> str:
    """The CSV text for ``rows`` of (query_scan, match_scan, method, score, fitness, query_time, match_time, T)."""
    out = [",".join(LOOPS_HEADER)]
    for q, m, method, score, fit, tq, tm, T in rows:
        T = np.asarray(T, dtype=np.float64)
        quat = Rotation.from_matrix(T[:3, :3]).as_quat()
        x, y, z = T[:3, 3]
        out.append(f"{int(q)},{int(m)},{method},{score:.6g},{fit:.6g},{tq:.9f},{tm:.9f},"
                   f"{x:.6f},{y:.6f},{z:.6f},{quat[0]:.9f},{quat[1]:.9f},{quat[2]:.9f},{quat[3]:.9f}")
    return "\n".join(out) + "\n"


def read_loops_csv(path: str | Path) -> LoopRecords:
    """Read ``loops.csv``; a malformed file raises FormatError naming the file, line and field."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise FormatError(f"{path}: cannot read: {e.strerror or e}") from None
    reader = csv.reader(io.StringIO(text))
    header = next(reader, None)
    if header is None or tuple(h.strip() for h in header) != LOOPS_HEADER:
        raise FormatError(f"{path}: line 1: expected the header {','.join(LOOPS_HEADER)}")
    cols: dict[str, list] = {h: [] for h in LOOPS_HEADER}
    for lineno, row in enumerate(reader, start=2):
        if not row:
            continue
        if len(row) != len(LOOPS_HEADER):
            raise FormatError(f"{path}: line {lineno}: expected {len(LOOPS_HEADER)} fields, got {len(row)}")
        for h, v in zip(LOOPS_HEADER, row):
            if h == "method":
                cols[h].append(v.strip())
                continue
            try:
                cols[h].append(int(v) if h.endswith("_scan") else float(v))
            except ValueError:
                raise FormatError(f"{path}: line {lineno}: field '{h}': not a number: {v!r}") from None
    if not cols["query_scan"]:
        return LoopRecords.empty()
    quat = np.array([cols[k] for k in ("qx", "qy", "qz", "qw")]).T
    norms = np.linalg.norm(quat, axis=1)
    bad = np.flatnonzero(~np.isfinite(norms) | (np.abs(norms - 1.0) > 1e-3))
    if len(bad):
        raise FormatError(f"{path}: line {bad[0] + 2}: fields 'qx..qw': not a unit quaternion")
    T = np.tile(np.eye(4), (len(quat), 1, 1))
    T[:, :3, :3] = Rotation.from_quat(quat).as_matrix()
    T[:, :3, 3] = np.array([cols["x"], cols["y"], cols["z"]]).T
    return LoopRecords(np.array(cols["query_scan"], dtype=np.int64), np.array(cols["match_scan"], dtype=np.int64),
                       np.array(cols["method"], dtype=str), np.array(cols["score"]), np.array(cols["fitness"]),
                       np.array(cols["query_time"]), np.array(cols["match_time"]), T)
