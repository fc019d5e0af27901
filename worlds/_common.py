"""Helpers shared by the world generators (not a world itself: the leading underscore hides it)."""
from __future__ import annotations

import mujoco

GREY = [0.7, 0.7, 0.7, 1.0]
FLOOR = [0.45, 0.45, 0.45, 1.0]


def add_box(spec: mujoco.MjSpec, name: str, center, half_size, rgba=GREY, yaw=0.0, quat=None):
    """A static box body ``name`` with one geom of the same name (centre and half sizes in metres)."""
    body = spec.worldbody.add_body(name=name, pos=list(center))
    if quat is not None:
        body.quat = list(quat)
    elif yaw:
        import numpy as np

        body.quat = [float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))]
    body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half_size), rgba=list(rgba))
    return body


def new_spec(model_name: str) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.modelname = model_name
    spec.worldbody.add_light(name="sun", pos=[0, 0, 20], dir=[0, 0, -1])
    return spec
