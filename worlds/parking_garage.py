"""Underground parking garage (paper Scene 1): columns, ceiling beams, parked cars, speed bumps, drains.

The paper: "The main structures of the parking lot are columns, beams, cars, etc. The site is
relatively empty, and there are bumpy roads such as speed bumps and sewers so as to test the
accuracy and robustness of the positioning and mapping algorithm." World frame (REP-103),
metres; the floor top is z = 0, the underside of the ceiling slab z = 3.2.

Layout (plan view, x east, y north)::

    y = 20  +--wall_n-------------------------------------------------------------+
            | walkway_n (kerb, 0.15 m)                             [room_pump]    |
            | row D  (bays y 13.0..18.5, nose north)                              |
    y 13.5  | o   o   o   o   o   o   o      <- column line r3                    |
  ramp ===  |  aisle N   (y 5.5..13.0, centre 9.25) ......... speed bumps, drain  |
  (west)    | o   o   o   o   o   o   o      <- column line r2 (y 4.5)            |
            | row C  (bays y 0.15..5.5, nose south) | passage x -8.1..0 (no cars) |
            | row B  (bays y -5.5..-0.15, nose north)                             |
            | o   o   o   o   o   o   o      <- column line r1 (y -4.5)           |
            |  aisle S   (y -13.0..-5.5, centre -9.25) ...... speed bumps, drain  |
    y -13.5 | o   o   o   o   o   o   o      <- column line r0                    |
            | row A  (bays y -18.5..-13.0, nose south)                            |
            | [room_stair]          walkway_s (kerb, 0.15 m)                      |
    y = -20 +--wall_s-------------------------------------------------------------+
          x = -30          cross aisles: x -30..-24.6 (west), 24.6..30 (east)     x = 30

* ``floor_NN`` (class ground): the floor slab (top z = 0, 0.2 m thick) split into tiles
  around the drain channels. ``ceiling``: slab, underside z = 3.2. ``wall_n/s/e``,
  ``wall_w_s``/``wall_w_n``: 0.2 m outer walls (the west wall has the ramp opening).
* ``column_r{i}_c{j}``: 0.6 x 0.6 m full-height free-standing columns on a regular grid,
  7 along x (spacing 8.1 m = 3 bays of 2.5 m + a column) by 4 along y (spacing 9.0 m),
  centre of column (i, j) = (-24.3 + 8.1 j, -13.5 + 9.0 i); ``info["columns"]``.
* ``beam_x_{i}`` (along x over column line i) and ``beam_y_{j}`` (along y over column line j):
  0.4 m wide, 0.55 m deep downstand beams, bottom at z = 2.65, wall to wall.
  ``duct_main`` (0.8 x 0.4 m ventilation duct along x at y = -2.0, z 2.2..2.6) and
  ``pipe_s``/``pipe_n`` (0.15 m pipes along x at y = -/+11.0, z = 2.5) hang under the slab.
* ``car_{k}``: one body per parked car (lower body box, cabin box, four wheel cylinders),
  length 4.2-4.9 m, width 1.72-1.88 m, height 1.40-1.75 m, parked nose-in in the 60 bays of
  rows A-D (2.5 m wide, 3 between adjacent columns; in each row one column interval is a
  service room or the passage instead), 34 of them occupied; which bays, the small offsets
  (+-0.12 m sideways, 0.25-0.6 m off the bay end), the yaw (+-2.5 deg), size and colour
  come from the seed. ``wheel_stop_{row}{n}``: 0.12 m
  concrete wheel stops in every bay (static, off the route).
* ``speed_bump_{k}`` (class ground): 0.08 m high, 0.45 m wide circular-segment bumps across
  the aisles (aisle S at x = -10 and 12, aisle N at x = 6 and -20).
* ``drain_{s,n,e}`` (class ground): 0.25 m wide, 0.08 m deep channels (a gap in the floor
  slab with a channel bottom and three longitudinal grate bars, tops 1 cm below the floor):
  across aisle S at x = 2.0, across aisle N at x = -14.0, across the east cross aisle at y = 1.0.
* ``ramp_*``: a ramp stub through the west wall at the end of aisle N down to level B2
  (y 6.25..12.25, x -42..-30.2, descending 8 deg to z = -1.66, flat ceiling at 3.2, closed by
  ``ramp_gate``); ``ramp_floor`` is class ground. ``room_stair`` (south-west, x -23.8..-16.7,
  y -20..-14) and ``room_pump`` (north-east, x 16.7..23.8, y 14..20): closed service rooms
  with a door; ``walkway_s``/``walkway_n``: 1.5 m wide, 0.15 m high raised walkways (kerbs,
  static) along the long walls, under the rooms; ``cabinet_{k}``: seeded wall-mounted boxes.
  Ramp, rooms and cabinets break the symmetry.

Routes (start (-20, -9.25) facing +x):

* ``perimeter_loop`` (146.2 m): counter-clockwise through aisle S, the east cross aisle
  (x = 27.3), aisle N and the west cross aisle (x = -27.3) back to the start; it crosses
  the four speed bumps and the three drains, >= 2.7 m from any column, car or wall.
* ``aisle_loop`` (83.5 m): aisle S east to the passage at x = -4.05, north through it to
  aisle N, west, south along the west cross aisle and back (bumps at x = -10 and -20,
  drain N).
"""
from __future__ import annotations

import mujoco
import numpy as np

from sim.physics.description import WorldDescription
from worlds._common import FLOOR, GREY, add_box, new_spec

NAME = "parking_garage"

# Enclosure (interior faces of the outer walls) and heights.
X_MIN, X_MAX, Y_MIN, Y_MAX = -30.0, 30.0, -20.0, 20.0
H = 3.2  # floor top to the underside of the ceiling slab
T = 0.1  # half thickness of walls and slabs

# Column grid.
COL_NX, COL_NY = 7, 4
COL_SX, COL_SY = 8.1, 9.0
COL_X0, COL_Y0 = -24.3, -13.5
COL_SIZE = 0.6

# Ceiling beams over the column lines.
BEAM_W, BEAM_D = 0.4, 0.55

# Aisles (route centre lines) and parking rows.
AISLE_W = 7.5
AISLE_S_Y, AISLE_N_Y = -9.25, 9.25
CROSS_W_X, CROSS_E_X = -27.3, 27.3
BAY_W = 2.5
WALKWAY_W, WALKWAY_H = 1.5, 0.15
# Rows: name, y of the nose end of the bays, nose direction (+1 = north), interval indices
# (between column j and j + 1) that hold no bays.
PASSAGE_INTERVAL = 2  # x -8.1 .. 0: the through passage of the double row B/C
ROWS = (
    ("a", Y_MIN + WALKWAY_W, -1, (0,)),  # wall row south; interval 0 is room_stair
    ("b", -0.15, +1, (PASSAGE_INTERVAL,)),
    ("c", 0.15, -1, (PASSAGE_INTERVAL,)),
    ("d", Y_MAX - WALKWAY_W, +1, (5,)),  # wall row north; interval 5 is room_pump
)
N_CARS = 34

# Speed bumps: circular segment (a cylinder mostly below the floor), across the aisles.
BUMP_H, BUMP_W = 0.08, 0.45
BUMP_R = ((BUMP_W / 2) ** 2 + BUMP_H ** 2) / (2 * BUMP_H)
BUMP_LEN = AISLE_W - 0.3
SPEED_BUMPS = (  # name, centre x, centre y, axis of the bump ("y" = across an x-aisle)
    ("speed_bump_0", -10.0, AISLE_S_Y, "y"),
    ("speed_bump_1", 12.0, AISLE_S_Y, "y"),
    ("speed_bump_2", 6.0, AISLE_N_Y, "y"),
    ("speed_bump_3", -20.0, AISLE_N_Y, "y"),
)

# Drain channels: gaps in the floor slab with a channel bottom and a grate.
DRAIN_W, DRAIN_DEPTH = 0.25, 0.08
GRATE_BAR_W, GRATE_BAR_H, GRATE_TOP = 0.025, 0.04, -0.01
DRAINS = (  # name, (x0, x1, y0, y1) of the channel
    ("drain_s", (2.0 - DRAIN_W / 2, 2.0 + DRAIN_W / 2, AISLE_S_Y - AISLE_W / 2, AISLE_S_Y + AISLE_W / 2)),
    ("drain_n", (-14.0 - DRAIN_W / 2, -14.0 + DRAIN_W / 2, AISLE_N_Y - AISLE_W / 2, AISLE_N_Y + AISLE_W / 2)),
    ("drain_e", (24.7, X_MAX, 1.0 - DRAIN_W / 2, 1.0 + DRAIN_W / 2)),
)

# Ramp stub through the west wall, down to the (absent) level B2. It descends rather than
# rises so that no ground surface is higher than the bumps: the truth grid's height band
# then stays below the beams, pipes and duct (see sim/truth/grid.py, _mark_surfaces).
RAMP_Y0, RAMP_Y1 = 6.25, 12.25
RAMP_X_END = -42.0
RAMP_PITCH = np.deg2rad(8.0)
RAMP_DROP = (X_MIN - 2 * T - RAMP_X_END) * np.tan(RAMP_PITCH)

# Service rooms (solid boxes, full height) in the corner bays.
ROOMS = (
    ("room_stair", (-23.8, -16.7, Y_MIN, -14.0), +1),  # door faces north
    ("room_pump", (16.7, 23.8, 14.0, Y_MAX), -1),  # door faces south
)

CONCRETE = [0.72, 0.72, 0.70, 1.0]
COLUMN_RGBA = [0.80, 0.80, 0.76, 1.0]
BEAM_RGBA = [0.68, 0.68, 0.66, 1.0]
CAR_COLOURS = np.array([[0.92, 0.92, 0.92], [0.08, 0.08, 0.09], [0.62, 0.63, 0.65], [0.35, 0.36, 0.38],
                        [0.65, 0.08, 0.07], [0.10, 0.20, 0.50], [0.12, 0.30, 0.18], [0.75, 0.70, 0.55]])

START = (-20.0, AISLE_S_Y, 0.0)
ROUTES = {
    "perimeter_loop": [(-20.0, AISLE_S_Y), (CROSS_E_X, AISLE_S_Y), (CROSS_E_X, AISLE_N_Y),
                       (CROSS_W_X, AISLE_N_Y), (CROSS_W_X, AISLE_S_Y), (-20.0, AISLE_S_Y)],
    "aisle_loop": [(-20.0, AISLE_S_Y), (-4.05, AISLE_S_Y), (-4.05, AISLE_N_Y),
                   (CROSS_W_X, AISLE_N_Y), (CROSS_W_X, AISLE_S_Y), (-20.0, AISLE_S_Y)],
}


def _quat_axis(axis: str):
    """Quaternion turning a cylinder's local z axis onto world ``axis`` ('x' or 'y')."""
    c = float(np.cos(np.pi / 4))
    return [c, 0.0, c, 0.0] if axis == "x" else [c, c, 0.0, 0.0]


def _floor_tiles(outer, holes):
    """Rectangles (x0, x1, y0, y1) covering ``outer`` minus the ``holes`` (few, axis-aligned)."""
    xs = sorted({outer[0], outer[1], *[h[0] for h in holes], *[h[1] for h in holes]})
    tiles, prev = [], None
    for xa, xb in zip(xs[:-1], xs[1:]):
        cut = sorted((h[2], h[3]) for h in holes if h[0] <= xa and h[1] >= xb)
        spans, y = [], outer[2]
        for y0, y1 in cut:
            if y0 > y:
                spans.append((y, y0))
            y = max(y, y1)
        if y < outer[3]:
            spans.append((y, outer[3]))
        if prev is not None and prev[1] == spans:  # same y spans as the previous column: widen it
            prev[0][1] = xb
            continue
        prev = ([xa, xb], spans)
        tiles.append(prev)
    return [(xr[0], xr[1], y0, y1) for xr, spans in tiles for (y0, y1) in spans]


def _box(spec, name, x0, x1, y0, y1, z0, z1, rgba=GREY):
    return add_box(spec, name, ((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2),
                   ((x1 - x0) / 2, (y1 - y0) / 2, (z1 - z0) / 2), rgba)


def _add_car(spec, name, x, y, yaw, length, width, height, rgba):
    """One parked car: a body at (x, y, 0) heading ``yaw`` with body, cabin and four wheels."""
    body = spec.worldbody.add_body(name=name, pos=[x, y, 0.0],
                                   quat=[float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))])
    box, cyl = mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CYLINDER
    z0, z1 = 0.25, 0.95  # lower body: 0.25 m ground clearance
    body.add_geom(name=f"{name}_body", type=box, size=[length / 2, width / 2, (z1 - z0) / 2],
                  pos=[0.0, 0.0, (z0 + z1) / 2], rgba=rgba)
    cab_l = 0.55 * length
    body.add_geom(name=f"{name}_cabin", type=box, size=[cab_l / 2, width / 2 - 0.07, (height - z1) / 2],
                  pos=[-0.05 * length, 0.0, (z1 + height) / 2], rgba=[0.15, 0.17, 0.2, 1.0])
    r, hw = 0.32, 0.11
    for tag, sx, sy in (("fl", 1, 1), ("fr", 1, -1), ("rl", -1, 1), ("rr", -1, -1)):
        body.add_geom(name=f"{name}_wheel_{tag}", type=cyl, size=[r, hw, 0.0],
                      pos=[sx * (length / 2 - 0.85), sy * (width / 2 - 0.13), r],
                      quat=_quat_axis("y"), rgba=[0.06, 0.06, 0.06, 1.0])


def build(seed: int = 0) -> WorldDescription:
    rng = np.random.default_rng(seed)
    spec = new_spec(NAME)
    classes: dict[str, str] = {}

    # ------------------------------------------------------------------ slabs and walls
    holes = [d[1] for d in DRAINS]
    outer = (X_MIN - 2 * T, X_MAX + 2 * T, Y_MIN - 2 * T, Y_MAX + 2 * T)
    tiles = _floor_tiles(outer, holes)
    for k, (x0, x1, y0, y1) in enumerate(tiles):
        _box(spec, f"floor_{k:02d}", x0, x1, y0, y1, -2 * T, 0.0, FLOOR)
        classes[f"floor_{k:02d}"] = "ground"
    _box(spec, "ceiling", *outer, H, H + 2 * T, CONCRETE)
    _box(spec, "wall_s", X_MIN - 2 * T, X_MAX + 2 * T, Y_MIN - 2 * T, Y_MIN, 0.0, H, CONCRETE)
    _box(spec, "wall_n", X_MIN - 2 * T, X_MAX + 2 * T, Y_MAX, Y_MAX + 2 * T, 0.0, H, CONCRETE)
    _box(spec, "wall_e", X_MAX, X_MAX + 2 * T, Y_MIN, Y_MAX, 0.0, H, CONCRETE)
    _box(spec, "wall_w_s", X_MIN - 2 * T, X_MIN, Y_MIN, RAMP_Y0, 0.0, H, CONCRETE)
    _box(spec, "wall_w_n", X_MIN - 2 * T, X_MIN, RAMP_Y1, Y_MAX, 0.0, H, CONCRETE)

    # ------------------------------------------------------------------ ramp stub down to level B2
    # The ramp floor descends west from the edge of the floor slab (x = -30.2, z = 0); the
    # ramp keeps the park's flat ceiling, so its headroom grows towards the closed gate.
    th = float(RAMP_PITCH)
    x_top = X_MIN - 2 * T  # where the ramp floor leaves the slab
    xa, xb = RAMP_X_END, x_top
    xm = (xa + xb) / 2
    n = np.array([-np.sin(th), 0.0, np.cos(th)])  # the ramp floor's up normal
    half_t = 0.15
    centre = np.array([xm, (RAMP_Y0 + RAMP_Y1) / 2, -(x_top - xm) * np.tan(th)]) - half_t * n
    add_box(spec, "ramp_floor", centre, ((xb - xa) / 2 / np.cos(th), (RAMP_Y1 - RAMP_Y0) / 2 + 2 * T, half_t),
            FLOOR, quat=[float(np.cos(th / 2)), 0.0, float(-np.sin(th / 2)), 0.0])
    classes["ramp_floor"] = "ground"
    z_lo = -RAMP_DROP - 0.6
    _box(spec, "ramp_ceiling", RAMP_X_END - 2 * T, x_top, RAMP_Y0 - 2 * T, RAMP_Y1 + 2 * T, H, H + 2 * T, CONCRETE)
    _box(spec, "ramp_wall_s", RAMP_X_END - 2 * T, x_top, RAMP_Y0 - 2 * T, RAMP_Y0, z_lo, H, CONCRETE)
    _box(spec, "ramp_wall_n", RAMP_X_END - 2 * T, x_top, RAMP_Y1, RAMP_Y1 + 2 * T, z_lo, H, CONCRETE)
    _box(spec, "ramp_gate", RAMP_X_END - 2 * T, RAMP_X_END, RAMP_Y0, RAMP_Y1, z_lo, H, [0.55, 0.5, 0.3, 1.0])

    # ------------------------------------------------------------------ columns and beams
    col_x = np.round(COL_X0 + COL_SX * np.arange(COL_NX), 9)
    col_y = np.round(COL_Y0 + COL_SY * np.arange(COL_NY), 9)
    column_names = []
    for i, cy in enumerate(col_y):
        for j, cx in enumerate(col_x):
            nm = f"column_r{i}_c{j}"
            add_box(spec, nm, (cx, cy, H / 2), (COL_SIZE / 2, COL_SIZE / 2, H / 2), COLUMN_RGBA)
            column_names.append(nm)
    beams = []
    zb = H - BEAM_D
    for i, cy in enumerate(col_y):
        _box(spec, f"beam_x_{i}", X_MIN, X_MAX, cy - BEAM_W / 2, cy + BEAM_W / 2, zb, H, BEAM_RGBA)
        beams.append({"name": f"beam_x_{i}", "axis": "x", "y": float(cy), "z_bottom_m": zb,
                      "width_m": BEAM_W, "depth_m": BEAM_D})
    for j, cx in enumerate(col_x):
        _box(spec, f"beam_y_{j}", cx - BEAM_W / 2, cx + BEAM_W / 2, Y_MIN, Y_MAX, zb, H, BEAM_RGBA)
        beams.append({"name": f"beam_y_{j}", "axis": "y", "x": float(cx), "z_bottom_m": zb,
                      "width_m": BEAM_W, "depth_m": BEAM_D})
    _box(spec, "duct_main", X_MIN, X_MAX, -2.4, -1.6, 2.2, 2.6, [0.78, 0.78, 0.8, 1.0])
    for nm, py in (("pipe_s", -11.0), ("pipe_n", 11.0)):
        body = spec.worldbody.add_body(name=nm, pos=[0.0, py, 2.5], quat=_quat_axis("x"))
        body.add_geom(name=nm, type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.075, (X_MAX - X_MIN) / 2, 0.0],
                      rgba=[0.7, 0.15, 0.1, 1.0])

    # ------------------------------------------------------------------ rooms, walkways, fixtures
    rooms = []
    for nm, (x0, x1, y0, y1), door in ROOMS:
        _box(spec, nm, x0, x1, y0, y1, 0.0, H, [0.75, 0.74, 0.68, 1.0])
        face = y1 if door > 0 else y0
        dx = (x0 + x1) / 2 + (1.5 if door > 0 else -1.5)
        _box(spec, f"{nm}_door", dx - 0.5, dx + 0.5, min(face, face + door * 0.06), max(face, face + door * 0.06),
             0.0, 2.1, [0.3, 0.35, 0.45, 1.0])
        rooms.append({"name": nm, "xy_range": [x0, x1, y0, y1]})
    stair, pump = ROOMS[0][1], ROOMS[1][1]
    # Raised walkways along the long walls, wall to wall; the rooms stand over them (overlapping
    # solids, no coincident faces for the truth grid's inside test).
    _box(spec, "walkway_s", X_MIN, X_MAX, Y_MIN, Y_MIN + WALKWAY_W, 0.0, WALKWAY_H, CONCRETE)
    _box(spec, "walkway_n", X_MIN, X_MAX, Y_MAX - WALKWAY_W, Y_MAX, 0.0, WALKWAY_H, CONCRETE)
    # Wall cabinets (fire hose, electrics) at seeded positions along the long walls.
    cab_x = np.concatenate([rng.uniform(stair[1] + 1.0, X_MAX - 1.0, 3), rng.uniform(X_MIN + 1.0, pump[0] - 1.0, 3)])
    for k, cx in enumerate(cab_x):
        w = rng.uniform(0.6, 1.0)
        z0 = WALKWAY_H + rng.uniform(0.6, 1.0)
        if k < 3:
            _box(spec, f"cabinet_{k}", cx - w / 2, cx + w / 2, Y_MIN, Y_MIN + 0.25, z0, z0 + 0.9, [0.7, 0.1, 0.1, 1])
        else:
            _box(spec, f"cabinet_{k}", cx - w / 2, cx + w / 2, Y_MAX - 0.25, Y_MAX, z0, z0 + 0.9, [0.7, 0.1, 0.1, 1])

    # ------------------------------------------------------------------ bays, wheel stops, cars
    bays = []  # (row, x centre, nose-end y, nose direction)
    for row, y_nose, sgn, skip in ROWS:
        for j in range(COL_NX - 1):
            if j in skip:
                continue
            for b in range(3):
                bx = col_x[j] + COL_SIZE / 2 + BAY_W * (b + 0.5)
                ys = y_nose - sgn * 0.55
                nm = f"wheel_stop_{row}{sum(1 for q_ in bays if q_[0] == row):02d}"
                bays.append((row, float(bx), y_nose, sgn))
                _box(spec, nm, bx - 0.8, bx + 0.8, ys - 0.075, ys + 0.075, 0.0, 0.12, [0.6, 0.6, 0.55, 1.0])
    occupied = np.sort(rng.choice(len(bays), size=N_CARS, replace=False))
    cars = []
    for k, b in enumerate(occupied):
        row, bx, y_nose, sgn = bays[int(b)]
        length = rng.uniform(4.2, 4.9)
        width = rng.uniform(1.72, 1.88)
        height = rng.uniform(1.40, 1.75)
        gap = rng.uniform(0.25, 0.6)
        x = bx + rng.uniform(-0.12, 0.12)
        y = y_nose - sgn * (gap + length / 2)
        yaw = sgn * np.pi / 2 + np.deg2rad(rng.uniform(-2.5, 2.5))
        colour = CAR_COLOURS[rng.integers(len(CAR_COLOURS))] * rng.uniform(0.9, 1.05)
        nm = f"car_{k:02d}"
        _add_car(spec, nm, x, y, yaw, length, width, height, [*np.clip(colour, 0, 1).tolist(), 1.0])
        cars.append({"name": nm, "row": row, "xy": [float(x), float(y)], "yaw": float(yaw),
                     "size_m": [float(length), float(width), float(height)]})

    # ------------------------------------------------------------------ speed bumps and drains
    bumps = []
    for nm, bx, by, axis in SPEED_BUMPS:
        body = spec.worldbody.add_body(name=nm, pos=[bx, by, BUMP_H - BUMP_R], quat=_quat_axis(axis))
        body.add_geom(name=nm, type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[BUMP_R, BUMP_LEN / 2, 0.0],
                      rgba=[0.85, 0.75, 0.1, 1.0])
        classes[nm] = "ground"
        bumps.append({"name": nm, "xy": [bx, by], "axis": axis, "height_m": BUMP_H, "width_m": BUMP_W,
                      "length_m": BUMP_LEN})
    drains = []
    for nm, (x0, x1, y0, y1) in DRAINS:
        along_x = (x1 - x0) > (y1 - y0)
        body = spec.worldbody.add_body(name=nm)
        box = mujoco.mjtGeom.mjGEOM_BOX
        body.add_geom(name=f"{nm}_bottom", type=box, pos=[(x0 + x1) / 2, (y0 + y1) / 2, (-2 * T - DRAIN_DEPTH) / 2],
                      size=[(x1 - x0) / 2, (y1 - y0) / 2, (2 * T - DRAIN_DEPTH) / 2], rgba=[0.3, 0.3, 0.3, 1.0])
        for b, off in enumerate((-0.075, 0.0, 0.075)):
            cx = (x0 + x1) / 2 + (0.0 if along_x else off)
            cy = (y0 + y1) / 2 + (off if along_x else 0.0)
            sx = (x1 - x0) / 2 if along_x else GRATE_BAR_W / 2
            sy = GRATE_BAR_W / 2 if along_x else (y1 - y0) / 2
            body.add_geom(name=f"{nm}_bar_{b}", type=box, pos=[cx, cy, GRATE_TOP - GRATE_BAR_H / 2],
                          size=[sx, sy, GRATE_BAR_H / 2], rgba=[0.25, 0.25, 0.28, 1.0])
        classes[nm] = "ground"
        drains.append({"name": nm, "xy_range": [x0, x1, y0, y1], "axis": "x" if along_x else "y",
                       "width_m": DRAIN_W, "depth_m": DRAIN_DEPTH, "grate_top_z_m": GRATE_TOP,
                       "center_xy": [(x0 + x1) / 2, (y0 + y1) / 2]})

    route_len = {k: float(np.sum(np.linalg.norm(np.diff(np.asarray(r), axis=0), axis=1))) for k, r in ROUTES.items()}
    info = {
        "interior_xy": [X_MIN, X_MAX, Y_MIN, Y_MAX],
        "size_m": [X_MAX - X_MIN, Y_MAX - Y_MIN],
        "ceiling_height_m": H,
        "slab_thickness_m": 2 * T,
        "columns": {"nx": COL_NX, "ny": COL_NY, "spacing_x_m": COL_SX, "spacing_y_m": COL_SY,
                    "size_m": COL_SIZE, "origin_xy": [COL_X0, COL_Y0], "height_m": H},
        "column_names": column_names,
        "beams": beams,
        "aisles": {"width_m": AISLE_W, "south_y": AISLE_S_Y, "north_y": AISLE_N_Y,
                   "cross_west_x": CROSS_W_X, "cross_east_x": CROSS_E_X,
                   "passage_x": [float(col_x[PASSAGE_INTERVAL]) + 0.0, float(col_x[PASSAGE_INTERVAL + 1]) + 0.0]},
        "n_bays": len(bays),
        "n_cars": N_CARS,
        "cars": cars,
        "speed_bumps": bumps,
        "drains": drains,
        "ramp": {"xy_range": [RAMP_X_END, X_MIN - 2 * T, RAMP_Y0, RAMP_Y1],
                 "pitch_deg": float(np.rad2deg(RAMP_PITCH)), "drop_m": float(RAMP_DROP)},
        "rooms": rooms,
        "floor_tiles": len(tiles),
        "route_lengths_m": route_len,
    }
    return WorldDescription(name=NAME, spec=spec, classes=classes, start=START,
                            routes={k: list(v) for k, v in ROUTES.items()}, info=info)
