"""The bundled worlds: they compile, their routes are drivable, seeds are deterministic, scenarios exist."""
from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

import worlds
from sim.bench.scenario import load_scenario
from sim.physics.assembly import assemble_world
from sim.physics.control import resolve_route
from sim.physics.drive import drive_route
from sim.physics.world import bundled_world_names, compile_static, load_world

ROOT = Path(__file__).resolve().parents[2]
PAPER_WORLDS = ["mine_roadway", "parking_garage", "loop_corridor", "narrow_corridor"]
ALL = bundled_world_names()


def test_the_four_paper_worlds_are_bundled():
    assert set(PAPER_WORLDS) <= set(ALL)


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("seed", [0, 1])
def test_world_compiles_with_robot_and_has_classes(name, seed):
    desc = load_world(name, seed=seed)
    assert desc.routes and desc.name == name
    world, _ = assemble_world(desc)
    classes = {o["class"] for o in world.objects.values()}
    assert "ground" in classes and "static" in classes
    names = [o["name"] for o in world.objects.values()]
    assert len(names) == len(set(names))
    # World geoms stay out of the robot's and pedestrians' groups.
    world_geoms = world.geom_object >= 0
    assert not np.isin(world.model.geom_group[world_geoms], (3, 4)).any()
    for route in desc.routes.values():
        assert np.asarray(route).shape[1] == 2


def _build_fresh(name: str, seed: int, cache: Path, monkeypatch):
    """Build a world with an empty mesh cache; return the compiled static model."""
    from worlds import _common

    monkeypatch.setattr(_common, "CACHE_DIR", cache)
    model = compile_static(load_world(name, seed=seed)).model
    return model, sorted(cache.glob("*.npz")) if cache.exists() else []


def _fingerprint(model: mujoco.MjModel) -> bytes:
    parts = [model.mesh_vert, model.mesh_face, model.geom_pos, model.geom_size, model.geom_quat, model.body_pos,
             model.hfield_data, model.geom_type]
    return b"".join(np.ascontiguousarray(p).tobytes() for p in parts)


@pytest.mark.parametrize("name", PAPER_WORLDS)
def test_same_seed_same_bytes_other_seed_other_world(name, tmp_path, monkeypatch):
    m0, files0 = _build_fresh(name, 0, tmp_path / "a", monkeypatch)
    m0b, files0b = _build_fresh(name, 0, tmp_path / "b", monkeypatch)
    m1, _ = _build_fresh(name, 1, tmp_path / "c", monkeypatch)
    assert _fingerprint(m0) == _fingerprint(m0b)
    assert [f.name for f in files0] == [f.name for f in files0b]
    for f, g in zip(files0, files0b):  # generated meshes: identical cache bytes
        with np.load(f) as za, np.load(g) as zb:
            assert za["vertices"].tobytes() == zb["vertices"].tobytes()
            assert za["faces"].tobytes() == zb["faces"].tobytes()
    assert _fingerprint(m0) != _fingerprint(m1)


def test_generated_meshes_are_cached_outside_the_package():
    from worlds import _common

    package = Path(worlds.__file__).resolve().parent
    assert package not in _common.CACHE_DIR.resolve().parents  # an installed package may be read-only
    big = [p for p in package.rglob("*") if p.is_file() and ".cache" not in p.parts and p.stat().st_size > 200_000]
    assert not big, f"large files in worlds/: {big}"


def _routes():
    return [(n, r) for n in ALL for r in load_world(n).routes if n != "calibration_room"]


@pytest.mark.parametrize(("name", "route"), _routes())
def test_route_is_driven_without_collision(name, route):
    rep = drive_route(name, route, seed=0, speed_mps=0.8)
    assert rep.collisions == [], str(rep)
    assert rep.done and rep.goal_error_m < 0.5, str(rep)


@pytest.mark.parametrize("name", PAPER_WORLDS)
def test_scenarios_exist_for_every_paper_world(name):
    full = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
    short = load_scenario(ROOT / "scenarios" / f"{name}_short.yaml")
    assert full.world == name and short.world == name
    assert short.duration_s <= 60.0
    desc = load_world(name, seed=full.seed)
    route = np.asarray(resolve_route(full.robot.route, desc))
    start = np.asarray(desc.start[:2] if full.robot.start is None else (full.robot.start.x, full.robot.start.y))
    assert np.linalg.norm(route[-1] - route[0]) < 0.5, "the full route returns to its start"
    assert np.linalg.norm(route[0] - start) < 1.0
    length = float(np.sum(np.linalg.norm(np.diff(route, axis=0), axis=1)))
    assert full.duration_s * full.robot.speed_mps > length, "duration too short for the route"
    if name == "narrow_corridor":  # the paper's Scene 3 had walking pedestrians
        assert full.pedestrians


def test_named_route_follows_the_world_seed_and_unknown_names_fail():
    from legosm.errors import ScenarioError

    d0, d1 = load_world("narrow_corridor", seed=0), load_world("narrow_corridor", seed=1)
    assert resolve_route("there_and_back", d0) != resolve_route("there_and_back", d1)
    with pytest.raises(ScenarioError, match="no route 'nope'.*there_and_back"):
        resolve_route("nope", d0, "x.yaml")
