"""Worlds: a bundled world generator or a user MJCF file -> WorldDescription; compiling; the ground probe.

Bundled worlds are Python generators in the repository's ``worlds/`` folder: a module
``worlds/<name>.py`` exposing ``build(seed: int) -> WorldDescription``. A user world is an
MJCF file; the bench adds the crawler and the pedestrians to it.

Objects: every geom belongs to an object — its body's name, or for geoms attached directly
to the world body, the geom's own name. Each object has a class: ``ground`` (what the robot
drives on), ``static`` (everything else fixed) or ``dynamic`` (pedestrians). Bundled
worlds state classes explicitly; in a user MJCF, planes and geoms/bodies whose name contains
"floor" or "ground" are ground, the rest static. World geoms must be in groups 0-2 (groups 3
and 4 are the robot's and the pedestrians'); user geoms in groups 3-5 are moved to group 2.
After compiling, ground geoms are moved to group 1 (``GROUND_GROUP``) so that vertical rays
can find the floor under a point while ignoring roofs. Bundled worlds may put invisible
collision proxies in group 5 (``COLLIDER_GROUP``, e.g. a height field standing in for a rough
non-convex wall mesh, which MuJoCo would otherwise collide by its convex hull): physics sees
them, the LiDAR and the truth grid do not.

LiDAR reflectivity of a geom = luminance of its rgba (0.2126 R + 0.7152 G + 0.0722 B),
clipped to [0.02, 1]; a bundled world can override it per object.
"""
from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

import worlds as _worlds
from legosm.errors import WorldError
from sim.physics.description import AssembledWorld, WorldDescription
from sim.physics.groups import COLLIDER_GROUP, GROUND_GROUP

PHYSICS_TIMESTEP_S = 0.002

__all__ = ["PHYSICS_TIMESTEP_S", "bundled_world_names", "load_world", "compile_static", "compile_spec", "classify_geoms", "ground_height"]


def bundled_world_names() -> list[str]:
    """Names of the bundled worlds (the generator modules of the :mod:`worlds` package)."""
    return _worlds.names()


def _load_generator(name: str):
    module = _worlds.generator(name)
    if not hasattr(module, "build"):
        raise WorldError(f"{module.__file__}: a world generator must define build(seed) -> WorldDescription")
    return module


def load_world(world: str | Path, seed: int = 0) -> WorldDescription:
    """A bundled world by name, or a user MJCF file by path."""
    text = str(world)
    if text in bundled_world_names():
        desc = _load_generator(text).build(seed)
        desc.spec.option.timestep = PHYSICS_TIMESTEP_S
        return desc
    path = Path(text)
    if path.suffix.lower() != ".xml":
        raise WorldError(f"unknown world {text!r}; bundled worlds: {', '.join(bundled_world_names())}; "
                         "or give a path to an MJCF .xml file")
    if not path.is_file():
        raise WorldError(f"MJCF file not found: {path}")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # mujoco raises ValueError with a multi-line message
        raise WorldError(f"{path}: cannot load MJCF: {str(exc).splitlines()[0]}") from None
    for g in spec.geoms:
        if g.group > 2:
            g.group = 2
    spec.option.timestep = PHYSICS_TIMESTEP_S
    return WorldDescription(name=path.stem, spec=spec, info={"mjcf": str(path.resolve())})


def _object_key(model: mujoco.MjModel, g: int) -> str:
    b = int(model.geom_bodyid[g])
    if b != 0:
        return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"


def _default_class(model: mujoco.MjModel, g: int, key: str) -> str:
    low = key.lower()
    if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE or "floor" in low or "ground" in low:
        return "ground"
    return "static"


def classify_geoms(model: mujoco.MjModel, desc: WorldDescription, robot_prefix: str, ped_names):
    """Object id, class and reflectivity of every geom; moves ground geoms to GROUND_GROUP."""
    geom_object = np.full(model.ngeom, -1, dtype=np.int32)
    refl = np.full(model.ngeom, 0.5)
    objects: dict[int, dict] = {}
    key_to_id: dict[str, int] = {}
    for g in range(model.ngeom):
        key = _object_key(model, g)
        if key.startswith(robot_prefix):
            continue
        cls = None
        if "/" in key and key.split("/")[0] in ped_names:
            key, cls = key.split("/")[0], "dynamic"
        if key not in key_to_id:
            key_to_id[key] = len(key_to_id)
            objects[key_to_id[key]] = {"name": key,
                                       "class": cls or desc.classes.get(key) or _default_class(model, g, key)}
        oid = key_to_id[key]
        geom_object[g] = oid
        if objects[oid]["class"] == "ground" and model.geom_group[g] != COLLIDER_GROUP:
            model.geom_group[g] = GROUND_GROUP
        rgba = model.geom_rgba[g]
        lum = 0.2126 * rgba[0] + 0.7152 * rgba[1] + 0.0722 * rgba[2]
        refl[g] = float(np.clip(desc.reflectivity.get(key, lum), 0.02, 1.0))
    return geom_object, objects, refl


def ground_height(model: mujoco.MjModel, data: mujoco.MjData, xy: np.ndarray, top_z: float = 1000.0,
                  groups=None) -> np.ndarray:
    """(N,) height of the ground under each world (x, y) (metres, world z); NaN where there is none.

    The bench's one ground probe: vertical rays cast down from ``top_z`` that see only the geom
    ``groups`` (default: GROUND_GROUP, so roofs and ceilings are ignored).
    """
    mask = np.zeros(6, dtype=np.uint8)
    mask[[GROUND_GROUP] if groups is None else list(groups)] = 1
    down = np.array([0.0, 0.0, -1.0])
    geomid = np.zeros(1, dtype=np.int32)
    out = np.full(len(xy), np.nan)
    for i, (x, y) in enumerate(np.asarray(xy, dtype=np.float64)):
        dist = mujoco.mj_ray(model, data, np.array([x, y, top_z]), down, mask, 1, -1, geomid)
        if dist >= 0:
            out[i] = top_z - dist
    return out


def compile_static(desc: WorldDescription) -> AssembledWorld:
    """The world alone (no robot, no pedestrians), compiled, kinematics done: for ground truth."""
    model = compile_spec(desc.spec.copy(), desc.name)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    geom_object, objects, refl = classify_geoms(model, desc, "crawler/", ())
    return AssembledWorld(name=desc.name, model=model, data=data, objects=objects, geom_object=geom_object,
                          geom_reflectivity=refl, description=desc)


def compile_spec(spec: mujoco.MjSpec, name: str) -> mujoco.MjModel:
    try:
        return spec.compile()
    except Exception as exc:
        raise WorldError(f"world {name!r} does not compile: {str(exc).splitlines()[0]}") from None
