"""Does the built map serve navigation? The A* + pure-pursuit baseline on a bench run's grids, in the
grid env and in the MuJoCo world.

* :func:`evaluate_baseline`: ``episodes`` episodes of :class:`sim.nav.env.GridNavEnv` on the
  run's ``grid.yaml`` with collisions judged on its ``truth_grid.yaml``, driven by
  :class:`sim.nav.planner.AStarPursuit`. Per episode: outcome (success, collision, timeout,
  no plan), driven path length, and its ratio to the truth-grid optimum
  (:func:`sim.nav.planner.truth_optimum_m`).
* :func:`closed_loop`: episodes drawn the same way, planned on the built grid, then driven by the
  physics crawler in the run's world (:func:`sim.physics.drive.drive_route`, static world: no
  pedestrians); reached = within ``goal_tolerance_m`` of the goal with no contact.

World frame, metres, seconds. The run's ``metrics.json`` names its world and seed.
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from legosm.errors import FormatError
from legosm.polyline import arc_length
from sim.nav.env import GridNavEnv
from sim.nav.map_set import run_grids
from sim.nav.planner import AStarPursuit, clearance_cost, plan_path, truth_optimum_m
from sim.physics.drive import drive_route

__all__ = ["NavEpisode", "NavReport", "ClosedLoopEpisode", "run_grids", "evaluate_baseline", "closed_loop",
           "evaluate_policy", "evaluate_policy_crawler", "path_vs_reference"]

OUTCOMES = ("success", "collision", "timeout", "no_plan")


@dataclass
class NavEpisode:
    """One baseline episode. ``path_ratio``: (driven length + final distance to the goal) / truth
    optimum, for successes only (NaN otherwise)."""

    index: int
    start: list[float]
    goal: list[float]
    outcome: str
    steps: int
    path_length_m: float
    plan_length_m: float
    optimum_m: float
    path_ratio: float


@dataclass
class NavReport:
    map_yaml: str
    truth_yaml: str | None
    seed: int
    episodes: list[NavEpisode] = field(default_factory=list)
    wall_s: float = 0.0

    def rate(self, outcome: str) -> float:
        return sum(e.outcome == outcome for e in self.episodes) / max(len(self.episodes), 1)

    @property
    def success_rate(self) -> float:
        return self.rate("success")

    @property
    def collision_rate(self) -> float:
        return self.rate("collision")

    def ratios(self) -> np.ndarray:
        return np.array([e.path_ratio for e in self.episodes if e.outcome == "success"])

    def summary(self) -> dict:
        r = self.ratios()
        out = {"episodes": len(self.episodes), **{f"{o}_rate": self.rate(o) for o in OUTCOMES}}
        out.update({"path_ratio_mean": float(r.mean()) if len(r) else None,
                    "path_ratio_median": float(np.median(r)) if len(r) else None,
                    "path_ratio_max": float(r.max()) if len(r) else None, "wall_s": self.wall_s})
        return out

    def to_dict(self) -> dict:
        return {"map_yaml": self.map_yaml, "truth_yaml": self.truth_yaml, "seed": self.seed, **self.summary(),
                "per_episode": [asdict(e) for e in self.episodes]}


def evaluate_baseline(map_yaml, truth_yaml=None, *, episodes: int = 50, seed: int = 0,
                      max_episode_steps: int = 3000, speed_mps: float = 0.8, inflation_m: float = 0.1,
                      progress=None) -> NavReport:
    """Run the reference navigator for ``episodes`` episodes (the first reset seeded with ``seed``)."""

    if not isinstance(episodes, int) or episodes < 1:
        raise FormatError(f"episodes must be a positive integer, got {episodes!r}")
    t0 = time.perf_counter()
    env = GridNavEnv(map_yaml=map_yaml, truth_yaml=truth_yaml, inflation_m=inflation_m,
                     max_episode_steps=max_episode_steps, observation=("goal",))
    agent = AStarPursuit(env.maps, speed_mps=speed_mps)
    report = NavReport(str(map_yaml), None if truth_yaml is None else str(truth_yaml), int(seed))
    for k in range(episodes):
        _, info = env.reset(seed=seed if k == 0 else None)
        start, goal = info["pose"].tolist(), info["goal_xy"].tolist()
        plan = agent.reset(info["pose"], info["goal_xy"])
        optimum = truth_optimum_m(env.maps, info["pose"][:2], info["goal_xy"])
        outcome, steps = "no_plan", 0
        if plan is not None:
            while True:
                _, _, terminated, truncated, info = env.step(agent.act(info["pose"]))
                steps += 1
                if terminated or truncated:
                    outcome = "success" if info["is_success"] else "collision" if info["collision"] else "timeout"
                    break
        driven = float(info["path_length_m"])
        ratio = (driven + info["distance_m"]) / optimum if outcome == "success" and optimum > 0 else math.nan
        report.episodes.append(NavEpisode(k, start, goal, outcome, steps, driven,
                                          plan.length_m if plan is not None else math.nan, optimum, ratio))
        if progress is not None:
            progress(k + 1, episodes, outcome)
    report.wall_s = time.perf_counter() - t0
    return report


@dataclass
class ClosedLoopEpisode:
    """One drive of the physics crawler along a plan made on the built grid."""

    index: int
    start: list[float]
    goal: list[float]
    plan_length_m: float
    reached: bool
    contacts: list[tuple[float, str]]
    goal_error_m: float
    driven_m: float
    sim_seconds: float
    wall_s: float

    @property
    def ok(self) -> bool:
        return self.reached and not self.contacts


def _cut_end(xy: np.ndarray, cut_m: float) -> np.ndarray:
    """The polyline ``xy`` without its last ``cut_m`` of arc length (unchanged when shorter than 2 cut)."""

    s = arc_length(xy)
    if s[-1] <= 2 * cut_m:
        return xy
    end = s[-1] - cut_m
    k = int(np.searchsorted(s, end))
    last = xy[k - 1] + (xy[k] - xy[k - 1]) * (end - s[k - 1]) / max(s[k] - s[k - 1], 1e-12)
    return np.vstack([xy[:k], last])


def closed_loop(run_dir, *, episodes: int = 1, seed: int = 0, speed_mps: float = 0.8, inflation_m: float = 0.1,
                goal_tolerance_m: float = 0.3, progress=None) -> list[ClosedLoopEpisode]:
    """Plan on the run's built grid, drive the MuJoCo crawler along the plan in the run's world.

    Start and goal come from the env's sampler (first reset seeded with ``seed``), so the same
    seed gives the same episodes as :func:`evaluate_baseline`.
    """

    grid, truth, metrics = run_grids(run_dir)
    world, world_seed = metrics.get("world"), metrics.get("seed")
    if not world or world_seed is None:
        raise FormatError(f"{Path(run_dir) / 'metrics.json'}: needs the fields 'world' and 'seed' "
                          "(a legosm-bench run folder)")
    env = GridNavEnv(map_yaml=grid, truth_yaml=truth, inflation_m=inflation_m, observation=("goal",))
    extra = clearance_cost(env.maps)
    out = []
    for k in range(episodes):
        _, info = env.reset(seed=seed if k == 0 else None)
        start, goal = info["pose"], info["goal_xy"]
        plan = plan_path(env.maps, start[:2], goal, extra=extra)
        t0 = time.perf_counter()
        if plan is None:
            out.append(ClosedLoopEpisode(k, start.tolist(), goal.tolist(), math.nan, False, [], math.nan, 0.0, 0.0,
                                         0.0))
            continue
        # the episode's goal is a disc of goal_tolerance_m, as in the env: the crawler is sent to the
        # point of the plan 0.8 tolerance before its end, so it stops inside the disc
        wp = _cut_end(plan.waypoints_xy, 0.8 * goal_tolerance_m)
        rep = drive_route(world, seed=int(world_seed), speed_mps=speed_mps, waypoints=wp,
                          start=tuple(float(v) for v in start))
        err = float(np.linalg.norm(rep.final_xy - goal))
        out.append(ClosedLoopEpisode(k, start.tolist(), goal.tolist(), plan.length_m,
                                     bool(err <= goal_tolerance_m), list(rep.collisions), err, rep.path_length_m,
                                     rep.sim_seconds, time.perf_counter() - t0))
        if progress is not None:
            progress(k + 1, episodes, "reached" if out[-1].ok else "failed")
    return out


# ---------------------------------------------------------------------------------------------- a trained policy

def _policy_report(episodes, env, map_yaml, truth_yaml, seed: int, t0: float) -> NavReport:
    rep = NavReport(str(map_yaml), None if truth_yaml is None else str(truth_yaml), int(seed))
    core = getattr(env, "grid", env)
    for e in episodes:
        optimum = truth_optimum_m(core.maps, np.asarray(e.start[:2]), np.asarray(e.goal))
        ratio = ((e.path_length_m + e.final_distance_m) / optimum if e.outcome == "success" and optimum > 0
                 else math.nan)
        rep.episodes.append(NavEpisode(e.index, e.start, e.goal, e.outcome, e.steps, e.path_length_m, math.nan,
                                       optimum, ratio))
    rep.wall_s = time.perf_counter() - t0
    return rep


def evaluate_policy(map_yaml, truth_yaml, policy, *, episodes: int = 50, seed: int = 0,
                    max_episode_steps: int = 1000, progress=None) -> NavReport:
    """A trained policy (:class:`sim.nav.rl.NavPolicy`) in ``GridNav-v0`` on one map pair: the episodes of
    :func:`evaluate_baseline` with the same ``seed`` (same sampler, same draws)."""
    from sim.nav.rl import run_policy

    if not isinstance(episodes, int) or episodes < 1:
        raise FormatError(f"episodes must be a positive integer, got {episodes!r}")
    t0 = time.perf_counter()
    kw = {k: v for k, v in policy.env_kwargs.items() if k != "max_episode_steps"}
    env = GridNavEnv(map_yaml=map_yaml, truth_yaml=truth_yaml, max_episode_steps=max_episode_steps, **kw)
    eps = run_policy(env, policy, episodes, seed, max_steps=max_episode_steps, progress=progress)
    return _policy_report(eps, env, map_yaml, truth_yaml, seed, t0)


def evaluate_policy_crawler(world: str, world_seed: int, map_yaml, truth_yaml, policy, *, episodes: int = 10,
                            seed: int = 0, max_episode_steps: int = 1000, physics_timestep_s: float = 0.01,
                            progress=None) -> NavReport:
    """The policy driving the MuJoCo crawler (``CrawlerNav-v0``) in ``world``: the same episodes as
    :func:`evaluate_policy` with the same ``seed``; collisions are MuJoCo contacts."""
    from sim.nav.crawler_env import CrawlerNavEnv
    from sim.nav.rl import run_policy

    t0 = time.perf_counter()
    kw = {k: v for k, v in policy.env_kwargs.items() if k != "max_episode_steps"}
    env = CrawlerNavEnv(world=world, world_seed=int(world_seed), map_yaml=map_yaml, truth_yaml=truth_yaml,
                        physics_timestep_s=physics_timestep_s, max_episode_steps=max_episode_steps, **kw)
    eps = run_policy(env, policy, episodes, seed, max_steps=max_episode_steps, progress=progress)
    return _policy_report(eps, env, map_yaml, truth_yaml, seed, t0)


def path_vs_reference(report: NavReport, reference: NavReport) -> np.ndarray:
    """Per episode that both succeeded: (driven + final distance) of ``report`` over that of ``reference``
    (the A* baseline on the same episodes)."""
    out = []
    for a, b in zip(report.episodes, reference.episodes):
        if a.outcome == "success" and b.outcome == "success":
            out.append(a.path_ratio / b.path_ratio)
    return np.array(out)
