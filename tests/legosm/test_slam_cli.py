"""``legosm slam`` end to end on a synthetic sequence (analytic box room, known straight motion)."""
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from legosm.cli import main
from legosm.config import LegoSMConfig, load_config
from legosm.errors import ConfigError
from legosm.io.loops import read_loops_csv
from legosm.io.sequence import SequenceWriter
from legosm.io.tum import read_tum
from legosm.lie import se3_exp
from legosm.sensors import sensor_preset

_spec = importlib.util.spec_from_file_location("synthetic", Path(__file__).parent / "synthetic.py")
synthetic = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(synthetic)

VLP16 = sensor_preset("vlp16")
N = 30
STEP = se3_exp(np.array([0.06, 0.0, 0.0, 0.0, 0.0, np.radians(0.3)]))  # per sweep: 0.6 m/s, 3 deg/s


@pytest.fixture(scope="module")
def sequence(tmp_path_factory):
    """N distorted scans of the box room while driving forward and turning slowly, with truth."""
    path = tmp_path_factory.mktemp("seq") / "sequence"
    T = np.eye(4)
    with SequenceWriter(path, VLP16, source={"world": "synthetic box room"}) as w:
        for i in range(N):
            w.add(synthetic.cast(VLP16, T, STEP, noise_m=0.005, seed=i), 0.1 * i, T_world_lidar=T)
            T = T @ STEP
    return path


def run(args, capsys):
    code = main(args)
    err = capsys.readouterr().err
    return code, err


def test_slam_writes_every_output_and_tracks_the_motion(sequence, tmp_path, capsys):
    """Measured end error 0.07 m of 1.73 m: this analytic room shows the known surf-map bias
    toward the keyframe (see test_pipeline_sensors); the bound is measured + margin."""
    out = tmp_path / "slam"
    code, err = run(["slam", str(sequence), "--out", str(out), "--quiet", "--loop", "none"], capsys)
    assert code == 0, err
    for f in ("trajectory.tum", "odometry.tum", "loops.csv", "scans.csv", "timing.json", "config.yaml"):
        assert (out / f).is_file(), f
    est = read_tum(out / "trajectory.tum")
    assert len(est) == N
    T_true = np.linalg.matrix_power(STEP, N - 1)
    assert np.linalg.norm(est.poses[-1][:3, 3] - T_true[:3, 3]) < 0.10
    timing = json.loads((out / "timing.json").read_text())
    assert timing["scans"] == N and timing["scans_per_s"] > 0
    assert {"projection", "segmentation", "features", "odometry", "mapping", "total"} <= set(timing["stages"])
    assert len(read_loops_csv(out / "loops.csv")) == 0  # a straight line: no loop
    assert LegoSMConfig.model_validate(__import__("yaml").safe_load((out / "config.yaml").read_text())["slam"])


def test_same_input_gives_the_same_trajectory(sequence, tmp_path, capsys):
    for name in ("a", "b"):
        assert run(["slam", str(sequence), "--out", str(tmp_path / name), "--quiet"], capsys)[0] == 0
    assert (tmp_path / "a" / "trajectory.tum").read_bytes() == (tmp_path / "b" / "trajectory.tum").read_bytes()


def _copy(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst)
    return dst


def test_nan_points_are_dropped_and_empty_scans_skipped(sequence, tmp_path, capsys):
    seq = _copy(sequence, tmp_path / "seq")
    scan = np.load(seq / "scans" / "000005.npy")
    scan["x"][:7] = np.nan
    scan["z"][7:10] = np.inf
    np.save(seq / "scans" / "000005.npy", scan)
    np.save(seq / "scans" / "000010.npy", scan[:0])
    out = tmp_path / "slam"
    code, err = run(["slam", str(seq), "--out", str(out), "--quiet"], capsys)
    assert code == 0, err
    counters = json.loads((out / "timing.json").read_text())["counters"]
    assert counters["dropped_nonfinite"] == 10
    assert counters["skipped_scans"] == 1
    assert "dropped 10 NaN/inf points" in err and "1 empty scans skipped" in err
    est = read_tum(out / "trajectory.tum")
    assert len(est) == N and np.all(np.isfinite(est.poses))
    # the skipped scan's pose is extrapolated with the motion model (one 6 cm step on), not frozen at the last one
    step = np.linalg.norm(est.poses[10][:3, 3] - est.poses[9][:3, 3])
    prev = np.linalg.norm(est.poses[9][:3, 3] - est.poses[8][:3, 3])
    assert step > 0.5 * np.linalg.norm(STEP[:3, 3]) and abs(step - prev) < 0.02, (step, prev)


def test_missing_time_field_is_derived_from_azimuth_and_reported(sequence, tmp_path, capsys):
    seq = _copy(sequence, tmp_path / "seq")
    for f in sorted((seq / "scans").glob("*.npy")):
        s = np.load(f)
        s["time"] = 0.0
        np.save(f, s)
    out = tmp_path / "slam"
    code, err = run(["slam", str(seq), "--out", str(out), "--quiet"], capsys)
    assert code == 0, err
    assert json.loads((out / "timing.json").read_text())["counters"]["time_from_azimuth"] == N
    assert "no per-point time: derived from azimuth" in err
    est = read_tum(out / "trajectory.tum")
    T_true = np.linalg.matrix_power(STEP, N - 1)
    assert np.linalg.norm(est.poses[-1][:3, 3] - T_true[:3, 3]) < 0.10


def test_bad_config_is_one_line_and_writes_nothing(sequence, tmp_path, capsys):
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text("mapping:\n  knn_typo: 5\n")
    out = tmp_path / "slam"
    code, err = run(["slam", str(sequence), "--out", str(out), "--config", str(cfg)], capsys)
    assert code == 1 and len(err.strip().splitlines()) == 1
    assert f"{cfg}:2: mapping.knn_typo: unknown key; valid keys:" in err  # file, line, key (legosm.strict_yaml)
    assert not out.exists()


def test_existing_output_needs_force_and_unknown_source_is_an_error(sequence, tmp_path, capsys):
    out = tmp_path / "slam"
    out.mkdir()
    code, err = run(["slam", str(sequence), "--out", str(out)], capsys)
    assert code == 1 and "--force" in err
    code, err = run(["slam", str(tmp_path / "nowhere"), "--out", str(tmp_path / "o2")], capsys)
    assert code == 1 and "no such file or folder" in err


def test_config_rejects_unknown_keys_and_bad_values(tmp_path):
    with pytest.raises(ConfigError, match="config: loop.euclidean.radius: unknown key; valid keys: search_radius_m"):
        LegoSMConfig().with_overrides({"loop": {"euclidean": {"radius": 5}}})
    with pytest.raises(ConfigError, match="segmentation.theta_deg"):
        LegoSMConfig().with_overrides({"segmentation": {"theta_deg": -1}})
    bad = tmp_path / "bad.yaml"
    bad.write_text("mapping: [1, 2\n")
    with pytest.raises(ConfigError, match=r"bad.yaml:1: invalid YAML"):
        load_config(bad)
    dup = tmp_path / "dup.yaml"
    dup.write_text("loop:\n  method: none\nloop:\n  method: both\n")
    with pytest.raises(ConfigError, match=r"dup.yaml:3: loop: duplicate key \(first given on line 1\)"):
        load_config(dup)
    with pytest.raises(ConfigError, match=r"config file not found: .*nope.yaml"):
        load_config(tmp_path / "nope.yaml")
    ok = tmp_path / "ok.yaml"
    ok.write_text("loop:\n  method: none\n")
    assert load_config(ok).loop.method == "none"


def test_preset_runs_lego_loam_rules_under_a_config_file(sequence, tmp_path, capsys):
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text("mapping:\n  knn: 6\n")
    out = tmp_path / "slam"
    code, err = run(["slam", str(sequence), "--out", str(out), "--quiet", "--no-maps", "--preset", "lego-loam",
                     "--config", str(cfg)], capsys)
    assert code == 0, err
    slam = __import__("yaml").safe_load((out / "config.yaml").read_text())["slam"]
    assert slam["mapping"]["interval_s"] == 0.3 and slam["odometry"]["step_scale"] == 0.05  # the preset
    assert slam["mapping"]["knn"] == 6 and slam["loop"]["method"] == "euclidean"  # the file on top
    est = read_tum(out / "trajectory.tum")
    T_true = np.linalg.matrix_power(STEP, N - 1)
    assert np.linalg.norm(est.poses[-1][:3, 3] - T_true[:3, 3]) < 0.5  # LeGO-LOAM's rules track this room too
    with pytest.raises(SystemExit) as exc:
        main(["slam", str(sequence), "--out", str(tmp_path / "x"), "--preset", "loam"])
    assert exc.value.code == 2 and "invalid choice: 'loam'" in capsys.readouterr().err
