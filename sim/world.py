"""World assembly: a bundled world generator or a user MJCF file, plus robot and pedestrians -> MjModel.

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

import importlib.util
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from legosm.errors import WorldError

from sim.lidar import GROUND_GROUP

WORLDS_DIR = Path(__file__).resolve().parent.parent / "worlds"

PHYSICS_TIMESTEP_S = 0.002
COLLIDER_GROUP = 5  # invisible collision proxies (physics only)

__all__ = ["WORLDS_DIR", "PHYSICS_TIMESTEP_S", "COLLIDER_GROUP", "WorldDescription", "AssembledWorld",
           "bundled_world_names", "load_world", "assemble_world", "compile_static"]


def bundled_world_names() -> list[str]:
    """Names of the bundled worlds (the generator modules in ``worlds/``)."""
    return sorted(p.stem for p in WORLDS_DIR.glob("*.py") if not p.stem.startswith("_"))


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


def _load_generator(name: str):
    path = WORLDS_DIR / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"legosm_worlds_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if not hasattr(module, "build"):
        raise WorldError(f"{path}: a world generator must define build(seed) -> WorldDescription")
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


def _classify(model: mujoco.MjModel, desc: WorldDescription, robot_prefix: str, ped_names):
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


def ground_height(model: mujoco.MjModel, data: mujoco.MjData, xy: np.ndarray, top_z: float = 1000.0) -> np.ndarray:
    """(N,) height of the ground-class surface under each world (x, y); NaN where there is none.

    Vertical rays from ``top_z`` see only GROUND_GROUP geoms, so roofs and ceilings are ignored.
    """
    mask = np.zeros(6, dtype=np.uint8)
    mask[GROUND_GROUP] = 1
    down = np.array([0.0, 0.0, -1.0])
    geomid = np.zeros(1, dtype=np.int32)
    out = np.full(len(xy), np.nan)
    for i, (x, y) in enumerate(np.asarray(xy, dtype=np.float64)):
        dist = mujoco.mj_ray(model, data, np.array([x, y, top_z]), down, mask, 1, -1, geomid)
        if dist >= 0:
            out[i] = top_z - dist
    return out


def assemble_world(desc: WorldDescription, robot_start=None, crawler_params=None, people=None,
                   robot_prefix: str = "crawler/"):
    """Add the crawler and pedestrians to ``desc`` and compile.

    The crawler is placed level, 5 mm above the highest ground point under its footprint
    (ground = objects of class ``ground``). Returns ``(AssembledWorld, Pedestrians | None)``.
    ``robot_start`` = (x, y, yaw) or the world's default start; ``people`` = list of
    :class:`sim.pedestrians.PedestrianSpec`.
    """
    from sim.pedestrians import Pedestrians
    from sim.robot import CrawlerParams, add_crawler

    spec = desc.spec
    x, y, yaw = robot_start if robot_start is not None else desc.start
    # Find the ground under the robot's footprint on the world alone.
    static = compile_static(desc)
    bare, bare_data = static.model, static.data
    c, s = np.cos(yaw), np.sin(yaw)
    corners = np.array([[0.0, 0.0], [0.6, 0.39], [0.6, -0.39], [-0.6, 0.39], [-0.6, -0.39]])
    z = ground_height(bare, bare_data, np.array([x, y]) + corners @ np.array([[c, s], [-s, c]]))
    if np.all(np.isnan(z)):
        raise WorldError(f"world {desc.name!r}: no ground-class surface under the robot start ({x:.2f}, {y:.2f})")
    add_crawler(spec, x, y, yaw, crawler_params or CrawlerParams(), z=float(np.nanmax(z)) + 0.005)
    peds = Pedestrians(people) if people else None
    ped_names = peds.add_to_spec(spec) if peds else []
    model = _compile(spec, desc.name)
    data = mujoco.MjData(model)
    geom_object, objects, refl = _classify(model, desc, robot_prefix, set(ped_names))
    mujoco.mj_forward(model, data)
    if peds:
        peds.bind(model, data)
    world = AssembledWorld(name=desc.name, model=model, data=data, objects=objects, geom_object=geom_object,
                           geom_reflectivity=refl, description=desc)
    return world, peds


def compile_static(desc: WorldDescription) -> AssembledWorld:
    """The world alone (no robot, no pedestrians), compiled, kinematics done: for ground truth."""
    model = _compile(desc.spec.copy(), desc.name)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    geom_object, objects, refl = _classify(model, desc, "crawler/", ())
    return AssembledWorld(name=desc.name, model=model, data=data, objects=objects, geom_object=geom_object,
                          geom_reflectivity=refl, description=desc)


def _compile(spec: mujoco.MjSpec, name: str) -> mujoco.MjModel:
    try:
        return spec.compile()
    except Exception as exc:
        raise WorldError(f"world {name!r} does not compile: {str(exc).splitlines()[0]}") from None
