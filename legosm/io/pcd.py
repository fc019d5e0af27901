"""PCD point clouds (PCL's format, v0.7): binary writer, ascii/binary reader of x y z.

``write_pcd`` writes ``FIELDS x y z`` as float32, ``DATA binary``, ``VIEWPOINT`` identity,
atomically (temporary name, then rename). ``read_pcd`` reads ``DATA ascii`` or ``binary``
clouds of any field layout that has x, y, z (``binary_compressed`` is refused with a clear
error: convert it with ``pcl_convert_pcd_ascii_binary``). Metres, the cloud's own frame.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from legosm.errors import FormatError
from legosm.io.atomic import atomic_write_bytes

__all__ = ["write_pcd", "read_pcd", "pcd_bytes"]

_TYPES = {("F", 4): np.float32, ("F", 8): np.float64, ("U", 1): np.uint8, ("U", 2): np.uint16,
          ("U", 4): np.uint32, ("I", 1): np.int8, ("I", 2): np.int16, ("I", 4): np.int32,
          ("U", 8): np.uint64, ("I", 8): np.int64}


def _pcd_header(n: int) -> bytes:
    return ("# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n"
            f"COUNT 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n").encode("ascii")


def pcd_bytes(n: int) -> int:
    """Size in bytes of the binary PCD :func:`write_pcd` writes for ``n`` points (12 bytes each + header)."""
    return len(_pcd_header(int(n))) + 12 * int(n)


def write_pcd(path: str | Path, xyz: np.ndarray) -> Path:
    """Write (N, 3) points as a binary PCD (float32 x y z). Returns the path."""
    xyz = np.ascontiguousarray(np.asarray(xyz, dtype=np.float32).reshape(-1, 3))
    path = Path(path)
    atomic_write_bytes(path, _pcd_header(len(xyz)) + xyz.tobytes())
    return path


def read_pcd(path: str | Path) -> np.ndarray:
    """(N, 3) float64 x y z of a PCD file; FormatError naming the file and the header field on bad input."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise FormatError(f"{path}: cannot read PCD: {e.strerror or e}") from None
    head: dict[str, list[str]] = {}
    pos = 0
    while True:
        end = raw.find(b"\n", pos)
        if end < 0:
            raise FormatError(f"{path}: PCD header has no DATA line")
        line = raw[pos:end].decode("ascii", errors="replace").strip()
        pos = end + 1
        if not line or line.startswith("#"):
            continue
        key, *vals = line.split()
        head[key.upper()] = vals
        if key.upper() == "DATA":
            break
    for key in ("FIELDS", "SIZE", "TYPE", "POINTS"):
        if key not in head:
            raise FormatError(f"{path}: PCD header misses {key}")
    fields = head["FIELDS"]
    count = [int(c) for c in head.get("COUNT", ["1"] * len(fields))]
    if not (len(head["SIZE"]) == len(head["TYPE"]) == len(count) == len(fields)):
        raise FormatError(f"{path}: PCD header FIELDS, SIZE, TYPE and COUNT have different lengths")
    missing = [f for f in "xyz" if f not in fields]
    if missing:
        raise FormatError(f"{path}: PCD FIELDS {fields} lack {missing}")
    try:
        n = int(head["POINTS"][0])
        dt = np.dtype([(f if c == 1 else f"{f}_{i}", _TYPES[(t, int(s))]) for f, s, t, c in
                       zip(fields, head["SIZE"], head["TYPE"], count) for i in range(c)])
    except (KeyError, ValueError, IndexError):
        raise FormatError(f"{path}: PCD header has an unsupported SIZE/TYPE or a bad POINTS value") from None
    mode = head["DATA"][0].lower() if head["DATA"] else ""
    if mode == "binary":
        body = raw[pos:]
        if len(body) < n * dt.itemsize:
            raise FormatError(f"{path}: PCD says {n} points of {dt.itemsize} bytes, the file holds {len(body)} bytes")
        arr = np.frombuffer(body, dtype=dt, count=n)
        xyz = np.column_stack([arr["x"], arr["y"], arr["z"]]).astype(np.float64)
    elif mode == "ascii":
        try:
            vals = np.loadtxt(raw[pos:].decode("ascii").splitlines(), ndmin=2)
        except ValueError:
            raise FormatError(f"{path}: PCD ascii data is not numeric") from None
        if vals.shape != (n, len(dt.names)) and not (n == 0 and vals.size == 0):
            raise FormatError(f"{path}: PCD says {n} points of {len(dt.names)} values, found {vals.shape}")
        idx = [dt.names.index(f) for f in "xyz"]
        xyz = vals.reshape(-1, len(dt.names))[:, idx].astype(np.float64)
    else:
        raise FormatError(f"{path}: PCD DATA {mode or '(empty)'} is not supported (ascii or binary)")
    if not np.isfinite(xyz).all():
        raise FormatError(f"{path}: PCD holds NaN or infinite coordinates")
    return xyz
