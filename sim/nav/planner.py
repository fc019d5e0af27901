"""The reference navigator: A* (8-connected) on the inflated built grid, then pure pursuit.

World frame, metres, radians. The planner puts the robot centre on ``plan_passable`` cells
(inscribed radius + inflation from every built occupied or unknown cell) and prefers cells with
more clearance: a step into a cell with clearance c costs ``1 + weight * clip((prefer - c) /
(prefer - plan_radius), 0, 1)`` times its length, ``prefer`` = circumscribed radius + inflation
(where the robot can turn on the spot), so in a corridor the plan runs down the middle and at an
obstacle it passes as wide as the room allows. The cell path is smoothed (moving average over
``smooth_m``) and resampled every ``spacing_m`` into the waypoints that
:class:`sim.physics.robot.RouteController` (pure pursuit, the same controller that drives the physics
crawler) follows.

:func:`truth_optimum_m` is the yardstick of path length: the shortest path on the truth grid with
the same clearance (A* without the clearance cost, then line-of-sight shortcuts, so it is close to
the any-angle optimum rather than the 8-connected one).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from legosm.polyline import Polyline, arc_length
from sim.nav import kernels as K
from sim.nav.maps import NavMaps, nearest_passable
from sim.physics.control import RouteController

__all__ = ["Plan", "plan_path", "clearance_cost", "truth_optimum_m", "AStarPursuit", "arc_length"]


@dataclass
class Plan:
    """A planned path: ``cells`` (n, 2) (i, j) from start to goal, ``waypoints_xy`` (m, 2) world
    metres (smoothed, start and goal exact), ``length_m`` of the waypoint polyline."""

    cells: np.ndarray
    waypoints_xy: np.ndarray
    length_m: float


def clearance_cost(maps: NavMaps, weight: float = 2.0) -> np.ndarray:
    """The per-cell extra cost of the planner (see the module docstring), float64 (H, W)."""
    r0 = maps.plan_radius_m
    prefer = maps.circumscribed_m + maps.inflation_m
    span = max(prefer - r0, 1e-6)
    return weight * np.clip((prefer - maps.plan_clearance_m) / span, 0.0, 1.0)


def plan_path(maps: NavMaps, start_xy, goal_xy, *, extra: np.ndarray | None = None, smooth_m: float = 0.35,
              spacing_m: float = 0.25, snap_cells: int = 20) -> Plan | None:
    """A* on the built grid from ``start_xy`` to ``goal_xy`` (world m); None when unreachable.

    ``extra``: the clearance cost (default :func:`clearance_cost`; pass it in when planning many
    times on one map). A start or goal on a cell that is not passable (too close to a wall) is
    snapped to the nearest passable cell within ``snap_cells``.
    """
    if extra is None:
        extra = clearance_cost(maps)
    s = nearest_passable(maps.plan_passable, maps.cell_of(start_xy), snap_cells)
    g = nearest_passable(maps.plan_passable, maps.cell_of(goal_xy), snap_cells)
    if s is None or g is None:
        return None
    cost, cells = K.astar(maps.plan_passable, extra, s[0], s[1], g[0], g[1])
    if cost < 0:
        return None
    xy = maps.center_of(cells)
    xy[0], xy[-1] = np.asarray(start_xy[:2], dtype=np.float64), np.asarray(goal_xy[:2], dtype=np.float64)
    wp = _smooth_resample(xy, smooth_m, spacing_m, maps.resolution)
    return Plan(cells=cells, waypoints_xy=wp, length_m=Polyline(wp).length)


def _smooth_resample(xy: np.ndarray, smooth_m: float, spacing_m: float, res: float) -> np.ndarray:
    """Moving average over ~``smooth_m`` of arc length (ends fixed), resampled every ``spacing_m``."""
    if len(xy) < 3:
        return xy.copy()
    half = max(int(round(0.5 * smooth_m / res)), 1)
    pad = np.concatenate([np.repeat(xy[:1], half, 0), xy, np.repeat(xy[-1:], half, 0)])
    kernel = np.ones(2 * half + 1) / (2 * half + 1)
    sm = np.column_stack([np.convolve(pad[:, 0], kernel, "valid"), np.convolve(pad[:, 1], kernel, "valid")])
    sm[0], sm[-1] = xy[0], xy[-1]
    s = arc_length(sm)
    if s[-1] < 1e-9:
        return sm[[0, -1]]
    n = max(int(math.ceil(s[-1] / spacing_m)), 1)
    t = np.linspace(0.0, s[-1], n + 1)
    return np.column_stack([np.interp(t, s, sm[:, 0]), np.interp(t, s, sm[:, 1])])


def truth_optimum_m(maps: NavMaps, start_xy, goal_xy, snap_cells: int = 20) -> float:
    """Length (m) of the shortest path on the truth grid with the planner's clearance, or NaN."""
    mask = maps.truth_passable
    s = nearest_passable(mask, maps.cell_of(start_xy), snap_cells)
    g = nearest_passable(mask, maps.cell_of(goal_xy), snap_cells)
    if s is None or g is None:
        return float("nan")
    cost, cells = K.astar(mask, np.zeros(mask.shape), s[0], s[1], g[0], g[1])
    if cost < 0:
        return float("nan")
    keep = K.shortcut(cells, mask)
    xy = maps.center_of(cells[keep])
    xy[0], xy[-1] = np.asarray(start_xy[:2], dtype=np.float64), np.asarray(goal_xy[:2], dtype=np.float64)
    return Polyline(xy).length


class AStarPursuit:
    """Reference policy for :class:`sim.nav.env.GridNavEnv`: plan once per episode with
    :func:`plan_path` on the *built* grid, turn to the path on the spot, follow it with pure pursuit
    (:class:`sim.physics.robot.RouteController`).

    It reads the robot pose from the env's ``info["pose"]`` (x, y, yaw): the built grid is in the
    world frame, so this is a robot localised on its own map; it knows nothing of the truth.

    * **Initial turn**: towards the path ``lookahead_m`` ahead, the way (short or long) whose
      footprint sweep keeps ``inflation_m`` from built occupied and unknown cells, committed once
      chosen; when neither way is clear it creeps (0.2 m/s, at most 1 m) along its heading towards
      more clearance first.

    ``act`` returns (v m/s, omega rad/s) as float32; (0, 0) when there is no plan.
    """

    def __init__(self, maps: NavMaps, *, speed_mps: float = 0.8, lookahead_m: float = 1.0,
                 max_yaw_rate: float = 1.0, dt_s: float = 0.1, align_tolerance_rad: float = math.radians(20.0)):
        self.maps = maps
        self.speed_mps, self.lookahead_m, self.max_yaw_rate, self.dt_s = speed_mps, lookahead_m, max_yaw_rate, dt_s
        self.align_tolerance_rad = align_tolerance_rad
        self.extra = clearance_cost(maps)
        self.plan: Plan | None = None
        self._ctrl = None
        self._t = 0.0
        self._aligning = False
        self._turn = 0.0
        self._target_yaw = 0.0
        self._creep = 0.0
        # the turn check keeps the inflation margin from built occupied and unknown cells (a wall mapped
        # a cell off, or not at all, must not make a turn look clear)
        margin = max(maps.inflation_m, maps.resolution)
        self._blocked = np.ascontiguousarray(maps.plan_clearance_m < margin, dtype=np.uint8)
        self._fp_x, self._fp_y = maps.footprint_samples()

    def reset(self, pose, goal_xy) -> Plan | None:
        """Plan from ``pose`` (x, y, yaw) to ``goal_xy``; the plan, or None when there is none."""

        self.plan = plan_path(self.maps, pose[:2], goal_xy, extra=self.extra)
        self._ctrl = None
        self._t = 0.0
        self._aligning = False
        self._turn = 0.0
        self._creep = 0.0
        if self.plan is not None and len(self.plan.waypoints_xy) >= 2 and self.plan.length_m > 1e-6:
            wp = self.plan.waypoints_xy
            self._ctrl = RouteController(wp, self.speed_mps, self.lookahead_m, max_yaw_rate=self.max_yaw_rate)
            s = arc_length(wp)
            ahead = wp[min(int(np.searchsorted(s, min(self.lookahead_m, s[-1]))), len(wp) - 1)]
            self._target_yaw = math.atan2(ahead[1] - pose[1], ahead[0] - pose[0])
            self._aligning = True
        return self.plan

    def _hits(self, x, y, yaw) -> bool:
        m = self.maps
        return bool(K.footprint_hits(self._blocked, m.origin_xy[0], m.origin_xy[1], 1.0 / m.resolution, x, y,
                                     math.cos(yaw), math.sin(yaw), self._fp_x, self._fp_y))

    def _sweep_clear(self, x, y, yaw, turn) -> bool:
        n = max(int(abs(turn) / math.radians(3.0)), 1)
        return not any(self._hits(x, y, yaw + turn * k / n) for k in range(1, n + 1))

    def _align(self, x, y, yaw):
        err = (self._target_yaw - yaw + math.pi) % (2 * math.pi) - math.pi
        if self._turn != 0.0:  # committed: keep turning this way until aligned
            left = err if err * self._turn > 0 else err + math.copysign(2 * math.pi, self._turn)
            if abs(err) < self.align_tolerance_rad or abs(left) < self.align_tolerance_rad:
                self._aligning = False
                return None
            return 0.0, math.copysign(min(self.max_yaw_rate, 2.0 * abs(left) + 0.2), self._turn)
        if abs(err) < self.align_tolerance_rad:
            self._aligning = False
            return None
        for turn in (err, err - math.copysign(2 * math.pi, err)):
            if self._sweep_clear(x, y, yaw, turn):
                self._turn = math.copysign(1.0, turn)
                return 0.0, math.copysign(min(self.max_yaw_rate, 2.0 * abs(turn) + 0.2), turn)
        if self._creep > 1.0:  # give up on a clean turn; pure pursuit pivots as it can
            self._aligning = False
            return None
        m = self.maps
        c, s = math.cos(yaw), math.sin(yaw)
        ahead = m.cell_of((x + 0.3 * c, y + 0.3 * s))
        behind = m.cell_of((x - 0.3 * c, y - 0.3 * s))
        clear = [m.plan_clearance_m[ij] if m.on_canvas(ij) else -1.0 for ij in (ahead, behind)]
        v = 0.2 if clear[0] >= clear[1] else -0.2
        self._creep += abs(v) * self.dt_s
        return v, 0.0

    def act(self, pose) -> np.ndarray:
        if self._ctrl is None:
            return np.zeros(2, dtype=np.float32)
        x, y, yaw = (float(v) for v in pose[:3])
        cmd = self._align(x, y, yaw) if self._aligning else None
        if cmd is None:
            T = np.eye(4)
            c, s = math.cos(yaw), math.sin(yaw)
            T[:2, :2] = [[c, -s], [s, c]]
            T[0, 3], T[1, 3] = x, y
            cmd = self._ctrl.command(T, self._t)
            self._t += self.dt_s
        return np.array(cmd, dtype=np.float32)
