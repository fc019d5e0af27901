"""TUM trajectory files: one pose per line, ``t x y z qx qy qz qw``.

``t`` is in seconds, ``x y z`` in metres and the quaternion in the file's (x, y, z, w)
order; inside legosm quaternions are (w, x, y, z) and this module is the only place
that converts. Lines starting with ``#`` and blank lines are ignored. Poses are
``T_world_frame`` (e.g. ``T_world_lidar`` for ``ground_truth.tum``).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from legosm.errors import FormatError, TrajectoryError
from legosm.io.atomic import atomic_write_text
from legosm.types import Trajectory, first_unordered, quat_wxyz_from_matrix

__all__ = ["read_tum", "write_tum", "format_tum", "parse_tum", "rows_from_text", "check_stamps"]

_HEADER = "# timestamp x y z qx qy qz qw\n"
_QUAT_NORM_TOL = 1e-2  # a quaternion further from unit norm than this is a broken file


def rows_from_text(text: str, name: str, n_values: int, layout: str) -> tuple[np.ndarray, np.ndarray]:
    """Parse whitespace/comma separated numeric rows; returns (values (N, n_values), line numbers)."""
    rows, lines = [], []
    for lineno, line in enumerate(text.splitlines(), start=1):
        line = line.split("#", 1)[0].replace(",", " ").strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) != n_values:
            raise FormatError(f"{name}:{lineno}: expected {n_values} values '{layout}', got {len(parts)}")
        try:
            rows.append([float(p) for p in parts])
        except ValueError:
            raise FormatError(f"{name}:{lineno}: not a number in {line[:60]!r} (expected '{layout}')") from None
        lines.append(lineno)
    values = np.array(rows, dtype=np.float64).reshape(-1, n_values)
    bad = ~np.all(np.isfinite(values), axis=1)
    if bad.any():
        raise FormatError(f"{name}:{lines[int(np.argmax(bad))]}: NaN/inf value")
    return values, np.array(lines, dtype=np.int64)


def check_stamps(stamps: np.ndarray, lines: np.ndarray, name: str) -> None:
    i = first_unordered(stamps)
    if i is not None:
        raise TrajectoryError(f"{name}:{lines[i]}: timestamp {stamps[i]!r} is not after the previous "
                              f"one {stamps[i - 1]!r} (line {lines[i - 1]}); stamps must increase strictly")


def parse_tum(text: str, name: str = "<tum>") -> Trajectory:
    """Parse the text of a TUM file; ``name`` is used in error messages."""
    values, lines = rows_from_text(text, name, 8, "t x y z qx qy qz qw")
    stamps, xyz, q_xyzw = values[:, 0], values[:, 1:4], values[:, 4:8]
    norms = np.linalg.norm(q_xyzw, axis=1)
    bad = np.abs(norms - 1.0) > _QUAT_NORM_TOL
    if bad.any():
        i = int(np.argmax(bad))
        raise FormatError(f"{name}:{lines[i]}: quaternion (qx qy qz qw) has norm {norms[i]:.6g}, expected 1")
    check_stamps(stamps, lines, name)
    q_wxyz = q_xyzw[:, [3, 0, 1, 2]] / norms[:, None]
    try:
        return Trajectory.from_positions_quats(stamps, xyz, q_wxyz)
    except TrajectoryError as e:
        raise TrajectoryError(f"{name}: {e}") from None


def read_tum(path) -> Trajectory:
    """Read a TUM trajectory file (poses T_world_frame, stamps in seconds)."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise FormatError(f"{path}: no such TUM file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise FormatError(f"{path}: cannot read TUM file: {e}") from None
    return parse_tum(text, str(path))


def format_tum(traj: Trajectory) -> str:
    """TUM text of ``traj``: stamps '%.9f', other values at full (round-trip) precision."""
    if not isinstance(traj, Trajectory):
        raise TrajectoryError(f"expected a Trajectory, got {type(traj).__name__}")
    q = quat_wxyz_from_matrix(traj.poses[:, :3, :3]) if len(traj) else np.zeros((0, 4))
    vals = np.concatenate([traj.positions_xyz, q[:, [1, 2, 3, 0]]], axis=1)
    body = "".join(
        f"{t:.9f} " + " ".join(map(repr, row)) + "\n" for t, row in zip(traj.stamps.tolist(), vals.tolist())
    )
    return _HEADER + body


def write_tum(path, traj: Trajectory) -> None:
    """Write ``traj`` as a TUM file (atomically)."""
    atomic_write_text(path, format_tum(traj))
