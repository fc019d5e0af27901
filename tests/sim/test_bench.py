"""The bench run and regressions on a tiny scenario: files, keys, verdicts, exit codes, determinism."""
import json
from pathlib import Path

import pytest
import yaml

from sim.bench.cli import main
from sim.bench.run import check_expect
from sim.bench.scenario import Threshold

# The static crawler in the calibration room, 1.5 s: every phase of a bench run in a few seconds.
TINY = {"description": "tiny bench check", "world": "calibration_room", "seed": 0, "duration_s": 1.5,
        "robot": {"start": {"x": 0.0, "y": 0.0, "yaw_deg": 0.0}}, "lidar": {"model": "vlp16"},
        "slam": {"loop_method": "none"}}


def _scenario(tmp_path: Path, expect: dict, name: str = "tiny") -> Path:
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump({**TINY, "expect": expect}))
    return p


def test_check_expect_median_and_worst():
    runs = [{"ate_rmse_m": v, "loop_recall": r} for v, r in ((0.1, 0.9), (0.2, 0.5), (0.5, 1.0))]
    c_med, c_worst, c_rec = check_expect({"ate_rmse_m": Threshold(max=0.3, over="median"),
                                          "loop_recall": Threshold(min=0.6)} | {"x": Threshold(max=1.0)}, runs)[:3]
    assert c_med.passed and c_med.value == pytest.approx(0.2)
    assert not c_worst.passed and c_worst.value == pytest.approx(0.5)  # worst recall is the smallest
    assert not c_rec.passed and c_rec.value is None  # a missing metric fails


def test_run_fails_on_an_impossible_threshold_and_names_it(tmp_path, capsys):
    sc = _scenario(tmp_path, {"length_gt_m": {"min": 1000.0}, "ate_rmse_m": {"max": 1.0}})
    out = tmp_path / "run"
    assert main(["run", str(sc), "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "expect failed: length_gt_m" in err and ">= 1000" in err
    assert "ate_rmse_m" not in err  # the passing threshold is not reported as failed
    m = json.loads((out / "metrics.json").read_text())
    assert m["length_gt_m"] < 1.0 and m["scenario"] == "tiny"
    report = (out / "report.md").read_text()
    assert "Verdict: FAIL" in report and "`length_gt_m`" in report
    # the folder is complete and replaced only with --force
    assert main(["run", str(sc), "--out", str(out), "--quiet"]) == 1
    assert "output folder exists" in capsys.readouterr().err


def test_regress_exits_1_naming_the_metric_and_is_deterministic(tmp_path, capsys):
    tight = _scenario(tmp_path, {"length_gt_m": {"min": 1000.0, "over": "median"}}, "tight")
    loose = _scenario(tmp_path, {"ate_rmse_m": {"max": 1.0}}, "loose")
    out = tmp_path / "reg"
    assert main(["regress", str(tight), str(loose), "--seeds", "0,1", "--jobs", "1", "--out", str(out),
                 "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "tight: length_gt_m" in err and "median over seeds" in err and "loose" not in err
    s = json.loads((out / "summary.json").read_text())
    assert not s["passed"] and s["scenarios"]["loose"]["passed"] and not s["scenarios"]["tight"]["passed"]
    assert (out / "summary.md").read_text().startswith("# Regression: FAIL")
    for seed in (0, 1):
        assert (out / "tight" / f"seed{seed}" / "metrics.json").is_file()
    first = s["scenarios"]["loose"]["metrics"]["ate_rmse_m"]["values"]
    assert main(["regress", str(loose), "--seeds", "0,1", "--jobs", "2", "--out", str(tmp_path / "again"),
                 "--quiet"]) == 0
    again = json.loads((tmp_path / "again" / "summary.json").read_text())
    assert again["scenarios"]["loose"]["metrics"]["ate_rmse_m"]["values"] == first


def test_run_rejects_a_bad_scenario_in_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**TINY, "world": "atlantis"}))
    assert main(["run", str(bad), "--out", str(tmp_path / "x"), "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.yaml" in err[0] and "atlantis" in err[0]
    assert not (tmp_path / "x").exists()
    assert main(["regress", str(bad), "--seeds", "1", "--out", str(tmp_path / "r"), "--quiet"]) == 1
    assert "bad.yaml" in capsys.readouterr().err


def test_run_with_rerun_and_a_peer(tmp_path, capsys):
    sc = _scenario(tmp_path, {})
    out = tmp_path / "run"
    assert main(["run", str(sc), "--out", str(out), "--quiet", "--rerun", "--peer", "kiss-icp"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    peer = m["peers"]["kiss-icp"]
    assert peer["ate_rmse_m"] is not None and peer["ate_rmse_m"] < 0.2 and peer["scans_per_s"] > 0
    assert (out / "peer_kiss-icp.tum").is_file()
    assert "| metric | LegoSM | kiss-icp |" in (out / "report.md").read_text()
    assert (out / "run.rrd").stat().st_size > 10_000
    assert main(["view", str(out), "--print-command"]) == 0
    assert str(out / "run.rrd") in capsys.readouterr().out


def test_view_needs_a_recording(tmp_path, capsys):
    assert main(["view", str(tmp_path), "--print-command"]) == 1
    assert "run.rrd" in capsys.readouterr().err


def test_report_shows_missing_values_as_dashes():
    from sim.bench.run import report_md
    from sim.bench.scenario import scenario_from_dict

    sc = scenario_from_dict({**TINY, "expect": {"grid_iou": {"min": 0.5}}})
    m = {"scans": 10, "sim_seconds": 1.0, "ate_rmse_m": 0.01, "grid_iou": None, "grid_iou_as_built": None,
         "dimensions": {"A": {"true_length_m": 1.0, "length_m": None, "length_error_m": None, "true_width_m": 0.5,
                              "width_m": 0.49, "width_error_m": -0.01}}}
    text = report_md(sc, m, check_expect(sc.expect, [m]), [])
    assert "Verdict: FAIL" in text and "| `grid_iou` | missing |" in text
    assert "| A | 1 | — | — | 0.5 | 0.49 | -0.010 |" in text and "| `grid_iou` | — / — |\n" in text


MOVING = {**TINY, "duration_s": 4.0,
          "robot": {"start": {"x": -1.5, "y": 0.0, "yaw_deg": 0.0}, "route": [[-1.5, 0.0], [1.5, 0.0]],
                    "speed_mps": 0.8}}
# A deliberately worse SLAM: one solver iteration per stage, the last keyframe as the only map.
WORSE = ["odometry.max_iterations=1", "mapping.max_iterations=1", "mapping.local_map=recent", "mapping.local_map_keyframes=1",
         "deskew.enabled=false"]


def test_regress_baseline_fails_a_worse_config_naming_the_metric(tmp_path, capsys):
    sc = tmp_path / "moving.yaml"
    sc.write_text(yaml.safe_dump({**MOVING, "expect": {"ate_rmse_m": {"max": 10.0}}}))
    base = tmp_path / "baseline.json"
    args = ["regress", str(sc), "--seeds", "0,1", "--jobs", "2", "--quiet"]
    assert main([*args, "--out", str(tmp_path / "a"), "--write-baseline", str(base)]) == 0
    doc = json.loads(base.read_text())
    assert doc["format"] == "legosm-baseline/1" and "ate_rmse_m" in doc["scenarios"]["moving"]["metrics"]
    # The same config against its own baseline: deterministic, so nothing regresses.
    assert main([*args, "--out", str(tmp_path / "b"), "--baseline", str(base)]) == 0
    capsys.readouterr()
    worse = [x for s in WORSE for x in ("--set", s)]
    assert main([*args, "--out", str(tmp_path / "c"), "--baseline", str(base), *worse]) == 1
    err = capsys.readouterr().err
    assert "regression against" in err and "moving: ate_rmse_m" in err
    summary = json.loads((tmp_path / "c" / "summary.json").read_text())
    assert any(r["metric"] == "ate_rmse_m" for r in summary["baseline"]["regressions"])
    assert summary["slam_overrides"]["mapping"]["max_iterations"] == 1


def test_compare_baseline_tolerance_is_spread_or_margin():
    from sim.bench.regress import compare_baseline

    def doc(metric, vals):
        return {"scenarios": {"s": {"metrics": {metric: {"median": sorted(vals)[len(vals) // 2],
                                                         "worst": max(vals) if metric != "grid_iou" else min(vals),
                                                         "values": vals}}}}}

    base = doc("ate_rmse_m", [0.010, 0.012, 0.011])
    assert compare_baseline(doc("ate_rmse_m", [0.011, 0.012, 0.0125]), base) == []  # within the 2 mm margin
    regs = compare_baseline(doc("ate_rmse_m", [0.020, 0.030, 0.025]), base)
    assert {r.stat for r in regs} == {"median", "worst"} and regs[0].metric == "ate_rmse_m"
    # A wide seed-to-seed spread in the baseline tolerates as much.
    assert compare_baseline(doc("ate_rmse_m", [0.5, 0.6, 0.7]), doc("ate_rmse_m", [0.1, 0.9, 0.5])) == []
    # Higher is better for IoU: a drop regresses, a rise does not.
    assert compare_baseline(doc("grid_iou", [0.9, 0.9, 0.9]), doc("grid_iou", [0.8, 0.8, 0.8])) == []
    assert compare_baseline(doc("grid_iou", [0.7, 0.7, 0.7]), doc("grid_iou", [0.8, 0.8, 0.8]))
    # Timing is never compared.
    assert compare_baseline(doc("scans_per_s", [1.0]), doc("scans_per_s", [100.0])) == []


def test_regress_rejects_a_bad_baseline_and_a_bad_override(tmp_path, capsys):
    sc = tmp_path / "moving.yaml"
    sc.write_text(yaml.safe_dump({**MOVING, "expect": {"ate_rmse_m": {"max": 10.0}}}))
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["regress", str(sc), "--seeds", "1", "--out", str(tmp_path / "r"), "--baseline", str(bad),
                 "--quiet"]) == 1
    assert "bad.json: not a JSON baseline" in capsys.readouterr().err
    assert main(["regress", str(sc), "--seeds", "1", "--out", str(tmp_path / "r"), "--set", "mapping.nope=1",
                 "--quiet"]) == 1
    assert "--set: mapping.nope: unknown key; valid keys:" in capsys.readouterr().err


def test_run_resolves_the_scenario_slam_block_under_the_command_line(tmp_path):
    sc = tmp_path / "cfg.yaml"
    sc.write_text(yaml.safe_dump({**TINY, "slam": {"loop_method": "none", "mapping": {"keyframe_distance_m": 0.5,
                                                                                      "knn": 6}}}))
    out = tmp_path / "run"
    assert main(["run", str(sc), "--out", str(out), "--quiet", "--set", "mapping.knn=7"]) == 0
    doc = yaml.safe_load((out / "config.yaml").read_text())
    cfg = doc["slam"]
    assert cfg["mapping"]["keyframe_distance_m"] == 0.5 and cfg["mapping"]["knn"] == 7  # --set wins
    assert cfg["loop"]["method"] == "none" and cfg["odometry"]["max_iterations"] == 25  # the rest: defaults
    assert doc["overrides"] == {"scenario": {"loop": {"method": "none"},
                                             "mapping": {"keyframe_distance_m": 0.5, "knn": 6}},
                                "command_line": {"mapping": {"knn": 7}}}
    assert json.loads((out / "metrics.json").read_text())["loop_method"] == "none"


def test_the_map_of_a_static_run_is_aligned_by_its_orientations():
    """A static robot's positions do not fix the rotation of their Umeyama fit (it is noise): the map's SE(3)
    alignment then takes the poses' axes, and stays level; a moving run keeps evo's position-only alignment."""
    import numpy as np

    from legosm.lie import se3_exp
    from legosm.metrics.trajectory import umeyama
    from legosm.types import Trajectory
    from sim.truth.map_scoring import aligned_keyframes

    class Keyframes:
        T_world_lidar = np.eye(4)[None]

        def with_poses(self, T):
            return T

    rng = np.random.default_rng(0)
    stamps = np.arange(20) * 0.1
    gt = Trajectory(stamps, np.stack([se3_exp(np.r_[rng.normal(0, 5e-7, 3), 0, 0, 0]) for _ in stamps]))  # as simulated
    jitter = np.stack([se3_exp(np.r_[rng.normal(0, 3e-4, 3), rng.normal(0, 1e-4, 3)]) for _ in stamps])
    est = Trajectory(stamps, jitter)
    noise_only = umeyama(est.positions_xyz, gt.positions_xyz)
    assert np.degrees(np.arccos((np.trace(noise_only[:3, :3]) - 1) / 2)) > 5  # position-only: any rotation
    _, T = aligned_keyframes(Keyframes(), est, gt)
    assert np.degrees(np.arccos(min(1.0, (np.trace(T[:3, :3]) - 1) / 2))) < 0.1
    moving = Trajectory(stamps, np.stack([se3_exp(np.r_[0.1 * k, 0.02 * np.sin(k), 0, 0, 0, 0.01 * k])
                                          for k in range(20)]))
    _, T = aligned_keyframes(Keyframes(), moving, moving)
    np.testing.assert_allclose(T, umeyama(moving.positions_xyz, moving.positions_xyz), atol=1e-9)
