"""Scenario schema and loader: defaults, round trip, overrides and one-line errors with file:line."""
from __future__ import annotations

import textwrap
from pathlib import Path

import pytest
from pydantic import ValidationError

from legosm.errors import ConfigError, ScenarioError
from legosm.sensors import SENSOR_PRESETS, SensorSpec
from sim.bench import scenario as sc_mod
from sim.bench.scenario import METRIC_KEYS, Scenario, Threshold, load_scenario, scenario_from_dict
from sim.physics import world as world_mod

FULL = """\
name: corridor_test
description: a straight corridor and back
world: alpha
seed: 7
duration_s: 45.5
robot:
  start: {x: 1.0, y: -2.0, yaw_deg: 90}
  route:
    - [0, 0]
    - [10.5, 0]
    - [10.5, 4]
  speed_mps: 1.2
  lookahead_m: 0.7
  lidar_height_m: 0.5
lidar:
  model: hdl32e
  rate_hz: 20
  min_range_m: 0.8
  max_range_m: 60
  noise_sigma_m: 0.02
  noise_clip_m: 0.05
  grazing_dropout_deg: 85
  dropout_prob: 0.1
  distortion: false
  backend: mujoco
pedestrians:
  - path: [[0, 1], [8, 1]]
    speed_mps: 1.1
    count: 2
    mode: loop
    height_m: 1.8
  - path: [[2, 2], [3, 3], [4, 2]]
slam:
  loop_method: euclidean
expect:
  ate_rmse_m: {max: 0.3}
  loop_recall: {min: 0.5, max: 1.0, over: median}
"""


@pytest.fixture(autouse=True)
def _bundled_worlds(monkeypatch):
    """Pretend the bundled worlds are 'alpha' and 'beta' (independent of worlds/)."""
    monkeypatch.setattr(world_mod, "bundled_world_names", lambda: ["alpha", "beta"])


def write(tmp_path: Path, text: str, name: str = "x.yaml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text), encoding="utf-8")
    return p


def error_of(path: Path, **kw) -> str:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, **kw)
    msg = str(info.value)
    assert "\n" not in msg, msg
    return msg


def assert_error(msg: str, path: Path, line: int, key: str, *fragments: str) -> None:
    prefix = f"{path}:{line}: {key}: "
    assert msg.startswith(prefix), f"expected prefix {prefix!r}, got {msg!r}"
    for f in fragments:
        assert f in msg, f"{f!r} not in {msg!r}"


# ---------------------------------------------------------------- valid files


def test_minimal_file_gets_every_default(tmp_path):
    p = write(tmp_path, "world: alpha\nduration_s: 10\n", name="tiny_run.yaml")
    s = load_scenario(p)
    assert s.name == "tiny_run"  # file stem
    assert s.description == "" and s.seed == 0 and s.duration_s == 10.0
    assert s.world == "alpha" and s.world_path is None
    assert s.source_file == p
    r = s.robot
    assert r.start is None  # the world's start pose
    assert r.route == () and r.speed_mps == 0.8 and r.lookahead_m == 1.0 and r.lidar_height_m == 0.35
    li = s.lidar
    assert li.model == "vlp16" and li.rate_hz is None and li.min_range_m is None and li.max_range_m is None
    assert (li.noise_sigma_m, li.noise_clip_m, li.grazing_dropout_deg, li.dropout_prob) == (0.01, 0.02, 88.0, 0.0)
    assert li.distortion is True and li.backend == "embree"
    assert s.pedestrians == () and s.slam.loop_method is None and s.slam_config().loop.method == "both"
    assert s.slam.overrides() == {} and s.expect == {}
    assert s.sensor_spec() == SENSOR_PRESETS["vlp16"]


def test_full_file_values_and_pedestrian_defaults(tmp_path):
    s = load_scenario(write(tmp_path, FULL))
    assert s.name == "corridor_test" and s.seed == 7 and s.duration_s == 45.5
    assert s.robot.start.yaw_deg == 90.0 and s.robot.route == ((0.0, 0.0), (10.5, 0.0), (10.5, 4.0))
    assert s.lidar.model == "hdl32e" and s.lidar.distortion is False and s.lidar.backend == "mujoco"
    a, b = s.pedestrians
    assert a.speed_mps == 1.1 and a.speed_range_mps == (1.1, 1.1) and a.count == 2 and a.mode == "loop"
    assert b.speed_mps == (0.8, 1.6) and b.count == 1 and b.mode == "back_and_forth" and b.height_m == 1.75
    assert s.slam.loop_method == "euclidean"
    assert s.expect["ate_rmse_m"] == Threshold(max=0.3)
    assert s.expect["loop_recall"].over == "median"


def test_round_trip_to_yaml_load_equal(tmp_path):
    s = load_scenario(write(tmp_path, FULL))
    out = tmp_path / "run" / "scenario.yaml"
    out.parent.mkdir()
    text = s.to_yaml(out)
    assert out.read_text() == text
    again = load_scenario(out)
    assert again == s
    assert again.source_file == out and s.source_file != out  # provenance is not content


def test_round_trip_keeps_user_world_absolute(tmp_path):
    (tmp_path / "worlds").mkdir()
    (tmp_path / "worlds" / "mine.xml").write_text("<mujoco/>")
    s = load_scenario(write(tmp_path, "world: worlds/mine.xml\nduration_s: 3\n"))
    other = tmp_path / "elsewhere"
    other.mkdir()
    (other / "saved.yaml").write_text(s.to_yaml())
    assert load_scenario(other / "saved.yaml") == s


def test_models_are_frozen_and_strict():
    s = scenario_from_dict({"world": "alpha", "duration_s": 1})
    with pytest.raises(ValidationError):
        s.seed = 3  # type: ignore[misc]
    with pytest.raises(ValidationError):
        s.robot.speed_mps = 1.0  # type: ignore[misc]
    for model in (Scenario, sc_mod.RobotConfig, sc_mod.Pose2D, sc_mod.ScenarioLidar, sc_mod.PedestrianGroup,
                  sc_mod.SlamConfig, Threshold):
        assert model.model_config["extra"] == "forbid" and model.model_config["frozen"] is True
    with pytest.raises(ValidationError):
        sc_mod.ScenarioLidar(min_range_m=5.0, max_range_m=2.0)  # cross-field checks raise, never fix


def test_metric_keys_constant():
    arch6 = ("ate_rmse_m ate_mean_m ate_max_m ate_std_m ate_rmse_unaligned_m rpe_trans_rmse_m rpe_rot_rmse_deg "
             "length_est_m length_gt_m length_deviation_m end_drift_m end_drift_deg loops_accepted loops_true "
             "loops_false loop_recall scans_per_s sim_realtime_factor grid_iou grid_precision grid_recall "
             "dynamic_ghost_cells static_obstacle_recall bytes_pcd bytes_octomap bytes_grid").split()
    assert len(METRIC_KEYS) == len(set(METRIC_KEYS))
    assert set(arch6) <= set(METRIC_KEYS)  # every key of ARCHITECTURE §6 may carry a threshold
    s = scenario_from_dict({"world": "alpha", "duration_s": 1, "expect": {k: {"max": 1} for k in METRIC_KEYS}})
    assert tuple(s.expect) == METRIC_KEYS


def test_threshold_passes():
    assert Threshold(max=0.3).passes(0.2) and not Threshold(max=0.3).passes([0.2, 0.4])
    assert Threshold(max=0.3, over="median").passes([0.1, 0.2, 0.9])
    assert not Threshold(min=0.5).passes(float("nan"))


# ---------------------------------------------------------------- world resolution


def test_user_mjcf_relative_to_scenario_folder(tmp_path, monkeypatch):
    sub = tmp_path / "scenarios"
    (sub / "models").mkdir(parents=True)
    xml = sub / "models" / "mine.xml"
    xml.write_text("<mujoco/>")
    monkeypatch.chdir(tmp_path)  # the cwd must not matter
    s = load_scenario(write(sub, "world: models/mine.xml\nduration_s: 3\n"))
    assert s.world_path == xml.resolve() and s.world_path.is_absolute()
    assert s.world == str(xml.resolve())


def test_user_mjcf_absolute_path(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    xml = tmp_path / "b" / "abs.xml"
    xml.write_text("<mujoco/>")
    s = load_scenario(write(tmp_path / "a", f"world: {xml}\nduration_s: 3\n"))
    assert s.world_path == xml.resolve()


def test_scenario_from_dict_resolves_against_base_dir(tmp_path):
    (tmp_path / "w.xml").write_text("<mujoco/>")
    s = scenario_from_dict({"world": "w.xml", "duration_s": 2}, base_dir=tmp_path)
    assert s.world_path == (tmp_path / "w.xml").resolve() and s.source_file is None
    assert s.name == "scenario"


def test_unknown_world_lists_bundled(tmp_path):
    p = write(tmp_path, "duration_s: 3\nworld: moon\n")
    assert_error(error_of(p), p, 2, "world",
                 "unknown world 'moon'; bundled worlds: alpha, beta; or give a path to an MJCF .xml file")


def test_missing_mjcf_file(tmp_path):
    p = write(tmp_path, "duration_s: 3\nworld: gone/file.xml\n")
    assert_error(error_of(p), p, 2, "world", f"MJCF file not found: {(tmp_path / 'gone/file.xml').resolve()}")


# ---------------------------------------------------------------- errors with file:line: key


BAD_ROBOT = """\
name: x
world: alpha
duration_s: 5
robot:
  start: {x: 0}
  route: [[0, 0], [1, 0]]
  sped_mps: 1.0
"""


def test_unknown_key_names_its_line_and_the_valid_keys(tmp_path):
    p = write(tmp_path, BAD_ROBOT)
    assert_error(error_of(p), p, 7, "robot.sped_mps",
                 "unknown key; valid keys: kind, start, route, speed_mps, lookahead_m, lidar_height_m, corner_radius_m")


def test_unknown_top_level_key(tmp_path):
    p = write(tmp_path, "world: alpha\nduration_s: 5\nlidr: {}\n")
    assert_error(error_of(p), p, 3, "lidr", "unknown key; valid keys: name, description, world, seed")


def test_out_of_range_value(tmp_path):
    p = write(tmp_path, BAD_ROBOT.replace("  sped_mps: 1.0", "  lookahead_m: 1\n\n  speed_mps: -1.0"))
    assert_error(error_of(p), p, 9, "robot.speed_mps", "must be > 0 (got -1.0)")


def test_bad_choice(tmp_path):
    p = write(tmp_path, "world: alpha\nlidar:\n  model: vlp32\nduration_s: 5\n")
    assert_error(error_of(p), p, 3, "lidar.model", "'vlp32' is not a valid choice; valid: vlp16, vlp32c, hdl32e, hdl64e, os1-64, os1-32, os1-128, pandar-xt32")


def test_missing_required_key_names_parent_line(tmp_path):
    p = write(tmp_path, "# header\nworld: alpha\nseed: 1\n")
    assert_error(error_of(p), p, 2, "duration_s", "missing required key")
    p = write(tmp_path, "duration_s: 1\n")
    assert_error(error_of(p), p, 1, "world", "missing required key")
    p = write(tmp_path, "world: alpha\nduration_s: 1\npedestrians:\n  - count: 2\n")
    assert_error(error_of(p), p, 4, "pedestrians[0].path", "missing required key")


def test_first_error_by_line_is_reported(tmp_path):
    p = write(tmp_path, "world: alpha\nduration_s: 1\nseed: -4\nrobot: {speed_mps: 9}\nlidar: {model: x}\n")
    assert_error(error_of(p), p, 3, "seed", "must be >= 0 (got -4)")


@pytest.mark.parametrize(
    ("body", "line", "key", "fragment"),
    [
        ("seed: 1.5\n", 3, "seed", "must be an integer (got 1.5)"),
        ("seed: true\n", 3, "seed", "must be an integer (got true)"),
        ("robot:\n  speed_mps: '0.8'\n", 4, "robot.speed_mps", "must be a number (got '0.8')"),
        ("robot:\n  speed_mps: 1.6\n", 4, "robot.speed_mps", "the crawler drives at most 1.5 m/s (got 1.6); use kind: rig"),
        ("robot:\n  lidar_height_m: 0.01\n", 4, "robot.lidar_height_m", "must be >= 0.05"),
        ("robot:\n  route:\n    - [0, 0]\n    - [1, 2, 3]\n", 6, "robot.route[1]", "exactly 2 values"),
        ("robot:\n  route:\n    - [0, 0]\n    - [1]\n", 6, "robot.route[1]", "exactly 2 values"),
        ("robot:\n  route: [[0, .nan]]\n", 4, "robot.route[0][1]", "must be a finite number"),
        ("robot: 3\n", 3, "robot", "must be a mapping of keys (got 3)"),
        ("robot:\n  start: {x: 1, z: 2}\n", 4, "robot.start.z", "unknown key; valid keys: x, y, yaw_deg"),
        ("lidar:\n  rate_hz: 0\n", 4, "lidar.rate_hz", "must be > 0 (got 0)"),
        ("lidar:\n  grazing_dropout_deg: 91\n", 4, "lidar.grazing_dropout_deg", "must be <= 90"),
        ("lidar:\n  dropout_prob: 1.5\n", 4, "lidar.dropout_prob", "must be <= 1"),
        ("lidar:\n  distortion: 1\n", 4, "lidar.distortion", "must be true or false (got 1)"),
        ("lidar:\n  backend: optix\n", 4, "lidar.backend", "valid: embree, mujoco"),
        ("lidar:\n  min_range_m: 5\n  max_range_m: 2\n", 5, "lidar.max_range_m",
         "must be > min_range_m (5.0) (got 2.0)"),
        ("lidar:\n  min_range_m: 500\n", 4, "lidar.min_range_m", "max_range_m (100.0)"),
        ("pedestrians:\n  - path: [[0, 0]]\n", 4, "pedestrians[0].path", "at least 2 items (got 1)"),
        ("pedestrians:\n  - path: [[0, 0], [1, 1]]\n    speed_mps: [2.0, 1.0]\n", 5,
         "pedestrians[0].speed_mps", "lo <= hi"),
        ("pedestrians:\n  - path: [[0, 0], [1, 1]]\n    speed_mps: 5\n", 5,
         "pedestrians[0].speed_mps", "[0.1, 3.0]"),
        ("pedestrians:\n  - path: [[0, 0], [1, 1]]\n    speed_mps: [1, 2, 3]\n", 5,
         "pedestrians[0].speed_mps", "[lo, hi] range"),
        ("pedestrians:\n  - path: [[0, 0], [1, 1]]\n    count: 0\n", 5, "pedestrians[0].count", "must be >= 1"),
        ("pedestrians:\n  - path: [[0, 0], [1, 1]]\n    mode: pingpong\n", 5, "pedestrians[0].mode",
         "valid: loop, back_and_forth"),
        ("pedestrians:\n  - path: [[0, 0], [1, 1]]\n    height_m: 2.5\n", 5, "pedestrians[0].height_m",
         "must be <= 2.2"),
        ("slam:\n  loop_method: icp\n", 4, "slam.loop_method", "valid: none, euclidean, segmatch, both"),
        ("slam:\n  mapping:\n    keyframe_distance_m: -1.0\n", 5, "slam.mapping.keyframe_distance_m",
         "must be > 0"),
        ("slam:\n  mapping:\n    keyframe_distanc_m: 1.0\n", 5, "slam.mapping.keyframe_distanc_m",
         "unknown key; valid keys: interval_s, keyframe_distance_m"),
        ("slam:\n  odometry: 3\n", 4, "slam.odometry", "must be a mapping"),
        ("slam:\n  preset: lego\n", 4, "slam.preset", "valid: default, lego-loam, lego-loam-sm"),
        ("slam:\n  loop_method: none\n  loop:\n    method: both\n", 4, "slam.loop_method",
         "contradicts loop.method 'both'"),
        ("slam:\n  maps:\n    grid:\n      resolution_m: 0.3\n", 5, "slam.maps",
         "maps.grid.resolution_m must equal maps.octomap.resolution_m"),
        ("expect:\n  ate_rmse: {max: 1}\n", 4, "expect.ate_rmse", "unknown metric 'ate_rmse'"),
        ("expect:\n  ate_rmse_m: {over: worst}\n", 4, "expect.ate_rmse_m", "give min, max or both"),
        ("expect:\n  ate_rmse_m:\n    min: 2\n    max: 1\n", 6, "expect.ate_rmse_m.max", "must be >= min"),
        ("expect:\n  ate_rmse_m: {max: 1, over: mean}\n", 4, "expect.ate_rmse_m.over", "valid: median, worst"),
        ("expect:\n  ate_rmse_m: {maximum: 1}\n", 4, "expect.ate_rmse_m.maximum", "valid keys: min, max, over"),
    ],
)
def test_value_errors(tmp_path, body, line, key, fragment):
    p = write(tmp_path, "world: alpha\nduration_s: 5\n" + body)
    assert_error(error_of(p), p, line, key, fragment)


def test_duplicate_key(tmp_path):
    p = write(tmp_path, "world: alpha\nduration_s: 5\nrobot:\n  speed_mps: 1\n  speed_mps: 2\n")
    assert_error(error_of(p), p, 5, "robot.speed_mps", "duplicate key (first given on line 4)")


def test_invalid_yaml_names_syntax_error_line(tmp_path):
    p = write(tmp_path, "world: alpha\nduration_s: 5\nrobot:\n  speed_mps: [1, 2\n  lookahead_m: 1\n")
    msg = error_of(p)
    assert msg.startswith(f"{p}:5: invalid YAML: "), msg
    p = write(tmp_path, "world: alpha\n  duration_s: 5\n")
    assert error_of(p).startswith(f"{p}:2: invalid YAML: ")


@pytest.mark.parametrize("text", ["", "\n", "# only a comment\n"])
def test_empty_file(tmp_path, text):
    p = write(tmp_path, text)
    msg = error_of(p)
    assert msg.startswith(f"{p}:1: ") and "empty scenario file" in msg


@pytest.mark.parametrize(("text", "got"), [("- a\n- b\n", "a list"), ("just text\n", "scalar")])
def test_non_mapping_top_level(tmp_path, text, got):
    p = write(tmp_path, text)
    msg = error_of(p)
    assert msg.startswith(f"{p}:1: ") and "top level must be a mapping" in msg and got in msg


def test_missing_scenario_file(tmp_path):
    p = tmp_path / "nope.yaml"
    assert error_of(p) == f"scenario file not found: {p}"


def test_scenario_error_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError):
        load_scenario(tmp_path / "nope.yaml")


def test_scenario_from_dict_errors_name_the_source():
    with pytest.raises(ScenarioError, match=r"^<dict>: robot\.speed_mps: must be > 0 \(got 0\)$"):
        scenario_from_dict({"world": "alpha", "duration_s": 1, "robot": {"speed_mps": 0}})
    with pytest.raises(ScenarioError, match=r"^<dict>: a scenario must be a mapping"):
        scenario_from_dict([1, 2])  # type: ignore[arg-type]


# ---------------------------------------------------------------- overrides


def test_overrides_replace_top_level_values(tmp_path):
    p = write(tmp_path, FULL)
    s = load_scenario(p, overrides={"seed": 3, "duration_s": 10.0})
    assert s.seed == 3 and s.duration_s == 10.0
    assert s.robot == load_scenario(p).robot


def test_overrides_nested_and_dotted(tmp_path):
    p = write(tmp_path, FULL)
    s = load_scenario(p, overrides={"lidar.noise_sigma_m": 0.05, "robot": {"speed_mps": 0.5}})
    assert s.lidar.noise_sigma_m == 0.05 and s.lidar.model == "hdl32e"
    assert s.robot.speed_mps == 0.5 and s.robot.lookahead_m == 0.7


def test_overrides_are_validated(tmp_path):
    p = write(tmp_path, FULL)
    with pytest.raises(ScenarioError, match=r"\(override\): seed: must be >= 0 \(got -1\)$"):
        load_scenario(p, overrides={"seed": -1})
    with pytest.raises(ScenarioError, match=r"\(override\): sed: unknown key; valid keys: name,"):
        load_scenario(p, overrides={"sed": 1})
    with pytest.raises(ScenarioError, match=r"\(override\): duration_s: must be a number \(got '10'\)"):
        load_scenario(p, overrides={"duration_s": "10"})


# ---------------------------------------------------------------- sensor spec


def test_sensor_spec_applies_overrides(tmp_path):
    s = load_scenario(write(tmp_path, FULL))
    spec = s.sensor_spec()
    assert isinstance(spec, SensorSpec)
    base = SENSOR_PRESETS["hdl32e"]
    assert (spec.rate_hz, spec.min_range_m, spec.max_range_m) == (20.0, 0.8, 60.0)
    assert spec.rings == base.rings == 32 and spec.elevations_deg == base.elevations_deg
    assert spec.columns == base.columns


def test_sensor_spec_partial_override(tmp_path):
    s = load_scenario(write(tmp_path, "world: alpha\nduration_s: 1\nlidar: {model: os1-64, max_range_m: 50}\n"))
    spec = s.sensor_spec()
    assert spec.max_range_m == 50.0 and spec.min_range_m == SENSOR_PRESETS["os1-64"].min_range_m
    assert spec.rate_hz == SENSOR_PRESETS["os1-64"].rate_hz and spec.rings == 64


def test_slam_block_overrides_any_config_field_over_its_preset(tmp_path):
    from legosm.presets import preset_config

    p = tmp_path / "s.yaml"
    p.write_text("world: alpha\nduration_s: 2.0\nslam:\n  preset: lego-loam\n  loop_method: none\n"
                 "  mapping:\n    knn: 6\n  odometry:\n    max_iterations: 12\n")
    s = load_scenario(p)
    cfg = s.slam_config()
    ref = preset_config("lego-loam")
    assert cfg.mapping.knn == 6 and cfg.odometry.max_iterations == 12 and cfg.loop.method == "none"
    assert cfg.mapping.surf_leaf_m == ref.mapping.surf_leaf_m == 0.4  # the preset's other fields stay
    # the command line goes on top; the round trip keeps only what the file set (not the defaults)
    assert s.slam_config({"mapping": {"knn": 9}}).mapping.knn == 9
    again = load_scenario(_write(tmp_path, s.to_yaml(), "again.yaml"))
    assert again.slam_config() == cfg and "surf_leaf_m" not in s.to_yaml()
    # a scenario without a slam block runs the defaults
    from legosm.config import LegoSMConfig

    assert load_scenario(_write(tmp_path, "world: alpha\nduration_s: 2.0\n", "plain.yaml")).slam_config() \
        == LegoSMConfig()


def _write(tmp_path, text, name):
    p = tmp_path / name
    p.write_text(text)
    return p
