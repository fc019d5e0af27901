"""Issue 25: map sets, GridNav-v0 on many maps, the waypoint observation, PPO training and its CLI,
legosm/CrawlerNav-v0 (the crawler in MuJoCo) and the drift-aware evaluation."""
from __future__ import annotations

import json
import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
import yaml
from gymnasium.utils.env_checker import check_env

import sim.nav  # noqa: F401  (registers the ids)
from legosm.errors import ConfigError, FormatError
from sim.bench.cli import main as bench_main
from sim.nav.demo_maps import TOP_LEFT, TOP_RIGHT, write_loop_maps
from sim.nav.env import GridNavEnv
from sim.nav.map_set import build_map_set, load_map_set
from sim.nav.maps import load_nav_maps


def _fake_run(folder, *, error=None, world="demo", scenario="loop_demo", seed=0, ate=0.01, tag="default"):
    """A bench-run-shaped folder (grids, metrics.json, job.json) around the synthetic loop maps."""
    write_loop_maps(folder, error=error)
    (folder / "metrics.json").write_text(json.dumps({"world": world, "scenario": scenario, "seed": seed,
                                                     "ate_rmse_m": ate}))
    (folder / "job.json").write_text(json.dumps({"format": "legosm-job/1", "tag": tag}))
    return folder


@pytest.fixture(scope="module")
def sweep_like(tmp_path_factory):
    """OUT/runs/<config>/<scenario>/seed<k>/ as a sweep writes it: 2 configs x 2 seeds, one with a false obstacle."""
    root = tmp_path_factory.mktemp("sweep")
    for cfg, err in (("default", None), ("kf1", "false_obstacle")):
        for seed in (0, 1):
            _fake_run(root / "runs" / cfg / "loop_demo" / f"seed{seed}", error=err, seed=seed, tag=cfg,
                      ate=0.01 * (seed + 1) * (5 if err else 1))
    (root / "runs" / "default" / "loop_demo" / ".seed2.tmp-123").mkdir()  # an unfinished run: skipped
    return root


# ------------------------------------------------------------------ map sets

def test_map_set_from_sweep_output(sweep_like, tmp_path):
    out = tmp_path / "maps"
    entries = build_map_set([sweep_like], out)
    assert [e.name for e in entries] == ["default-loop_demo-seed0", "default-loop_demo-seed1",
                                         "kf1-loop_demo-seed0", "kf1-loop_demo-seed1"]
    doc = yaml.safe_load((out / "maps.yaml").read_text())
    assert doc["format"] == "legosm-navmaps/1"
    assert doc["maps"][3]["ate_rmse_m"] == pytest.approx(0.1) and doc["maps"][3]["config"] == "kf1"
    for e in entries:  # self-contained: the grids were copied
        assert e.grid.parent.parent == out and e.truth_grid.is_file() and (e.grid.parent / "grid.pgm").is_file()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left
    # filters; a folder of runs without maps.yaml reads the same
    assert [e.name for e in load_map_set(out, seeds=[1], configs=["kf*"])] == ["kf1-loop_demo-seed1"]
    assert [e.name for e in load_map_set(sweep_like)] == [e.name for e in entries]
    # rebuilding replaces the set
    assert len(build_map_set([sweep_like], out, seeds=[0])) == 2 and len(load_map_set(out)) == 2


def test_map_set_errors_are_one_line(tmp_path, sweep_like):
    with pytest.raises(FormatError, match="no bench run folder"):
        build_map_set([tmp_path], tmp_path / "out")
    assert not (tmp_path / "out").exists()
    out = tmp_path / "m"
    build_map_set([sweep_like], out, seeds=[0])
    doc = yaml.safe_load((out / "maps.yaml").read_text())
    doc["maps"][0]["grid"] = "nowhere/grid.yaml"
    (out / "maps.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(FormatError, match=r"maps\.yaml: maps\[0\]\.grid: .*not found"):
        load_map_set(out)
    doc["maps"][0]["gird"] = doc["maps"][0].pop("grid")
    (out / "maps.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(FormatError, match=r"maps\[0\]: needs 'name' and 'grid'"):
        load_map_set(out)
    (out / "maps.yaml").write_text("format: other\nmaps: []\n")
    with pytest.raises(FormatError, match="field 'format'"):
        load_map_set(out)
    assert bench_main(["nav-maps", str(tmp_path / "missing"), "--out", str(tmp_path / "x")]) == 1


# ------------------------------------------------------------------ GridNav-v0 on many maps

def test_many_maps_one_drawn_per_reset_from_the_seed(sweep_like):
    entries = load_map_set(sweep_like)
    env = GridNavEnv(map_set=entries, observation=("goal", "waypoint"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env)

    def draws(seed):
        out = []
        _, info = env.reset(seed=seed)
        out.append((info["map"], tuple(info["pose"]), tuple(info["goal_xy"])))
        for _ in range(30):
            _, info = env.reset()
            out.append((info["map"], tuple(info["pose"]), tuple(info["goal_xy"])))
        return out

    a, b = draws(3), draws(3)
    assert a == b and draws(4) != a
    assert {m for m, _, _ in a} == {e.name for e in entries}        # every map is drawn
    _, info = env.reset(options={"map": "kf1-loop_demo-seed1"})
    assert info["map"] == "kf1-loop_demo-seed1" and info["map_index"] == 3 and env.map_name == info["map"]
    with pytest.raises(ValueError, match="map"):
        env.reset(options={"map": "nope"})
    with pytest.raises(ValueError, match="map"):
        env.reset(options={"map": 9})
    with pytest.raises(ConfigError, match="one of map_yaml, maps and map_set"):
        GridNavEnv(map_set=entries, map_yaml=entries[0].grid)


def test_one_map_gives_the_same_episodes_as_before(tmp_path):
    built, truth = write_loop_maps(tmp_path)
    single = GridNavEnv(map_yaml=built, truth_yaml=truth)
    as_set = GridNavEnv(map_set=[(built, truth)])
    uncropped = GridNavEnv(maps=load_nav_maps(built, truth, crop_margin_m=None))
    for env in (single, as_set, uncropped):
        _, info = env.reset(seed=11)
        first = [tuple(np.round(info["pose"], 9))]
        for _ in range(5):
            _, info = env.reset()
            first.append(tuple(np.round(info["pose"], 9)))
        env.first = first
    assert single.first == as_set.first == uncropped.first


def test_maps_share_their_arrays_between_envs(sweep_like):
    from sim.nav.map_set import load_map_list

    maps = load_map_list(load_map_set(sweep_like))
    a, b = GridNavEnv(maps=maps), GridNavEnv(maps=maps)
    assert a._states[2]["collide"] is b._states[2]["collide"]


def test_waypoint_follows_the_corridor_round_the_false_obstacle(tmp_path):
    """Goal TOP_RIGHT from TOP_LEFT with a false block in the top corridor: the goal bearing points along the
    top corridor (into the block), the waypoint down the west side, the way round the loop on the built map."""
    built, truth = write_loop_maps(tmp_path, error="false_obstacle")
    env = GridNavEnv(map_yaml=built, truth_yaml=truth, observation=("goal", "waypoint"), waypoint_lookahead_m=2.0)
    obs, _ = env.reset(seed=0, options={"start": (*TOP_LEFT, 0.0), "goal": TOP_RIGHT})
    assert abs(obs["goal"][1]) < 0.05                       # goal straight ahead (east)
    assert obs["waypoint"][0] <= 2.0 + 0.1
    assert obs["waypoint"][1] < -0.9                        # the waypoint is to the right: south, down the west side
    # near the goal the waypoint is the goal
    obs, _ = env.reset(seed=0, options={"start": (TOP_RIGHT[0] - 1.0, TOP_RIGHT[1], 0.0), "goal": TOP_RIGHT})
    assert obs["waypoint"] == pytest.approx(obs["goal"], abs=1e-5)


# ------------------------------------------------------------------ PPO and the CLI

def test_train_nav_and_nav_with_the_policy(sweep_like, tmp_path, capsys):
    maps = tmp_path / "maps"
    assert bench_main(["nav-maps", str(sweep_like), "--out", str(maps)]) == 0
    model = tmp_path / "ppo"
    assert bench_main(["train-nav", "--maps", str(maps), "--seeds", "0", "--eval-seeds", "1", "--steps", "1024",
                       "--envs", "2", "--eval-every", "512", "--eval-episodes", "2", "--out", str(model),
                       "--quiet"]) == 0
    meta = json.loads((model / "train.json").read_text())
    assert meta["format"] == "legosm-navpolicy/1" and meta["env_steps"] >= 1024
    assert meta["train_maps"] == ["default-loop_demo-seed0", "kf1-loop_demo-seed0"]
    assert meta["eval_maps"] == ["default-loop_demo-seed1", "kf1-loop_demo-seed1"]
    evals = [r for r in meta["curve"] if r.get("eval_success") is not None]
    assert len(evals) >= 2 and all(0 <= r["eval_success"] <= 1 for r in evals)
    for f in ("policy.zip", "learning_curve.csv", "learning_curve.png"):
        assert (model / f).is_file()
    run = sweep_like / "runs" / "default" / "loop_demo" / "seed1"
    out = tmp_path / "nav.json"
    capsys.readouterr()
    assert bench_main(["nav", str(run), "--episodes", "3", "--policy", str(model), "--json", str(out),
                       "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "policy: success" in text and "policy path / A* path" in text
    doc = json.loads(out.read_text())
    a, p = doc["per_episode"], doc["policy"]["per_episode"]
    assert [e["start"] for e in a] == [e["start"] for e in p]  # the same episodes as A*
    # the drift-aware report over a map set
    rep = tmp_path / "drift"
    assert bench_main(["nav", str(maps), "--episodes", "2", "--policy", str(model), "--out", str(rep),
                       "--quiet"]) == 0
    rows = (rep / "nav.csv").read_text().splitlines()
    assert rows[0].startswith("map,world,scenario,seed,config,ate_rmse_m") and len(rows) == 5
    assert (rep / "success_vs_ate.png").stat().st_size > 5000
    assert json.loads((rep / "nav.json").read_text())["summary"]["maps"] == 4
    # bad policy folder: one line, exit 1
    assert bench_main(["nav", str(run), "--policy", str(tmp_path), "--quiet"]) == 1
    assert "not a policy folder" in capsys.readouterr().err
    assert bench_main(["nav", str(run), "--crawler", "1", "--quiet"]) == 2


# ------------------------------------------------------------------ CrawlerNav-v0

@pytest.fixture(scope="module")
def room(tmp_path_factory):
    """The calibration room's truth grid as both the built and the truth map (a perfect SLAM map)."""
    from sim.truth.grid import write_truth

    out = tmp_path_factory.mktemp("room")
    write_truth("calibration_room", out, seed=0)
    return out / "truth_grid.yaml"


@pytest.fixture(scope="module")
def crawler_env(room):
    from sim.nav.crawler_env import CrawlerNavEnv

    return CrawlerNavEnv(world="calibration_room", world_seed=0, map_yaml=room, truth_yaml=room,
                         observation=("scan", "goal", "velocity", "waypoint", "patch"), max_episode_steps=400)


def test_crawler_nav_passes_check_env_and_draws_gridnav_episodes(crawler_env, room):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(crawler_env, skip_render_check=True)
    grid = GridNavEnv(map_yaml=room, truth_yaml=room)
    for seed in (0, 5):
        _, ci = crawler_env.reset(seed=seed)
        _, gi = grid.reset(seed=seed)
        assert np.allclose(ci["goal_xy"], gi["goal_xy"])
        assert np.allclose(ci["pose"][:2], gi["pose"][:2], atol=0.03)      # settled where it was put
        assert abs(math.remainder(ci["pose"][2] - gi["pose"][2], 2 * math.pi)) < 0.03
    assert gym.spec("legosm/CrawlerNav-v0").max_episode_steps == 1000


def test_crawler_nav_follows_set_points_and_its_scan_sees_the_world(crawler_env):
    env = crawler_env
    g = env.grid
    # a free spot with room around: the drawn start of seed 0, facing its goal
    _, info = env.reset(seed=0)
    obs = env._observe()
    # the LiDAR-derived scan and the one cast on the (truth = built) grid agree where both see a wall
    grid_scan = g._obs()["scan"] if "scan" in g.obs_keys else None
    assert grid_scan is not None
    both = (obs["scan"] < 7.0) & (grid_scan < 7.0)
    assert both.sum() > 20
    assert np.median(np.abs(obs["scan"][both] - grid_scan[both])) < 0.1
    # hold (0, 0.6) for 1 s: it turns on the spot by about 0.6 rad (skid-steer slip allowed)
    yaw0 = info["pose"][2]
    for _ in range(10):
        _, _, term, _, info = env.step(np.array([0.0, 0.6], dtype=np.float32))
        assert not term
    turned = math.remainder(info["pose"][2] - yaw0, 2 * math.pi)
    assert 0.4 < turned < 0.75
    assert np.linalg.norm(info["pose"][:2] - env.grid.pose[:2]) < 1e-9


def test_crawler_nav_collision_is_a_mujoco_contact(crawler_env):
    env = crawler_env
    _, info = env.reset(seed=1)
    term = False
    for _ in range(300):  # full speed ahead until something is hit
        _, r, term, trunc, info = env.step(np.array([1.5, 0.0], dtype=np.float32))
        if term or trunc:
            break
    assert term and info["collision"] and not info["is_success"]
    assert info["contacts"] and isinstance(info["contacts"][0][1], str) and r < -5


def test_crawler_nav_bad_arguments(room):
    from sim.nav.crawler_env import CrawlerNavEnv

    with pytest.raises(ConfigError, match="physics_timestep_s"):
        CrawlerNavEnv(world="calibration_room", map_yaml=room, physics_timestep_s=0.003)
    with pytest.raises(ConfigError, match="run .*or world and map_yaml"):
        CrawlerNavEnv(map_yaml=room)


def test_a_grid_policy_drives_the_crawler_on_the_same_episodes(room, tmp_path):
    """The sim-to-sim path: a policy trained in GridNav-v0 (here barely: the pipeline, not the skill) drives
    CrawlerNav-v0 on the episodes it had in the grid env."""
    from sim.nav.evaluate import evaluate_policy, evaluate_policy_crawler
    from sim.nav.map_set import MapEntry
    from sim.nav.rl import NavPolicy, TrainSettings, train_policy

    entry = MapEntry(name="room", grid=room, truth_grid=room, world="calibration_room", seed=0)
    train_policy([entry], tmp_path / "p", TrainSettings(steps=512, n_envs=2, eval_every=10**9, eval_episodes=1))
    policy = NavPolicy(tmp_path / "p" / "policy.zip")
    grid = evaluate_policy(room, room, policy, episodes=2, seed=4, max_episode_steps=60)
    crawl = evaluate_policy_crawler("calibration_room", 0, room, room, policy, episodes=2, seed=4,
                                    max_episode_steps=60)
    assert [e.goal for e in crawl.episodes] == [e.goal for e in grid.episodes]
    assert all(e.outcome in ("success", "collision", "timeout") for e in crawl.episodes)
    assert all(e.steps <= 60 for e in crawl.episodes)


def test_a_map_too_wrong_to_draw_episodes_is_a_row_not_a_crash(tmp_path):
    from legosm.io.mapserver import OCCUPIED, read_map_server, write_map_server
    from sim.nav.drift import evaluate_map_set, write_drift_report

    good = _fake_run(tmp_path / "runs" / "a" / "seed0", seed=0)
    bad = _fake_run(tmp_path / "runs" / "b" / "seed1", seed=1, ate=4.0, scenario="broken")
    g = read_map_server(bad / "truth_grid.yaml")
    g.data[:] = OCCUPIED                     # the world is nowhere where the built map says free
    write_map_server(g, bad / "truth_grid.yaml")
    entries = load_map_set(tmp_path / "runs")
    rows, details = evaluate_map_set(entries, episodes=3)
    assert rows[0]["error"] is None and rows[0]["astar_success"] == 1.0
    assert "passable in both" in rows[1]["error"] and rows[1]["astar_success"] is None
    summ = write_drift_report(rows, details, tmp_path / "rep")
    assert summ["maps_without_episodes"] == 1 and summ["astar_success"] == 1.0
    assert (tmp_path / "rep" / "success_vs_ate.png").is_file()
    assert good.name == "seed0"
