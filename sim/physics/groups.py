"""MuJoCo geom groups of the bench: the one place that says which group holds what.

The LiDAR, the ground probe, the truth grid and the world generators select geoms by group.
"""
from __future__ import annotations

__all__ = ["STATIC_GROUPS", "GROUND_GROUP", "ROBOT_GROUP", "DYNAMIC_GROUP", "COLLIDER_GROUP"]

STATIC_GROUPS = (0, 1, 2)  # world geometry the LiDAR sees (user MJCF geoms are kept in these)
GROUND_GROUP = 1  # geoms of class "ground" (moved here after compiling, see sim.physics.world)
ROBOT_GROUP = 3  # the crawler's own geoms (the LiDAR ignores them)
DYNAMIC_GROUP = 4  # pedestrians
COLLIDER_GROUP = 5  # invisible collision proxies: physics only, not the LiDAR nor the truth grid
