"""``legosm/GridNav-v0`` and ``legosm/GridNavDiscrete-v0``: drive the crawler to a goal on the grid the
SLAM built, collisions judged on the truth grid.

World frame (REP-103), metres, seconds, radians. Unicycle kinematics at 10 Hz (``DT_S``).

The robot is a rectangle (``footprint_m``, the crawler's 1.185 x 0.765 m chassis) centred on its
base. It knows only the built grid (``map_yaml``): the observation is cut from it. It lives in the
world of ``truth_yaml``: a step ends in a collision when the rectangle covers a truth cell that is
not free (without ``truth_yaml``: a built occupied cell). So a map that misleads the robot (a wall it
did not map, a ghost that is not there) shows up as collisions or detours. Masks:
:mod:`sim.nav.maps`.

**Action** (``GridNav-v0``): ``Box([-max_speed_mps, -max_yaw_rate], [max_speed_mps, max_yaw_rate])``
float32, (forward speed m/s, yaw rate rad/s), clipped. ``GridNavDiscrete-v0``: ``Discrete(7)``:

===  ======================================
0    forward, ``max_speed_mps``
1    forward, half speed
2    half speed, turning left (half ``max_yaw_rate``)
3    half speed, turning right
4    turn on the spot left (``max_yaw_rate``)
5    turn on the spot right
6    reverse, 0.3 ``max_speed_mps``
===  ======================================

**Observation** (``Dict``, every entry float32; ``observation`` chooses the keys):

============  ===========================  ==========================================================
``patch``     (patch_cells, patch_cells)   built grid around the robot in its frame: row 0 is
                                           ahead, column 0 is left; cell (i, j) is the base-frame
                                           point x = ((n-1)/2 - i) r, y = ((n-1)/2 - j) r
                                           (r = ``patch_resolution_m``); 0 free, 1 occupied,
                                           0.5 unknown or off the map. Nearest-cell sampling.
``goal``      (2,)                         straight-line distance to the goal (m) and its
                                           bearing in the robot frame (rad, left positive).
``velocity``  (2,)                         the (v, omega) applied in the last step.
``scan``      (scan_beams,)                ranges (m) cast on the built grid from the robot centre
                                           to the first occupied cell, beams from -pi
                                           counter-clockwise, ``scan_max_range_m`` when nothing.
``waypoint``  (2,)                         distance (m) and bearing (rad) of the point
                                           ``waypoint_lookahead_m`` ahead on the way to the goal over the
                                           built grid: the steepest descent of a distance field from the
                                           goal whose steps cost more near walls (the planner's clearance
                                           cost), so it runs round corners and down the middle; the goal
                                           itself when closer or when the robot is off the field. What a
                                           global planner hands a local controller.
============  ===========================  ==========================================================

**Reward** per step: ``progress_reward`` x (decrease of the geodesic distance to the goal on the
built grid, m) - ``time_penalty``; + ``goal_reward`` on reaching the goal; - ``collision_penalty``
on a collision. The geodesic distance is a Dijkstra field from the goal over the built free cells
with the inscribed radius of clearance; off that field a step earns no progress.

**Episode end**: terminated when the robot centre is within ``goal_tolerance_m`` of the goal
(``info["is_success"]``) or on a collision (``info["collision"]``); truncated after
``max_episode_steps`` (the registered ids: 1000 steps, 100 s, by gymnasium's TimeLimit; pass
``max_episode_steps=`` to ``gymnasium.make``; a directly constructed env truncates itself when
given one).

**Start and goal** are drawn with ``self.np_random`` from cells passable (with the inflated
clearance) in both grids, in one connected component of each, the goal ``min_goal_distance_m``
to ``max_goal_distance_m`` from the start (straight line). The start cell has
``start_clearance_m`` in both grids (default: circumscribed radius + inflation, so the robot,
placed at a uniform random yaw, can turn on the spot), and the start rectangle is clear of built
obstacles and of truth non-free cells. ``reset(options={"start": (x, y,
yaw), "goal": (x, y)})`` sets either.

**Many maps**: ``map_set`` (a map-set folder of :mod:`sim.nav.map_set`, a folder of bench runs, or a list
of entries / (built, truth) path pairs) or ``maps`` (a list of :class:`~sim.nav.maps.NavMaps`) gives the env
several map pairs; each reset draws one with ``self.np_random`` (uniformly; one map draws nothing, so a
single-map env's episodes are those of v0 before many maps), or takes ``options={"map": name or index}``.
The per-map arrays are shared by every env made on the same ``NavMaps`` objects.

**Info**: ``pose`` (x, y, yaw), ``goal_xy``, ``distance_m``, ``geodesic_m``, ``path_length_m``,
``collision``, ``is_success``, ``map`` (name), ``map_index``.

**Render** (``render_mode="rgb_array"``): the whole canvas fitted into ``render_size`` (H, W) px:
built free white, unknown grey, built occupied black, truth obstacles missing from the built grid
orange, the goal red, the driven path blue, the footprint green (red after a collision), and a
path given to :meth:`GridNavEnv.show_plan` light blue.

Arguments: see :class:`GridNavEnv`. Version history: v0 (issue 8); many maps and the ``waypoint``
entry added in issue 25 (backwards compatible: the same episodes on one map).
"""
from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from legosm.errors import ConfigError, FormatError
from legosm.io.mapserver import FREE, OCCUPIED, UNKNOWN
from sim.nav import kernels as K
from sim.nav.map_set import MapEntry, load_map_list, load_map_set
from sim.nav.maps import CRAWLER_FOOTPRINT_M, NavMaps, component_labels, load_nav_maps, nearest_passable
from sim.nav.planner import clearance_cost

__all__ = ["GridNavEnv", "GridNavDiscreteEnv", "DT_S", "OBSERVATION_KEYS", "DISCRETE_ACTIONS"]

DT_S = 0.1
OBSERVATION_KEYS = ("patch", "goal", "velocity", "scan", "waypoint")
#: (v fraction of max_speed_mps, omega fraction of max_yaw_rate) of each discrete action.
DISCRETE_ACTIONS = np.array([[1.0, 0.0], [0.5, 0.0], [0.5, 0.5], [0.5, -0.5], [0.0, 1.0], [0.0, -1.0],
                             [-0.3, 0.0]])
_UNKNOWN_VALUE = 0.5


def _positive(name, value, *, allow_zero=False):
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or value < 0 or (value == 0 and not allow_zero):
        raise ConfigError(f"GridNav: {name} must be a {'non-negative' if allow_zero else 'positive'} number, "
                          f"got {value!r}")
    return float(value)


class GridNavEnv(gym.Env):
    """Navigation on a built occupancy grid (module docstring: spaces, reward, episode end).

    Keyword-only arguments:

    =======================  ============  =====================================================
    map_yaml                 required      the built grid (map_server YAML), e.g. a bench run's
                                           ``grid.yaml``
    truth_yaml               None          the truth grid; collisions are judged on it
    footprint_m              1.185, 0.765  robot rectangle, length x width (m)
    inflation_m              0.1           clearance margin beyond the inscribed radius (m) for
                                           start/goal cells and the reference planner
    max_episode_steps        None          truncate after this many steps (direct construction)
    observation              patch, goal,  keys of the Dict observation (any of
                             velocity      ``OBSERVATION_KEYS``)
    patch_cells              64            side of the egocentric patch (cells)
    patch_resolution_m       0.1           cell size of the patch (m)
    scan_beams               64            beams of the ``scan`` entry
    scan_max_range_m         8.0           range of the ``scan`` entry (m)
    max_speed_mps            1.5           |v| limit (the crawler's ``CrawlerParams``)
    max_yaw_rate             1.0           |omega| limit (rad/s)
    goal_tolerance_m         0.3           success radius (m)
    min_goal_distance_m      2.0           start-goal straight-line distance range (m);
    max_goal_distance_m      None          None = no upper bound
    progress_reward          1.0           per metre of geodesic progress
    collision_penalty        10.0
    goal_reward              10.0
    time_penalty             0.01          per step
    start_clearance_m        None          clearance of start cells in both grids (m); None =
                                           circumscribed radius + inflation (the robot can turn
                                           on the spot where it starts, at any yaw)
    render_mode              None          None or "rgb_array"
    render_size              480, 640      rendered image (H, W) px
    maps                     None          a loaded :class:`~sim.nav.maps.NavMaps` (or a list of
                                           them) to share between envs (then map_yaml, truth_yaml,
                                           footprint_m and inflation_m are not read)
    map_set                  None          many maps (module docstring), instead of map_yaml
    waypoint_lookahead_m     2.0           how far ahead the ``waypoint`` entry looks (m)
    =======================  ============  =====================================================
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": int(round(1.0 / DT_S))}

    def __init__(self, *, map_yaml=None, truth_yaml=None, footprint_m=CRAWLER_FOOTPRINT_M, inflation_m: float = 0.1,
                 max_episode_steps: int | None = None, observation=("patch", "goal", "velocity"),
                 patch_cells: int = 64, patch_resolution_m: float = 0.1, scan_beams: int = 64,
                 scan_max_range_m: float = 8.0, max_speed_mps: float = 1.5, max_yaw_rate: float = 1.0,
                 goal_tolerance_m: float = 0.3, min_goal_distance_m: float = 2.0,
                 max_goal_distance_m: float | None = None, progress_reward: float = 1.0,
                 collision_penalty: float = 10.0, goal_reward: float = 10.0, time_penalty: float = 0.01,
                 start_clearance_m: float | None = None, render_mode: str | None = None, render_size=(480, 640),
                 maps: NavMaps | None = None, map_set=None, waypoint_lookahead_m: float = 2.0):
        if map_set is not None:
            if maps is not None or map_yaml is not None:
                raise ConfigError("GridNav: give one of map_yaml, maps and map_set")
            entries = load_map_set(map_set) if isinstance(map_set, (str, Path)) else list(map_set)
            if not entries:
                raise ConfigError("GridNav: map_set is empty")
            self.map_list = load_map_list(entries, footprint_m=footprint_m, inflation_m=inflation_m)
            self.map_names = [e.name if isinstance(e, MapEntry) else str(Path(e[0]).parent.name or e[0])
                              for e in entries]
        elif maps is not None:
            self.map_list = [maps] if isinstance(maps, NavMaps) else list(maps)
            if not self.map_list or not all(isinstance(m, NavMaps) for m in self.map_list):
                raise ConfigError("GridNav: maps must be a NavMaps or a non-empty list of them")
            self.map_names = [Path(m.map_yaml).parent.name or str(m.map_yaml) for m in self.map_list]
        elif map_yaml is not None:
            self.map_list = [load_nav_maps(map_yaml, truth_yaml, footprint_m=footprint_m, inflation_m=inflation_m)]
            self.map_names = [Path(map_yaml).parent.name or str(map_yaml)]
        else:
            raise ConfigError("GridNav: map_yaml (a built grid's map_server YAML), maps or map_set is required")
        obs_keys = (observation,) if isinstance(observation, str) else tuple(observation)
        bad = [k for k in obs_keys if k not in OBSERVATION_KEYS]
        if bad or not obs_keys:
            raise ConfigError(f"GridNav: observation must name some of {OBSERVATION_KEYS}, got {observation!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ConfigError(f"GridNav: render_mode must be None or 'rgb_array', got {render_mode!r}")
        if max_episode_steps is not None and (not isinstance(max_episode_steps, int) or max_episode_steps < 1):
            raise ConfigError(f"GridNav: max_episode_steps must be a positive integer, got {max_episode_steps!r}")
        for name, v in (("patch_cells", patch_cells), ("scan_beams", scan_beams)):
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ConfigError(f"GridNav: {name} must be a positive integer, got {v!r}")
        self.obs_keys = obs_keys
        self.max_episode_steps = max_episode_steps
        self.patch_cells = patch_cells
        self.patch_resolution_m = _positive("patch_resolution_m", patch_resolution_m)
        self.scan_beams = scan_beams
        self.scan_max_range_m = _positive("scan_max_range_m", scan_max_range_m)
        self.max_speed_mps = _positive("max_speed_mps", max_speed_mps)
        self.max_yaw_rate = _positive("max_yaw_rate", max_yaw_rate)
        self.goal_tolerance_m = _positive("goal_tolerance_m", goal_tolerance_m)
        self.min_goal_distance_m = _positive("min_goal_distance_m", min_goal_distance_m, allow_zero=True)
        self.max_goal_distance_m = (math.inf if max_goal_distance_m is None
                                    else _positive("max_goal_distance_m", max_goal_distance_m))
        if self.max_goal_distance_m <= self.min_goal_distance_m:
            raise ConfigError("GridNav: max_goal_distance_m must exceed min_goal_distance_m")
        self.progress_reward = float(progress_reward)
        self.collision_penalty = _positive("collision_penalty", collision_penalty, allow_zero=True)
        self.goal_reward = _positive("goal_reward", goal_reward, allow_zero=True)
        self.time_penalty = _positive("time_penalty", time_penalty, allow_zero=True)
        self.waypoint_lookahead_m = _positive("waypoint_lookahead_m", waypoint_lookahead_m)
        self._wp_field: np.ndarray | None = None
        self.render_mode = render_mode
        self.render_size = (int(render_size[0]), int(render_size[1]))

        n, r = patch_cells, self.patch_resolution_m
        ii, jj = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        self._patch_px = (((n - 1) / 2.0 - ii) * r).ravel()
        self._patch_py = (((n - 1) / 2.0 - jj) * r).ravel()
        self._scan_angles = np.linspace(-math.pi, math.pi, scan_beams, endpoint=False)
        self._start_clearance_arg = (None if start_clearance_m is None
                                     else _positive("start_clearance_m", start_clearance_m, allow_zero=True))
        self._states = [self._prepare(m) for m in self.map_list]
        self._map_k = -1
        self._render_base: np.ndarray | None = None
        self._use(0)
        diag = max(st["diag"] for st in self._states)
        obs = {
            "patch": spaces.Box(0.0, 1.0, (n, n), dtype=np.float32),
            "goal": spaces.Box(np.array([0.0, -math.pi], dtype=np.float32),
                               np.array([diag, math.pi], dtype=np.float32), dtype=np.float32),
            "velocity": spaces.Box(np.array([-self.max_speed_mps, -self.max_yaw_rate], dtype=np.float32),
                                   np.array([self.max_speed_mps, self.max_yaw_rate], dtype=np.float32),
                                   dtype=np.float32),
            "scan": spaces.Box(0.0, self.scan_max_range_m, (scan_beams,), dtype=np.float32),
            "waypoint": spaces.Box(np.array([0.0, -math.pi], dtype=np.float32),
                                   np.array([diag, math.pi], dtype=np.float32), dtype=np.float32),
        }
        self.observation_space = spaces.Dict({k: obs[k] for k in obs_keys})
        self.action_space = self._make_action_space()

        self._goal_obs_max = float(diag)
        self._x = self._y = self._th = 0.0
        self._gx = self._gy = 0.0
        self._v = self._w = 0.0
        self._field: np.ndarray | None = None
        self._geo_prev = math.nan
        self._steps = 0
        self._path_len = 0.0
        self._trace: list[tuple[float, float]] = []
        self._collided = False
        self._plan_xy: np.ndarray | None = None

    # ------------------------------------------------------------------ maps
    def _prepare(self, m: NavMaps) -> dict:
        """The per-map arrays of the sampler, the masks and the observation (one dict per map, read-only, so
        shared by every env made on the same :class:`NavMaps`: a vectorised env does not copy them)."""
        clear = (m.circumscribed_m + m.inflation_m if self._start_clearance_arg is None
                 else self._start_clearance_arg)
        cache = m.__dict__.setdefault("_env_states", {})
        if clear not in cache:
            cache[clear] = self._prepare_new(m, clear)
        return cache[clear]

    def _prepare_new(self, m: NavMaps, clear: float) -> dict:
        values = np.full(m.shape, _UNKNOWN_VALUE, dtype=np.float32)
        values[m.built == FREE] = 0.0
        values[m.built == OCCUPIED] = 1.0
        both = m.plan_passable & m.truth_passable
        starts = both & (m.plan_clearance_m >= clear) & (m.truth_clearance_m >= clear)
        if not starts.any():
            raise FormatError(f"{m.map_yaml}: no cell passable in both grids has {clear:.3f} m "
                              "clearance to start from; lower start_clearance_m")
        cand = np.flatnonzero(both)
        lab_b_grid = component_labels(m.plan_passable)
        lab_t_grid = component_labels(m.truth_passable)
        h, w = m.shape
        fp_x, fp_y = m.footprint_samples()
        return {"maps": m, "start_clearance_m": clear, "ox": float(m.origin_xy[0]), "oy": float(m.origin_xy[1]),
                "inv_res": 1.0 / m.resolution, "collide": np.ascontiguousarray(m.collide, dtype=np.uint8),
                "spawn_blocked": np.ascontiguousarray(m.collide | (m.built == OCCUPIED), dtype=np.uint8),
                "scan_blocked": np.ascontiguousarray(m.built == OCCUPIED, dtype=np.uint8),
                "patch_values": values, "fp_x": fp_x, "fp_y": fp_y, "both": both, "cand": cand,
                "start_k": np.flatnonzero(starts.ravel()[cand]), "lab_b_grid": lab_b_grid, "lab_t_grid": lab_t_grid,
                "lab_b": lab_b_grid.ravel()[cand], "lab_t": lab_t_grid.ravel()[cand],
                "cand_xy": m.center_of(np.column_stack(np.unravel_index(cand, m.shape))),
                "wp_cost": None, "diag": float(math.hypot(h, w) * m.resolution) + 10.0}

    def _use(self, k: int) -> None:
        """Make map ``k`` of :attr:`map_list` the current one."""
        if k == self._map_k:
            return
        st = self._states[k]
        self._map_k = k
        self.maps = st["maps"]
        self.start_clearance_m = st["start_clearance_m"]
        self._ox, self._oy, self._inv_res = st["ox"], st["oy"], st["inv_res"]
        self._collide, self._spawn_blocked, self._scan_blocked = st["collide"], st["spawn_blocked"], st["scan_blocked"]
        self._patch_values, self._fp_x, self._fp_y = st["patch_values"], st["fp_x"], st["fp_y"]
        self._both, self._cand, self._start_k = st["both"], st["cand"], st["start_k"]
        self._lab_b_grid, self._lab_t_grid = st["lab_b_grid"], st["lab_t_grid"]
        self._lab_b, self._lab_t, self._cand_xy = st["lab_b"], st["lab_t"], st["cand_xy"]
        self._render_base = None

    @property
    def map_index(self) -> int:
        """Index in :attr:`map_list` of the map of the current episode."""
        return self._map_k

    @property
    def map_name(self) -> str:
        return self.map_names[self._map_k]

    # ------------------------------------------------------------------ spaces and actions
    def _make_action_space(self):
        return spaces.Box(np.array([-self.max_speed_mps, -self.max_yaw_rate], dtype=np.float32),
                          np.array([self.max_speed_mps, self.max_yaw_rate], dtype=np.float32), dtype=np.float32)

    def _twist(self, action) -> tuple[float, float]:
        try:
            v, w = float(action[0]), float(action[1])
            extra = len(action) != 2
        except (TypeError, IndexError, ValueError):
            raise ValueError(f"GridNav action must be finite (v, omega), got {action!r}") from None
        if extra or not (math.isfinite(v) and math.isfinite(w)):
            raise ValueError(f"GridNav action must be finite (v, omega), got {action!r}")
        vmax, wmax = self.max_speed_mps, self.max_yaw_rate
        return min(max(v, -vmax), vmax), min(max(w, -wmax), wmax)

    # ------------------------------------------------------------------ geometry
    def footprint_collides(self, pose, mask: np.ndarray | None = None) -> bool:
        """True when the footprint at ``pose`` (x, y, yaw) covers a cell of ``mask`` (default: the
        collision mask) or leaves the canvas."""
        x, y, yaw = (float(v) for v in pose[:3])
        blocked = self._collide if mask is None else mask
        return bool(K.footprint_hits(blocked, self._ox, self._oy, self._inv_res, x, y, math.cos(yaw),
                                     math.sin(yaw), self._fp_x, self._fp_y))

    def _geodesic(self, x: float, y: float) -> float:
        i = math.floor((y - self._oy) * self._inv_res)
        j = math.floor((x - self._ox) * self._inv_res)
        h, w = self.maps.shape
        if self._field is None or not (0 <= i < h and 0 <= j < w):
            return math.inf
        return float(self._field[i, j])

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        k = options.get("map")
        if k is None:
            k = int(self.np_random.integers(len(self.map_list))) if len(self.map_list) > 1 else 0
        elif isinstance(k, str):
            if k not in self.map_names:
                raise ValueError(f"GridNav reset option 'map' {k!r} is not one of the env's maps")
            k = self.map_names.index(k)
        elif not isinstance(k, (int, np.integer)) or not 0 <= int(k) < len(self.map_list):
            raise ValueError(f"GridNav reset option 'map' must be a map name or an index in "
                             f"[0, {len(self.map_list)}), got {k!r}")
        self._use(int(k))
        start = options.get("start")
        goal = options.get("goal")
        if start is not None:
            start = self._check_pose(start, "start", 3)
        if goal is not None:
            goal = self._check_pose(goal, "goal", 2)
        if start is None or goal is None:
            start, goal = self._sample(start, goal)
        self._x, self._y, self._th = (float(v) for v in start)
        self._gx, self._gy = float(goal[0]), float(goal[1])
        self._v = self._w = 0.0
        self._steps = 0
        self._path_len = 0.0
        self._collided = False
        self._trace = [(self._x, self._y)]
        m = self.maps
        gi, gj = m.cell_of((self._gx, self._gy))
        g = nearest_passable(m.reward_passable, (gi, gj), 20)
        self._field = (K.dijkstra_field(m.reward_passable, g[0], g[1]) * m.resolution if g is not None
                       else np.full(m.shape, np.inf))
        d = self._geodesic(self._x, self._y)
        self._geo_prev = d if math.isfinite(d) else math.nan
        self._wp_field = None
        if "waypoint" in self.obs_keys and g is not None:
            st = self._states[self._map_k]
            if st["wp_cost"] is None:
                st["wp_cost"] = clearance_cost(m)
            self._wp_field = K.dijkstra_field_weighted(m.reward_passable, st["wp_cost"], g[0], g[1])
        return self._obs(), self._info(False, False)

    def _waypoint(self) -> tuple[float, float]:
        """World (x, y) of the point ``waypoint_lookahead_m`` ahead along the descent of the clearance-weighted
        distance field from the goal (the goal itself when the robot is off the field)."""
        f = self._wp_field
        if f is None:
            return self._gx, self._gy
        m = self.maps
        i, j = m.cell_of((self._x, self._y))
        if not (m.on_canvas((i, j)) and math.isfinite(f[i, j])):
            ij = nearest_passable(np.isfinite(f), (i, j), 6)
            if ij is None:
                return self._gx, self._gy
            i, j = ij
        ei, ej = K.descend(f, i, j, self.waypoint_lookahead_m * self._inv_res)
        if f[ei, ej] == 0.0:
            return self._gx, self._gy
        xy = m.center_of((ei, ej))
        return float(xy[0]), float(xy[1])

    def _check_pose(self, value, name: str, n: int) -> np.ndarray:
        a = np.asarray(value, dtype=np.float64).reshape(-1)
        if a.shape != (n,) or not np.all(np.isfinite(a)):
            raise ValueError(f"GridNav reset option {name!r} must be {n} finite numbers, got {value!r}")
        i, j = self.maps.cell_of(a[:2])
        if not self.maps.on_canvas((i, j)):
            raise ValueError(f"GridNav reset option {name!r} {a[:2].tolist()} is off the map")
        return a

    def _sample(self, start, goal):
        rng = self.np_random
        res = self.maps.resolution
        for _ in range(200):
            if start is None:
                k = int(self._start_k[int(rng.integers(len(self._start_k)))])
                xy = self._cand_xy[k] + rng.uniform(-0.5, 0.5, 2) * res
                s = np.array([xy[0], xy[1], rng.uniform(-math.pi, math.pi)])
                if K.footprint_hits(self._spawn_blocked, self._ox, self._oy, self._inv_res, s[0], s[1],
                                    math.cos(s[2]), math.sin(s[2]), self._fp_x, self._fp_y):
                    continue
                lab_b, lab_t = self._lab_b[k], self._lab_t[k]
            else:
                s = start
                lab_b, lab_t = self._labels_at(s[:2])
            if goal is not None:
                return s, goal
            d2 = np.sum((self._cand_xy - s[:2]) ** 2, axis=1)
            ok = ((self._lab_b == lab_b) & (self._lab_t == lab_t) & (d2 >= self.min_goal_distance_m ** 2)
                  & (d2 <= self.max_goal_distance_m ** 2))
            idx = np.flatnonzero(ok)
            if len(idx) == 0:
                if start is not None:
                    break
                continue
            g = self._cand_xy[idx[int(rng.integers(len(idx)))]]
            return s, g.copy()
        raise FormatError(f"{self.maps.map_yaml}: could not draw a start and goal {self.min_goal_distance_m}-"
                          f"{self.max_goal_distance_m} m apart in one connected passable region of both grids")

    def _labels_at(self, xy) -> tuple[int, int]:
        """Component labels (built, truth) of the passable cell nearest to ``xy`` (-1 when none near)."""
        ij = nearest_passable(self._both, self.maps.cell_of(xy), 20)
        if ij is None:
            return -1, -1
        return int(self._lab_b_grid[ij]), int(self._lab_t_grid[ij])

    def step(self, action):
        v, w = self._twist(self._action_to_twist(action))
        x, y, th = self._x, self._y, self._th
        if abs(w) < 1e-9:
            x += v * math.cos(th) * DT_S
            y += v * math.sin(th) * DT_S
        else:
            th1 = th + w * DT_S
            x += v / w * (math.sin(th1) - math.sin(th))
            y -= v / w * (math.cos(th1) - math.cos(th))
            th = th1
        th = (th + math.pi) % (2.0 * math.pi) - math.pi
        self._x, self._y, self._th = x, y, th
        self._v, self._w = v, w
        self._path_len += abs(v) * DT_S
        self._steps += 1
        self._trace.append((x, y))

        collision = bool(K.footprint_hits(self._collide, self._ox, self._oy, self._inv_res, x, y, math.cos(th),
                                          math.sin(th), self._fp_x, self._fp_y))
        reward, success = self.score_step(x, y, collision)
        terminated = collision or success
        truncated = (not terminated and self.max_episode_steps is not None
                     and self._steps >= self.max_episode_steps)
        return self._obs(), reward, terminated, truncated, self._info(collision, success)

    def _action_to_twist(self, action):
        return action

    def score_step(self, x: float, y: float, collision: bool) -> tuple[float, bool]:
        """(reward, success) of a step that ended at (x, y) (module docstring: the reward); advances the
        geodesic progress reference. Used by :meth:`step` and by envs whose motion comes from elsewhere."""
        success = (not collision) and math.hypot(x - self._gx, y - self._gy) <= self.goal_tolerance_m
        self._collided = collision
        reward = -self.time_penalty
        d = self._geodesic(x, y)
        if d < math.inf:
            if self._geo_prev == self._geo_prev:  # not NaN
                reward += self.progress_reward * (self._geo_prev - d)
            self._geo_prev = d
        if collision:
            reward -= self.collision_penalty
        if success:
            reward += self.goal_reward
        return reward, success

    def _obs(self) -> dict:
        x, y, th = self._x, self._y, self._th
        c, s = math.cos(th), math.sin(th)
        out = {}
        for key in self.obs_keys:
            if key == "patch":
                buf = np.empty(self._patch_px.size, dtype=np.float32)
                K.sample_patch(self._patch_values, self._ox, self._oy, self._inv_res, x, y, c, s, self._patch_px,
                               self._patch_py, _UNKNOWN_VALUE, buf)
                out[key] = buf.reshape(self.patch_cells, self.patch_cells)
            elif key == "goal":
                dx, dy = self._gx - x, self._gy - y
                bearing = math.atan2(-s * dx + c * dy, c * dx + s * dy)
                out[key] = np.array([min(math.hypot(dx, dy), self._goal_obs_max), bearing], dtype=np.float32)
            elif key == "velocity":
                out[key] = np.array([self._v, self._w], dtype=np.float32)
            elif key == "waypoint":
                wx, wy = self._waypoint()
                dx, dy = wx - x, wy - y
                bearing = math.atan2(-s * dx + c * dy, c * dx + s * dy)
                out[key] = np.array([min(math.hypot(dx, dy), self._goal_obs_max), bearing], dtype=np.float32)
            else:
                ranges = np.empty(self.scan_beams, dtype=np.float32)
                K.cast_scan(self._scan_blocked, self._ox, self._oy, self.maps.resolution, x, y, th,
                            self._scan_angles, self.scan_max_range_m, ranges)
                out[key] = ranges
        return out

    def _info(self, collision: bool, success: bool) -> dict:
        x, y = self._x, self._y
        return {"pose": np.array([x, y, self._th]), "goal_xy": np.array([self._gx, self._gy]),
                "distance_m": math.hypot(self._gx - x, self._gy - y),
                "geodesic_m": self._geodesic(x, y), "path_length_m": self._path_len,
                "collision": collision, "is_success": success, "map": self.map_names[self._map_k],
                "map_index": self._map_k}

    # ------------------------------------------------------------------ rendering
    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._render_base is None:
            self._render_base = self._draw_base()
        img = self._render_base.copy()
        if self._plan_xy is not None:
            for x, y in self._plan_xy:
                self._dot(img, x, y, 0, (120, 200, 255))
        for x, y in self._trace:
            self._dot(img, x, y, 1, (40, 90, 230))
        self._draw_footprint(img)
        r = max(int(round(self.goal_tolerance_m * self._scale / self.maps.resolution)), 3)
        self._dot(img, self._gx, self._gy, r, (220, 20, 20))
        return img

    def _to_px(self, x, y):
        m = self.maps
        col = self._off[1] + (x - self._ox) * self._inv_res * self._scale
        row = self._off[0] + (m.shape[0] - (y - self._oy) * self._inv_res) * self._scale
        return row, col

    def _draw_base(self) -> np.ndarray:
        m = self.maps
        H, W = self.render_size
        h, w = m.shape
        self._scale = min(H / h, W / w)
        self._off = ((H - h * self._scale) / 2.0, (W - w * self._scale) / 2.0)
        img = np.full((H, W, 3), 255, dtype=np.uint8)
        rows = ((np.arange(H) + 0.5 - self._off[0]) / self._scale).astype(int)
        cols = ((np.arange(W) + 0.5 - self._off[1]) / self._scale).astype(int)
        rin = (rows >= 0) & (rows < h)
        cin = (cols >= 0) & (cols < w)
        cells = m.built[::-1][np.clip(rows, 0, h - 1)][:, np.clip(cols, 0, w - 1)]
        palette = {FREE: (255, 255, 255), OCCUPIED: (0, 0, 0), UNKNOWN: (200, 200, 200)}
        for value, colour in palette.items():
            img[cells == value] = colour
        img[~(rin[:, None] & cin[None, :])] = (235, 235, 235)
        # splat thin features so downscaling never drops a one-cell wall
        if m.truth is not None:
            self._splat(img, (m.truth == OCCUPIED) & (m.built != OCCUPIED), (255, 165, 60))
        self._splat(img, m.built == OCCUPIED, (0, 0, 0))
        return img

    def _splat(self, img, mask, colour):
        ii, jj = np.nonzero(mask)
        if len(ii) == 0:
            return
        rows = (self._off[0] + (self.maps.shape[0] - 1 - ii + 0.5) * self._scale).astype(int)
        cols = (self._off[1] + (jj + 0.5) * self._scale).astype(int)
        H, W = self.render_size
        ok = (rows >= 0) & (rows < H) & (cols >= 0) & (cols < W)
        img[rows[ok], cols[ok]] = colour

    def _dot(self, img, x, y, radius: int, colour):
        r, c = self._to_px(x, y)
        H, W = self.render_size
        r0, r1 = max(int(r) - radius, 0), min(int(r) + radius + 1, H)
        c0, c1 = max(int(c) - radius, 0), min(int(c) + radius + 1, W)
        if r0 >= r1 or c0 >= c1:
            return
        rr, cc = np.mgrid[r0:r1, c0:c1]
        disk = (rr - int(r)) ** 2 + (cc - int(c)) ** 2 <= radius * radius
        img[rr[disk], cc[disk]] = colour

    def _draw_footprint(self, img):
        x, y, th = self._x, self._y, self._th
        length, width = self.maps.footprint_m
        c, s = math.cos(th), math.sin(th)
        corners = np.array([[length / 2, width / 2], [length / 2, -width / 2], [-length / 2, -width / 2],
                            [-length / 2, width / 2]])
        wx = x + c * corners[:, 0] - s * corners[:, 1]
        wy = y + s * corners[:, 0] + c * corners[:, 1]
        rows, cols = self._to_px(wx, wy)
        H, W = self.render_size
        r0, r1 = max(int(rows.min()), 0), min(int(rows.max()) + 2, H)
        c0, c1 = max(int(cols.min()), 0), min(int(cols.max()) + 2, W)
        if r0 >= r1 or c0 >= c1:
            return
        rr, cc = np.mgrid[r0:r1, c0:c1]
        # pixel centre back to the base frame; inside the rectangle?
        px = self._ox + ((cc + 0.5 - self._off[1]) / self._scale) * self.maps.resolution
        py = self._oy + (self.maps.shape[0] - (rr + 0.5 - self._off[0]) / self._scale) * self.maps.resolution
        bx = c * (px - x) + s * (py - y)
        by = -s * (px - x) + c * (py - y)
        inside = (np.abs(bx) <= length / 2) & (np.abs(by) <= width / 2)
        img[rr[inside], cc[inside]] = (220, 30, 30) if self._collided else (30, 170, 60)
        hx, hy = x + c * length / 2, y + s * length / 2
        self._dot(img, hx, hy, 1, (0, 90, 0))

    def show_plan(self, xy) -> None:
        """Draw the (N, 2) world path ``xy`` (a planner's, say) in light blue from the next render on;
        None removes it. A reset keeps it."""
        self._plan_xy = None if xy is None else np.asarray(xy, dtype=np.float64).reshape(-1, 2).copy()

    def place(self, pose, twist=(0.0, 0.0), *, path_step_m: float = 0.0) -> dict:
        """Put the robot at ``pose`` (x, y, yaw) with last twist ``twist`` without simulating a step (no
        reward, no collision test) and return the observation there: the hook of an env whose motion
        comes from elsewhere (:class:`sim.nav.crawler_env.CrawlerNavEnv`: physics). ``path_step_m`` is
        added to the driven path length."""
        self._x, self._y, self._th = (float(v) for v in pose[:3])
        self._v, self._w = float(twist[0]), float(twist[1])
        self._path_len += float(path_step_m)
        self._trace.append((self._x, self._y))
        return self._obs()

    @property
    def pose(self) -> np.ndarray:
        """Current (x, y, yaw), world frame."""
        return np.array([self._x, self._y, self._th])

    @property
    def goal_xy(self) -> np.ndarray:
        return np.array([self._gx, self._gy])


class GridNavDiscreteEnv(GridNavEnv):
    """:class:`GridNavEnv` with ``Discrete(7)`` actions (table in the module docstring)."""

    def _make_action_space(self):
        return spaces.Discrete(len(DISCRETE_ACTIONS))

    def _action_to_twist(self, action):
        a = int(np.asarray(action).reshape(()))
        if not 0 <= a < len(DISCRETE_ACTIONS):
            raise ValueError(f"GridNavDiscrete action must be in [0, {len(DISCRETE_ACTIONS)}), got {action!r}")
        f = DISCRETE_ACTIONS[a]
        return (f[0] * self.max_speed_mps, f[1] * self.max_yaw_rate)

