"""The bundled worlds, as a registry (in the manner of dm_control's suite).

Each world is a module ``worlds.<name>`` exposing ``build(seed: int) -> WorldDescription``
(:class:`sim.physics.description.WorldDescription`); modules whose name starts with ``_`` are
helpers. The robot models ship alongside in ``worlds/robots/`` (package data, so an installed,
non-editable package finds them too).

    >>> import worlds
    >>> worlds.names()                       # doctest: +SKIP
    ['calibration_room', 'loop_corridor', 'mine_roadway', ...]
    >>> desc = worlds.build("mine_roadway", seed=0)  # doctest: +SKIP
"""
from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path

__all__ = ["ROBOTS_DIR", "names", "build", "generator", "robot_mjcf"]

ROBOTS_DIR = Path(__file__).resolve().parent / "robots"


def names() -> list[str]:
    """Names of the bundled worlds, sorted."""
    return sorted(m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_"))


def generator(name: str):
    """The generator module of the bundled world ``name`` (KeyError when there is none)."""
    if name not in names():
        raise KeyError(name)
    return importlib.import_module(f"{__name__}.{name}")


def build(name: str, seed: int = 0):
    """The :class:`WorldDescription` of the bundled world ``name`` at ``seed``."""
    return generator(name).build(seed)


def robot_mjcf(name: str = "crawler") -> Path:
    """Path of a bundled robot model (MJCF)."""
    return ROBOTS_DIR / f"{name}.xml"
