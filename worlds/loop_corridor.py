"""Loop corridor (paper Scene 2): a long, narrow building corridor ringing a central block.

The paper's Scene 2 is "a building corridor [that] is long and narrow, and there is a looped
structure, which is similar to the coal mine underground scene with a single structure and a
few geometric features"; LeGO-LOAM misses the loop there. This world is that ring: long,
plain, feature-poor straights, with just enough structure (door frames, recesses, corners,
a few cabinets) for an honest scan matcher. World frame (REP-103), metres, floor at z = 0.

Layout
------
* Ring: the inner faces of the outer walls are at x = +-20, y = +-12.5 (ring outer size
  40 x 25 m); the central block's faces are at x = +-18, y = +-10.5 (36 x 21 m), so the
  corridor is 2.0 m wide (clear, wall face to wall face) all round, 3.0 m high. The corridor
  centre line is the rectangle x = +-19, y = +-11.5 (lap 122 m).
* ``floor`` (class ``ground``): one 0.2 m slab, top at z = 0, under the whole building
  (x in [-21.5, 21.5], y in [-14, 14]); ``ceiling``: the same slab on top, bottom at z = 3.0.
* Walls, 0.2 m thick boxes from the floor to the ceiling: ``wall_outer_{s,n,e,w}`` (outward of
  the ring faces), ``wall_inner_{s,n,e,w}`` (inward of the block faces, the block is a hollow,
  closed "room"), with openings for the doors and recesses (lintels above door openings).
  Each wall is one object (one body, several box geoms).
* Asymmetric corners: the block's SE corner is chamfered (``wall_chamfer_se``, a 45-deg wall
  from (16.5, -10.5) to (18, -9)); at the NW corner the block is notched back to a 5 x 5 m
  lift lobby (``wall_lobby_e`` at x = -15, ``wall_lobby_s`` at y = 7.5, for x in [-18, -15],
  y in [7.5, 10.5]) with two lift doors (``door_lift_a`` on the lobby's east wall,
  ``door_lift_b`` on its south wall) and a square pillar ``pillar_lobby``. The NE and SW
  corners are plain right angles.
* ``door_NN``: 10-16 corridor doors in both walls at seeded, irregular spacing (per wall:
  outer S 2-3, outer N 1-2, outer E 0-1, outer W 1, inner S 2-3, inner N 2-3, inner E 1-2,
  inner W 1): a 0.9-1.0 m wide, 2.1 m high opening with a 0.06 m architrave 0.02 m proud of
  the wall and a 0.04 m leaf recessed 0.10-0.16 m. Doors in the outer walls are shut; doors
  in the block walls are shut or (about 40 %, at least one) stand 8-30 deg open into the
  block, so the LiDAR sees a slice of the room behind. Lift doors: 1.1 m steel leaves.
* ``recess_stair``: a stair-lobby alcove in the outer N wall, 2.2-2.8 m wide, 0.8-1.0 m deep,
  full height, with a door leaf on its back wall. ``recess_alcove_a`` (inner S wall) and
  ``recess_alcove_b`` (inner N or E wall): alcoves 1.5-2.0 m wide, 0.5-0.8 m deep, opening
  2.4 m high under a bulkhead. ``recess_hose``: a fire-hose niche (0.8 m wide, z in
  [0.35, 1.85], 0.25 m deep) with a red hose cabinet at its back, in the inner W or E wall.
  Each recess is closed behind (back and side walls to the ceiling), so no ray escapes.
* ``cabinet_NN``: 4-5 boxes (0.9-1.2 m long, 0.35-0.40 m deep, 1.6-2.0 m high) standing against
  the outer walls (clear width left >= 1.6 m), at least 2.85 m from any route corner.
* ``light_NN``: flat ceiling lights (1.2 x 0.3 x 0.05 m) on the corridor centre line,
  about every 5 m (seeded phase).

Seeds move the doors, recesses, cabinets and lights (positions, widths, open angles); the
walls, corners, lobby and routes are the same for every seed.

Route
-----
The robot keeps 0.15 m to the block side of the centre line (the rectangle x = +-18.85,
y = +-11.35, lap 120.8 m): on the exact centre line a 0.4 m deep cabinet would leave the
0.765 m wide crawler only 0.22 m; with the offset it keeps >= 0.367 m to every cabinet (1.15 m
route-to-wall - 0.40 m cabinet - 0.3825 m half width) and about 0.45 m to the block walls'
door frames (pure pursuit tracks the straights within a few cm, cuts corners by <= 0.08 m).
``two_laps`` (main): start (0, -11.35) mid-way along the south side facing +x, two
counter-clockwise laps (E along the south side, N, W, S), back to the start, 241.6 m.
``one_lap``: the same, one lap (120.8 m).
"""
from __future__ import annotations

import math

import mujoco
import numpy as np

from sim.physics.description import WorldDescription
from worlds._common import new_spec

NAME = "loop_corridor"
H = 3.0            # clear height, floor to ceiling
T = 0.2            # wall thickness
XO, YO = 20.0, 12.5   # outer walls' inner faces
XI, YI = 18.0, 10.5   # central block faces
WIDTH = 2.0
ROUTE_OFFSET = 0.15   # towards the block
XR, YR = XO - WIDTH / 2 - ROUTE_OFFSET, YO - WIDTH / 2 - ROUTE_OFFSET  # 18.85, 11.35
CHAMFER = 1.5         # SE block corner
LOBBY = (-15.0, 7.5)  # NW block corner notched back to here
ROBOT_HALF_WIDTH = 0.3825
EPS = 0.05            # walls overlap floor and ceiling slabs by this

WALL_RGBA = [0.86, 0.85, 0.80, 1.0]
INNER_RGBA = [0.80, 0.81, 0.78, 1.0]
FLOOR_RGBA = [0.42, 0.42, 0.40, 1.0]
CEIL_RGBA = [0.90, 0.90, 0.90, 1.0]
DOOR_RGBA = [0.45, 0.32, 0.20, 1.0]
FRAME_RGBA = [0.60, 0.60, 0.62, 1.0]
STEEL_RGBA = [0.70, 0.72, 0.74, 1.0]
CABINET_RGBA = [0.35, 0.42, 0.55, 1.0]
HOSE_RGBA = [0.80, 0.08, 0.06, 1.0]
LIGHT_RGBA = [1.0, 1.0, 0.97, 1.0]


class Wall:
    """A straight wall: along ``axis`` ('x' or 'y') from ``lo`` to ``hi``, corridor face at
    ``face`` (the other coordinate), ``sign`` = direction of the face normal (into the corridor)
    along the other axis. ``depth`` coordinates go into the wall (against the normal)."""

    def __init__(self, name, axis, face, sign, lo, hi, rgba=WALL_RGBA):
        self.name, self.axis, self.face, self.sign, self.lo, self.hi = name, axis, face, sign, lo, hi
        self.rgba = rgba
        self.openings: list[tuple[float, float, float, float]] = []  # (a, b, z0, z1)
        t = np.array([1.0, 0.0]) if axis == "x" else np.array([0.0, 1.0])
        n = np.array([0.0, sign]) if axis == "x" else np.array([sign, 0.0])
        self.t, self.n = t, n

    def xy(self, along, depth):
        """World (x, y) of a point ``along`` the wall, ``depth`` behind its face."""
        p = self.t * along
        if self.axis == "x":
            p = p + np.array([0.0, self.face])
        else:
            p = p + np.array([self.face, 0.0])
        return p - self.n * depth

    def box(self, body, name, a0, a1, d0, d1, z0, z1, rgba, yaw_extra=0.0):
        """A box geom spanning [a0, a1] along, [d0, d1] deep, [z0, z1] high."""
        c = self.xy((a0 + a1) / 2, (d0 + d1) / 2)
        ha, hd = abs(a1 - a0) / 2, abs(d1 - d0) / 2
        half = [ha, hd, (z1 - z0) / 2] if self.axis == "x" else [hd, ha, (z1 - z0) / 2]
        g = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=half, rgba=list(rgba),
                          pos=[float(c[0]), float(c[1]), (z0 + z1) / 2])
        return g


def _box_geom(body, name, center, half, rgba, yaw=0.0):
    g = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=[float(h) for h in half],
                      rgba=list(rgba), pos=[float(c) for c in center])
    if yaw:
        g.quat = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    return g


def _build_wall(spec, wall: Wall):
    """The wall's body: full-height segments between openings, lintels/aprons around them."""
    body = spec.worldbody.add_body(name=wall.name)
    ops = sorted(wall.openings)
    k = 0
    cursor = wall.lo
    for a, b, _, _ in ops + [(wall.hi, wall.hi, 0.0, 0.0)]:
        if a - cursor > 1e-6:
            wall.box(body, f"{wall.name}_seg{k:02d}", cursor, a, 0.0, T, -EPS, H + EPS, wall.rgba)
            k += 1
        cursor = max(cursor, b)
    for j, (a, b, z0, z1) in enumerate(ops):
        if z0 > 0.0:
            wall.box(body, f"{wall.name}_apron{j:02d}", a, b, 0.0, T, -EPS, z0, wall.rgba)
        if z1 < H:
            wall.box(body, f"{wall.name}_lintel{j:02d}", a, b, 0.0, T, z1, H + EPS, wall.rgba)
    return body


def _place(rng, lo, hi, widths, min_gap):
    """Starts of items of ``widths`` in [lo, hi], in seeded order with seeded irregular gaps."""
    widths = np.asarray(widths, dtype=np.float64)
    n = len(widths)
    if n == 0:
        return np.zeros(0), np.zeros(0, dtype=int)
    slack = (hi - lo) - widths.sum() - (n + 1) * min_gap
    if slack < 0:
        raise ValueError(f"features do not fit in [{lo}, {hi}]")
    order = rng.permutation(n)
    gaps = min_gap + slack * rng.dirichlet(np.full(n + 1, 1.5))
    starts_sorted = lo + np.cumsum(gaps[:n]) + np.concatenate([[0.0], np.cumsum(widths[order][:-1])])
    starts = np.empty(n)
    starts[order] = starts_sorted
    return starts, order


def _door(spec, wall: Wall, name, a, width, height, recess, open_deg=0.0, hinge=0, leaf_rgba=DOOR_RGBA):
    """Door ``name`` in ``wall`` with its opening [a, a + width] x [0, height] (wall cut by the caller)."""
    body = spec.worldbody.add_body(name=name)
    b = a + width
    fw, proud = 0.06, 0.02
    wall.box(body, f"{name}_jamb0", a - fw, a, -proud, 0.0, 0.0, height + fw, FRAME_RGBA)
    wall.box(body, f"{name}_jamb1", b, b + fw, -proud, 0.0, 0.0, height + fw, FRAME_RGBA)
    wall.box(body, f"{name}_head", a - fw, b + fw, -proud, 0.0, height, height + fw, FRAME_RGBA)
    lt = 0.04
    if open_deg <= 0.0:
        wall.box(body, f"{name}_leaf", a - 0.02, b + 0.02, recess, recess + lt, -0.02, height + 0.02, leaf_rgba)
    else:
        th = math.radians(open_deg)
        deep = -wall.n
        s = 1.0 if hinge == 0 else -1.0
        d = s * math.cos(th) * wall.t + math.sin(th) * deep  # along the leaf, from the hinge
        e = np.array([-d[1], d[0]])
        if e @ deep < 0:
            e = -e
        hinge_xy = wall.xy(a if hinge == 0 else b, recess)
        c = hinge_xy + d * (width - 0.01) / 2 + e * lt / 2
        _box_geom(body, f"{name}_leaf", (c[0], c[1], height / 2), ((width - 0.01) / 2, lt / 2, height / 2 + 0.02),
                  leaf_rgba, yaw=math.atan2(d[1], d[0]))
    return body


def _recess(spec, wall: Wall, name, a, width, depth, z0, z1):
    """A closed recess behind the opening [a, a + width] x [z0, z1] in ``wall``: back, sides
    (and top/bottom if it does not reach floor/ceiling)."""
    body = spec.worldbody.add_body(name=name)
    b = a + width
    back_t = 0.2 if z0 == 0.0 else 0.05
    zb, zt = (-EPS if z0 == 0.0 else z0 - back_t), (H + EPS if z1 >= H else z1 + back_t)
    wall.box(body, f"{name}_back", a - back_t, b + back_t, depth, depth + back_t, zb, zt, wall.rgba)
    wall.box(body, f"{name}_side0", a - back_t, a, 0.0, depth + back_t, zb, zt, wall.rgba)
    wall.box(body, f"{name}_side1", b, b + back_t, 0.0, depth + back_t, zb, zt, wall.rgba)
    if z0 > 0.0:
        wall.box(body, f"{name}_sill", a, b, 0.0, depth, z0 - back_t, z0, wall.rgba)
    if z1 < H:
        wall.box(body, f"{name}_top", a, b, 0.0, depth, z1, z1 + back_t, wall.rgba)
    return body


def build(seed: int = 0) -> WorldDescription:
    rng = np.random.default_rng(seed)
    spec = new_spec(NAME)
    body = spec.worldbody.add_body(name="floor")
    _box_geom(body, "floor", (0, 0, -0.1), (XO + 1.5, YO + 1.5, 0.1), FLOOR_RGBA)
    body = spec.worldbody.add_body(name="ceiling")
    _box_geom(body, "ceiling", (0, 0, H + 0.1), (XO + 1.5, YO + 1.5, 0.1), CEIL_RGBA)

    lx, ly = LOBBY
    walls = {
        "outer_s": Wall("wall_outer_s", "x", -YO, +1, -XO - T, XO + T),
        "outer_n": Wall("wall_outer_n", "x", YO, -1, -XO - T, XO + T),
        "outer_e": Wall("wall_outer_e", "y", XO, -1, -YO, YO),
        "outer_w": Wall("wall_outer_w", "y", -XO, +1, -YO, YO),
        "inner_s": Wall("wall_inner_s", "x", -YI, -1, -XI, XI - CHAMFER, INNER_RGBA),
        "inner_n": Wall("wall_inner_n", "x", YI, +1, lx, XI, INNER_RGBA),
        "inner_e": Wall("wall_inner_e", "y", XI, +1, -YI + CHAMFER, YI, INNER_RGBA),
        "inner_w": Wall("wall_inner_w", "y", -XI, -1, -YI, ly, INNER_RGBA),
        "lobby_e": Wall("wall_lobby_e", "y", lx, -1, ly - T, YI, INNER_RGBA),
        "lobby_s": Wall("wall_lobby_s", "x", ly, +1, -XI, lx + T, INNER_RGBA),
    }
    # Feature intervals (along each wall): clear of corners; cabinets >= 2.85 m from route corners.
    span = {"outer_s": (-16.0, 16.0), "outer_n": (-16.0, 16.0), "outer_e": (-8.5, 8.5), "outer_w": (-8.5, 8.5),
            "inner_s": (-17.3, 15.8), "inner_n": (-14.3, 17.3), "inner_e": (-8.3, 9.8), "inner_w": (-9.8, 6.8)}

    # ---- what goes on each wall (kind, width); positions are placed below
    items: dict[str, list[dict]] = {k: [] for k in span}
    door_counts = {"outer_s": (2, 3), "outer_n": (1, 2), "outer_e": (0, 1), "outer_w": (1, 1),
                   "inner_s": (2, 3), "inner_n": (2, 3), "inner_e": (1, 2), "inner_w": (1, 1)}
    for key, (lo, hi) in door_counts.items():
        for _ in range(int(rng.integers(lo, hi + 1))):
            open_deg = float(rng.uniform(8.0, 30.0)) if key.startswith("inner") and rng.uniform() < 0.4 else 0.0
            items[key].append({"kind": "door", "width": float(rng.uniform(0.9, 1.0)), "open_deg": open_deg,
                               "recess": float(rng.uniform(0.10, 0.16)), "hinge": int(rng.integers(0, 2))})
    inner_doors = [f for key in items if key.startswith("inner") for f in items[key]]
    if not any(f["open_deg"] > 0 for f in inner_doors):  # at least one door stands open
        inner_doors[int(rng.integers(len(inner_doors)))]["open_deg"] = float(rng.uniform(8.0, 30.0))
    items["outer_n"].append({"kind": "stair", "width": float(rng.uniform(2.2, 2.8)),
                             "depth": float(rng.uniform(0.8, 1.0))})
    items["inner_s"].append({"kind": "alcove", "name": "recess_alcove_a", "width": float(rng.uniform(1.5, 2.0)),
                             "depth": float(rng.uniform(0.5, 0.8))})
    items[str(rng.choice(["inner_n", "inner_e"]))].append(
        {"kind": "alcove", "name": "recess_alcove_b", "width": float(rng.uniform(1.5, 2.0)),
         "depth": float(rng.uniform(0.5, 0.8))})
    items[str(rng.choice(["inner_w", "inner_e"]))].append({"kind": "hose", "width": 0.8, "depth": 0.25})
    n_cab = int(rng.integers(4, 6))
    outer = ["outer_s", "outer_n", "outer_e", "outer_w"]
    cab_walls = list(rng.choice(outer, size=n_cab, p=[0.32, 0.32, 0.18, 0.18]))
    for key in cab_walls:
        items[str(key)].append({"kind": "cabinet", "width": float(rng.uniform(0.9, 1.2)),
                                "depth": float(rng.uniform(0.35, 0.40)), "height": float(rng.uniform(1.6, 2.0))})

    doors_info, recess_info, cabinet_info = [], [], []
    door_k = cab_k = 0
    fw = 0.06
    for key in span:
        wall = walls[key]
        lo, hi = span[key]
        feats = items[key]
        # footprint along the wall: door = opening + frames; recess = opening + side walls
        pad = {"door": 2 * fw, "stair": 0.4, "alcove": 0.4, "hose": 0.1, "cabinet": 0.0}
        widths = [f["width"] + pad[f["kind"]] for f in feats]
        starts, order = _place(rng, lo, hi, widths, min_gap=0.6)
        for idx in np.argsort(starts):
            f = feats[idx]
            a = float(starts[idx]) + pad[f["kind"]] / 2
            b = a + f["width"]
            mid = wall.xy((a + b) / 2, 0.0)
            if f["kind"] == "door":
                name = f"door_{door_k:02d}"
                door_k += 1
                recess, open_deg, hinge = f["recess"], f["open_deg"], f["hinge"]
                wall.openings.append((a, b, 0.0, 2.1))
                _door(spec, wall, name, a, f["width"], 2.1, recess, open_deg, hinge)
                doors_info.append({"name": name, "wall": wall.name, "center": [float(mid[0]), float(mid[1])],
                                   "width": f["width"], "height": 2.1, "recess": recess, "open_deg": open_deg,
                                   "hinge": hinge})
            elif f["kind"] in ("stair", "alcove"):
                name = "recess_stair" if f["kind"] == "stair" else f["name"]
                z1 = H if f["kind"] == "stair" else 2.4
                wall.openings.append((a, b, 0.0, z1))
                body = _recess(spec, wall, name, a, f["width"], f["depth"], 0.0, z1)
                if f["kind"] == "stair":  # fire door on the back wall of the stair lobby
                    dw = 1.0
                    da = (a + b) / 2 - dw / 2
                    wall.box(body, f"{name}_door_leaf", da, da + dw, f["depth"] - 0.04, f["depth"], 0.0, 2.1,
                             DOOR_RGBA)
                    wall.box(body, f"{name}_door_head", da - fw, da + dw + fw, f["depth"] - 0.05, f["depth"],
                             2.1, 2.1 + fw, FRAME_RGBA)
                recess_info.append({"name": name, "wall": wall.name, "center": [float(mid[0]), float(mid[1])],
                                    "width": f["width"], "depth": f["depth"], "z": [0.0, z1]})
            elif f["kind"] == "hose":
                z0, z1 = 0.35, 1.85
                wall.openings.append((a, b, z0, z1))
                body = _recess(spec, wall, "recess_hose", a, f["width"], f["depth"], z0, z1)
                wall.box(body, "recess_hose_cabinet", a + 0.02, b - 0.02, 0.10, f["depth"], z0, z1, HOSE_RGBA)
                recess_info.append({"name": "recess_hose", "wall": wall.name,
                                    "center": [float(mid[0]), float(mid[1])], "width": f["width"],
                                    "depth": f["depth"], "z": [z0, z1]})
            else:  # cabinet standing against the wall
                name = f"cabinet_{cab_k:02d}"
                cab_k += 1
                body = spec.worldbody.add_body(name=name)
                wall.box(body, name, a, b, -f["depth"], 0.0, 0.0, f["height"], CABINET_RGBA)
                c = wall.xy((a + b) / 2, -f["depth"] / 2)
                route_to_face = WIDTH / 2 + ROUTE_OFFSET - f["depth"]
                cabinet_info.append({"name": name, "wall": wall.name,
                                     "center": [float(c[0]), float(c[1]), f["height"] / 2],
                                     "size": [f["width"], f["depth"], f["height"]],
                                     "clear_width_m": WIDTH - f["depth"],
                                     "route_clearance_m": route_to_face - ROBOT_HALF_WIDTH})
    # ---- NW lobby: lift doors and a pillar; SE chamfer
    lifts = []
    for name, key, along in (("door_lift_a", "lobby_e", 9.0), ("door_lift_b", "lobby_s", -16.5)):
        wall = walls[key]
        a = along - 0.55
        wall.openings.append((a, a + 1.1, 0.0, 2.1))
        _door(spec, wall, name, a, 1.1, 2.1, 0.10, leaf_rgba=STEEL_RGBA)
        mid = wall.xy(along, 0.0)
        lifts.append({"name": name, "wall": wall.name, "center": [float(mid[0]), float(mid[1])], "width": 1.1,
                      "height": 2.1, "recess": 0.10, "open_deg": 0.0, "hinge": 0})
    body = spec.worldbody.add_body(name="pillar_lobby")
    _box_geom(body, "pillar_lobby", (-16.3, 8.8, H / 2), (0.2, 0.2, H / 2 + EPS), WALL_RGBA)
    for wall in walls.values():
        _build_wall(spec, wall)
    body = spec.worldbody.add_body(name="wall_chamfer_se")
    p0, p1 = np.array([XI - CHAMFER, -YI]), np.array([XI, -YI + CHAMFER])
    u = (p1 - p0) / np.linalg.norm(p1 - p0)
    inward = np.array([-u[1], u[0]])  # (-1, 1)/sqrt2: into the block
    c = (p0 + p1) / 2 + inward * T / 2
    _box_geom(body, "wall_chamfer_se", (c[0], c[1], H / 2), (np.linalg.norm(p1 - p0) / 2, T / 2, H / 2 + EPS),
              INNER_RGBA, yaw=math.atan2(u[1], u[0]))

    # ---- ceiling lights on the corridor centre line, about every 5 m
    cx, cy = XO - WIDTH / 2, YO - WIDTH / 2
    loop = np.array([(-cx, -cy), (cx, -cy), (cx, cy), (-cx, cy), (-cx, -cy)])
    seg = np.diff(loop, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    s0 = np.concatenate([[0.0], np.cumsum(seg_len)])
    n_light = int(s0[-1] // 5.0)
    s = (rng.uniform(0.0, 5.0) + 5.0 * np.arange(n_light)) % s0[-1]
    k = np.clip(np.searchsorted(s0, s, side="right") - 1, 0, 3)
    pos = loop[k] + (s - s0[k])[:, None] * (seg[k] / seg_len[k, None])
    corner_d = np.min(np.abs(s[:, None] - s0[None, :]), axis=1)
    pos, k = pos[corner_d > 1.0], k[corner_d > 1.0]  # none right at a corner
    for j, (p, kk) in enumerate(zip(pos, k)):
        body = spec.worldbody.add_body(name=f"light_{j:02d}")
        half = (0.6, 0.15, 0.03) if kk % 2 == 0 else (0.15, 0.6, 0.03)
        _box_geom(body, f"light_{j:02d}", (p[0], p[1], H - 0.02), half, LIGHT_RGBA)

    lap = [(0.0, -YR), (XR, -YR), (XR, YR), (-XR, YR), (-XR, -YR), (0.0, -YR)]
    two = lap + lap[1:]
    length = lambda r: float(np.sum(np.linalg.norm(np.diff(np.asarray(r), axis=0), axis=1)))  # noqa: E731
    info = {
        "ring_outer_m": [2 * XO, 2 * YO],
        "outer_faces": {"x": XO, "y": YO},
        "block_m": [2 * XI, 2 * YI],
        "block_faces": {"x": XI, "y": YI},
        "corridor_width_m": WIDTH,
        "height_m": H,
        "wall_thickness_m": T,
        "centre_line": {"x": XO - WIDTH / 2, "y": YO - WIDTH / 2},
        "route_offset_m": ROUTE_OFFSET,
        "route_rect": {"x": XR, "y": YR},
        "route_lengths_m": {"two_laps": round(length(two), 3), "one_lap": round(length(lap), 3)},
        "chamfer_se": {"from": [float(p0[0]), float(p0[1])], "to": [float(p1[0]), float(p1[1])]},
        "lobby_nw": {"x": [-XI, lx], "y": [ly, YI], "pillar": [-16.3, 8.8, 0.4]},
        "doors": doors_info,
        "lift_doors": lifts,
        "n_doors": len(doors_info),
        "recesses": recess_info,
        "cabinets": cabinet_info,
        "min_clear_width_m": float(min([WIDTH] + [c["clear_width_m"] for c in cabinet_info])),
        "n_lights": int(len(pos)),
    }
    return WorldDescription(name=NAME, spec=spec, classes={"floor": "ground"}, start=(0.0, -YR, 0.0),
                            routes={"two_laps": two, "one_lap": lap}, info=info)
