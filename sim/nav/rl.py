"""A trained navigation baseline: PPO (stable-baselines3) on ``legosm/GridNav-v0`` over many maps.

The policy sees :data:`FEATURE_KEYS` of the env's observation, flattened by :class:`NavFeatures` into one
float32 vector in [-1, 1] (scan / range limit; goal and waypoint distance, cosine and sine of their
bearings; the last twist over its limits) and acts in [-1, 1]^2, rescaled to (v m/s, omega rad/s) by
gymnasium's ``RescaleAction``. The same wrappers make ``legosm/CrawlerNav-v0`` usable by the same policy
(its scan comes from the simulated LiDAR instead of the built grid).

* :func:`train_policy`: PPO on ``n_envs`` copies of a multi-map ``GridNavEnv`` (one map drawn per reset),
  evaluated every ``eval_every`` env steps on held-out maps (deterministic actions, the same episodes each
  time): the learning curve. Writes a policy folder (:data:`POLICY_FORMAT`): ``policy.zip`` (SB3),
  ``train.json`` (env settings, maps, curve, timings), ``learning_curve.csv`` and ``learning_curve.png``.
* :class:`NavPolicy`: a policy folder loaded for acting; :func:`run_policy`: its episodes in any nav env.

Frames and units as in :mod:`sim.nav.env`.
"""
from __future__ import annotations

import csv
import json
import math
import shutil
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import RescaleAction, TimeLimit

from legosm.errors import ConfigError, FormatError

__all__ = ["POLICY_FORMAT", "FEATURE_KEYS", "NavFeatures", "wrap_for_policy", "NavPolicy", "PolicyEpisode",
           "run_policy", "train_policy", "TrainSettings"]

POLICY_FORMAT = "legosm-navpolicy/1"
FEATURE_KEYS = ("scan", "goal", "waypoint", "velocity")
_GOAL_SCALE_M = 10.0


def _nav_core(env):
    """The GridNavEnv behind ``env`` (a CrawlerNavEnv's inner grid env)."""
    base = env.unwrapped
    return getattr(base, "grid", base)


class NavFeatures(gym.ObservationWrapper):
    """The Dict observation of a nav env as one vector in [-1, 1] (module docstring)."""

    def __init__(self, env):
        super().__init__(env)
        missing = [k for k in FEATURE_KEYS if k not in env.observation_space.spaces]
        if missing:
            raise ConfigError(f"NavFeatures: the env's observation lacks {missing}; make it with "
                              f"observation={FEATURE_KEYS}")
        core = _nav_core(env)
        self._scan_max = float(core.scan_max_range_m)
        self._wp = float(core.waypoint_lookahead_m)
        self._vmax, self._wmax = float(core.max_speed_mps), float(core.max_yaw_rate)
        n = env.observation_space["scan"].shape[0] + 3 + 3 + 2
        self.observation_space = spaces.Box(-1.0, 1.0, (n,), dtype=np.float32)

    def observation(self, obs):
        g, w, v = obs["goal"], obs["waypoint"], obs["velocity"]
        return np.concatenate([
            np.clip(obs["scan"] / self._scan_max, 0.0, 1.0),
            [min(g[0] / _GOAL_SCALE_M, 1.0), math.cos(g[1]), math.sin(g[1])],
            [min(w[0] / self._wp, 1.0), math.cos(w[1]), math.sin(w[1])],
            [v[0] / self._vmax, v[1] / self._wmax]]).astype(np.float32)


def wrap_for_policy(env):
    """``NavFeatures(RescaleAction(env, -1, 1))``: the env as the policy sees it."""
    n = env.action_space.shape[0]
    return NavFeatures(RescaleAction(env, np.full(n, -1.0, np.float32), np.full(n, 1.0, np.float32)))


@dataclass
class TrainSettings:
    """PPO and env settings of :func:`train_policy` (saved in ``train.json``)."""

    steps: int = 300_000
    n_envs: int = 8
    seed: int = 0
    n_steps: int = 256              # per env per rollout
    batch_size: int = 128
    n_epochs: int = 10
    learning_rate: float = 3e-4
    lr_decay: bool = True           # linear to 0 over the run: the last policy is not caught mid-oscillation
    gamma: float = 0.99
    gae_lambda: float = 0.95
    net_arch: tuple[int, ...] = (128, 128)
    log_std_init: float = -1.0      # initial action noise: std 0.37 of the [-1, 1] range (0: std 1, mostly crashes)
    max_episode_steps: int = 1000
    eval_every: int = 50_000
    eval_episodes: int = 60
    eval_seed: int = 12345
    scan_beams: int = 64
    waypoint_lookahead_m: float = 2.0


def _env_kwargs(s: TrainSettings) -> dict:
    return {"observation": FEATURE_KEYS, "scan_beams": s.scan_beams, "waypoint_lookahead_m": s.waypoint_lookahead_m}


class NavPolicy:
    """A trained policy folder (``policy.zip`` + ``train.json``), acting deterministically."""

    def __init__(self, path):
        from stable_baselines3 import PPO

        path = Path(path)
        folder = path.parent if path.suffix == ".zip" else path
        meta_p, zip_p = folder / "train.json", folder / "policy.zip"
        if not zip_p.is_file() or not meta_p.is_file():
            raise FormatError(f"{folder}: not a policy folder (needs policy.zip and train.json from "
                              "legosm-bench train-nav)")
        try:
            self.meta = json.loads(meta_p.read_text())
        except json.JSONDecodeError as exc:
            raise FormatError(f"{meta_p}: malformed JSON ({exc.msg}, line {exc.lineno})") from None
        if self.meta.get("format") != POLICY_FORMAT:
            raise FormatError(f"{meta_p}: field 'format' must be {POLICY_FORMAT!r}")
        try:
            self.model = PPO.load(zip_p, device="cpu")
        except Exception as exc:  # SB3 raises many kinds on a damaged zip
            raise FormatError(f"{zip_p}: cannot load the policy ({type(exc).__name__}: {exc})") from None
        self.path = folder
        self.env_kwargs = dict(self.meta["env"])
        self.env_kwargs["observation"] = tuple(self.env_kwargs["observation"])

    def wrap(self, env):
        """``env`` as this policy sees it (:func:`wrap_for_policy`), checking the observation fits."""
        w = wrap_for_policy(env)
        if w.observation_space.shape != self.model.observation_space.shape:
            raise ConfigError(f"{self.path}: the policy takes {self.model.observation_space.shape} features, the env "
                              f"gives {w.observation_space.shape} (scan_beams must be {self.env_kwargs['scan_beams']})")
        return w

    def act(self, features: np.ndarray) -> np.ndarray:
        a, _ = self.model.predict(features, deterministic=True)
        return a


@dataclass
class PolicyEpisode:
    """One episode of a policy: outcome (success, collision, timeout), steps, driven path (m)."""

    index: int
    map: str
    start: list[float]
    goal: list[float]
    outcome: str
    steps: int
    path_length_m: float
    final_distance_m: float


def run_policy(env, policy: NavPolicy, episodes: int, seed: int, *, max_steps: int = 1000,
               progress=None) -> list[PolicyEpisode]:
    """``episodes`` episodes of ``policy`` in the nav env ``env`` (unwrapped: GridNav or CrawlerNav), the first
    reset seeded with ``seed`` (so the episodes are those of :func:`sim.nav.evaluate.evaluate_baseline` with
    the same seed on the same single map)."""
    w = policy.wrap(env)
    out = []
    for k in range(episodes):
        obs, info = w.reset(seed=seed if k == 0 else None)
        start, goal = info["pose"].tolist(), info["goal_xy"].tolist()
        outcome, steps = "timeout", 0
        while steps < max_steps:
            obs, _, terminated, truncated, info = w.step(policy.act(obs))
            steps += 1
            if terminated or truncated:
                if info["is_success"]:
                    outcome = "success"
                elif info["collision"]:
                    outcome = "collision"
                break
        out.append(PolicyEpisode(k, str(info.get("map", "")), start, goal, outcome, steps,
                                 float(info["path_length_m"]), float(info["distance_m"])))
        if progress is not None:
            progress(k + 1, episodes, outcome)
    return out


# ---------------------------------------------------------------------------------------------- training

class _Eval:
    """Deterministic episodes on the held-out maps, the same ones at every call."""

    def __init__(self, maps, names, s: TrainSettings):
        from sim.nav.env import GridNavEnv

        env = GridNavEnv(maps=maps, max_episode_steps=s.max_episode_steps, **_env_kwargs(s))
        env.map_names = list(names)
        self.env = wrap_for_policy(env)
        self.s = s

    def __call__(self, model) -> dict:
        res = {"success": 0, "collision": 0, "timeout": 0}
        obs, _ = self.env.reset(seed=self.s.eval_seed)
        for k in range(self.s.eval_episodes):
            if k:
                obs, _ = self.env.reset()
            while True:
                a, _ = model.predict(obs, deterministic=True)
                obs, _, term, trunc, info = self.env.step(a)
                if term or trunc:
                    res["success" if info["is_success"] else "collision" if info["collision"] else "timeout"] += 1
                    break
        n = self.s.eval_episodes
        return {f"eval_{k}": v / n for k, v in res.items()}


class _linear:
    """SB3 schedule: ``value`` x the fraction of training left (picklable, so the saved model loads anywhere)."""

    def __init__(self, value: float):
        self.value = float(value)

    def __call__(self, remaining: float) -> float:
        return self.value * remaining


def _plot_curve(rows: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    x = [r["env_steps"] for r in rows]
    ax.plot(x, [r["train_success"] for r in rows], color="0.6", label="training episodes (last 200)")
    ev = [r for r in rows if r.get("eval_success") is not None]
    if ev:
        ax.plot([r["env_steps"] for r in ev], [r["eval_success"] for r in ev], "o-", color="C0",
                label="held-out maps (deterministic)")
        ax.plot([r["env_steps"] for r in ev], [r["eval_collision"] for r in ev], "x--", color="C3",
                label="held-out collisions")
    ax.axhline(0.9, color="C2", lw=0.8, ls=":", label="goal 90 %")
    ax.set_xlabel("env steps")
    ax.set_ylabel("rate")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="center right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def train_policy(train_entries, out, settings: TrainSettings | None = None, *, eval_entries=None,
                 progress=None, log=None) -> dict:
    """Train PPO on the maps ``train_entries`` (map-set entries), evaluate on ``eval_entries`` (default: the
    training maps), write the policy folder ``out`` (temporary folder, renamed at the end). ``progress(steps,
    total)`` is called after every rollout, ``log(str)`` after every evaluation. Returns ``train.json``'s dict."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv

    from sim.nav.env import GridNavEnv
    from sim.nav.map_set import load_map_list

    s = settings or TrainSettings()
    if not isinstance(s.steps, int) or s.steps < 1:
        raise ConfigError(f"train-nav: steps must be a positive integer, got {s.steps!r}")
    out = Path(out)
    train_entries = list(train_entries)
    eval_entries = list(eval_entries) if eval_entries is not None else train_entries
    torch.set_num_threads(1)  # small MLP: one thread is fastest, more only spin against the envs
    t0 = time.perf_counter()
    maps = load_map_list(train_entries)
    names = [e.name for e in train_entries]
    eval_maps = load_map_list(eval_entries) if eval_entries is not train_entries else maps
    evaluate = _Eval(eval_maps, [e.name for e in eval_entries], s)

    def factory(i):
        def make():
            env = GridNavEnv(maps=maps, **_env_kwargs(s))
            env.map_names = list(names)
            return wrap_for_policy(TimeLimit(env, s.max_episode_steps))
        return make

    venv = DummyVecEnv([factory(i) for i in range(s.n_envs)])
    venv.seed(s.seed)
    model = PPO("MlpPolicy", venv, n_steps=s.n_steps, batch_size=s.batch_size, n_epochs=s.n_epochs,
                learning_rate=_linear(s.learning_rate) if s.lr_decay else s.learning_rate, gamma=s.gamma,
                gae_lambda=s.gae_lambda, seed=s.seed, device="cpu",
                policy_kwargs={"net_arch": {"pi": list(s.net_arch), "vf": list(s.net_arch)},
                               "log_std_init": s.log_std_init}, verbose=0)
    rows: list[dict] = []
    recent: list[tuple[bool, bool]] = []
    next_eval = [0]

    class _Curve(BaseCallback):
        def _on_step(self) -> bool:
            for done, info in zip(self.locals["dones"], self.locals["infos"]):
                if done:
                    recent.append((bool(info.get("is_success")), bool(info.get("collision"))))
            del recent[:-200]
            return True

        def _on_rollout_end(self) -> None:
            n = self.num_timesteps
            row = {"env_steps": n, "wall_s": round(time.perf_counter() - t0, 1),
                   "train_success": float(np.mean([r[0] for r in recent])) if recent else 0.0,
                   "train_collision": float(np.mean([r[1] for r in recent])) if recent else 0.0,
                   "eval_success": None, "eval_collision": None, "eval_timeout": None}
            if n >= next_eval[0]:
                row.update(evaluate(self.model))
                next_eval[0] = n + s.eval_every
                if log is not None:
                    log(f"{n} env steps, {row['wall_s']:.0f} s: held-out success {row['eval_success']:.3f}, "
                        f"collisions {row['eval_collision']:.3f}; training episodes {row['train_success']:.3f}")
            rows.append(row)
            if progress is not None:
                progress(n, s.steps)

    next_eval[0] = s.eval_every
    model.learn(total_timesteps=s.steps, callback=_Curve())
    final = evaluate(model)
    rows.append({"env_steps": model.num_timesteps, "wall_s": round(time.perf_counter() - t0, 1),
                 "train_success": rows[-1]["train_success"] if rows else 0.0,
                 "train_collision": rows[-1]["train_collision"] if rows else 0.0, **final})
    wall = time.perf_counter() - t0
    meta = {"format": POLICY_FORMAT, "algorithm": "PPO (stable-baselines3)", "settings": asdict(s),
            "env": {**_env_kwargs(s), "max_episode_steps": s.max_episode_steps},
            "features": list(FEATURE_KEYS), "train_maps": names, "eval_maps": [e.name for e in eval_entries],
            "env_steps": int(model.num_timesteps), "wall_s": round(wall, 1),
            "steps_per_s": round(model.num_timesteps / wall, 1), "final_eval": final, "curve": rows}
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    try:
        model.save(tmp / "policy.zip")
        (tmp / "train.json").write_text(json.dumps(meta, indent=1) + "\n")
        with open(tmp / "learning_curve.csv", "w", newline="") as f:
            wr = csv.DictWriter(f, fieldnames=list(rows[0]))
            wr.writeheader()
            wr.writerows(rows)
        _plot_curve(rows, tmp / "learning_curve.png",
                    f"PPO on {len(names)} maps, held-out {len(eval_entries)} maps ({wall / 60:.1f} min)")
        if out.exists():
            shutil.rmtree(out)
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return meta
