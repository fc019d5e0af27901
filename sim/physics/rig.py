"""A moving-sensor rig: a kinematic sensor carrier driven along a route at vehicle speed.

The crawler tops out at 1.5 m/s. Real recordings come from cars at 10-30 m/s and from
hand-held sensors that swing fast; the rig is the bench's way to drive the LiDAR like that
(issue 18). It is not physics: the carrier body's pose is *set* every physics step from a
precomputed motion, so the LiDAR still casts every column at its own firing time and the
scans carry the real rolling-sweep distortion of that motion.

The motion, world frame (REP-103), metres, seconds, radians:

* path: the route polyline with every corner rounded by a circular arc of
  ``corner_radius_m`` (smaller where a leg is too short for it); reversals (> 150 deg) are
  refused, a rig does not turn on the spot;
* speed: ``speed_mps`` on the straights, limited in the arcs by ``max_yaw_rate`` (v <= w r)
  and ``max_lateral_accel_mps2`` (v^2 / r), with ``max_accel_mps2`` for speeding up and
  braking (a forward and a backward pass over the arc length). The rig *starts moving* at
  its first speed, as a recording that begins while the car drives;
* height: the ground under the path (``ground_height``, sampled every 0.25 m);
* attitude: heading along the path, pitch along the floor's grade, plus a suspension-like pitch / roll
  vibration of
  ``vibration_deg`` amplitude (two incommensurate sines, 1.3 and 1.9 Hz).
"""
from __future__ import annotations

import math

import numpy as np

from legosm.errors import ScenarioError
from legosm.polyline import arc_length

__all__ = ["RigMotion"]

_DS_M = 0.01  # arc-length step of the sampled path
_MAX_TURN_RAD = math.radians(150.0)


class RigMotion:
    """Pose of the rig's ground frame as a function of time since the rig started.

    ``waypoints`` (N, 2) world xy; ``ground`` maps (M, 2) xy to (M,) ground z (NaN where none).
    """

    def __init__(self, waypoints, speed_mps: float, *, corner_radius_m: float = 1.0,
                 max_yaw_rate: float = math.radians(90.0), max_accel_mps2: float = 3.0,
                 max_lateral_accel_mps2: float = 4.0, vibration_deg: float = 0.3, ground=None,
                 label: str = "scenario"):
        wp = np.asarray(waypoints, dtype=np.float64).reshape(-1, 2)
        keep = np.r_[True, np.linalg.norm(np.diff(wp, axis=0), axis=1) > 1e-6]
        wp = wp[keep]
        if len(wp) < 2:
            raise ScenarioError(f"{label}: robot.route: a rig needs a route of at least 2 distinct points")
        xy, heading, curv = _rounded_path(wp, corner_radius_m, label)
        with np.errstate(divide="ignore"):
            inv_k = np.where(np.abs(curv) > 1e-9, 1.0 / np.abs(curv), np.inf)
        v_lim = np.minimum.reduce([np.full(len(xy), float(speed_mps)), max_yaw_rate * inv_k,
                                   np.sqrt(max_lateral_accel_mps2 * inv_k)])
        v = v_lim.tolist()
        ds = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        two_a_ds = (2.0 * max_accel_mps2 * ds).tolist()
        for i in range(1, len(v)):  # speeding up (a loop over ~1e4 samples, once per run)
            v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + two_a_ds[i - 1]))
        for i in range(len(v) - 2, -1, -1):  # braking
            v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + two_a_ds[i]))
        v = np.asarray(v)
        self.t = np.r_[0.0, np.cumsum(2.0 * ds / (v[1:] + v[:-1]))]
        self.xy, self.heading, self.speed = xy, np.unwrap(heading), v
        self.duration_s = float(self.t[-1])
        self.length_m = float(ds.sum())
        self.z = np.zeros(len(xy))
        self.grade = np.zeros(len(xy))
        self.vibration_rad = math.radians(vibration_deg)
        self._label = label
        if ground is not None:
            self.follow_ground(ground)

    def follow_ground(self, ground) -> None:
        """Set the path's height from ``ground`` ((M, 2) xy -> (M,) z, NaN where none), sampled every 0.25 m."""
        n = len(self.xy)
        idx = np.linspace(0, n - 1, max(2, int(self.length_m / 0.25) + 1)).round().astype(int)
        zs = np.asarray(ground(self.xy[idx]), dtype=np.float64)
        if not np.any(np.isfinite(zs)):
            raise ScenarioError(f"{self._label}: robot.route: no ground under the rig's route")
        zs = np.nan_to_num(zs, nan=float(np.nanmin(zs)))
        self.z = np.interp(np.arange(n), idx, zs)
        # Nose up on a rising floor (REP-103: positive pitch is nose down), slope over the 0.25 m samples.
        s_k = arc_length(self.xy)[idx]
        slope = np.gradient(zs, s_k) if len(idx) > 2 else np.full(len(idx), (zs[-1] - zs[0]) / max(s_k[-1], 1e-9))
        self.grade = np.interp(np.arange(n), idx, -np.arctan(slope))

    @property
    def start(self) -> tuple[float, float, float]:
        """(x, y, yaw) at t = 0."""
        return float(self.xy[0, 0]), float(self.xy[0, 1]), float(self.heading[0])

    def done(self, t: float) -> bool:
        return t >= self.duration_s

    def shift(self, dxy) -> None:
        """Move the rest of the run sideways by ``dxy`` (m, world frame): a bump (:mod:`sim.sensor.faults`)."""
        self.offset = getattr(self, "offset", np.zeros(2)) + np.asarray(dxy, dtype=np.float64)

    def pose(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,), quaternion wxyz (4,)) of the ground frame at time ``t`` (clamped to the run)."""
        t = min(max(float(t), 0.0), self.duration_s)
        i = int(np.searchsorted(self.t, t, side="right")) - 1
        i = min(max(i, 0), len(self.t) - 2)
        u = (t - self.t[i]) / (self.t[i + 1] - self.t[i])
        x, y = (1.0 - u) * self.xy[i] + u * self.xy[i + 1] + getattr(self, "offset", 0.0)
        z = (1.0 - u) * self.z[i] + u * self.z[i + 1]
        yaw = (1.0 - u) * self.heading[i] + u * self.heading[i + 1]
        a = self.vibration_rad
        pitch = (1.0 - u) * self.grade[i] + u * self.grade[i + 1] + a * math.sin(2.0 * math.pi * 1.3 * t)
        roll = a * math.sin(2.0 * math.pi * 1.9 * t + 1.0)
        return np.array([x, y, z]), _quat_zyx(yaw, pitch, roll)


def _quat_zyx(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """wxyz quaternion of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def _rounded_path(wp: np.ndarray, radius: float, label: str):
    """Sample the polyline with rounded corners every _DS_M: (xy (K, 2), heading (K,), curvature (K,))."""
    seg = np.diff(wp, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    u = seg / lengths[:, None]
    # Per interior vertex: signed turn angle and the tangent distance of its arc.
    turn = np.arctan2(u[:-1, 0] * u[1:, 1] - u[:-1, 1] * u[1:, 0], np.sum(u[:-1] * u[1:], axis=1))
    if np.any(np.abs(turn) > _MAX_TURN_RAD):
        k = int(np.argmax(np.abs(turn) > _MAX_TURN_RAD)) + 1
        raise ScenarioError(f"{label}: robot.route: the rig cannot reverse: the route turns "
                            f"{math.degrees(abs(turn[k - 1])):.0f} deg at waypoint {k} (at most 150)")
    tan_half = np.tan(np.abs(turn) / 2.0)
    d = radius * tan_half
    room = 0.5 * np.minimum(lengths[:-1], lengths[1:])
    d = np.minimum(d, room)
    r = np.where(tan_half > 1e-9, d / np.maximum(tan_half, 1e-12), np.inf)
    pieces = []  # (kind, data) in order
    cursor = wp[0]
    for k in range(len(seg)):
        end = wp[k + 1] - (u[k] * d[k] if k < len(turn) else 0.0)
        pieces.append(("line", cursor, end, u[k]))
        if k < len(turn):
            if np.isfinite(r[k]) and d[k] > 1e-9:
                pieces.append(("arc", end, u[k], turn[k], r[k]))
            cursor = wp[k + 1] + u[k + 1] * d[k]
    xs, hs, ks = [], [], []
    for p in pieces:
        if p[0] == "line":
            _, a, b, dirn = p
            n = max(int(round(np.linalg.norm(b - a) / _DS_M)), 1)
            f = np.arange(n)[:, None] / n
            xs.append(a + f * (b - a))
            hs.append(np.full(n, math.atan2(dirn[1], dirn[0])))
            ks.append(np.zeros(n))
        else:
            _, a, dirn, th, rad = p
            sgn = 1.0 if th > 0 else -1.0
            normal = sgn * np.array([-dirn[1], dirn[0]])
            centre = a + rad * normal
            n = max(int(round(abs(th) * rad / _DS_M)), 1)
            h0 = math.atan2(dirn[1], dirn[0])
            h = h0 + th * np.arange(n) / n
            # Position on the arc: centre - normal rotated by the heading change.
            phi = np.arctan2(-normal[1], -normal[0]) + (h - h0)
            xs.append(centre + rad * np.stack([np.cos(phi), np.sin(phi)], axis=1))
            hs.append(h)
            ks.append(np.full(n, sgn / rad))
    last = pieces[-1]
    xs.append(last[2][None, :])
    hs.append(np.array([math.atan2(last[3][1], last[3][0])]))
    ks.append(np.zeros(1))
    return np.vstack(xs), np.concatenate(hs), np.concatenate(ks)
