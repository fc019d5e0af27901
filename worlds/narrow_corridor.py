"""Narrow corridor with static obstacles (paper Scene 3, Table 4): a stand-in for a coal-mine roadway.

The free space is exactly 46.803 m long (x in [0, 46.803]) and 1.822 m wide
(y in [-0.911, 0.911]), 2.8 m high, with 0.2 m thick concrete walls, floor slab (class
``ground``) and ceiling slab. Few features, as in the paper: a door (its frame 3 cm proud of
the wall) near each end and five small wall-mounted boxes at 1.4-1.9 m, nothing else.

Static obstacles (footprints from Table 4, length along x by width along y; heights are ours,
the paper gives none), each standing on the floor 0.15 m off a wall so its footprint stays
separable from the wall in a 0.05 m grid, long side along the corridor:

======  =================  ========  =======================  ====
object  footprint (m)      height    x range (m)              side
======  =================  ========  =======================  ====
A       0.765 x 0.411      0.600     [14.000, 14.765]         left  (y in [0.350, 0.761])
B       0.567 x 0.378      0.450     [24.000, 24.567]         right (y in [-0.761, -0.383])
C       0.688 x 0.210      0.900     [33.000, 33.688]         left  (y in [0.551, 0.761])
======  =================  ========  =======================  ====

The seed moves the obstacles along x by up to +-1.5 m and the wall fixtures; dimensions never
change. Route ``there_and_back``: from (2.0, 0) to (44.8, 0) and back, weaving past the
obstacles with >= 0.24 m clearance on both sides of the 0.765 m wide crawler, turning on the
spot at the far end (the crawler's 1.41 m diagonal fits the 1.822 m width). Route
``there_and_back_short``: its first 36.5 m, from the start past C to x = 38.5 (CI size).
World frame, metres.
"""
from __future__ import annotations

import numpy as np

from sim.physics.description import WorldDescription
from worlds._common import FLOOR, GREY, add_box, new_spec

LENGTH = 46.803
WIDTH = 1.822
HEIGHT = 2.8
WALL = 0.2
HALF_W = WIDTH / 2
WALL_GAP = 0.15  # obstacle to wall

# name: (length x, width y, height, nominal x_min, side +1 left / -1 right)
OBSTACLES = {
    "obstacle_A": (0.765, 0.411, 0.600, 14.000, +1),
    "obstacle_B": (0.567, 0.378, 0.450, 24.000, -1),
    "obstacle_C": (0.688, 0.210, 0.900, 33.000, +1),
}
OBSTACLE_RGBA = [0.8, 0.15, 0.1, 1.0]
LANE_OFFSET = 0.36  # lateral shift of the route past an obstacle (m, away from it)


def build(seed: int = 0) -> WorldDescription:
    rng = np.random.default_rng(seed)
    spec = new_spec("narrow_corridor")
    cx = LENGTH / 2
    add_box(spec, "floor", (cx, 0, -0.1), (cx + WALL + 0.5, HALF_W + WALL + 0.5, 0.1), FLOOR)
    add_box(spec, "ceiling", (cx, 0, HEIGHT + 0.1), (cx + WALL, HALF_W + WALL, 0.1), GREY)
    add_box(spec, "wall_left", (cx, HALF_W + WALL / 2, HEIGHT / 2), (cx + WALL, WALL / 2, HEIGHT / 2))
    add_box(spec, "wall_right", (cx, -HALF_W - WALL / 2, HEIGHT / 2), (cx + WALL, WALL / 2, HEIGHT / 2))
    add_box(spec, "wall_start", (-WALL / 2, 0, HEIGHT / 2), (WALL / 2, HALF_W, HEIGHT / 2))
    add_box(spec, "wall_end", (LENGTH + WALL / 2, 0, HEIGHT / 2), (WALL / 2, HALF_W, HEIGHT / 2))

    # Doors: a 1.0 x 2.1 m frame standing 3 cm proud of the wall face.
    door_x = (1.2 + rng.uniform(0, 1.0), LENGTH - 2.5 - rng.uniform(0, 1.0))
    for k, (x, side) in enumerate(zip(door_x, (-1, +1))):
        add_box(spec, f"door_frame_{k}", (x, side * (HALF_W - 0.015), 1.05), (0.5, 0.015, 1.05),
                [0.35, 0.25, 0.2, 1.0])
    # Sparse wall fixtures (a fire-extinguisher box, junction boxes), seeded positions, high up.
    fixtures = []
    for k, x in enumerate(np.sort(rng.uniform(4.0, LENGTH - 4.0, 5))):
        side = 1 if k % 2 else -1
        z = rng.uniform(1.4, 1.9)
        add_box(spec, f"wallbox_{k}", (x, side * (HALF_W - 0.06), z), (0.15, 0.06, 0.2), [0.7, 0.7, 0.2, 1.0])
        fixtures.append({"name": f"wallbox_{k}", "x": float(x), "z": float(z), "side": side})

    info_obs = {}
    for name, (lx, wy, h, x0, side) in OBSTACLES.items():
        x_min = x0 + rng.uniform(-1.5, 1.5)
        y_in = side * (HALF_W - WALL_GAP - wy)  # face towards the corridor centre
        y_out = side * (HALF_W - WALL_GAP)
        center = (x_min + lx / 2, (y_in + y_out) / 2, h / 2)
        add_box(spec, name, center, (lx / 2, wy / 2, h / 2), OBSTACLE_RGBA)
        info_obs[name] = {"footprint_m": [lx, wy], "height_m": h, "x_range": [x_min, x_min + lx],
                          "y_range": sorted([y_in, y_out]), "center": list(center)}

    route = _route(info_obs)
    one_way = route[:len(route) // 2 + 1]
    short = [p for p in one_way if p[0] <= 38.5] + [(38.5, 0.0)]
    info = {"length_m": LENGTH, "width_m": WIDTH, "height_m": HEIGHT, "wall_thickness_m": WALL,
            "free_x_range": [0.0, LENGTH], "free_y_range": [-HALF_W, HALF_W],
            "obstacles": info_obs, "doors_x": [float(x) for x in door_x], "wall_fixtures": fixtures}
    return WorldDescription(name="narrow_corridor", spec=spec, classes={"floor": "ground"},
                            start=(2.0, 0.0, 0.0), routes={"there_and_back": route, "there_and_back_short": short},
                            info=info,
                            reflectivity={n: 0.6 for n in OBSTACLES})


def _route(obstacles: dict) -> list[tuple[float, float]]:
    """Centre line with a lateral lane change 1.5 m before to 1.0 m after each obstacle."""
    out = [(2.0, 0.0)]
    for name in sorted(obstacles, key=lambda n: obstacles[n]["x_range"][0]):
        o = obstacles[name]
        side = 1.0 if o["center"][1] > 0 else -1.0
        y = -side * LANE_OFFSET
        x0, x1 = o["x_range"]
        out += [(x0 - 2.5, 0.0), (x0 - 0.8, y), (x1 + 0.8, y), (x1 + 2.5, 0.0)]
    out.append((LENGTH - 2.0, 0.0))
    back = out[::-1][1:]
    return [(float(x), float(y)) for x, y in out + back]
