"""What a world is, before and after compiling: :class:`WorldDescription` (an MjSpec plus object classes,
start, routes and reflectivity) and :class:`AssembledWorld` (model, data and per-geom truth tables).

World frame: REP-103, x forward (east in the bundled worlds), y left, z up, metres.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

__all__ = ["WorldDescription", "AssembledWorld"]


@dataclass
class WorldDescription:
    """A static world before the robot and people are added.

    ``spec``: the MjSpec (world frame, metres); ``classes``: object name -> class
    (objects not listed are static); ``start``: default robot start (x, y, yaw rad);
    ``routes``: named waypoint lists (N, 2); ``reflectivity``: object name -> 0..1 override.
    """

    name: str
    spec: mujoco.MjSpec
    classes: dict[str, str] = field(default_factory=dict)
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    routes: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    reflectivity: dict[str, float] = field(default_factory=dict)
    info: dict = field(default_factory=dict)


@dataclass
class AssembledWorld:
    """The compiled bench: model, data and the per-geom truth tables the LiDAR and truth use."""

    name: str
    model: mujoco.MjModel
    data: mujoco.MjData
    objects: dict[int, dict]  # object id -> {name, class}
    geom_object: np.ndarray  # (ngeom,) int32 object id, -1 for robot geoms
    geom_reflectivity: np.ndarray  # (ngeom,) float64
    description: WorldDescription

    def geom_classes(self) -> np.ndarray:
        """(ngeom,) object class of every geom ("static", "ground", "dynamic"; "" for robot geoms)."""
        out = np.full(self.model.ngeom, "", dtype=object)
        ok = self.geom_object >= 0
        out[ok] = [self.objects[int(o)]["class"] for o in self.geom_object[ok]]
        return out
