"""Coal-mine roadway network: a main roadway and a parallel return airway joined by three cross-cuts.

Layout (world frame, metres; x east along the roadways, y north, z up). The plan is a ladder
with two loops:

- **main roadway** (haulage): centre line y = 0, x in [-1.7, 161.7] (163.4 m), nominal width
  4.0 m, height 3.2 m;
- **return airway**: centre line y = 25, same x range, width 3.6 m, height 3.0 m; the coal
  pillar between the two is 21.2 m wide;
- **cross-cuts** along y at x = 0, 80 and 160, width 3.4 m, height 2.9 m, from the main
  roadway's centre line to the airway's (the end ones flush with the roadway ends, so the
  corners are L-junctions and x = 80 is a pair of T-junctions);
- **side niches** (refuge bays) 2.0 m wide, 1.5 m deep, 2.2 m high in the north wall of
  both roadways, four each, about every 36 m at seeded positions (main x ~ 17, 53, 89, 125,
  airway x ~ 35, 71, 107, 143, each +-4 m), each with a green self-rescuer cabinet
  (``niche_main_<k>``, ``niche_air_<k>``, 0.6 x 0.35 x 1.1 m boxes at the back).

Cross-section: a semicircular arch of radius W/2 on vertical legs, springline 1.2 m above
the local floor (an arched profile). Where two openings meet, the free space is the union of
the two profiles (a groin vault); the ends of every opening are rounded the same way.

Grade and floor: the floor rises along +x at 3 deg, z = x tan(3 deg) + u(x, y), u a smooth
undulation (cubic B-spline noise, 1.6 m lattice, std 2 cm, seeded). Everything (rock,
arches, duct, conveyor, cables) is built relative to the local floor and follows it. The
robot drives on height fields (class ``ground``, 0.1 m grid): ``floor_main``,
``floor_airway``, ``floor_xc000`` / ``floor_xc080`` / ``floor_xc160``.

Rock (``rock_t00`` .. ``rock_t07``, eight ~20.6 m tiles along x, static, non-colliding): the
iso-surface, extracted with surface nets on a 0.125 m grid, of the nominal profile pushed
outward by a seeded 3-D roughness r(x, y, z) in [0.05, 0.20] m (two octaves of B-spline
noise, 0.9 m and 0.35 m lattices: coal/rock faces smooth at the decimetre scale); normals
point into the tunnel; walls reach 0.3 m below the floor, so LiDAR rays cannot leak.

Supports and services (all static meshes, non-colliding):

- ``arch_main_<t>``, ``arch_air_<t>`` (per 20.6 m tile), ``arch_xc000`` / ``arch_xc080`` /
  ``arch_xc160``: steel arches every 1.2 m (the repetitive structure), an I-section 0.12 m
  deep x 0.10 m wide whose outer face lies on the nominal profile (the rock is 5-20 cm
  behind it); no arch within 0.3 m of a cross-cut opening or 0.25 m of a niche opening;
- ``duct_<t>``: a ventilation duct (0.6 m diameter) in the main roadway hanging below the
  roof on the north side (axis y = 0.95, 2.35 m above the floor), x in [3, 157], 10 m
  sections with collars at the joints, a hanger wire to every arch;
- ``conveyor_frame_<t>`` / ``conveyor_belt_<t>`` / ``conveyor_tail`` / ``conveyor_head``: a
  belt conveyor along the south wall of the main roadway, x in [3, 157], y in [-1.83, -0.73]
  (1.1 m wide): stands every 3 m, stringers 0.80-0.92 m high, troughed carrying idlers every
  1.5 m, the troughed belt (1.04-1.2 m), the return belt at 0.30 m on return rollers every 3 m;
  2.6 m of drivable width remain north of it;
- ``cable_<t>``: three cables on brackets every 2.4 m (every other arch) on the south wall
  above the conveyor, 1.64 m above the floor, sagging between brackets.

Walls for physics: ``collider_wall_<k>`` invisible boxes (group 5) fill the plan's complement
once each opening is shrunk by 0.13 m (the arch legs' inner face plus 1 cm), and
``collider_conveyor`` covers the conveyor's footprint (y <= -0.72), so a collision-free drive
never touches rock, arches or the conveyor.

Routes (driving lane y = 0.5 in the main roadway, the centre lines elsewhere; both start and
end at (5, 0.5); the robot starts 0.3 m along the first leg, at (5.3, 0.5) facing +x, so the
route controller cannot take the start for the end of the loop):

- ``network_loop``: east along the main roadway to x = 160, north through the far cross-cut,
  west along the whole airway, south through the x = 0 cross-cut and back to the start
  (369 m, both loops);
- ``small_loop``: the same through the middle cross-cut (x = 80) (209 m, the west loop).

Reflectivity: coal 0.08, floor 0.12, steel arches 0.4, duct (yellow fabric) 0.6, conveyor
frame 0.35, belt 0.05, cables 0.12, cabinets 0.35.
"""
from __future__ import annotations

import math

import mujoco
import numpy as np

from sim.physics.description import WorldDescription
from worlds._common import add_box, add_collider_box, add_mesh, cached_mesh, new_spec
from worlds._mine_parts import (
    LatticeNoise,
    boxes,
    complement_boxes,
    cylinders,
    merge,
    split_by_x,
    surface_nets,
    sweep_section,
    tube,
)

NAME = "mine_roadway"
VERSION = 2  # bump when the geometry code changes (part of every mesh cache key)

# ----------------------------------------------------------------------------- layout
GRADE_DEG = 3.0
TAN_GRADE = math.tan(math.radians(GRADE_DEG))
HS = 1.2  # springline above the local floor
MAIN_Y, MAIN_W = 0.0, 4.0
AIR_Y, AIR_W = 25.0, 3.6
XC_X, XC_W = (0.0, 80.0, 160.0), 3.4
X_LO, X_HI = XC_X[0] - XC_W / 2, XC_X[-1] + XC_W / 2  # roadway ends, flush with the end cross-cuts
NICHE_W, NICHE_D, NICHE_R = 2.0, 1.5, 1.0
NICHE_MAIN_X = (17.0, 53.0, 89.0, 125.0)  # nominal, +- NICHE_JITTER from the seed
NICHE_AIR_X = (35.0, 71.0, 107.0, 143.0)
NICHE_JITTER = 4.0

ROUGH = (0.05, 0.20)  # rock surface behind the nominal profile, m
ROUGH_SPACING = (0.9, 0.35)  # noise lattices (coarse, fine), m
ROUGH_WEIGHT = (0.75, 0.55)
VOXEL = 0.125
FLOOR_RES = 0.1
UNDULATION_STD, UNDULATION_SPACING = 0.02, 1.6
N_TILES = 8

ARCH_SPACING, ARCH_DEPTH, ARCH_WIDTH = 1.2, 0.12, 0.10
ARCH_FLANGE, ARCH_WEB = 0.014, 0.010
ARCH_FOOT = -0.10  # arch legs start this far below the floor
ARCH_MAIN_X0 = 2.0  # first arch station in both roadways
COLLIDER_INSET = ARCH_DEPTH + 0.01

DUCT_Y, DUCT_Z, DUCT_R = 0.95, 2.35, 0.30
DUCT_X = (3.0, 157.0)
DUCT_SECTION = 10.0

CONV_X = (3.0, 157.0)
CONV_Y = (MAIN_Y - MAIN_W / 2 + ARCH_DEPTH + 0.05, MAIN_Y - MAIN_W / 2 + ARCH_DEPTH + 0.05 + 1.10)  # -1.83, -0.73
CONV_STAND, CONV_IDLER = 3.0, 1.5
CABLE_Z = 1.64

LANE_Y = 0.5
# The robot starts 0.3 m along the first leg of the closed routes, so the controller's first
# projection cannot mistake the start for the end of the last leg (which ends at (5, 0.5)).
START = (5.3, LANE_Y, 0.0)

RGBA = {
    "rock": [0.13, 0.12, 0.11, 1.0], "floor": [0.22, 0.2, 0.18, 1.0], "arch": [0.45, 0.46, 0.5, 1.0],
    "duct": [0.95, 0.78, 0.1, 1.0], "frame": [0.25, 0.4, 0.3, 1.0], "belt": [0.05, 0.05, 0.05, 1.0],
    "cable": [0.12, 0.12, 0.12, 1.0], "cabinet": [0.15, 0.55, 0.3, 1.0],
}
REFLECTIVITY = {"rock": 0.08, "floor": 0.12, "arch": 0.4, "duct": 0.6, "frame": 0.35, "belt": 0.05,
                "cable": 0.12, "cabinet": 0.35}


# ----------------------------------------------------------------------------- plan
def _openings(niche_main, niche_air):
    """Nominal openings as (name, x0, x1, y0, y1); the profile radius is half the smaller side."""
    rects = [("main", X_LO, X_HI, MAIN_Y - MAIN_W / 2, MAIN_Y + MAIN_W / 2),
             ("airway", X_LO, X_HI, AIR_Y - AIR_W / 2, AIR_Y + AIR_W / 2)]
    for x in XC_X:
        rects.append((f"xc{int(x):03d}", x - XC_W / 2, x + XC_W / 2, MAIN_Y, AIR_Y))
    wall_main, wall_air = MAIN_Y + MAIN_W / 2, AIR_Y + AIR_W / 2
    for k, x in enumerate(niche_main):
        rects.append((f"niche_main_{k}", x - NICHE_W / 2, x + NICHE_W / 2, wall_main - NICHE_R, wall_main + NICHE_D))
    for k, x in enumerate(niche_air):
        rects.append((f"niche_air_{k}", x - NICHE_W / 2, x + NICHE_W / 2, wall_air - NICHE_R, wall_air + NICHE_D))
    return rects


def _grid_bounds():
    return (X_LO - 0.6, X_HI + 0.6, MAIN_Y - MAIN_W / 2 - 0.6, AIR_Y + AIR_W / 2 + NICHE_D + 0.6)


class _Floor:
    """z of the floor: the grade plus a seeded smooth undulation."""

    def __init__(self, rng):
        x0, x1, y0, y1 = _grid_bounds()
        self.noise = LatticeNoise(rng, (x0 - 3, y0 - 3), (x1 + 3, y1 + 3), UNDULATION_SPACING)

    def __call__(self, x, y):
        x = np.asarray(x, dtype=np.float64)
        return x * TAN_GRADE + UNDULATION_STD * self.noise(x, y).astype(np.float64)


def _to_world(V, floor):
    V = np.array(V, dtype=np.float64)
    V[:, 2] += floor(V[:, 0], V[:, 1])
    return V


def _tile_edges():
    x0, x1, _, _ = _grid_bounds()
    return np.linspace(x0, x1, N_TILES + 1)


# ----------------------------------------------------------------------------- rock
def _rock_field(rects, rough_noise):
    """Field F on the voxel grid (positive in free space) and the grid origin."""
    x0, x1, y0, y1 = _grid_bounds()
    z0, z1 = -0.35, HS + MAIN_W / 2 + ROUGH[1] + 0.25
    h = VOXEL
    n = [int(np.ceil((b - a) / h)) + 1 for a, b in ((x0, x1), (y0, y1), (z0, z1))]
    F = np.full(n, -1.0, dtype=np.float32)
    zs = (z0 + h * np.arange(n[2])).astype(np.float32)
    margin = 0.6
    for _, rx0, rx1, ry0, ry1 in rects:
        cx, cy, hx, hy = 0.5 * (rx0 + rx1), 0.5 * (ry0 + ry1), 0.5 * (rx1 - rx0), 0.5 * (ry1 - ry0)
        R = np.float32(min(hx, hy))
        i0, i1 = max(0, int((rx0 - margin - x0) / h)), min(n[0], int(np.ceil((rx1 + margin - x0) / h)) + 1)
        j0, j1 = max(0, int((ry0 - margin - y0) / h)), min(n[1], int(np.ceil((ry1 + margin - y0) / h)) + 1)
        X = (x0 + h * np.arange(i0, i1)).astype(np.float32)[:, None]
        Y = (y0 + h * np.arange(j0, j1)).astype(np.float32)[None, :]
        qx, qy = np.abs(X - cx) - hx, np.abs(Y - cy) - hy
        d = -(np.hypot(np.maximum(qx, 0), np.maximum(qy, 0)) + np.minimum(np.maximum(qx, qy), 0))
        d3 = d[:, :, None]
        dz = zs[None, None, :] - np.float32(HS)
        arch = R - np.sqrt((R - np.minimum(d3, R)) ** 2 + dz ** 2)
        f3 = np.where(dz > 0, arch, d3)
        blk = F[i0:i1, j0:j1]
        np.maximum(blk, f3, out=blk)
    # Roughness: the rock sits r in (ROUGH) behind the nominal profile; only near the surface matters.
    band = np.nonzero((F > -0.5) & (F < 0.3))
    px = x0 + h * band[0]
    py = y0 + h * band[1]
    pz = z0 + h * band[2]
    n_sum = sum(w * noise(px, py, pz) for w, noise in zip(ROUGH_WEIGHT, rough_noise))
    n_sum /= np.float32(np.hypot(*ROUGH_WEIGHT))
    mid, half = 0.5 * (ROUGH[0] + ROUGH[1]), 0.5 * (ROUGH[1] - ROUGH[0])
    F += np.float32(mid)
    F[band] += np.float32(half) * np.tanh(n_sum)
    return F, (x0, y0, z0)


def _build_rock(rects, rough_noise, floor):
    F, origin = _rock_field(rects, rough_noise)
    V, T = surface_nets(F, origin, VOXEL)
    del F
    V = _to_world(V, floor)
    return split_by_x(V, T, _tile_edges())


# ----------------------------------------------------------------------------- arches
def _arch_section():
    b, D, tf, tw = ARCH_WIDTH / 2, ARCH_DEPTH, ARCH_FLANGE, ARCH_WEB / 2
    return np.array([(-b, 0), (b, 0), (b, tf), (tw, tf), (tw, D - tf), (b, D - tf), (b, D), (-b, D),
                     (-b, D - tf), (-tw, D - tf), (-tw, tf), (-b, tf)])


def _arch_profile(R, n_arc=16):
    """(s, z) points and outward normals of the nominal profile: right leg, arch, left leg."""
    th = np.linspace(0.0, np.pi, n_arc + 1)
    s = np.concatenate([[R], R * np.cos(th), [-R]])
    z = np.concatenate([[ARCH_FOOT], HS + R * np.sin(th), [ARCH_FOOT]])
    ns = np.concatenate([[1.0], np.cos(th), [-1.0]])
    nz = np.concatenate([[0.0], np.sin(th), [0.0]])
    return s, z, ns, nz


def _arches(stations, axis, R, floor):
    """Merged arch mesh: one arch per station (K, 2) across a roadway running along ``axis`` (2,)."""
    stations = np.atleast_2d(np.asarray(stations, dtype=np.float64))
    if not len(stations):
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int32)
    t = np.array([axis[0], axis[1], 0.0])
    lat = np.array([-axis[1], axis[0], 0.0])
    s, z, ns, nz = _arch_profile(R)
    K = len(stations)
    base = np.column_stack([stations, np.zeros(K)])
    P = base[:, None, :] + s[None, :, None] * lat + z[None, :, None] * np.array([0, 0, 1.0])
    N = ns[None, :, None] * lat + nz[None, :, None] * np.array([0, 0, 1.0])
    N = np.broadcast_to(N, P.shape)
    V, F = sweep_section(P, N, np.broadcast_to(t, (K, 3)), _arch_section())
    return _to_world(V, floor), F


def _stations(lo, hi, skips):
    """Stations lo, lo + spacing, ... <= hi, except those within the (centre, half) skip zones."""
    x = lo + ARCH_SPACING * np.arange(int(np.floor((hi - lo) / ARCH_SPACING + 1e-9)) + 1)
    keep = np.ones(len(x), dtype=bool)
    for c, half in skips:
        keep &= np.abs(x - c) >= half
    return x[keep]


def _arch_layout(niche_main, niche_air):
    xc_skip = [(x, XC_W / 2 + 0.3) for x in XC_X]
    hi = X_HI - XC_W - 0.3 + 1e-6
    main = _stations(ARCH_MAIN_X0, hi, xc_skip + [(x, NICHE_W / 2 + 0.25) for x in niche_main])
    air = _stations(ARCH_MAIN_X0, hi, xc_skip + [(x, NICHE_W / 2 + 0.25) for x in niche_air])
    y_lo, y_hi = MAIN_Y + MAIN_W / 2 + 0.35, AIR_Y - AIR_W / 2 - 0.35  # centred between the two openings
    n = int(np.floor((y_hi - y_lo) / ARCH_SPACING)) + 1
    xc = 0.5 * (y_lo + y_hi) + ARCH_SPACING * (np.arange(n) - 0.5 * (n - 1))
    return main, air, xc


# ----------------------------------------------------------------------------- services
def _duct(arch_x, floor):
    parts = []
    joints = np.arange(DUCT_X[0], DUCT_X[1] + 1e-6, DUCT_SECTION)
    for a, b in zip(joints[:-1], joints[1:]):
        xs = np.linspace(a + 0.03, b - 0.03, int(round((b - a) / 1.0)) + 1)
        path = np.column_stack([xs, np.full_like(xs, DUCT_Y), np.full_like(xs, DUCT_Z)])
        parts.append(tube(path, DUCT_R, sides=20))
    parts.append(cylinders(np.column_stack([joints - 0.07, np.full_like(joints, DUCT_Y), np.full_like(joints, DUCT_Z)]),
                           np.column_stack([joints + 0.07, np.full_like(joints, DUCT_Y),
                                            np.full_like(joints, DUCT_Z)]), DUCT_R + 0.025, sides=20))
    hx = arch_x[(arch_x > DUCT_X[0] + 0.2) & (arch_x < DUCT_X[1] - 0.2)]
    top = HS + math.sqrt((MAIN_W / 2 - ARCH_DEPTH) ** 2 - (DUCT_Y - MAIN_Y) ** 2) + 0.005
    lo = np.column_stack([hx - 0.004, np.full_like(hx, DUCT_Y - 0.004), np.full_like(hx, DUCT_Z + DUCT_R - 0.01)])
    hi = np.column_stack([hx + 0.004, np.full_like(hx, DUCT_Y + 0.004), np.full_like(hx, top)])
    parts.append(boxes(lo, hi))
    V, F = merge(parts)
    return _to_world(V, floor), F


def _conveyor(floor):
    """(frame, belt, tail, head) meshes in world coordinates."""
    ya, yb = CONV_Y
    leg = 0.06
    x0, x1 = CONV_X[0] + 0.6, CONV_X[1] - 1.0  # frame between the tail and the drive head
    stands = np.arange(x0, x1 + 1e-6, CONV_STAND)
    ns = len(stands)
    frame = []
    # legs (two per stand) and two cross members
    for y in (ya, yb - leg):
        frame.append(boxes(np.column_stack([stands - leg / 2, np.full(ns, y), np.full(ns, -0.02)]),
                           np.column_stack([stands + leg / 2, np.full(ns, y + leg), np.full(ns, 0.92)])))
    for z in (0.15, 0.74):
        frame.append(boxes(np.column_stack([stands - 0.025, np.full(ns, ya), np.full(ns, z)]),
                           np.column_stack([stands + 0.025, np.full(ns, yb), np.full(ns, z + 0.05)])))
    # stringers, one box per span and side (straight between stands, following the floor there)
    sa, sb = stands[:-1], stands[1:]
    m = len(sa)
    for y in (ya, yb - leg):
        frame.append(boxes(np.column_stack([sa, np.full(m, y), np.full(m, 0.80)]),
                           np.column_stack([sb, np.full(m, y + leg), np.full(m, 0.92)])))
    # carrying idlers: centre roll and two wing rolls inclined 30 deg, every CONV_IDLER
    ix = np.arange(x0 + CONV_IDLER / 2, x1, CONV_IDLER)
    ni = len(ix)
    yc0, yc1, zr, r = -1.47, -1.09, 0.98, 0.055
    wing = 0.33
    dy, dz = wing * math.cos(math.radians(30)), wing * math.sin(math.radians(30))
    for (ya_, za_), (yb_, zb_) in (((yc0, zr), (yc1, zr)), ((yc0 - 0.02 - dy, zr + dz), (yc0 - 0.02, zr)),
                                   ((yc1 + 0.02, zr), (yc1 + 0.02 + dy, zr + dz))):
        frame.append(cylinders(np.column_stack([ix, np.full(ni, ya_), np.full(ni, za_)]),
                               np.column_stack([ix, np.full(ni, yb_), np.full(ni, zb_)]), r, sides=8))
    # idler brackets: a bar under each set resting on the stringers
    frame.append(boxes(np.column_stack([ix - 0.03, np.full(ni, ya), np.full(ni, 0.92)]),
                       np.column_stack([ix + 0.03, np.full(ni, yb), np.full(ni, 0.94)])))
    # return rollers under the frame, every stand
    frame.append(cylinders(np.column_stack([stands + 1.5, np.full(ns, ya + 0.02), np.full(ns, 0.25)])[:-1],
                           np.column_stack([stands + 1.5, np.full(ns, yb - 0.02), np.full(ns, 0.25)])[:-1],
                           0.05, sides=8))
    # belt: troughed carrying strand and the flat return strand, one closed prism per span
    top = np.array([(yc0 - 0.02 - dy - 0.02, zr + dz + r), (yc0, zr + r), (yc1, zr + r),
                    (yc1 + 0.02 + dy + 0.02, zr + dz + r)])
    thick = 0.015
    bx = np.arange(x0, x1 + 1e-6, CONV_IDLER)
    belt = [_prism_x(bx[:-1], bx[1:], np.array([top[k], top[k + 1], top[k + 1] + [0, thick], top[k] + [0, thick]]))
            for k in range(len(top) - 1)]  # three flat panels: two wings and the centre
    belt.append(boxes(np.column_stack([bx[:-1], np.full(len(bx) - 1, ya + 0.05), np.full(len(bx) - 1, 0.30)]),
                      np.column_stack([bx[1:], np.full(len(bx) - 1, yb - 0.05), np.full(len(bx) - 1, 0.312)])))
    # tail end (return station) and drive head
    tail = merge([boxes([[CONV_X[0], ya, -0.02]], [[x0, yb, 0.85]]),
                  cylinders([[CONV_X[0] + 0.3, ya + 0.03, 1.0]], [[CONV_X[0] + 0.3, yb - 0.03, 1.0]], 0.22, sides=16)])
    head = merge([boxes([[x1, ya, -0.02]], [[CONV_X[1], yb, 1.0]]),
                  cylinders([[x1 + 0.5, ya + 0.03, 1.15]], [[x1 + 0.5, yb - 0.03, 1.15]], 0.3, sides=16),
                  cylinders([[x1 + 0.2, ya + 0.1, 1.55]], [[CONV_X[1] - 0.1, ya + 0.1, 1.55]], 0.12, sides=12)])
    out = []
    for V, F in (merge(frame), merge(belt), tail, head):
        out.append((_to_world(V, floor), F))
    return out


def _prism_x(xa, xb, section):
    """Closed prisms of a convex 2-D (y, z) ``section`` between xa[i] and xb[i]."""
    n, p = len(xa), len(section)
    sec = np.asarray(section, dtype=np.float64)
    area = 0.5 * np.sum(sec[:, 0] * np.roll(sec[:, 1], -1) - np.roll(sec[:, 0], -1) * sec[:, 1])
    if area < 0:
        sec = sec[::-1]
    ring0 = np.concatenate([np.broadcast_to(xa[:, None, None], (n, p, 1)), np.broadcast_to(sec, (n, p, 2))], axis=2)
    ring1 = ring0.copy()
    ring1[:, :, 0] = xb[:, None]
    V = np.concatenate([ring0, ring1], axis=1)  # (n, 2p, 3)
    j = np.arange(p)
    j1 = (j + 1) % p
    # section CCW in (y, z) seen from +x: the side faces (a_j, b_j, b_j1) point outward
    side = np.concatenate([np.stack([j, p + j1, p + j], 1), np.stack([j, j1, p + j1], 1)])
    fan = np.arange(1, p - 1)
    caps = np.concatenate([np.stack([np.zeros(p - 2, int), fan + 1, fan], 1),
                           np.stack([np.full(p - 2, p), p + fan, p + fan + 1], 1)])
    f = np.concatenate([side, caps])
    F = f[None] + 2 * p * np.arange(n)[:, None, None]
    return V.reshape(-1, 3), F.reshape(-1, 3).astype(np.int32)


def _cables(arch_x, floor):
    wall = MAIN_Y - MAIN_W / 2 + ARCH_DEPTH  # inner face of the south arch legs
    bx = arch_x[::2]
    n = len(bx)
    parts = [boxes(np.column_stack([bx - 0.02, np.full(n, wall - 0.005), np.full(n, CABLE_Z - 0.02)]),
                   np.column_stack([bx + 0.02, np.full(n, wall + 0.26), np.full(n, CABLE_Z)])),
             boxes(np.column_stack([bx - 0.02, np.full(n, wall + 0.24), np.full(n, CABLE_Z)]),
                   np.column_stack([bx + 0.02, np.full(n, wall + 0.26), np.full(n, CABLE_Z + 0.07)]))]
    # cables resting on the brackets, sagging in between (parabola, sag ~ span^2)
    u = np.linspace(0.0, 1.0, 7)[:-1]
    span = np.diff(bx)
    xs = np.concatenate([bx[:-1, None] + span[:, None] * u[None, :], bx[-1:, None]], axis=None)
    sag_k = np.concatenate([4 * u * (1 - u) * (0.05 * (s / 2.4) ** 2) for s in span] + [np.zeros(1)])
    for y, r in ((wall + 0.07, 0.03), (wall + 0.14, 0.022), (wall + 0.2, 0.018)):
        path = np.column_stack([xs, np.full_like(xs, y), CABLE_Z + r - sag_k])
        parts.append(tube(path, r, sides=6))
    V, F = merge(parts)
    return _to_world(V, floor), F


# ----------------------------------------------------------------------------- floor
def _add_floor(spec, name, x0, x1, y0, y1, floor):
    """A height field named ``name`` on the global FLOOR_RES lattice covering [x0, x1] x [y0, y1]."""
    i0, i1 = int(np.floor(x0 / FLOOR_RES)), int(np.ceil(x1 / FLOOR_RES))
    j0, j1 = int(np.floor(y0 / FLOOR_RES)), int(np.ceil(y1 / FLOOR_RES))
    xs = FLOOR_RES * np.arange(i0, i1 + 1)
    ys = FLOOR_RES * np.arange(j0, j1 + 1)
    X, Y = np.meshgrid(xs, ys)  # rows = y
    Z = floor(X, Y)
    zmin, zmax = float(Z.min()), float(Z.max())
    data = (Z - zmin) / (zmax - zmin)
    rx, ry = 0.5 * (xs[-1] - xs[0]), 0.5 * (ys[-1] - ys[0])
    spec.add_hfield(name=f"{name}_hfield", size=[rx, ry, zmax - zmin, 0.5], nrow=len(ys), ncol=len(xs),
                    userdata=data.ravel().tolist())
    body = spec.worldbody.add_body(name=name, pos=[0.5 * (xs[0] + xs[-1]), 0.5 * (ys[0] + ys[-1]), zmin])
    body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname=f"{name}_hfield", rgba=RGBA["floor"])
    return [float(xs[0]), float(xs[-1]), float(ys[0]), float(ys[-1])]


# ----------------------------------------------------------------------------- build
def build(seed: int = 0) -> WorldDescription:
    rng = np.random.default_rng(seed)
    niche_main = tuple(float(x) for x in np.round(np.array(NICHE_MAIN_X) + rng.uniform(-1, 1, 4) * NICHE_JITTER, 2))
    niche_air = tuple(float(x) for x in np.round(np.array(NICHE_AIR_X) + rng.uniform(-1, 1, 4) * NICHE_JITTER, 2))
    floor = _Floor(rng)
    x0, x1, y0, y1 = _grid_bounds()
    rough_noise = [LatticeNoise(rng, (x0, y0, -1.0), (x1, y1, 4.0), s) for s in ROUGH_SPACING]
    rects = _openings(niche_main, niche_air)
    base = {"version": VERSION, "rects": [list(r[1:]) for r in rects], "grade": GRADE_DEG, "hs": HS,
            "und": [UNDULATION_STD, UNDULATION_SPACING]}

    spec = new_spec(NAME)
    spec.stat.extent = 60.0  # viewer scale only
    classes, refl = {}, {}

    def mesh(name, kind, V, F):
        if len(F):
            add_mesh(spec, name, V, F, RGBA[kind])
            refl[name] = REFLECTIVITY[kind]

    def tiled(part, params, builder, count):
        memo = {}

        def get(k):
            def b():
                if "all" not in memo:
                    memo["all"] = builder()
                return memo["all"][k]
            return cached_mesh(NAME, f"{part}_{k:02d}", seed, params, b)
        return [get(k) for k in range(count)]

    # Rock
    rock_params = {**base, "voxel": VOXEL, "rough": list(ROUGH), "rough_spacing": list(ROUGH_SPACING),
                   "rough_weight": list(ROUGH_WEIGHT), "tiles": N_TILES}
    for k, (V, F) in enumerate(tiled("rock", rock_params, lambda: _build_rock(rects, rough_noise, floor), N_TILES)):
        mesh(f"rock_t{k:02d}", "rock", V, F)

    # Floors (height fields on one lattice; they overlap where openings meet)
    m = 0.4
    floors = {
        "floor_main": (X_LO - m, X_HI + m, MAIN_Y - MAIN_W / 2 - m, MAIN_Y + MAIN_W / 2 + NICHE_D + m),
        "floor_airway": (X_LO - m, X_HI + m, AIR_Y - AIR_W / 2 - m, AIR_Y + AIR_W / 2 + NICHE_D + m),
    }
    for x in XC_X:
        floors[f"floor_xc{int(x):03d}"] = (x - XC_W / 2 - m, x + XC_W / 2 + m, MAIN_Y + MAIN_W / 2 + NICHE_D,
                                          AIR_Y - AIR_W / 2)
    floor_extent = {}
    for name, (a, b, c, d) in floors.items():
        floor_extent[name] = _add_floor(spec, name, a, b, c, d, floor)
        classes[name] = "ground"
        refl[name] = REFLECTIVITY["floor"]

    # Arches
    main_x, air_x, xc_y = _arch_layout(niche_main, niche_air)
    edges = _tile_edges()
    arch_params = {**base, "spacing": ARCH_SPACING, "section": _arch_section().tolist(), "foot": ARCH_FOOT}

    def arch_tiles(xs, yc, R):
        def builder():
            out = []
            for k in range(N_TILES):
                sel = xs[(xs >= edges[k]) & (xs < edges[k + 1])]
                out.append(_arches(np.column_stack([sel, np.full(len(sel), yc)]), (1.0, 0.0), R, floor))
            return out
        return builder
    for road, xs, yc, W in (("main", main_x, MAIN_Y, MAIN_W), ("air", air_x, AIR_Y, AIR_W)):
        for k, (V, F) in enumerate(tiled(f"arch_{road}", arch_params, arch_tiles(xs, yc, W / 2), N_TILES)):
            mesh(f"arch_{road}_{k:02d}", "arch", V, F)
    for x in XC_X:
        part = f"arch_xc{int(x):03d}"
        V, F = cached_mesh(NAME, part, seed, arch_params,
                           lambda x=x: _arches(np.column_stack([np.full(len(xc_y), x), xc_y]), (0.0, 1.0),
                                               XC_W / 2, floor))
        mesh(part, "arch", V, F)

    # Services in the main roadway
    svc_params = {**base, "arch_x": main_x.tolist()}

    def by_tile(builder):
        return lambda: split_by_x(*builder(), edges)
    for k, (V, F) in enumerate(tiled("duct", svc_params, by_tile(lambda: _duct(main_x, floor)), N_TILES)):
        mesh(f"duct_{k:02d}", "duct", V, F)
    for k, (V, F) in enumerate(tiled("cable", svc_params, by_tile(lambda: _cables(main_x, floor)), N_TILES)):
        mesh(f"cable_{k:02d}", "cable", V, F)
    conv = {}

    def conveyor_all():
        if not conv:
            conv["parts"] = _conveyor(floor)
        return conv["parts"]
    for part, kind in (("conveyor_frame", "frame"), ("conveyor_belt", "belt")):
        idx = 0 if kind == "frame" else 1
        tiles = tiled(part, svc_params, lambda idx=idx: split_by_x(*conveyor_all()[idx], edges), N_TILES)
        for k, (V, F) in enumerate(tiles):
            mesh(f"{part}_{k:02d}", kind, V, F)
    for part, idx in (("conveyor_tail", 2), ("conveyor_head", 3)):
        V, F = cached_mesh(NAME, part, seed, svc_params, lambda idx=idx: conveyor_all()[idx])
        mesh(part, "frame", V, F)

    # Self-rescuer cabinets at the back of the niches (primitives: they collide)
    pitch = -math.radians(GRADE_DEG)
    quat = [math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0]
    niches = []
    for road, xs, wall in (("main", niche_main, MAIN_Y + MAIN_W / 2), ("air", niche_air, AIR_Y + AIR_W / 2)):
        for k, x in enumerate(xs):
            yc = wall + NICHE_D - 0.05 - 0.175
            z = float(floor(np.array([x]), np.array([yc]))[0])
            name = f"niche_{road}_{k}"
            add_box(spec, name, (x, yc, z + 0.55 - 0.03), (0.3, 0.175, 0.55), RGBA["cabinet"], quat=quat)
            refl[name] = REFLECTIVITY["cabinet"]
            niches.append({"name": name, "roadway": "main" if road == "main" else "airway", "x_m": x, "side": "north",
                           "width_m": NICHE_W, "depth_m": NICHE_D, "height_m": HS + NICHE_R,
                           "y_range_m": [wall, wall + NICHE_D]})

    # Invisible wall colliders: the complement of the openings shrunk to the arch legs' inner face
    c = COLLIDER_INSET
    shrunk = []
    for _, a, b, lo, hi in rects:
        shrunk.append((a + c, b - c, lo + c, hi - c))
    bbox = (X_LO - 2.0, X_HI + 2.0, MAIN_Y - MAIN_W / 2 - 2.0, AIR_Y + AIR_W / 2 + NICHE_D + 2.0)
    zlo, zhi = X_LO * TAN_GRADE - 3.0, X_HI * TAN_GRADE + 8.0
    walls = complement_boxes(shrunk, bbox)
    for k, (a, b, lo, hi) in enumerate(walls):
        add_collider_box(spec, f"collider_wall_{k:02d}", (0.5 * (a + b), 0.5 * (lo + hi), 0.5 * (zlo + zhi)),
                         (0.5 * (b - a), 0.5 * (hi - lo), 0.5 * (zhi - zlo)))
    cy0, cy1 = MAIN_Y - MAIN_W / 2 + 0.05, CONV_Y[1] + 0.01
    add_collider_box(spec, "collider_conveyor", (0.5 * sum(CONV_X), 0.5 * (cy0 + cy1), 0.5 * (zlo + zhi)),
                     (0.5 * (CONV_X[1] - CONV_X[0]) + 0.05, 0.5 * (cy1 - cy0), 0.5 * (zhi - zlo)))

    routes = {
        "network_loop": [(5.0, LANE_Y), (XC_X[2], LANE_Y), (XC_X[2], AIR_Y), (XC_X[0], AIR_Y), (XC_X[0], LANE_Y),
                         (5.0, LANE_Y)],
        "small_loop": [(5.0, LANE_Y), (XC_X[1], LANE_Y), (XC_X[1], AIR_Y), (XC_X[0], AIR_Y), (XC_X[0], LANE_Y),
                       (5.0, LANE_Y)],
    }
    info = {
        "main_roadway": {"y_m": MAIN_Y, "x_range_m": [X_LO, X_HI], "length_m": round(X_HI - X_LO, 6),
                         "width_m": MAIN_W, "height_m": HS + MAIN_W / 2,
                         "springline_m": HS, "arch_radius_m": MAIN_W / 2},
        "return_airway": {"y_m": AIR_Y, "x_range_m": [X_LO, X_HI], "length_m": round(X_HI - X_LO, 6),
                          "width_m": AIR_W, "height_m": HS + AIR_W / 2, "springline_m": HS, "arch_radius_m": AIR_W / 2},
        "crosscuts": {"x_m": list(XC_X), "width_m": XC_W, "height_m": HS + XC_W / 2,
                      "y_range_m": [MAIN_Y + MAIN_W / 2, AIR_Y - AIR_W / 2]},
        "pillar_width_m": (AIR_Y - AIR_W / 2) - (MAIN_Y + MAIN_W / 2),
        "profile": "semicircular arch (radius = width / 2) on vertical legs; springline 1.2 m above the floor",
        "grade_deg": GRADE_DEG,
        "floor": {"z": "x * tan(grade) + undulation", "undulation_std_m": UNDULATION_STD,
                  "undulation_lattice_m": UNDULATION_SPACING, "hfield_resolution_m": FLOOR_RES,
                  "hfields": floor_extent},
        "roughness_m": list(ROUGH), "rock_voxel_m": VOXEL, "rock_tiles": N_TILES,
        "arch": {"spacing_m": ARCH_SPACING, "section_depth_m": ARCH_DEPTH, "section_width_m": ARCH_WIDTH,
                 "count_main": int(len(main_x)), "count_airway": int(len(air_x)),
                 "count_per_crosscut": int(len(xc_y)), "main_x_m": [float(v) for v in main_x],
                 "airway_x_m": [float(v) for v in air_x], "crosscut_y_m": [float(v) for v in xc_y]},
        "niches": niches,
        "niche_main_x_m": list(niche_main), "niche_airway_x_m": list(niche_air),
        "conveyor": {"roadway": "main", "side": "south", "x_range_m": list(CONV_X),
                     "y_range_m": [round(v, 6) for v in CONV_Y], "width_m": round(CONV_Y[1] - CONV_Y[0], 6),
                     "belt_height_m": [1.04, 1.2], "frame_height_m": [0.8, 0.92],
                     "stand_spacing_m": CONV_STAND, "idler_spacing_m": CONV_IDLER,
                     "drivable_width_m": round((MAIN_Y + MAIN_W / 2 - ARCH_DEPTH) - CONV_Y[1], 6)},
        "duct": {"roadway": "main", "side": "north", "diameter_m": 2 * DUCT_R, "axis_y_m": DUCT_Y,
                 "axis_height_m": DUCT_Z, "x_range_m": list(DUCT_X), "section_m": DUCT_SECTION},
        "cables": {"roadway": "main", "side": "south", "height_m": CABLE_Z, "bracket_spacing_m": 2 * ARCH_SPACING,
                   "count": 3},
        "wall_collider": {
            "description": "invisible boxes (group 5) filling the plan's complement once every opening is shrunk "
                           "by collider_inset_m (the arch legs' inner face + 1 cm); collider_conveyor covers the "
                           "conveyor's footprint",
            "wall_boxes": len(walls), "z_range_m": [zlo, zhi],
            "conveyor_box_xy_m": [round(v, 6) for v in (CONV_X[0] - 0.05, CONV_X[1] + 0.05, cy0, cy1)]},
        "collider_inset_m": COLLIDER_INSET,
        "lane_y_m": LANE_Y,
        "route_length_m": {k: float(np.sum(np.linalg.norm(np.diff(np.asarray(r), axis=0), axis=1)))
                           for k, r in routes.items()},
    }
    return WorldDescription(name=NAME, spec=spec, classes=classes, start=START, routes=routes, reflectivity=refl,
                            info=info)
