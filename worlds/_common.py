"""Helpers shared by the world generators (not a world itself: the leading underscore hides it)."""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import mujoco
import numpy as np

from sim.physics.groups import COLLIDER_GROUP

GREY = [0.7, 0.7, 0.7, 1.0]
FLOOR = [0.45, 0.45, 0.45, 1.0]


def add_box(spec: mujoco.MjSpec, name: str, center, half_size, rgba=GREY, yaw=0.0, quat=None):
    """A static box body ``name`` with one geom of the same name (centre and half sizes in metres)."""
    body = spec.worldbody.add_body(name=name, pos=list(center))
    if quat is not None:
        body.quat = list(quat)
    elif yaw:
        body.quat = [float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))]
    body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half_size), rgba=list(rgba))
    return body


def new_spec(model_name: str) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.modelname = model_name
    spec.worldbody.add_light(name="sun", pos=[0, 0, 20], dir=[0, 0, -1])
    return spec


# --------------------------------------------------------------------------- meshes
# Generated meshes are cached keyed by world, part, seed and a hash of the generator parameters,
# so a world loads fast the second time and the same seed always gives the same bytes. The cache
# lives outside the package (an installed package may be read-only): $LEGOSM_CACHE_DIR/worlds,
# else $XDG_CACHE_HOME/legosm/worlds, else ~/.cache/legosm/worlds.
def _cache_dir() -> Path:
    root = os.environ.get("LEGOSM_CACHE_DIR")
    if not root:
        root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "legosm"
    return Path(root) / "worlds"


CACHE_DIR = _cache_dir()


def cached_mesh(world: str, part: str, seed: int, params: dict, builder):
    """(V, 3) float64 vertices and (F, 3) int32 faces of a generated mesh, from cache or ``builder()``.

    ``builder`` must be deterministic given ``params`` and ``seed``. Faces are counter-clockwise
    seen from the side their normal points to; world generators point normals into free space.
    """
    path = mesh_cache_path(world, part, seed, params)
    if path.is_file():
        try:
            with np.load(path) as z:
                return z["vertices"].astype(np.float64), z["faces"].astype(np.int32)
        except Exception:  # a damaged cache file is rebuilt, never trusted
            path.unlink(missing_ok=True)
    verts, faces = builder()
    verts = np.ascontiguousarray(verts, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int32)
    CACHE_DIR.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.npz")
    np.savez(tmp, vertices=verts, faces=faces)
    os.replace(tmp, path)
    return verts, faces


def mesh_cache_path(world: str, part: str, seed: int, params: dict) -> Path:
    """Where :func:`cached_mesh` keeps this mesh: world, part, seed and a hash of the parameters."""
    blob = json.dumps({"world": world, "part": part, "seed": int(seed), "params": params}, sort_keys=True,
                      default=float)
    key = hashlib.sha256(blob.encode()).hexdigest()[:12]
    return CACHE_DIR / f"{world}-{part}-s{int(seed)}-{key}.npz"


def add_mesh(spec: mujoco.MjSpec, name: str, vertices, faces, rgba=GREY, collide: bool = False):
    """A static body ``name`` with one world-frame mesh geom of the same name.

    Meshes do not collide by default: MuJoCo collides meshes by their convex hull, which for a
    tunnel or a rough wall would fill the free space. Give non-convex meshes an invisible
    collision proxy instead (a box, or a height field in ``COLLIDER_GROUP``).
    """
    mesh = spec.add_mesh(name=f"{name}_mesh")
    mesh.uservert = np.asarray(vertices, dtype=np.float64).ravel().tolist()
    mesh.userface = np.asarray(faces, dtype=np.int64).ravel().tolist()
    mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    body = spec.worldbody.add_body(name=name)
    geom = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{name}_mesh", rgba=list(rgba))
    if not collide:
        geom.contype = 0
        geom.conaffinity = 0
    return body


def add_collider_box(spec: mujoco.MjSpec, name: str, center, half_size, yaw=0.0):
    """An invisible static collision box (``COLLIDER_GROUP``): seen by physics only."""
    body = add_box(spec, name, center, half_size, [0.0, 1.0, 0.0, 0.0], yaw=yaw)
    body.geoms[0].group = COLLIDER_GROUP
    return body
