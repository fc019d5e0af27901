"""The grid-navigation env (sim.nav), its planner and the `legosm-bench nav` command, on synthetic map
pairs (sim.nav.demo_maps) whose truth is known exactly."""
from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim.nav  # noqa: F401  (registers the ids)
from legosm.errors import ConfigError, FormatError
from legosm.io.mapserver import FREE, OCCUPIED, OccupancyGrid, read_map_server, write_map_server
from sim.bench.cli import main as bench_main
from sim.nav import ENV_IDS
from sim.nav.demo_maps import TOP_LEFT, TOP_RIGHT, write_loop_maps
from sim.nav.env import DISCRETE_ACTIONS, DT_S, GridNavEnv
from sim.nav.evaluate import evaluate_baseline
from sim.nav.maps import CRAWLER_FOOTPRINT_M, component_labels, load_nav_maps
from sim.nav.planner import AStarPursuit, plan_path, truth_optimum_m
from sim.physics.robot import CrawlerParams

GRID_ENV_IDS = sorted(k for k in ENV_IDS if k.startswith("legosm/GridNav"))  # CrawlerNav: test_nav_rl.py


@pytest.fixture(scope="module")
def maps_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("navmaps")
    return {err: write_loop_maps(root / str(err), error=err) for err in (None, "false_obstacle", "missing_wall")}


@pytest.fixture()
def clean(maps_dir):
    return maps_dir[None]


def _drive(env, agent, start, goal, max_steps=3000):
    _, info = env.reset(seed=0, options={"start": start, "goal": goal})
    plan = agent.reset(info["pose"], info["goal_xy"])
    for _ in range(max_steps):
        _, _, term, trunc, info = env.step(agent.act(info["pose"]))
        if term or trunc:
            break
    return plan, info


# ------------------------------------------------------------------ gymnasium contract

@pytest.mark.parametrize("env_id", GRID_ENV_IDS)
def test_check_env_passes(env_id, clean):
    built, truth = clean
    for obs in (("patch", "goal", "velocity"), ("patch", "goal", "velocity", "scan")):
        env = gym.make(env_id, map_yaml=built, truth_yaml=truth, observation=obs, render_mode="rgb_array")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the checker's advice to normalise a Box in physical units
            check_env(env.unwrapped)
        env.close()


def test_registration_is_lazy_and_versioned():
    for env_id, entry in ENV_IDS.items():
        spec = gym.spec(env_id)
        assert isinstance(spec.entry_point, str) and spec.entry_point == entry
        assert spec.namespace == "legosm" and spec.version == 0
        assert spec.max_episode_steps == 1000


def test_action_limits_and_footprint_are_the_crawlers(clean):
    p = CrawlerParams()
    env = GridNavEnv(map_yaml=clean[0])
    assert env.action_space.high.tolist() == [p.max_speed_mps, p.max_yaw_rate]
    assert env.action_space.low.tolist() == [-p.max_speed_mps, -p.max_yaw_rate]
    assert env.maps.footprint_m == CRAWLER_FOOTPRINT_M == (1.185, 0.765)  # worlds/robots/crawler.xml chassis


@pytest.mark.parametrize("env_id", GRID_ENV_IDS)
def test_same_seed_same_rollout(env_id, clean):
    built, truth = clean

    def rollout(seed):
        env = gym.make(env_id, map_yaml=built, truth_yaml=truth, observation=("patch", "goal", "velocity", "scan"))
        env.action_space.seed(seed)
        obs, info = env.reset(seed=seed)
        trace = [obs, info["pose"]]
        for _ in range(300):
            obs, r, term, trunc, info = env.step(env.action_space.sample())
            trace += [obs, r, term, trunc, info["pose"]]
            if term or trunc:
                obs, info = env.reset()
                trace += [obs, info["pose"]]
        return trace

    a, b, c = rollout(7), rollout(7), rollout(8)
    assert len(a) == len(b)
    for x, y in zip(a, b):
        if isinstance(x, dict):
            assert x.keys() == y.keys() and all(np.array_equal(x[k], y[k]) for k in x)
        else:
            assert np.array_equal(x, y)
    assert not np.array_equal(a[1], c[1])  # another seed, another start


def test_make_vec_sync_and_async(clean):
    built, truth = clean
    for mode, n in (("sync", 3), ("async", 2)):
        envs = gym.make_vec("legosm/GridNav-v0", num_envs=n, vectorization_mode=mode, map_yaml=str(built),
                            truth_yaml=str(truth))
        obs, _ = envs.reset(seed=3)
        assert obs["patch"].shape == (n, 64, 64) and obs["patch"].dtype == np.float32
        for _ in range(20):
            obs, r, term, trunc, _ = envs.step(envs.action_space.sample())
        assert r.shape == (n,) and obs["goal"].shape == (n, 2)
        envs.close()


# ------------------------------------------------------------------ dynamics, observation, reward

def test_unicycle_kinematics_and_clipping(clean):
    built, truth = clean
    env = GridNavEnv(map_yaml=built, truth_yaml=truth)
    env.reset(seed=0, options={"start": (2.0, 8.9, 0.0), "goal": TOP_RIGHT})
    for _ in range(10):
        obs, *_ = env.step(np.array([1.0, 0.0], dtype=np.float32))
    assert env.pose == pytest.approx([3.0, 8.9, 0.0], abs=1e-9)
    obs, *_ = env.step(np.array([5.0, -9.0], dtype=np.float32))  # clipped to the crawler's limits
    assert obs["velocity"] == pytest.approx([1.5, -1.0])
    # an arc of radius 0.5 m: omega 1 rad/s, v 0.5 m/s for 1.5 s, in the east corridor heading north
    env.reset(seed=0, options={"start": (15.2, 4.0, math.pi / 2), "goal": TOP_RIGHT})
    for _ in range(15):
        _, _, term, _, _ = env.step(np.array([0.5, 1.0]))
        assert not term
    x, y, th = env.pose
    t = 15 * DT_S
    assert (x, y, th) == pytest.approx((15.2 - 0.5 * (1 - math.cos(t)), 4.0 + 0.5 * math.sin(t), math.pi / 2 + t),
                                       abs=1e-9)


def test_patch_is_egocentric_and_goal_bearing(clean):
    built, truth = clean
    env = GridNavEnv(map_yaml=built, truth_yaml=truth, observation=("patch", "goal", "scan"), scan_beams=4)
    # facing +y (north) 0.6 m below the outer wall's face at y = 9.8
    obs, _ = env.reset(seed=0, options={"start": (4.0, 9.2, math.pi / 2), "goal": (10.0, 9.2)})
    patch = obs["patch"]
    n = patch.shape[0]
    # rows are base-frame x (ahead at the top): the wall 0.6 m ahead lies ~6 rows above the centre
    centre = (n - 1) / 2.0
    col = patch[:, n // 2]
    ahead_rows = np.flatnonzero(col[: n // 2] == 1.0)
    behind_rows = n // 2 + np.flatnonzero(col[n // 2:] == 1.0)
    assert (centre - ahead_rows.max()) * 0.1 == pytest.approx(0.6, abs=0.1)
    assert (behind_rows.min() - centre) * 0.1 == pytest.approx(1.6, abs=0.1)  # the block's face at y = 7.6 m
    # columns are base-frame y (left at column 0): facing north, the west is left; the map edge is
    # unknown (0.5) beyond the outer wall at x = 0.2 m, 3.8 m to the left, outside the 3.2 m half-patch
    assert patch[n // 2, 0] == 0.0 and patch[n // 2, -1] == 0.0
    assert patch[n // 2, n // 2] == 0.0  # under the robot: free
    # the goal is 6 m east = to the robot's right: bearing -pi/2
    assert obs["goal"] == pytest.approx([6.0, -math.pi / 2], abs=1e-5)
    # scan beams from -pi counter-clockwise: index 2 (0 rad) points ahead, to the wall 0.6 m away
    assert obs["scan"][2] == pytest.approx(0.6, abs=0.06)
    # beam index 1 (-pi/2) points east along the corridor: open for > 5 m
    assert obs["scan"][1] > 5.0


def test_reward_is_geodesic_progress(clean):
    built, truth = clean
    env = GridNavEnv(map_yaml=built, truth_yaml=truth, time_penalty=0.01)
    _, info = env.reset(seed=0, options={"start": (3.02, 8.9, 0.0), "goal": TOP_RIGHT})
    g0 = info["geodesic_m"]
    assert g0 == pytest.approx(TOP_RIGHT[0] - 3.02, abs=0.1)
    _, r, *_ = env.step(np.array([1.0, 0.0]))
    assert r == pytest.approx(0.1 - 0.01, abs=0.02)
    _, r, *_ = env.step(np.array([-1.0, 0.0]))
    assert r == pytest.approx(-0.1 - 0.01, abs=0.02)


def test_goal_and_collision_terminate(clean):
    built, truth = clean
    env = GridNavEnv(map_yaml=built, truth_yaml=truth, goal_reward=10.0, collision_penalty=10.0)
    env.reset(seed=0, options={"start": (13.0, 8.9, 0.0), "goal": (13.5, 8.9)})
    _, r, term, _, info = None, None, False, None, None
    for _ in range(10):
        _, r, term, _, info = env.step(np.array([1.0, 0.0]))
        if term:
            break
    assert term and info["is_success"] and not info["collision"] and r > 9.0
    env.reset(seed=0, options={"start": (13.0, 8.9, math.pi / 2), "goal": (4.0, 8.9)})  # facing the north wall
    for _ in range(20):
        _, r, term, _, info = env.step(np.array([1.0, 0.0]))
        if term:
            break
    assert term and info["collision"] and not info["is_success"] and r < -9.0
    # nose at y = 8.9 + 0.5925 + 0.1 k: the face at 9.8 is reached in the 4th step
    assert env._steps == 4


def test_sampled_starts_and_goals_are_free_and_connected_in_both(tmp_path):
    # the built grid believes in a room the world does not have: free in built, rock in truth
    truth_g = read_map_server(write_loop_maps(tmp_path)[1])
    built = truth_g.data.copy()
    room = (slice(60, 140), slice(150, 250))  # inside the central block (y 2.5-6.5, x 7-12 m)
    built[room] = FREE
    built_yaml = write_map_server(OccupancyGrid(built, 0.05, truth_g.origin_xy), tmp_path / "room.yaml")
    env = GridNavEnv(map_yaml=built_yaml, truth_yaml=tmp_path / "truth_grid.yaml")
    m = env.maps
    lab_b, lab_t = component_labels(m.plan_passable), component_labels(m.truth_passable)
    obs, info = env.reset(seed=11)
    for k in range(300):
        if k:
            obs, info = env.reset()
        s, g = info["pose"], info["goal_xy"]
        si, gi = m.cell_of(s), m.cell_of(g)
        for ij in (si, gi):
            assert m.plan_passable[ij] and m.truth_passable[ij]
        assert lab_b[si] == lab_b[gi] and lab_t[si] == lab_t[gi]
        assert not (60 <= si[0] < 140 and 150 <= si[1] < 250)
        assert np.hypot(*(s[:2] - g)) >= 2.0
        assert not env.footprint_collides(s)
        assert m.plan_clearance_m[si] >= m.circumscribed_m + m.inflation_m - 1e-9


def test_render_draws_map_footprint_goal(clean):
    built, truth = clean
    env = gym.make("legosm/GridNav-v0", map_yaml=built, truth_yaml=truth, render_mode="rgb_array")
    env.reset(seed=0, options={"start": (*TOP_LEFT, 0.0), "goal": TOP_RIGHT})
    env.unwrapped.show_plan(np.column_stack([np.linspace(1.1, 14.9, 200), np.full(200, 8.5)]))
    for _ in range(30):
        env.step(np.array([1.0, 0.0]))
    img = env.render()
    assert img.shape == (480, 640, 3) and img.dtype == np.uint8
    colours = {tuple(c) for c in img.reshape(-1, 3)[::7]}
    assert (30, 170, 60) in colours and (220, 20, 20) in colours and (0, 0, 0) in colours
    every = {tuple(c) for c in img.reshape(-1, 3)}
    assert (40, 90, 230) in every and (120, 200, 255) in every  # the driven path, the plan


def test_discrete_actions_map_to_twists(clean):
    built, truth = clean
    env = gym.make("legosm/GridNavDiscrete-v0", map_yaml=built, truth_yaml=truth)
    assert env.action_space.n == len(DISCRETE_ACTIONS) == 7
    env.reset(seed=0, options={"start": (3.0, 8.9, 0.0), "goal": TOP_RIGHT})
    obs, *_ = env.step(4)
    assert obs["velocity"] == pytest.approx([0.0, 1.0])
    obs, *_ = env.step(0)
    assert obs["velocity"] == pytest.approx([1.5, 0.0])
    with pytest.raises(ValueError):
        env.step(7)


# ------------------------------------------------------------------ planner and map errors

def test_astar_matches_the_truth_optimum_on_a_clean_map(clean):
    built, truth = clean
    env = GridNavEnv(map_yaml=built, truth_yaml=truth)
    plan, info = _drive(env, AStarPursuit(env.maps), (*TOP_LEFT, 0.0), TOP_RIGHT)
    assert info["is_success"] and not info["collision"]
    assert truth_optimum_m(env.maps, TOP_LEFT, TOP_RIGHT) == pytest.approx(13.8, abs=0.05)
    assert plan.length_m == pytest.approx(13.8, abs=0.1)
    # the plan keeps the robot mid-corridor: every waypoint has the clearance the footprint needs
    m = env.maps
    clear = np.array([m.plan_clearance_m[m.cell_of(p)] for p in plan.waypoints_xy[3:-3]])
    assert clear.min() >= m.plan_radius_m


def test_false_obstacle_makes_the_planner_detour(maps_dir):
    built, truth = maps_dir["false_obstacle"]
    env = GridNavEnv(map_yaml=built, truth_yaml=truth, max_episode_steps=3000)
    plan, info = _drive(env, AStarPursuit(env.maps), (*TOP_LEFT, 0.0), TOP_RIGHT)
    assert info["is_success"] and not info["collision"]
    optimum = truth_optimum_m(env.maps, TOP_LEFT, TOP_RIGHT)
    assert optimum == pytest.approx(13.8, abs=0.05)
    assert plan.length_m > 1.8 * optimum  # round the bottom of the loop
    assert min(p[1] for p in plan.waypoints_xy) < 2.0  # the bottom corridor spans y 0.2-2.4 m
    assert (info["path_length_m"] + info["distance_m"]) / optimum > 1.8


def test_missing_wall_is_a_collision_on_truth(maps_dir):
    built, truth = maps_dir["missing_wall"]
    env = GridNavEnv(map_yaml=built, truth_yaml=truth)
    plan, info = _drive(env, AStarPursuit(env.maps), (*TOP_LEFT, 0.0), TOP_RIGHT)
    assert plan.length_m == pytest.approx(13.8, abs=0.1)  # straight through where the wall is
    assert info["collision"] and not info["is_success"]
    assert info["pose"][0] + CRAWLER_FOOTPRINT_M[0] / 2 == pytest.approx(7.95, abs=0.11)  # nose at the wall
    # judged on the built grid alone the same drive succeeds: the map hides the wall
    env_b = GridNavEnv(map_yaml=built)
    _, info_b = _drive(env_b, AStarPursuit(env_b.maps), (*TOP_LEFT, 0.0), TOP_RIGHT)
    assert info_b["is_success"]
    # and the truth optimum goes round the loop
    assert truth_optimum_m(env.maps, TOP_LEFT, TOP_RIGHT) > 25.0


def test_evaluate_baseline_on_clean_and_misleading_maps(maps_dir):
    clean = evaluate_baseline(*maps_dir[None], episodes=30, seed=0)
    assert clean.success_rate >= 0.95 and clean.collision_rate == 0.0
    assert 0.98 <= np.median(clean.ratios()) < 1.05
    again = evaluate_baseline(*maps_dir[None], episodes=30, seed=0)
    assert [e.outcome for e in again.episodes] == [e.outcome for e in clean.episodes]
    assert [e.path_length_m for e in again.episodes] == [e.path_length_m for e in clean.episodes]
    wall = evaluate_baseline(*maps_dir["missing_wall"], episodes=30, seed=0)
    assert wall.collision_rate > 0.1  # every episode whose plan crosses x = 8 m along the top


def test_plan_none_when_unreachable(tmp_path):
    truth_g = read_map_server(write_loop_maps(tmp_path)[1])
    data = truth_g.data.copy()
    data[:, 150:154] = OCCUPIED  # cut the loop in two (x = 7 m) ...
    data[:, 250:254] = OCCUPIED  # ... twice
    g = write_map_server(OccupancyGrid(data, 0.05, truth_g.origin_xy), tmp_path / "cut.yaml")
    maps = load_nav_maps(g)
    assert plan_path(maps, (3.0, 8.9), (1.3, 3.0)) is not None
    assert plan_path(maps, (3.0, 8.9), (9.5, 8.9)) is None


# ------------------------------------------------------------------ bad input

def test_bad_input_gives_clear_errors(tmp_path, clean):
    built, truth = clean
    with pytest.raises(FormatError, match="nothing.yaml: map YAML not found"):
        GridNavEnv(map_yaml=tmp_path / "nothing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("image: [unclosed\n")
    with pytest.raises(FormatError, match="bad.yaml: malformed YAML"):
        GridNavEnv(map_yaml=bad)
    nofield = tmp_path / "nofield.yaml"
    nofield.write_text("image: grid.pgm\nresolution: 0.05\n")
    with pytest.raises(FormatError, match="nofield.yaml: missing field 'origin'"):
        GridNavEnv(map_yaml=nofield)
    # a PGM whose body is not width x height
    pgm = tmp_path / "short.pgm"
    pgm.write_bytes(b"P5\n10 10\n255\n" + bytes(50))
    short = tmp_path / "short.yaml"
    short.write_text("image: short.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(FormatError, match=r"short.pgm: PGM says 10 x 10 = 100 pixels, the file holds 50 bytes"):
        GridNavEnv(map_yaml=short)
    coarse = tmp_path / "coarse.yaml"
    coarse.write_text(f"image: {truth.with_suffix('.pgm')}\nresolution: 0.1\norigin: [-0.5, -0.5, 0]\n")
    with pytest.raises(FormatError, match="coarse.yaml: field 'resolution' is 0.1 m"):
        GridNavEnv(map_yaml=built, truth_yaml=coarse)
    with pytest.raises(ConfigError, match="observation must name some of"):
        GridNavEnv(map_yaml=built, observation=("patch", "lidar"))
    with pytest.raises(ConfigError, match="footprint_m"):
        GridNavEnv(map_yaml=built, footprint_m=(1.0, -1.0))
    with pytest.raises(FormatError, match="the robot fits nowhere"):
        GridNavEnv(map_yaml=built, footprint_m=(6.0, 5.0))
    with pytest.raises(ConfigError, match="map_yaml"):
        GridNavEnv()
    env = GridNavEnv(map_yaml=built)
    with pytest.raises(ValueError, match="'start'.*off the map"):
        env.reset(options={"start": (100.0, 0.0, 0.0)})
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0]))


def test_nav_cli(tmp_path, clean, capsys):
    built, truth = clean
    run = built.parent
    out = tmp_path / "nav.json"
    assert bench_main(["nav", str(run), "--episodes", "5", "--seed", "1", "--json", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "success" in text and "100.0 %" in text and "path / truth optimum" in text
    import json

    rec = json.loads(out.read_text())
    assert rec["episodes"] == 5 and rec["success_rate"] == 1.0 and len(rec["per_episode"]) == 5
    # closed loop needs the run's world: a folder without metrics.json says so in one line
    assert bench_main(["nav", str(run), "--episodes", "1", "--closed-loop", "1", "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "metrics.json: needs the fields 'world' and 'seed'" in err[0]
    assert bench_main(["nav", str(tmp_path / "none"), "--quiet"]) == 1
    assert "not a bench run folder" in capsys.readouterr().err
    # a gate: the missing-wall map fails --min-success
    wall_run = tmp_path / "wall"
    write_loop_maps(wall_run, error="missing_wall")
    assert bench_main(["nav", str(wall_run), "--episodes", "20", "--min-success", "0.95", "--quiet"]) == 1
    assert "below --min-success 0.95" in capsys.readouterr().err
