"""Recordings whose clock failed run to the end (issue 23): a sequence folder and ROS 1 / 2 bags with stamps that
repeat or go backwards are ordered, dropped and counted by the ingest, never refused whole; the outputs name the
source's scans."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from legosm.io.rosbag import RosbagSource, write_rosbag
from legosm.io.sequence import SequenceReader, SequenceWriter
from legosm.lie import se3_exp
from legosm.runner import run_slam
from legosm.sensors import sensor_preset

_spec = importlib.util.spec_from_file_location("synthetic", Path(__file__).parent / "synthetic.py")
synthetic = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(synthetic)

V = sensor_preset("vlp16")
STEP = se3_exp(np.array([0.06, 0.0, 0.0, 0.0, 0.0, np.radians(0.3)]))
N = 30


def bad_clock() -> list[float]:
    s = [100.0 + 0.1 * i for i in range(N)]
    s[10], s[11] = s[11], s[10]          # a late scan
    s[20] = s[19]                        # a repeated stamp
    for i in range(25, N):               # the clock steps back 3 s and runs on
        s[i] -= 3.0
    return s


@pytest.fixture(scope="module")
def sequence(tmp_path_factory):
    path = tmp_path_factory.mktemp("clock") / "seq"
    T = np.eye(4)
    with SequenceWriter(path, V, {"world": "synthetic box room"}, strict_stamps=False) as w:
        for i, t in enumerate(bad_clock()):
            w.add(synthetic.cast(V, T, STEP, noise_m=0.005, seed=i), t, T_world_lidar=T, true_stamp=100.0 + 0.1 * i)
            T = T @ STEP
    return path


def test_the_strict_writer_still_refuses_unordered_stamps(tmp_path):
    from legosm.errors import SequenceError

    with pytest.raises(SequenceError, match="not after"):
        with SequenceWriter(tmp_path / "s", V) as w:
            w.add(synthetic.cast(V, np.eye(4), STEP, seed=0), 1.0)
            w.add(synthetic.cast(V, np.eye(4), STEP, seed=1), 1.0)


def test_a_sequence_with_a_failed_clock_runs_to_the_end(sequence, tmp_path):
    seq = SequenceReader(sequence)
    assert np.any(np.diff(seq.stamps) <= 0)
    res = run_slam(seq, tmp_path / "out", progress=False)
    c = res.counters
    assert c["ingest_reordered"] == 1 and c["ingest_dropped_duplicate"] == 1 and c["ingest_clock_resets"] == 1
    assert len(res.trajectory) == N - 1 and np.all(np.diff(res.trajectory.stamps) > 0)
    # the rows name the source's scans: 11 before 10, 20 (the repeat) missing
    idx = res.source_index.tolist()
    assert idx[10:12] == [11, 10] and 20 not in idx
    rows = (tmp_path / "out" / "scans.csv").read_text().splitlines()
    assert [int(r.split(",")[0]) for r in rows[1:]] == idx
    # ... and the poses are right: the box room's truth, scan by scan
    true = seq.true_poses()
    err = np.linalg.norm(res.trajectory.poses[:, :3, 3] - true[idx][:, :3, 3], axis=1)
    assert err.max() < 0.05, err


@pytest.mark.parametrize("version", [1, 2])
def test_a_bag_with_a_repeated_header_stamp_runs_to_the_end(sequence, tmp_path, version):
    bag = write_rosbag(SequenceReader(sequence), tmp_path / ("b.bag" if version == 1 else "b"), version=version)
    src = RosbagSource(bag)
    assert np.any(np.diff(src.stamps) <= 0)
    res = run_slam(src, None, progress=False)
    assert len(res.trajectory) == len(src) - res.counters["ingest_dropped_duplicate"] > 0
    assert res.counters["ingest_dropped_duplicate"] >= 1
