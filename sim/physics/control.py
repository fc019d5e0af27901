"""Route control without MuJoCo: pure pursuit along a 2-D polyline and the polyline helpers it uses.

Reads only the pose it is given (a 4x4 world-from-base transform, REP-103, metres, radians), so the
same controller drives the MuJoCo crawler (:mod:`sim.physics.drive`) and the 2-D navigation
baseline (:mod:`sim.nav.planner`).
"""
from __future__ import annotations

import math

import numpy as np

from legosm.errors import ConfigError, ScenarioError

__all__ = ["CONTROL_EVERY_STEPS", "FIRST_TIE_M", "RouteController", "resolve_route"]

CONTROL_EVERY_STEPS = 10  # physics steps per controller update (50 Hz at the 2 ms physics step)


def resolve_route(route, desc, label: str = "scenario") -> list:
    """Waypoints of a scenario route: given waypoints, or the world's route of that name."""
    if isinstance(route, str):
        if route not in desc.routes:
            raise ScenarioError(f"{label}: robot.route: world {desc.name!r} has no route {route!r}; "
                                f"its routes: {', '.join(desc.routes) or 'none'}")
        return list(desc.routes[route])
    return list(route)


# -------------------------------------------------------------------- route control

#: Corner cut / lookahead of pure pursuit on a polyline corner, by turn angle (deg); measured
#: with an ideal unicycle at constant speed and lookahead (as tests/sim/test_robot.py::_unicycle).
_CORNER_CUT_PER_LOOKAHEAD = (np.array([0.0, 20.0, 45.0, 60.0, 90.0, 120.0, 150.0, 180.0]),
                             np.array([0.0, 0.067, 0.141, 0.176, 0.213, 0.245, 0.45, 0.6]))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


FIRST_TIE_M = 0.25


class RouteController:
    """Pure pursuit along a 2-D polyline with a speed profile; reads only the pose it is given.

    The lookahead point lies ``L`` metres of arc length ahead of the robot's projection on
    the route, ``L = clip(lookahead_gain_s * v, min_lookahead_m, lookahead_m)``
    (``min_lookahead_m`` defaults to min(0.35 m, lookahead_m)). The speed
    set-point ``speed_mps`` is limited by

    * the curvature of the pursuit arc (``max_lat_accel_mps2`` and ``max_yaw_rate``),
    * every corner: a corner of turn angle theta is taken with the lookahead whose corner
      cut (about 0.21 L at 90 deg, see ``_CORNER_CUT_PER_LOOKAHEAD``) is
      ``max_corner_cut_m``, at the speed that gives that lookahead and respects the
      lateral-acceleration and yaw-rate limits on the pursuit arc, from a
      constant-deceleration ramp to one lookahead before the corner until one after it,
    * the distance left to the final waypoint (the robot stops there), and
    * ``max_accel_mps2`` / ``max_decel_mps2`` on the commanded speed.

    When the lookahead point is more than ``pivot_angle_rad`` off the heading (a start
    facing away, a hairpin) the robot brakes and turns on the spot first.

    ``command(T_world_base, t)`` returns (v m/s, omega rad/s); ``done`` becomes True once
    the robot is within ``goal_tolerance_m`` of the final waypoint and stopped (speed
    estimated from the given poses). A start off the first segment is fine: the first
    call projects onto the whole route (the earliest segment within ``FIRST_TIE_M`` = 0.25 m
    of the nearest); later calls search forward from the last projection only, so closed
    loops (end = start) work.
    """

    def __init__(self, waypoints, speed_mps: float, lookahead_m: float = 1.0, *,
                 min_lookahead_m: float | None = None, lookahead_gain_s: float = 1.0,
                 max_accel_mps2: float = 0.4, max_decel_mps2: float = 0.6,
                 max_lat_accel_mps2: float = 0.4, max_yaw_rate: float = 1.0,
                 max_corner_cut_m: float = 0.08, pivot_angle_rad: float = math.radians(60.0),
                 pivot_gain: float = 2.0, goal_tolerance_m: float = 0.15,
                 stop_distance_m: float = 0.03, min_speed_mps: float = 0.05):
        w = np.asarray(waypoints, dtype=np.float64)
        if w.ndim != 2 or w.shape[1] != 2 or len(w) < 2 or not np.all(np.isfinite(w)):
            raise ConfigError(f"waypoints must be a finite (N >= 2, 2) array of x, y in metres, "
                              f"got shape {w.shape}")
        keep = np.concatenate([[True], np.linalg.norm(np.diff(w, axis=0), axis=1) > 1e-9])
        w = w[keep]
        if len(w) < 2:
            raise ConfigError("waypoints must contain at least two distinct points")
        if min_lookahead_m is None:
            min_lookahead_m = min(0.35, lookahead_m) if lookahead_m > 0 else 0.35
        if not (isinstance(lookahead_gain_s, (int, float)) and math.isfinite(lookahead_gain_s)
                and lookahead_gain_s >= 0):
            raise ConfigError(f"RouteController lookahead_gain_s must be >= 0 s, got {lookahead_gain_s!r}")
        positive = dict(speed_mps=speed_mps, lookahead_m=lookahead_m, min_lookahead_m=min_lookahead_m,
                        max_accel_mps2=max_accel_mps2, max_decel_mps2=max_decel_mps2,
                        max_lat_accel_mps2=max_lat_accel_mps2, max_yaw_rate=max_yaw_rate,
                        max_corner_cut_m=max_corner_cut_m, pivot_angle_rad=pivot_angle_rad,
                        goal_tolerance_m=goal_tolerance_m, min_speed_mps=min_speed_mps)
        for name, value in positive.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f"RouteController {name} must be a positive number, got {value!r}")
        if min_lookahead_m > lookahead_m:
            raise ConfigError(f"min_lookahead_m ({min_lookahead_m}) must be <= lookahead_m ({lookahead_m})")
        if not 0 <= stop_distance_m < goal_tolerance_m:
            raise ConfigError(f"need 0 <= stop_distance_m < goal_tolerance_m, got {stop_distance_m}, "
                              f"{goal_tolerance_m}")
        self.waypoints = w
        self.speed_mps = float(speed_mps)
        self.lookahead_m = float(lookahead_m)
        self.min_lookahead_m = float(min_lookahead_m)
        self.lookahead_gain_s = float(lookahead_gain_s)
        self.max_accel_mps2 = float(max_accel_mps2)
        self.max_decel_mps2 = float(max_decel_mps2)
        self.max_lat_accel_mps2 = float(max_lat_accel_mps2)
        self.max_yaw_rate = float(max_yaw_rate)
        self.max_corner_cut_m = float(max_corner_cut_m)
        self.pivot_angle_rad = float(pivot_angle_rad)
        self.pivot_gain = float(pivot_gain)
        self.goal_tolerance_m = float(goal_tolerance_m)
        self.stop_distance_m = float(stop_distance_m)
        self.min_speed_mps = float(min_speed_mps)

        seg = np.diff(w, axis=0)
        self._seg_len = np.linalg.norm(seg, axis=1)
        self._seg_dir = seg / self._seg_len[:, None]
        self._s0 = np.concatenate([[0.0], np.cumsum(self._seg_len)])  # arc length at each vertex
        self.length_m = float(self._s0[-1])
        corners = []
        for k in range(1, len(w) - 1):
            h0 = math.atan2(self._seg_dir[k - 1, 1], self._seg_dir[k - 1, 0])
            h1 = math.atan2(self._seg_dir[k, 1], self._seg_dir[k, 0])
            theta = abs(_wrap(h1 - h0))
            if theta < math.radians(1.0):
                continue
            corners.append((self._s0[k], *self._corner(theta)))
        self._corners = np.array(corners, dtype=np.float64).reshape(-1, 3)  # s, speed, lookahead

        self._seg: int | None = None  # segment of the last projection
        self._s = 0.0                 # arc length of the last projection
        self._v = 0.0                 # last commanded speed
        self._t: float | None = None
        self._p: np.ndarray | None = None
        self._speed_est = 0.0
        self._stopping = False
        self.done = False
        self.pivoting = False
        self.cross_track_m = 0.0      # distance to the route at the last command

    def _lookahead(self, v: float) -> float:
        return float(np.clip(self.lookahead_gain_s * v, self.min_lookahead_m, self.lookahead_m))

    def _corner(self, theta: float) -> tuple[float, float]:
        """(speed, lookahead) for a corner of turn angle ``theta`` (rad) with a bounded cut."""
        ratio = float(np.interp(math.degrees(theta), *_CORNER_CUT_PER_LOOKAHEAD))
        L = float(np.clip(self.max_corner_cut_m / ratio, self.min_lookahead_m, self.lookahead_m))
        radius = L / (2.0 * math.sin(min(theta, math.pi) / 2.0))  # tightest pursuit arc
        v = min(self.speed_mps, math.sqrt(self.max_lat_accel_mps2 * radius), self.max_yaw_rate * radius)
        if self.lookahead_gain_s > 0.0:
            v = min(v, L / self.lookahead_gain_s)
        return max(v, self.min_speed_mps), L

    # -- geometry
    def _project(self, p: np.ndarray) -> None:
        if self._seg is None:
            candidates = range(len(self._seg_len))
        else:
            hi = int(np.searchsorted(self._s0, self._s + max(2.0 * self.lookahead_m, 1.0), side="right"))
            candidates = range(self._seg, min(hi, len(self._seg_len)))
        best_d, best_k, best_s = math.inf, self._seg or 0, self._s
        found = []
        for k in candidates:
            u = float(np.clip((p - self.waypoints[k]) @ self._seg_dir[k], 0.0, self._seg_len[k]))
            s = self._s0[k] + u
            if self._seg is not None and s < self._s - 0.05:
                continue
            d = float(np.linalg.norm(p - (self.waypoints[k] + u * self._seg_dir[k])))
            found.append((d, k, s))
            if d < best_d - 1e-9:
                best_d, best_k, best_s = d, k, s
        if self._seg is None and found:
            # First projection: a closed route's start touches both its first and last segment;
            # take the earliest segment within FIRST_TIE_M of the nearest (a robot that crept
            # 1 mm towards the last leg must not start "done").
            best_d, best_k, best_s = next(f for f in found if f[0] <= best_d + FIRST_TIE_M)
        if math.isinf(best_d):
            best_d = float(np.linalg.norm(p - self._point_at(self._s)))
        self.cross_track_m, self._seg = best_d, best_k
        self._s = best_s if self._t is None else max(best_s, self._s)

    def _point_at(self, s: float) -> np.ndarray:
        if s >= self.length_m:  # beyond the end: extend the last segment, so the pursuit stays straight
            return self.waypoints[-1] + (s - self.length_m) * self._seg_dir[-1]
        k = int(np.clip(np.searchsorted(self._s0, s, side="right") - 1, 0, len(self._seg_len) - 1))
        return self.waypoints[k] + (s - self._s0[k]) * self._seg_dir[k]

    @property
    def progress_m(self) -> float:
        """Arc length of the robot's projection on the route, metres."""
        return self._s

    @property
    def remaining_m(self) -> float:
        """Arc length left to the final waypoint, metres."""
        return max(self.length_m - self._s, 0.0)

    # -- control
    def command(self, T_world_base: np.ndarray, t: float) -> tuple[float, float]:
        """(v m/s, omega rad/s) for the base pose ``T_world_base`` (4x4) at time ``t`` (s)."""
        T = np.asarray(T_world_base, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ConfigError(f"T_world_base must be a finite 4x4 pose, got shape {T.shape}")
        p = T[:2, 3].copy()
        heading = math.atan2(T[1, 0], T[0, 0])
        dt = 0.0 if self._t is None else max(float(t) - self._t, 0.0)
        if dt > 0.0:
            inst = float(np.linalg.norm(p - self._p)) / dt
            self._speed_est += min(dt / 0.1, 1.0) * (inst - self._speed_est)
        self._project(p)
        self._t, self._p = float(t), p

        remaining = self.remaining_m
        if remaining <= self.stop_distance_m:
            self._stopping = True
        if self._stopping:
            self.pivoting = False
            self._v = max(self._v - 2.0 * self.max_decel_mps2 * dt, 0.0)
            goal_dist = float(np.linalg.norm(p - self.waypoints[-1]))
            if self._v == 0.0 and self._speed_est < 0.02 and goal_dist <= self.goal_tolerance_m:
                self.done = True
            return self._v, 0.0

        # Pure pursuit: lookahead point and the curvature of the arc through it.
        target = self._point_at(self._s + self._lookahead(self._v))
        dx, dy = target - p
        c, s = math.cos(heading), math.sin(heading)
        x_r, y_r = c * dx + s * dy, -s * dx + c * dy
        alpha = math.atan2(y_r, x_r)
        kappa = 2.0 * math.sin(alpha) / max(math.hypot(x_r, y_r), 1e-6)

        if abs(alpha) > self.pivot_angle_rad or (self.pivoting and abs(alpha) > 0.1):
            # Turn on the spot: brake first, then rotate towards the lookahead point.
            self.pivoting = True
            self._v = max(self._v - self.max_decel_mps2 * dt, 0.0)
            if self._v > 0.0:
                return self._v, float(np.clip(self._v * kappa, -self.max_yaw_rate, self.max_yaw_rate))
            return 0.0, float(np.clip(self.pivot_gain * alpha, -self.max_yaw_rate, self.max_yaw_rate))
        self.pivoting = False

        v_target = self.speed_mps
        if abs(kappa) > 1e-9:
            v_target = min(v_target, math.sqrt(self.max_lat_accel_mps2 / abs(kappa)),
                           self.max_yaw_rate / abs(kappa))
        # Ramps down to each corner ahead and to the goal, planned with the (smaller)
        # acceleration limit so the deceleration limit never cuts them short.
        a = min(self.max_accel_mps2, self.max_decel_mps2)
        if len(self._corners):
            # A corner holds its speed from one corner lookahead before it (where the pursuit
            # starts turning) to one after it, with a braking ramp before that zone.
            near = self._corners[self._corners[:, 0] + self._corners[:, 2] > self._s]
            if len(near):
                to_go = np.maximum(near[:, 0] - near[:, 2] - self._s, 0.0)
                v_target = min(v_target, float(np.min(np.sqrt(near[:, 1] ** 2 + 2.0 * a * to_go))))
        v_target = min(v_target, math.sqrt(2.0 * a * max(remaining - self.stop_distance_m, 0.0)))
        v_target = max(v_target, self.min_speed_mps)
        if v_target > self._v:
            self._v = min(v_target, self._v + self.max_accel_mps2 * dt)
        else:
            self._v = max(v_target, self._v - self.max_decel_mps2 * dt)
        omega = float(np.clip(self._v * kappa, -self.max_yaw_rate, self.max_yaw_rate))
        return self._v, omega
