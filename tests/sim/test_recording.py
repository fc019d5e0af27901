"""Rerun recordings: a tiny synthetic sequence written to run.rrd and read back; the viewer command."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from legosm.errors import LegosmError
from legosm.io.loops import LoopRecords
from legosm.io.mapserver import FREE, OCCUPIED, OccupancyGrid
from legosm.io.sequence import SequenceReader, SequenceWriter
from legosm.sensors import sensor_preset
from legosm.types import Trajectory, make_scan
from sim.bench.recording import RRD_NAME, entity_paths, open_viewer, resolve_rrd, write_recording

N_SCANS, N_POINTS = 5, 300


@pytest.fixture
def sequence(tmp_path):
    rng = np.random.default_rng(0)
    path = tmp_path / "seq"
    with SequenceWriter(path, sensor_preset("vlp16"), source={"world": "synthetic"}) as w:
        for i in range(N_SCANS):
            T = np.eye(4)
            T[:3, 3] = (0.5 * i, 0.0, 0.7)
            xyz = rng.uniform(-5.0, 5.0, (N_POINTS, 3))
            w.add(make_scan(xyz, intensity=rng.random(N_POINTS)), 0.1 * i + 0.5, T)
    return SequenceReader(path)


def _estimate(seq):
    poses = seq.ground_truth.poses.copy()
    poses[:, 1, 3] += 0.01 * np.arange(len(poses))
    return Trajectory(seq.stamps, poses)


def _grid():
    data = np.full((40, 60), FREE, dtype=np.int8)
    data[[0, -1], :] = OCCUPIED
    return OccupancyGrid(data, 0.05, (-1.0, -1.0))


def test_write_recording_and_read_back(tmp_path, sequence):
    est = _estimate(sequence)
    loops = LoopRecords(np.array([4, 3]), np.array([0, 1]), np.array(["euclidean"] * 2), np.zeros(2), np.zeros(2),
                        np.zeros(2), np.zeros(2), np.tile(np.eye(4), (2, 1, 1)))
    calls = []
    out = write_recording(tmp_path / RRD_NAME, sequence, est, odometry=sequence.ground_truth, loops=loops,
                          loop_true=[True, False], map_xyz=np.random.default_rng(1).uniform(-5, 5, (1000, 3)),
                          grid=_grid(), truth_grid=_grid(), voxel_m=0.5, progress=lambda i, n: calls.append((i, n)))
    assert out == tmp_path / RRD_NAME
    assert out.is_file() and out.stat().st_size > 1000
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temporary left behind
    assert calls == [(i, N_SCANS) for i in range(1, N_SCANS + 1)]
    paths = set(entity_paths(out))
    expected = {"/world", "/world/scan", "/world/lidar", "/world/estimate/so_far", "/world/truth/so_far",
                "/world/truth/path", "/world/estimate/path", "/world/odometry/path", "/world/loops", "/world/map",
                "/world/grid/built", "/world/grid/truth", "/grids/built", "/grids/truth"}
    assert expected <= paths, expected - paths


def test_write_recording_minimal_with_stride(tmp_path, sequence):
    from rerun.chunk import RrdReader

    out = write_recording(tmp_path / "x.rrd", str(sequence.path), _estimate(sequence), scan_stride=2)
    paths = set(entity_paths(out))
    assert {"/world/scan", "/world/estimate/path", "/world/truth/path"} <= paths
    assert not paths & {"/world/loops", "/world/map", "/grids/built", "/world/odometry/path"}
    # The footer is written: the lazy (manifest) reader opens the file; scans 0, 2, 4 on the "scan" timeline.
    store = RrdReader(out).store()
    rows = [line for line in store.summary().splitlines() if line.startswith("/world/scan ")]
    assert sum(int(line.split("rows=")[1].split()[0]) for line in rows) == 3


def test_write_recording_skips_scans_without_a_pose(tmp_path, sequence):
    est = _estimate(sequence)
    short = Trajectory(est.stamps[1:4], est.poses[1:4])
    calls = []
    write_recording(tmp_path / "y.rrd", sequence, short, progress=lambda i, n: calls.append((i, n)))
    assert calls[-1] == (3, 3)


def test_open_viewer_dry_run_and_missing(tmp_path):
    rrd = tmp_path / RRD_NAME
    rrd.write_bytes(b"placeholder")
    cmd = open_viewer(tmp_path, dry_run=True)
    assert cmd[-1] == str(rrd)
    assert cmd[0] in (str(Path(sys.executable).parent / "rerun"), sys.executable)
    assert open_viewer(rrd, dry_run=True)[-1] == str(rrd)
    assert resolve_rrd(rrd) == rrd
    missing = tmp_path / "nope"
    with pytest.raises(LegosmError, match=str(missing / RRD_NAME)):
        open_viewer(missing, dry_run=True)
    with pytest.raises(LegosmError, match="other.rrd"):
        open_viewer(tmp_path / "other.rrd", dry_run=True)
