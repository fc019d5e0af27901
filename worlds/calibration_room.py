"""Calibration room: an empty box room with known wall distances, for sensor tests.

Interior (world frame, metres): x in [-4, 6], y in [-5, 3], z in [0, 3]; the robot starts
at the origin facing +x. Walls, floor and ceiling are 0.2 m thick boxes; nothing else is
in the room, so every range has an exact closed-form truth (``info["interior"]``).
"""
from __future__ import annotations

from sim.physics.description import WorldDescription
from worlds._common import FLOOR, GREY, add_box, new_spec

X0, X1, Y0, Y1, Z0, Z1 = -4.0, 6.0, -5.0, 3.0, 0.0, 3.0
T = 0.1  # wall half thickness


def build(seed: int = 0) -> WorldDescription:
    spec = new_spec("calibration_room")
    cx, cy = (X0 + X1) / 2, (Y0 + Y1) / 2
    hx, hy, hz = (X1 - X0) / 2 + 2 * T, (Y1 - Y0) / 2 + 2 * T, (Z1 - Z0) / 2
    add_box(spec, "floor", (cx, cy, Z0 - T), (hx, hy, T), FLOOR)
    add_box(spec, "ceiling", (cx, cy, Z1 + T), (hx, hy, T), GREY)
    add_box(spec, "wall_east", (X1 + T, cy, hz), (T, hy, hz), GREY)
    add_box(spec, "wall_west", (X0 - T, cy, hz), (T, hy, hz), GREY)
    add_box(spec, "wall_north", (cx, Y1 + T, hz), (hx, T, hz), GREY)
    add_box(spec, "wall_south", (cx, Y0 - T, hz), (hx, T, hz), GREY)
    return WorldDescription(
        name="calibration_room", spec=spec, classes={"floor": "ground"}, start=(0.0, 0.0, 0.0),
        routes={"stand": [(0.0, 0.0)]}, info={"interior": [X0, X1, Y0, Y1, Z0, Z1]},
    )
