"""Sequence folders (ARCHITECTURE.md section 4): the simulator's output and the SLAM input.

```
SEQ/sequence.yaml      # format: legosm-sequence/1; sensor; source; n_scans; has_labels; has_ground_truth
SEQ/scans/000000.npy   # one Scan (legosm.types.SCAN_DTYPE) per file, lidar frame
SEQ/stamps.txt         # one stamp per line, seconds, '%.9f'
SEQ/ground_truth.tum   # optional: T_world_lidar at each stamp (TUM)
SEQ/labels/000000.npy  # optional: int32 object id per point, same order as the scan; -1 = none
SEQ/objects.yaml       # optional: objects: {id: {name: str, class: static|dynamic|ground}}
SEQ/faults.yaml        # optional (a faulted simulation): faults, counts, events, true_stamps (one per scan)
```
Stamps are the recorded ones: on a clock fault they may repeat or go backwards (the SLAM's ingest orders
them, :mod:`legosm.ingest`). With ``faults.yaml`` the truth is timed by ``true_stamps`` (file order) and
``ground_truth.tum`` holds the same poses sorted by true time.
:class:`SequenceWriter` streams scans into a hidden temporary folder and renames it into
place only when the ``with`` block ends cleanly; :class:`SequenceReader` checks that the
files agree with each other and loads scans on demand.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pydantic
import yaml

from legosm.errors import FormatError, SequenceError, TrajectoryError
from legosm.io.atomic import atomic_dir
from legosm.io.source import nonfinite_allowed, poses_at
from legosm.io.tum import format_tum, read_tum, rows_from_text
from legosm.sensors import SensorSpec
from legosm.types import Trajectory, is_se3, validate_scan

__all__ = ["SEQUENCE_FORMAT", "OBJECT_CLASSES", "SequenceWriter", "SequenceReader", "write_sequence",
           "is_sequence"]

SEQUENCE_FORMAT = "legosm-sequence/1"
OBJECT_CLASSES = ("static", "dynamic", "ground")
_REQUIRED = ("format", "sensor", "n_scans", "has_labels", "has_ground_truth")
_KEYS = _REQUIRED + ("source",)
_STAMP_ATOL = 1e-6  # s; ground_truth.tum stamps must match stamps.txt to this


def is_sequence(path) -> bool:
    """True when ``path`` is a folder with a ``sequence.yaml``."""
    return (Path(path) / "sequence.yaml").is_file()


def _scan_name(i: int) -> str:
    return f"{i:06d}.npy"


def _check_objects(objects, name: str) -> dict[int, dict]:
    """Validate ``{id: {name: str, class: static|dynamic|ground, ...}}``; keys become ints."""
    if not isinstance(objects, dict):
        raise FormatError(f"{name}: field 'objects' must be a mapping id -> {{name, class}}, "
                          f"got {type(objects).__name__}")
    out: dict[int, dict] = {}
    for key, obj in objects.items():
        try:
            oid = int(key)
            if isinstance(key, bool) or (isinstance(key, float) and key != oid):
                raise ValueError
        except (TypeError, ValueError):
            raise FormatError(f"{name}: field 'objects': id {key!r} is not an integer") from None
        if oid < 0:
            raise FormatError(f"{name}: field 'objects.{oid}': ids must be >= 0 (-1 means 'no object')")
        if not isinstance(obj, dict):
            raise FormatError(f"{name}: field 'objects.{oid}' must be a mapping with name and class")
        if not isinstance(obj.get("name"), str):
            raise FormatError(f"{name}: field 'objects.{oid}.name' must be a string, got {obj.get('name')!r}")
        if obj.get("class") not in OBJECT_CLASSES:
            raise FormatError(f"{name}: field 'objects.{oid}.class' must be one of {list(OBJECT_CLASSES)}, "
                              f"got {obj.get('class')!r}")
        out[oid] = dict(obj)
    return out


def _check_labels(labels, n_points: int, what: str) -> np.ndarray:
    labels = np.asarray(labels)
    if labels.ndim != 1 or len(labels) != n_points:
        raise SequenceError(f"{what}: expected {n_points} labels (one per point), got shape {labels.shape}")
    if not np.issubdtype(labels.dtype, np.integer):
        raise SequenceError(f"{what}: labels must be integers (int32 object id, -1 = none), got {labels.dtype}")
    if len(labels) and (labels.min() < -1 or labels.max() > np.iinfo(np.int32).max):
        raise SequenceError(f"{what}: labels must be -1 or an int32 object id, got range "
                            f"[{labels.min()}, {labels.max()}]")
    return labels.astype(np.int32, copy=False)


class SequenceWriter:
    """Write a sequence folder atomically; use as ``with SequenceWriter(...) as w: w.add(...)``.

    ``sensor`` is the LiDAR geometry, ``source`` free metadata (world, scenario, seed, ...)
    that must be YAML-serialisable. Scans are written to disk as they are added.
    """

    def __init__(self, path, sensor: SensorSpec, source: dict | None = None, overwrite: bool = False,
                 strict_stamps: bool = True):
        self.path = Path(path)
        self.strict_stamps = strict_stamps
        self._true: list[float] = []
        self._faults: dict | None = None
        if not isinstance(sensor, SensorSpec):
            raise SequenceError(f"{self.path}: sensor must be a legosm.sensors.SensorSpec, got {type(sensor).__name__}")
        source = {} if source is None else source
        if not isinstance(source, dict):
            raise SequenceError(f"{self.path}: source must be a dict, got {type(source).__name__}")
        try:
            yaml.safe_dump(source)
        except yaml.YAMLError as e:
            raise SequenceError(f"{self.path}: source is not YAML-serialisable: {e}") from None
        self.sensor, self.source, self.overwrite = sensor, dict(source), overwrite
        self._cm = None
        self._tmp: Path | None = None
        self._stamps: list[float] = []
        self._poses: list[np.ndarray] = []
        self._has_gt: bool | None = None
        self._has_labels: bool | None = None
        self._objects: dict[int, dict] | None = None

    def __len__(self) -> int:
        return len(self._stamps)

    def __enter__(self) -> "SequenceWriter":
        if self._cm is not None:
            raise SequenceError(f"{self.path}: SequenceWriter is already open")
        if self.path.exists() and not self.overwrite:
            raise SequenceError(f"{self.path}: already exists (pass overwrite=True to replace it)")
        if not self.path.parent.is_dir():
            raise SequenceError(f"{self.path.parent}: output parent folder does not exist")
        self._cm = atomic_dir(self.path, overwrite=self.overwrite)
        self._tmp = self._cm.__enter__()
        (self._tmp / "scans").mkdir()
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        cm, self._cm = self._cm, None
        try:
            if exc_type is not None:
                cm.__exit__(exc_type, exc, tb)  # removes the temporary folder
                return False
            try:
                self._finish()
            except BaseException:
                cm.__exit__(*sys.exc_info())
                raise
            try:
                cm.__exit__(None, None, None)  # renames the temporary folder to self.path
            except FileExistsError as e:
                raise SequenceError(str(e)) from None
            return False
        finally:
            self._tmp = None

    def _require_open(self) -> Path:
        if self._tmp is None:
            raise SequenceError(f"{self.path}: SequenceWriter is not open; use 'with SequenceWriter(...) as w:'")
        return self._tmp

    def add(self, scan: np.ndarray, stamp: float, T_world_lidar=None, labels=None, true_stamp=None) -> None:
        """Append one scan with its stamp (s), optional true pose T_world_lidar (4x4) and labels; ``true_stamp``
        (s) when the recorded stamp is faulty (with ``strict_stamps=False``; needs :meth:`set_faults`)."""
        tmp = self._require_open()
        i = len(self._stamps)
        scan = validate_scan(scan, source=f"{self.path}: scan {i}", allow_empty=True)
        stamp = float(stamp)
        if not np.isfinite(stamp):
            raise SequenceError(f"{self.path}: scan {i}: stamp is {stamp}")
        stamp = float(f"{stamp:.9f}")  # the value stamps.txt will hold
        if self.strict_stamps and self._stamps and stamp <= self._stamps[-1]:
            raise SequenceError(f"{self.path}: scan {i}: stamp {stamp:.9f} is not after the previous "
                                f"{self._stamps[-1]:.9f}; stamps must increase strictly")
        has_gt, has_labels = T_world_lidar is not None, labels is not None
        if self._has_gt is not None and has_gt != self._has_gt:
            raise SequenceError(f"{self.path}: scan {i}: T_world_lidar must be given for every scan or for none "
                                f"(scan 0 {'had' if self._has_gt else 'had none'})")
        if self._has_labels is not None and has_labels != self._has_labels:
            raise SequenceError(f"{self.path}: scan {i}: labels must be given for every scan or for none "
                                f"(scan 0 {'had' if self._has_labels else 'had none'})")
        if has_gt:
            T = np.asarray(T_world_lidar, dtype=np.float64)
            if T.shape != (4, 4) or not is_se3(T, atol=1e-5):
                raise TrajectoryError(f"{self.path}: scan {i}: T_world_lidar must be a 4x4 rigid transform, "
                                      f"got shape {T.shape}" + ("" if T.shape != (4, 4) else " (not SE(3))"))
        if has_labels:
            labels = _check_labels(labels, len(scan), f"{self.path}: scan {i}")
            (tmp / "labels").mkdir(exist_ok=True)
            np.save(tmp / "labels" / _scan_name(i), labels, allow_pickle=False)
        np.save(tmp / "scans" / _scan_name(i), scan, allow_pickle=False)
        self._has_gt, self._has_labels = has_gt, has_labels
        self._stamps.append(stamp)
        self._true.append(stamp if true_stamp is None else float(f"{float(true_stamp):.9f}"))
        if has_gt:
            self._poses.append(T)

    def set_faults(self, faults: dict) -> None:
        """The fault record (``faults.yaml``: faults, counts, events); true stamps come from :meth:`add`."""
        self._faults = dict(faults)

    def set_objects(self, objects: dict) -> None:
        """Set the object table ``{id: {name: str, class: static|dynamic|ground}}`` (objects.yaml)."""
        objects = _check_objects(objects, f"{self.path}: objects")
        try:
            yaml.safe_dump(objects)
        except yaml.YAMLError as e:
            raise SequenceError(f"{self.path}: objects are not YAML-serialisable: {e}") from None
        self._objects = objects

    def _finish(self) -> None:
        tmp = self._tmp
        n = len(self._stamps)
        (tmp / "stamps.txt").write_text("".join(f"{t:.9f}\n" for t in self._stamps))
        if self._has_gt:
            true = np.array(self._true)
            if len(np.unique(true)) != len(true):
                raise SequenceError(f"{self.path}: ground truth needs one true time per scan, but the true stamps "
                                    f"repeat (give true_stamp to add() for scans whose recorded stamp is faulty)")
            order = np.argsort(true, kind="stable")
            (tmp / "ground_truth.tum").write_text(format_tum(Trajectory(true[order], np.stack(self._poses)[order])))
        if self._faults is not None or self._true != self._stamps:
            doc = dict(self._faults or {})
            doc["true_stamps"] = [float(f"{t:.9f}") for t in self._true]
            (tmp / "faults.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
        if self._objects is not None:
            (tmp / "objects.yaml").write_text(yaml.safe_dump({"objects": self._objects}, sort_keys=True))
        meta = {
            "format": SEQUENCE_FORMAT,
            "sensor": self.sensor.model_dump(mode="json"),
            "source": self.source,
            "n_scans": n,
            "has_labels": bool(self._has_labels),
            "has_ground_truth": bool(self._has_gt),
        }
        (tmp / "sequence.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))


def _read_faults(path: Path, n: int) -> tuple[dict, np.ndarray]:
    """(fault record, (n,) true stamps) of a ``faults.yaml``."""
    doc = _load_yaml(path)
    if not isinstance(doc, dict) or not isinstance(doc.get("true_stamps"), list):
        raise FormatError(f"{path}: field 'true_stamps': expected a list of {n} stamps (s), one per scan")
    try:
        true = np.array(doc["true_stamps"], dtype=np.float64)
    except (TypeError, ValueError):
        raise FormatError(f"{path}: field 'true_stamps': not all numbers") from None
    if true.ndim != 1 or len(true) != n or not np.all(np.isfinite(true)):
        raise FormatError(f"{path}: field 'true_stamps': expected {n} finite stamps (one per scan), "
                          f"got {true.size}")
    if len(np.unique(true)) != n:
        raise FormatError(f"{path}: field 'true_stamps': stamps repeat (the true clock is strictly increasing)")
    return doc, true


def _load_yaml(path: Path):
    try:
        return yaml.safe_load(path.read_text())
    except yaml.MarkedYAMLError as e:
        line = e.problem_mark.line + 1 if e.problem_mark else "?"
        raise FormatError(f"{path}:{line}: invalid YAML: {e.problem}") from None
    except (yaml.YAMLError, OSError, UnicodeDecodeError) as e:
        raise FormatError(f"{path}: cannot read YAML: {e}") from None


def _pydantic_message(err: pydantic.ValidationError, prefix: str) -> str:
    first = err.errors()[0]
    loc = ".".join(str(p) for p in (prefix, *first["loc"]))
    more = len(err.errors()) - 1
    return f"field '{loc}': {first['msg']}" + (f" (got {first['input']!r})" if first["loc"] else "") + \
        (f" (and {more} more error(s))" if more else "")


class SequenceReader:
    """A sequence folder as a :class:`~legosm.io.source.ScanSource` (scans loaded on demand).

    Attributes: ``stamps`` (N,) float64 s, ``sensor`` (SensorSpec), ``source`` (dict),
    ``ground_truth`` (Trajectory of T_world_lidar, or None), ``objects`` (dict or None),
    ``has_labels``. ``nonfinite="keep"`` passes NaN/inf points through instead of raising.
    """

    def __init__(self, path, nonfinite: str = "error"):
        self._allow_nonfinite = nonfinite_allowed(nonfinite)
        self.path = Path(path)
        if not self.path.is_dir():
            raise SequenceError(f"{self.path}: no such sequence folder")
        meta_path = self.path / "sequence.yaml"
        if not meta_path.is_file():
            raise SequenceError(f"{self.path}: not a sequence folder (no sequence.yaml)")
        meta = _load_yaml(meta_path)
        name = str(meta_path)
        if not isinstance(meta, dict):
            raise FormatError(f"{name}: expected a mapping with keys {list(_KEYS)}, got {type(meta).__name__}")
        missing = [k for k in _REQUIRED if k not in meta]
        if missing:
            raise FormatError(f"{name}: missing required field(s) {missing}")
        unknown = sorted(set(meta) - set(_KEYS), key=str)
        if unknown:
            raise FormatError(f"{name}: unknown field(s) {unknown}; valid fields are {list(_KEYS)}")
        if meta["format"] != SEQUENCE_FORMAT:
            raise FormatError(f"{name}: field 'format': expected {SEQUENCE_FORMAT!r}, got {meta['format']!r}")
        n = meta["n_scans"]
        if not isinstance(n, int) or isinstance(n, bool) or n < 0:
            raise FormatError(f"{name}: field 'n_scans': expected an integer >= 0, got {n!r}")
        for key in ("has_labels", "has_ground_truth"):
            if not isinstance(meta[key], bool):
                raise FormatError(f"{name}: field '{key}': expected true or false, got {meta[key]!r}")
        if not isinstance(meta["sensor"], dict):
            raise FormatError(f"{name}: field 'sensor': expected a mapping of SensorSpec fields, "
                              f"got {type(meta['sensor']).__name__}")
        try:
            self.sensor = SensorSpec.model_validate(meta["sensor"])
        except pydantic.ValidationError as e:
            raise FormatError(f"{name}: {_pydantic_message(e, 'sensor')}") from None
        source = meta.get("source") or {}
        if not isinstance(source, dict):
            raise FormatError(f"{name}: field 'source': expected a mapping, got {type(source).__name__}")
        self.source: dict = source
        self.has_labels: bool = meta["has_labels"]

        stamps_path = self.path / "stamps.txt"
        if not stamps_path.is_file():
            raise SequenceError(f"{stamps_path}: missing (one stamp per scan)")
        try:
            text = stamps_path.read_text()
        except (OSError, UnicodeDecodeError) as e:
            raise FormatError(f"{stamps_path}: cannot read: {e}") from None
        values, lines = rows_from_text(text, str(stamps_path), 1, "t")
        self.stamps = values[:, 0].copy()
        self.faults: dict | None = None
        self.true_stamps = self.stamps
        """(N,) s: when each scan was really taken (the recorded ``stamps`` unless ``faults.yaml`` says)."""
        faults_path = self.path / "faults.yaml"
        if faults_path.is_file():
            self.faults, self.true_stamps = _read_faults(faults_path, len(self.stamps))

        scan_dir = self.path / "scans"
        files = sorted(p.name for p in scan_dir.glob("*.npy")) if scan_dir.is_dir() else []
        if not (n == len(self.stamps) == len(files)):
            raise SequenceError(f"{self.path}: scan counts disagree: sequence.yaml n_scans={n}, "
                                f"stamps.txt has {len(self.stamps)} stamps, scans/ has {len(files)} .npy files")
        expected = [_scan_name(i) for i in range(n)]
        if files != expected:
            bad = next(e for e, f in zip(expected, files) if e != f)
            raise SequenceError(f"{scan_dir / bad}: missing (scans must be numbered 000000.npy ... "
                                f"{_scan_name(n - 1)})")

        if self.has_labels:
            label_dir = self.path / "labels"
            lfiles = sorted(p.name for p in label_dir.glob("*.npy")) if label_dir.is_dir() else []
            if lfiles != expected:
                raise SequenceError(f"{label_dir}: has_labels is true but labels/ holds {len(lfiles)} of the "
                                    f"{n} files 000000.npy ...")

        gt_path = self.path / "ground_truth.tum"
        self.ground_truth: Trajectory | None = None
        if meta["has_ground_truth"]:
            if not gt_path.is_file():
                raise SequenceError(f"{gt_path}: missing but sequence.yaml says has_ground_truth: true")
            gt = read_tum(gt_path)
            timing = np.sort(self.true_stamps)
            if len(gt) != n or not np.allclose(gt.stamps, timing, rtol=0, atol=_STAMP_ATOL):
                what = "true_stamps of faults.yaml" if self.faults is not None else "stamps of stamps.txt"
                raise SequenceError(f"{gt_path}: {len(gt)} poses whose stamps do not match the {n} {what} "
                                    f"(one pose per scan stamp expected)")
            self.ground_truth = gt
        elif gt_path.exists():
            raise SequenceError(f"{gt_path}: present but sequence.yaml says has_ground_truth: false")

        obj_path = self.path / "objects.yaml"
        self.objects: dict[int, dict] | None = None
        if obj_path.is_file():
            doc = _load_yaml(obj_path)
            if not isinstance(doc, dict) or "objects" not in doc:
                raise FormatError(f"{obj_path}: expected a mapping with key 'objects'")
            self.objects = _check_objects(doc["objects"] or {}, str(obj_path))

    def __len__(self) -> int:
        return len(self.stamps)

    def true_poses(self) -> np.ndarray | None:
        """(N, 4, 4) true T_world_lidar of every scan in file order (at ``true_stamps``), or None."""
        gt = self.ground_truth
        if gt is None:
            return None
        if self.faults is None:
            return gt.poses
        return gt.poses[np.searchsorted(gt.stamps, self.true_stamps - _STAMP_ATOL)]

    def _index(self, i) -> int:
        i = int(i)
        if not -len(self) <= i < len(self):
            raise IndexError(f"scan index {i} out of range for {len(self)} scans in {self.path}")
        return i % len(self)

    @staticmethod
    def _load(path: Path) -> np.ndarray:
        try:
            return np.load(path, allow_pickle=False)
        except FileNotFoundError:
            raise SequenceError(f"{path}: missing") from None
        except (ValueError, EOFError, OSError) as e:
            raise FormatError(f"{path}: cannot load .npy (truncated or corrupt?): {e}") from None

    def __getitem__(self, i: int) -> np.ndarray:
        """Scan ``i`` (Scan array, lidar frame), validated."""
        path = self.path / "scans" / _scan_name(self._index(i))
        return validate_scan(self._load(path), source=str(path), allow_empty=True,
                             allow_nonfinite=self._allow_nonfinite)

    def labels(self, i: int) -> np.ndarray | None:
        """(N,) int32 object ids of scan ``i`` (-1 = none), or None without labels."""
        if not self.has_labels:
            return None
        i = self._index(i)
        path = self.path / "labels" / _scan_name(i)
        n_points = len(self[i])
        return _check_labels(self._load(path), n_points, str(path))

    def __iter__(self):
        return (self[i] for i in range(len(self)))

    def __repr__(self) -> str:
        return f"SequenceReader({str(self.path)!r}, n_scans={len(self)}, sensor={self.sensor.name!r})"


def write_sequence(source, path, *, sensor: SensorSpec | None = None, overwrite: bool = False,
                   ground_truth: bool = True, info: dict | None = None) -> Path:
    """Copy any :class:`~legosm.io.source.ScanSource` into a sequence folder at ``path``.

    ``sensor`` overrides ``source.sensor`` (one of them is required). With
    ``ground_truth=True`` the source's ground truth is written at each scan stamp
    (interpolated when its stamps differ; it must cover the scans' time span).
    ``info`` becomes the ``source`` block of sequence.yaml.
    """
    path = Path(path)
    sensor = sensor if sensor is not None else source.sensor
    if len(source.stamps) != len(source):
        raise SequenceError(f"{path}: source has {len(source)} scans but {len(source.stamps)} stamps")
    if sensor is None:
        raise SequenceError(f"{path}: the source does not know its LiDAR; pass a sensor "
                            f"(CLI: --sensor PRESET or auto)")
    stamps = np.asarray(source.stamps, dtype=np.float64)
    gt = source.ground_truth if ground_truth else None
    poses = None if gt is None else poses_at(gt, stamps, str(path))
    with SequenceWriter(path, sensor, info, overwrite=overwrite) as w:
        for i, scan in zip(range(len(source)), source):  # iterate: one pass over bags
            w.add(scan, stamps[i], None if poses is None else poses[i])
        if len(w) != len(source):
            raise SequenceError(f"{path}: the source yielded {len(w)} of its {len(source)} scans")
    return path
