"""Simple loop corridor: a 2.5 m wide, 3 m high corridor around a 19 x 9 m central block.

Outer walls at x = +-12, y = +-7; the inner block spans x in [-9.5, 9.5], y in [-4.5, 4.5];
the corridor centre line is the rectangle x = +-10.75, y = +-5.75. Cabinets and pillars
along the walls give the scan-matcher something to hold on to. The route runs one lap
counter-clockwise from (0, -5.75) and returns to its start. World frame, metres.
"""
from __future__ import annotations

import numpy as np

from sim.physics.description import WorldDescription
from worlds._common import FLOOR, GREY, add_box, new_spec

H = 3.0
T = 0.1


def build(seed: int = 0) -> WorldDescription:
    rng = np.random.default_rng(seed)
    spec = new_spec("simple_loop")
    add_box(spec, "floor", (0, 0, -T), (12.5, 7.5, T), FLOOR)
    add_box(spec, "ceiling", (0, 0, H + T), (12.5, 7.5, T), GREY)
    add_box(spec, "wall_outer_e", (12 + T, 0, H / 2), (T, 7 + 2 * T, H / 2))
    add_box(spec, "wall_outer_w", (-12 - T, 0, H / 2), (T, 7 + 2 * T, H / 2))
    add_box(spec, "wall_outer_n", (0, 7 + T, H / 2), (12, T, H / 2))
    add_box(spec, "wall_outer_s", (0, -7 - T, H / 2), (12, T, H / 2))
    add_box(spec, "inner_block", (0, 0, H / 2), (9.5, 4.5, H / 2), [0.6, 0.6, 0.65, 1])
    # Features: cabinets against the outer walls, pillars in the recesses (seeded positions).
    k = 0
    for x in np.linspace(-9, 9, 5) + rng.uniform(-0.8, 0.8, 5):
        side = 1 if k % 2 == 0 else -1
        add_box(spec, f"cabinet_{k}", (x, side * (7 - 0.25), 0.9), (0.4, 0.25, 0.9), [0.3, 0.4, 0.7, 1])
        k += 1
    for y in (-3.0, 2.0):
        add_box(spec, f"pillar_e{int(y)}", (12 - 0.2, y, H / 2), (0.2, 0.2, H / 2), [0.8, 0.8, 0.75, 1])
        add_box(spec, f"pillar_w{int(y)}", (-12 + 0.2, y + 1.0, H / 2), (0.2, 0.2, H / 2), [0.8, 0.8, 0.75, 1])
    route = [(0.0, -5.75), (10.75, -5.75), (10.75, 5.75), (-10.75, 5.75), (-10.75, -5.75), (0.0, -5.75)]
    return WorldDescription(name="simple_loop", spec=spec, classes={"floor": "ground"}, start=(0.0, -5.75, 0.0),
                            routes={"lap": route}, info={"corridor_width_m": 2.5, "height_m": H})
