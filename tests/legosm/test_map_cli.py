"""``legosm slam`` writes the map products; ``legosm map`` rebuilds them with other parameters (synthetic box room)."""
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from legosm.cli import main
from legosm.io.mapserver import OCCUPIED, read_map_server
from legosm.io.pcd import read_pcd
from legosm.io.sequence import SequenceWriter
from legosm.io.tum import read_tum
from legosm.lie import se3_exp
from legosm.maps import MAP_FILES, MapKeyframes
from legosm.maps.octomap import read_bt
from legosm.sensors import sensor_preset

_spec = importlib.util.spec_from_file_location("synthetic", Path(__file__).parent / "synthetic.py")
synthetic = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(synthetic)

VLP16 = sensor_preset("vlp16")
N = 30
STEP = se3_exp(np.array([0.06, 0.0, 0.0, 0.0, 0.0, np.radians(0.3)]))
START = se3_exp(np.array([1.0, -0.5, 0.0, 0.0, 0.0, 0.1]))


@pytest.fixture(scope="module")
def slam_out(tmp_path_factory):
    """N scans of the box room (floor z = -0.8 m, lidar frame = world at scan 0), SLAM with --initial-pose gt."""
    root = tmp_path_factory.mktemp("mapcli")
    seq = root / "sequence"
    T = np.eye(4)
    with SequenceWriter(seq, VLP16, source={"world": "synthetic box room"}) as w:
        for i in range(N):
            w.add(synthetic.cast(VLP16, T, STEP, noise_m=0.005, seed=i), 0.1 * i, T_world_lidar=START @ T)
            T = T @ STEP
    out = root / "slam"
    assert main(["slam", str(seq), "--out", str(out), "--quiet", "--loop", "none", "--initial-pose", "gt"]) == 0
    return seq, out


def test_slam_writes_map_products_in_the_initial_pose_frame(slam_out):
    seq, out = slam_out
    for f in MAP_FILES + ("map_keyframes.npz",):
        assert (out / f).is_file(), f
    est = read_tum(out / "trajectory.tum")
    assert np.allclose(est.poses[0], START, atol=1e-9)  # anchored at the first true pose
    kf = MapKeyframes.load(out / "map_keyframes.npz")
    assert len(kf) >= 2
    pts = read_pcd(out / "map.pcd")
    room_world = (np.linalg.inv(START) @ np.c_[pts, np.ones(len(pts))].T).T[:, :3]  # back to the room frame
    lo, hi = synthetic.ROOM
    assert np.all(room_world > lo - 0.1) and np.all(room_world < hi + 0.1)
    grid = read_map_server(out / "grid.yaml")
    assert (grid.data == OCCUPIED).sum() > 100
    assert read_bt(out / "octomap.bt").getNumLeafNodes() > 0
    timing = json.loads((out / "timing.json").read_text())
    assert timing["maps"]["bytes"]["map.pcd"] == (out / "map.pcd").stat().st_size


def test_map_rebuilds_with_other_parameters(slam_out, tmp_path, capsys):
    _, out = slam_out
    before = read_map_server(out / "grid.yaml")
    cfg = tmp_path / "coarse.yaml"
    cfg.write_text("maps: {octomap: {resolution_m: 0.1}, grid: {resolution_m: 0.1}}\n")
    assert main(["map", str(out), "--config", str(cfg), "--quiet"]) == 0
    after = read_map_server(out / "grid.yaml")
    assert after.resolution == pytest.approx(0.1) and before.resolution == pytest.approx(0.05)
    assert abs(read_bt(out / "octomap.bt").getResolution() - 0.1) < 1e-9
    doc = yaml.safe_load((out / "config.yaml").read_text())
    assert doc["slam"]["maps"]["grid"]["resolution_m"] == pytest.approx(0.1)
    assert "wrote" in capsys.readouterr().out


def test_map_errors_are_one_line(slam_out, tmp_path, capsys):
    _, out = slam_out
    assert main(["map", str(tmp_path / "missing")]) == 1
    assert "no such run folder" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("maps: {grid: {band_m: [1.0, 0.5]}}\n")
    assert main(["map", str(out), "--config", str(bad), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "band_m" in err and len(err.strip().splitlines()) == 1
    empty = tmp_path / "run"
    empty.mkdir()
    (empty / "config.yaml").write_text(yaml.safe_dump({"slam": {}}))
    assert main(["map", str(empty), "--quiet"]) == 1
    assert "map_keyframes.npz" in capsys.readouterr().err


def test_initial_pose_option_is_checked(slam_out, tmp_path, capsys):
    seq, _ = slam_out
    assert main(["slam", str(seq), "--out", str(tmp_path / "o"), "--quiet", "--initial-pose", "1 2 3"]) == 1
    assert "7 finite numbers" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_no_maps_skips_the_products(slam_out, tmp_path):
    seq, _ = slam_out
    out = tmp_path / "nomaps"
    assert main(["slam", str(seq), "--out", str(out), "--quiet", "--loop", "none", "--no-maps", "--limit", "5"]) == 0
    assert (out / "trajectory.tum").is_file() and not (out / "map.pcd").exists()
