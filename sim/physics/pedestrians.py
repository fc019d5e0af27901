"""Moving people (and vehicles) for the bench: torso, head and two swinging legs, walking along polylines.

Each person is three mocap bodies (body = torso + head, left leg, right leg) whose poses are
set from an analytic gait every physics step, so their motion is exact and seeded. A vehicle
(``kind="vehicle"``) is one mocap box (``VEHICLE_SIZE_M``) driving its path, heading along it.
A mover may stand still at its start for ``wait_s`` seconds first (a semi-static object); in
``mode="once"`` it travels its path once and then leaves the scene (out of every sensor's reach). Their
geoms are in geom group 4 (the LiDAR's dynamic group) and do not collide with anything
(a pedestrian never pushes the robot; the bench scores maps, not crashes). Heights follow the
floor under the path (sampled once with downward rays). World frame, metres, seconds.
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from legosm.errors import ConfigError
from sim.physics.groups import DYNAMIC_GROUP
from sim.physics.world import ground_height

__all__ = ["PedestrianSpec", "Pedestrians", "expand_pedestrians", "VEHICLE_SIZE_M", "MODES", "KINDS"]

MODES = ("loop", "back_and_forth", "once")
KINDS = ("person", "vehicle")
#: length, width, height (m) of a vehicle: a mine shuttle car / utility vehicle
VEHICLE_SIZE_M = (2.8, 1.2, 1.4)


@dataclass(frozen=True)
class PedestrianSpec:
    """One walking person (or vehicle): path (N, 2) world xy, speed m/s, mode, height m, start offset along the
    path m, seconds standing still at the start before moving, kind."""

    path: tuple[tuple[float, float], ...]
    speed_mps: float
    mode: str = "back_and_forth"  # or "loop", "once"
    height_m: float = 1.75
    offset_m: float = 0.0
    wait_s: float = 0.0
    kind: str = "person"

    def __post_init__(self):
        if len(self.path) < 2:
            raise ConfigError("pedestrian path needs at least 2 points")
        if self.mode not in MODES:
            raise ConfigError(f"pedestrian mode {self.mode!r}; valid: {', '.join(MODES)}")
        if self.kind not in KINDS:
            raise ConfigError(f"pedestrian kind {self.kind!r}; valid: {', '.join(KINDS)}")
        if self.wait_s < 0:
            raise ConfigError(f"pedestrian wait_s must be >= 0 (got {self.wait_s})")
        if self.speed_mps <= 0:
            raise ConfigError(f"pedestrian speed must be > 0 (got {self.speed_mps})")


def expand_pedestrians(groups, rng: np.random.Generator) -> list[PedestrianSpec]:
    """Expand scenario pedestrian groups (path, speed or [lo, hi], count, mode, height) into people.

    People of a group are spread evenly along the path's travel cycle (``once``: they set off
    ``spacing_s`` apart instead); speeds drawn from ``rng`` when given as a range.
    """
    people = []
    for grp in groups:
        path = tuple((float(x), float(y)) for x, y in grp.path)
        pts = np.asarray(path)
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()
        cycle = seg * (2.0 if grp.mode == "back_and_forth" else 1.0)
        if grp.mode == "loop":
            cycle += float(np.linalg.norm(pts[-1] - pts[0]))
        for i in range(grp.count):
            lo, hi = grp.speed_range_mps
            speed = float(rng.uniform(lo, hi)) if hi > lo else float(lo)
            people.append(PedestrianSpec(path=path, speed_mps=speed, mode=grp.mode, height_m=grp.height_m,
                                         offset_m=cycle * i / grp.count if grp.mode != "once" else 0.0,
                                         wait_s=float(grp.wait_s) + i * float(grp.spacing_s), kind=grp.kind))
    return people


class _Polyline:
    def __init__(self, pts: np.ndarray, closed: bool):
        if closed:
            pts = np.vstack([pts, pts[:1]])
        self.pts = pts
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        self.cum = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(self.cum[-1])
        self._cum = self.cum.tolist()
        self._pts = [tuple(p) for p in pts.tolist()]

    def at(self, s: float):
        """Point (x, y) and unit heading (hx, hy) at arc length s in [0, length]."""
        i = min(max(bisect.bisect_right(self._cum, s) - 1, 0), len(self._pts) - 2)
        (ax, ay), (bx, by) = self._pts[i], self._pts[i + 1]
        L = self._cum[i + 1] - self._cum[i]
        u = (s - self._cum[i]) / L if L > 0 else 0.0
        inv = 1.0 / max(L, 1e-12)
        return (ax + u * (bx - ax), ay + u * (by - ay)), ((bx - ax) * inv, (by - ay) * inv)


class Pedestrians:
    """The people of a scenario: builds their mocap bodies into a spec and moves them in time."""

    def __init__(self, people: list[PedestrianSpec]):
        self.people = list(people)
        self._lines = [_Polyline(np.asarray(p.path, dtype=np.float64), p.mode == "loop") for p in self.people]
        self._dims = [self.dims(p.height_m) for p in self.people]

    # -- geometry (scaled to the person's height; 1.75 m reference)
    @staticmethod
    def dims(h: float) -> dict:
        """Body dimensions (m) of a person of height ``h``."""
        k = h / 1.75
        return dict(leg=0.88 * k, leg_r=0.065 * k, torso=(0.13 * k, 0.21 * k, 0.30 * k), head=0.105 * k,
                    hip_sep=0.10 * k)

    def add_to_spec(self, spec: mujoco.MjSpec, prefix: str = "ped") -> list[str]:
        """Add each person's mocap bodies and geoms; returns the object names (one per person)."""
        names = []
        for i, p in enumerate(self.people):
            dm = self._dims[i]
            name = f"{prefix}{i}"
            common = dict(group=DYNAMIC_GROUP, contype=0, conaffinity=0, rgba=[0.8, 0.5, 0.3, 1.0])
            body = spec.worldbody.add_body(name=f"{name}/body", mocap=True, pos=[0, 0, -50.0 - i])
            if p.kind == "vehicle":
                ln, wd, ht = VEHICLE_SIZE_M
                body.add_geom(name=f"{name}/hull", type=mujoco.mjtGeom.mjGEOM_BOX, size=[ln / 2, wd / 2, ht / 2 - 0.1],
                              pos=[0, 0, ht / 2 + 0.1], **common)
                names.append(name)
                continue
            tz = dm["leg"] + dm["torso"][2]
            body.add_geom(name=f"{name}/torso", type=mujoco.mjtGeom.mjGEOM_ELLIPSOID, size=list(dm["torso"]),
                          pos=[0, 0, tz], **common)
            body.add_geom(name=f"{name}/head", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[dm["head"], 0, 0],
                          pos=[0, 0, tz + dm["torso"][2] + dm["head"] * 0.95], **common)
            for side in ("l", "r"):
                leg = spec.worldbody.add_body(name=f"{name}/leg_{side}", mocap=True, pos=[0, 0, -50.0 - i])
                half = (dm["leg"] - dm["leg_r"]) / 2.0
                leg.add_geom(name=f"{name}/leg_{side}_geom", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                             size=[dm["leg_r"], half, 0], pos=[0, 0, -half], **common)
            names.append(name)
        return names

    def bind(self, model: mujoco.MjModel, data: mujoco.MjData, prefix: str = "ped"):
        """Resolve mocap indices and sample floor heights along each path."""
        self.m, self.d = model, data
        self._mocap = []
        for i, _ in enumerate(self.people):
            ids = []
            for part in ("body", "leg_l", "leg_r") if self.people[i].kind == "person" else ("body",):
                b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{prefix}{i}/{part}")
                ids.append(int(model.body_mocapid[b]))
            self._mocap.append(ids)
        self._floor = [self._sample_floor(line) for line in self._lines]
        self._stride = [0.7 * p.height_m / 1.75 for p in self.people]
        self._rows = sorted(r for ids in self._mocap for r in ids)
        self._mocap_pos: dict[int, tuple] = {}
        self._mocap_quat: dict[int, tuple] = {}

    def _sample_floor(self, line: _Polyline):
        """Floor height along the path every ~0.25 m: (s0, ds, [z...])."""

        s = np.linspace(0.0, line.length, max(2, int(line.length / 0.25) + 1))
        xy = np.array([line.at(sk)[0] for sk in s])
        z = ground_height(self.m, self.d, xy)
        z = np.nan_to_num(z, nan=float(np.nanmin(z)) if np.any(np.isfinite(z)) else 0.0)
        return 0.0, float(s[1] - s[0]), z.tolist()

    def arc_position(self, i: int, t: float) -> tuple[float, int]:
        """Arc length along the polyline at time t and walking direction (+1 / -1); direction 0: gone (``once``,
        past the end of its path)."""
        p, line = self.people[i], self._lines[i]
        d = p.offset_m + p.speed_mps * max(0.0, t - p.wait_s)
        if p.mode == "once":
            return (min(d, line.length), 1 if d <= line.length else 0)
        if p.mode == "loop":
            return d % line.length, 1
        cyc = d % (2.0 * line.length)
        return (cyc, 1) if cyc <= line.length else (2.0 * line.length - cyc, -1)

    def update(self, t: float):
        """Set every person's mocap bodies to their pose at time t (s)."""
        pos, quat = self._mocap_pos, self._mocap_quat
        for i, p in enumerate(self.people):
            s, direction = self.arc_position(i, t)
            (x, y), heading = self._lines[i].at(s)
            yaw = math.atan2((direction or 1) * heading[1], (direction or 1) * heading[0])
            fs0, fds, fz = self._floor[i]
            k = min(max(int((s - fs0) / fds), 0), len(fz) - 2)
            u = (s - fs0) / fds - k
            z0 = fz[k] + u * (fz[k + 1] - fz[k])
            if direction == 0:  # left the scene: parked far below the world
                x, y, z0 = 0.0, 0.0, -50.0 - i
            if p.kind == "vehicle":
                body = self._mocap[i][0]
                pos[body] = (x, y, z0)
                quat[body] = _quat_yaw_pitch(yaw, 0.0)
                continue
            dm = self._dims[i]
            walked = p.offset_m + p.speed_mps * max(0.0, t - p.wait_s)
            swing = _SWING_RAD * math.sin(math.pi * walked / self._stride[i]) if t >= p.wait_s else 0.0
            body, leg_l, leg_r = self._mocap[i]
            pos[body] = (x, y, z0)
            quat[body] = _quat_yaw_pitch(yaw, 0.0)
            lx, ly = -math.sin(yaw) * dm["hip_sep"], math.cos(yaw) * dm["hip_sep"]
            hz = z0 + dm["leg"]
            pos[leg_l] = (x + lx, y + ly, hz)
            quat[leg_l] = _quat_yaw_pitch(yaw, -swing)
            pos[leg_r] = (x - lx, y - ly, hz)
            quat[leg_r] = _quat_yaw_pitch(yaw, swing)
        self.d.mocap_pos[self._rows] = [pos[r] for r in self._rows]
        self.d.mocap_quat[self._rows] = [quat[r] for r in self._rows]


_SWING_RAD = math.radians(25.0)


def _quat_yaw_pitch(yaw: float, pitch: float) -> tuple:
    """wxyz quaternion of Rz(yaw) * Ry(pitch)."""
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    return (cy * cp, -sy * sp, cy * sp, sy * cp)
