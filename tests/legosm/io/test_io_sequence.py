"""Sequence folders: round trip, atomic writing, and clear errors on corrupt folders."""
from __future__ import annotations

import shutil

import numpy as np
import pytest
import yaml

from legosm.errors import FormatError, ScanError, SequenceError, TrajectoryError
from legosm.io.sequence import SequenceReader, SequenceWriter, write_sequence
from legosm.io.source import ScanSource
from legosm.types import SCAN_DTYPE


def test_round_trip(make_sequence, vlp16):
    path, scans, traj, labels = make_sequence()
    r = SequenceReader(path)
    assert isinstance(r, ScanSource)
    assert len(r) == 4 and r.sensor == vlp16 and r.has_labels
    assert r.source == {"world": "box_room", "scenario": "unit", "seed": 7}
    for i in range(4):
        assert r[i].dtype == SCAN_DTYPE and r[i].tobytes() == scans[i].tobytes()
        lab = r.labels(i)
        assert lab.dtype == np.int32 and np.array_equal(lab, labels[i])
    assert len(r[1]) == 0  # empty scans are legal
    assert [s.tobytes() for s in r] == [s.tobytes() for s in scans]
    assert r[-1].tobytes() == scans[-1].tobytes()
    np.testing.assert_allclose(r.stamps, traj.stamps, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.ground_truth.poses, traj.poses, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(r.ground_truth.stamps, r.stamps)
    assert r.objects == {0: {"name": "floor", "class": "ground"}, 1: {"name": "wall", "class": "static"},
                         2: {"name": "walker", "class": "dynamic"}}
    meta = yaml.safe_load((path / "sequence.yaml").read_text())
    assert meta["format"] == "legosm-sequence/1" and meta["n_scans"] == 4
    assert meta["has_labels"] is True and meta["has_ground_truth"] is True
    with pytest.raises(IndexError):
        r[4]


def test_without_optional_files(make_sequence):
    path, scans, _, _ = make_sequence(labels=False, gt=False, objects=False)
    r = SequenceReader(path)
    assert r.ground_truth is None and r.objects is None and r.labels(0) is None
    assert sorted(p.name for p in path.iterdir()) == ["scans", "sequence.yaml", "stamps.txt"]


def test_writer_checks(tmp_path, vlp16, make_scan_random):
    s = make_scan_random(10)
    with pytest.raises(SequenceError, match="stamp .* not after"):
        with SequenceWriter(tmp_path / "a", vlp16) as w:
            w.add(s, 1.0)
            w.add(s, 1.0)
    with pytest.raises(SequenceError, match="T_world_lidar must be given for every scan or for none"):
        with SequenceWriter(tmp_path / "b", vlp16) as w:
            w.add(s, 0.0, np.eye(4))
            w.add(s, 0.1)
    with pytest.raises(TrajectoryError, match="scan 0: T_world_lidar"):
        with SequenceWriter(tmp_path / "c", vlp16) as w:
            w.add(s, 0.0, 2 * np.eye(4))
    with pytest.raises(SequenceError, match="expected 10 labels"):
        with SequenceWriter(tmp_path / "d", vlp16) as w:
            w.add(s, 0.0, labels=np.zeros(9, np.int32))
    with pytest.raises(SequenceError, match="labels must be integers"):
        with SequenceWriter(tmp_path / "e", vlp16) as w:
            w.add(s, 0.0, labels=np.zeros(10))
    bad = s.copy()
    bad["y"][3] = np.nan
    with pytest.raises(ScanError, match="scan 0: field 'y'"):
        with SequenceWriter(tmp_path / "f", vlp16) as w:
            w.add(bad, 0.0)
    with pytest.raises(FormatError, match="objects.1.class"):
        SequenceWriter(tmp_path / "g", vlp16).set_objects({1: {"name": "x", "class": "wobbly"}})
    with pytest.raises(SequenceError, match="not open"):
        SequenceWriter(tmp_path / "h", vlp16).add(s, 0.0)
    assert list(tmp_path.iterdir()) == []  # every failed writer left nothing behind


def test_exception_leaves_nothing(tmp_path, vlp16, make_scan_random):
    with pytest.raises(KeyboardInterrupt):
        with SequenceWriter(tmp_path / "seq", vlp16) as w:
            w.add(make_scan_random(50), 0.0)
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_existing_path(make_sequence, vlp16, make_scan_random):
    path, *_ = make_sequence()
    with pytest.raises(SequenceError, match="already exists"):
        SequenceWriter(path, vlp16).__enter__()
    with SequenceWriter(path, vlp16, overwrite=True) as w:
        w.add(make_scan_random(5), 3.0)
    r = SequenceReader(path)
    assert len(r) == 1 and r.ground_truth is None and r.objects is None
    assert [p.name for p in path.parent.iterdir()] == ["seq"]


class _ListSource:
    def __init__(self, scans, stamps, sensor, gt=None):
        self.scans, self.stamps, self.sensor, self.ground_truth = scans, np.asarray(stamps), sensor, gt

    def __len__(self):
        return len(self.scans)

    def __getitem__(self, i):
        return self.scans[i]


def test_write_sequence_from_source(tmp_path, vlp16, make_scan_random, make_trajectory):
    gt = make_trajectory(6)
    scans = [make_scan_random(20) for _ in range(4)]
    stamps = np.linspace(gt.stamps[1], gt.stamps[-2], 4)  # ground truth is interpolated
    src = _ListSource(scans, stamps, vlp16, gt)
    assert isinstance(src, ScanSource)
    r = SequenceReader(write_sequence(src, tmp_path / "s"))
    np.testing.assert_allclose(r.ground_truth.poses, gt.interpolate(stamps), atol=1e-9)
    with pytest.raises(SequenceError, match="does not know its LiDAR"):
        write_sequence(_ListSource(scans, stamps, None), tmp_path / "t")
    with pytest.raises(SequenceError, match="ground truth covers"):
        write_sequence(_ListSource(scans, stamps + 100, vlp16, gt), tmp_path / "u")


# ---------------------------------------------------------------- corrupt folders

def _edit_meta(path, **changes):
    meta = yaml.safe_load((path / "sequence.yaml").read_text())
    for k, v in changes.items():
        if v is None:
            del meta[k]
        elif isinstance(v, dict) and isinstance(meta.get(k), dict):
            meta[k].update(v)
        else:
            meta[k] = v
    (path / "sequence.yaml").write_text(yaml.safe_dump(meta))


def test_truncated_npy(make_sequence):
    path, *_ = make_sequence()
    f = path / "scans" / "000002.npy"
    f.write_bytes(f.read_bytes()[:-100])
    r = SequenceReader(path)
    r[0]
    with pytest.raises(FormatError, match="000002.npy: cannot load"):
        r[2]
    f.write_bytes(b"\x93NUMPY garbage")
    with pytest.raises(FormatError, match="000002.npy"):
        r[2]


def test_nan_points_and_wrong_dtype(make_sequence):
    path, scans, *_ = make_sequence()
    bad = scans[0].copy()
    bad["z"][5] = np.nan
    np.save(path / "scans" / "000000.npy", bad)
    r = SequenceReader(path)
    with pytest.raises(ScanError, match=r"000000.npy: field 'z' has 1 NaN"):
        r[0]
    np.save(path / "scans" / "000000.npy", np.zeros((10, 4), np.float32))
    with pytest.raises(ScanError, match="000000.npy: expected a structured array"):
        r[0]


def test_labels_length_mismatch(make_sequence):
    path, *_ = make_sequence()
    np.save(path / "labels" / "000000.npy", np.zeros(3, np.int32))
    with pytest.raises(SequenceError, match="labels/000000.npy: expected 300 labels"):
        SequenceReader(path).labels(0)


@pytest.mark.parametrize("changes, needle", [
    ({"n_scans": None}, r"sequence.yaml: missing required field\(s\) \['n_scans'\]"),
    ({"format": "legosm-sequence/9"}, r"sequence.yaml: field 'format'"),
    ({"sensor": {"rings": 0}}, r"sequence.yaml: field 'sensor.rings'"),
    ({"sensor": {"rings": 15}}, r"sequence.yaml: field 'sensor'.*elevations_deg has 16 values"),
    ({"has_labels": "yes"}, r"sequence.yaml: field 'has_labels'"),
    ({"bogus": 1}, r"sequence.yaml: unknown field\(s\) \['bogus'\]"),
])
def test_bad_sequence_yaml(make_sequence, changes, needle):
    path, *_ = make_sequence()
    _edit_meta(path, **changes)
    with pytest.raises(FormatError, match=needle):
        SequenceReader(path)


def test_unparsable_yaml(make_sequence):
    path, *_ = make_sequence()
    (path / "sequence.yaml").write_text("format: [legosm\nsensor: {")
    with pytest.raises(FormatError, match="sequence.yaml:.*invalid YAML"):
        SequenceReader(path)


def test_scan_count_mismatch(make_sequence):
    path, *_ = make_sequence()
    (path / "scans" / "000003.npy").unlink()
    with pytest.raises(SequenceError, match="n_scans=4, stamps.txt has 4 stamps, scans/ has 3"):
        SequenceReader(path)
    shutil.copy(path / "scans" / "000002.npy", path / "scans" / "000005.npy")
    with pytest.raises(SequenceError, match="000003.npy: missing"):
        SequenceReader(path)


def test_missing_files(make_sequence, tmp_path):
    with pytest.raises(SequenceError, match="no such sequence folder"):
        SequenceReader(tmp_path / "nope")
    path, *_ = make_sequence()
    (path / "ground_truth.tum").unlink()
    with pytest.raises(SequenceError, match="ground_truth.tum: missing"):
        SequenceReader(path)
    (path / "sequence.yaml").unlink()
    with pytest.raises(SequenceError, match="no sequence.yaml"):
        SequenceReader(path)


def test_ground_truth_mismatch(make_sequence):
    path, *_ = make_sequence()
    lines = (path / "ground_truth.tum").read_text().splitlines()
    (path / "ground_truth.tum").write_text("\n".join(lines[:-1]) + "\n")
    with pytest.raises(SequenceError, match="ground_truth.tum: 3 poses"):
        SequenceReader(path)
