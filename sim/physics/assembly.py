"""Assembly: a world description plus the crawler and the pedestrians -> one compiled MjModel."""
from __future__ import annotations

import mujoco
import numpy as np

from legosm.errors import WorldError
from sim.physics.description import AssembledWorld, WorldDescription
from sim.physics.pedestrians import Pedestrians
from sim.physics.robot import CrawlerParams, add_crawler, ground_under_footprint
from sim.physics.world import classify_geoms, compile_spec, compile_static

__all__ = ["assemble_world"]


def assemble_world(desc: WorldDescription, robot_start=None, crawler_params=None, people=None,
                   robot_prefix: str = "crawler/"):
    """Add the crawler and pedestrians to ``desc`` and compile.

    The crawler is placed level, 5 mm above the highest ground point under its footprint
    (ground = objects of class ``ground``). Returns ``(AssembledWorld, Pedestrians | None)``.
    ``robot_start`` = (x, y, yaw) or the world's default start; ``people`` = list of
    :class:`sim.physics.pedestrians.PedestrianSpec`.
    """
    spec = desc.spec
    x, y, yaw = robot_start if robot_start is not None else desc.start
    # Find the ground under the robot's footprint on the world alone.
    static = compile_static(desc)
    bare, bare_data = static.model, static.data
    z = ground_under_footprint(bare, bare_data, x, y, yaw)
    if np.all(np.isnan(z)):
        raise WorldError(f"world {desc.name!r}: no ground-class surface under the robot start ({x:.2f}, {y:.2f})")
    add_crawler(spec, x, y, yaw, crawler_params or CrawlerParams(), z=float(np.nanmax(z)) + 0.005)
    peds = Pedestrians(people) if people else None
    ped_names = peds.add_to_spec(spec) if peds else []
    model = compile_spec(spec, desc.name)
    data = mujoco.MjData(model)
    geom_object, objects, refl = classify_geoms(model, desc, robot_prefix, set(ped_names))
    mujoco.mj_forward(model, data)
    if peds:
        peds.bind(model, data)
    world = AssembledWorld(name=desc.name, model=model, data=data, objects=objects, geom_object=geom_object,
                           geom_reflectivity=refl, description=desc)
    return world, peds
