"""Small synthetic map pairs for trying the nav env without a bench run, and for its tests.

:func:`write_loop_maps` writes a rectangular loop corridor (outer 16 x 10 m, corridor 2.2 m wide
around a solid block, walls 0.2 m thick, 5 cm cells) as ``truth_grid.yaml`` and ``grid.yaml``
(map_server) in ``out``. World frame, metres; the lower-left outer corner is at (0, 0). The
built grid is the truth, optionally with one of the two classic map errors in the top corridor
at x = 8 m:

* ``false_obstacle``: the built grid has a 0.6 m block across the top corridor that the world
  does not (a planner on the built grid detours round the loop);
* ``missing_wall``: the world has a wall across the top corridor that the built grid lacks (a
  planner on the built grid drives into it).

Useful poses: ``TOP_LEFT`` (1.1, 8.9) and ``TOP_RIGHT`` (14.9, 8.9), 13.8 m apart along the top
corridor and ~29 m round the bottom.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from legosm.io.mapserver import FREE, OCCUPIED, UNKNOWN, OccupancyGrid, write_map_server

__all__ = ["write_loop_maps", "TOP_LEFT", "TOP_RIGHT", "RESOLUTION_M"]

RESOLUTION_M = 0.05
TOP_LEFT = (1.1, 8.9)
TOP_RIGHT = (14.9, 8.9)
_W, _H, _WALL, _CORR = 16.0, 10.0, 0.2, 2.2


def _cells(v: float) -> int:
    return int(round(v / RESOLUTION_M))


def _grid(top_wall: bool, top_block: bool) -> OccupancyGrid:
    pad = 0.5
    h, w = _cells(_H + 2 * pad), _cells(_W + 2 * pad)
    data = np.full((h, w), UNKNOWN, dtype=np.int8)
    o = _cells(pad)
    outer = (slice(o, o + _cells(_H)), slice(o, o + _cells(_W)))
    data[outer] = OCCUPIED
    t = _cells(_WALL)
    data[o + t:o + _cells(_H) - t, o + t:o + _cells(_W) - t] = FREE
    c = _cells(_WALL + _CORR)
    block = (slice(o + c, o + _cells(_H) - c), slice(o + c, o + _cells(_W) - c))
    data[block] = OCCUPIED
    data[o + c + t:o + _cells(_H) - c - t, o + c + t:o + _cells(_W) - c - t] = UNKNOWN
    x8 = o + _cells(8.0)
    top = slice(o + _cells(_H) - c, o + _cells(_H) - t)
    if top_wall:
        data[top, x8 - t // 2:x8 + t // 2] = OCCUPIED
    if top_block:
        data[top, x8 - _cells(0.3):x8 + _cells(0.3)] = OCCUPIED
    return OccupancyGrid(data, RESOLUTION_M, np.array([-pad, -pad]))


def write_loop_maps(out, *, error: str | None = None) -> tuple[Path, Path]:
    """Write the pair into ``out``; returns (built ``grid.yaml``, ``truth_grid.yaml``).

    ``error``: None (built = truth), ``"false_obstacle"`` or ``"missing_wall"``.
    """
    if error not in (None, "false_obstacle", "missing_wall"):
        raise ValueError(f"error must be None, 'false_obstacle' or 'missing_wall', got {error!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    truth = _grid(top_wall=error == "missing_wall", top_block=False)
    built = _grid(top_wall=False, top_block=error == "false_obstacle")
    return write_map_server(built, out / "grid.yaml"), write_map_server(truth, out / "truth_grid.yaml")
