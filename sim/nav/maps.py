"""The grids a navigation episode uses: the SLAM-built grid (what the robot knows) and, optionally,
the truth grid (what the world is), on one common canvas, with the masks derived from them.

World frame (REP-103, x forward/east, y left/north), metres, radians. Both grids are ROS
map_server pairs (:mod:`legosm.io.mapserver`) of the same resolution on a common lattice (every
grid legosm and the bench write is); they are copied into one canvas covering both, cells off a
grid being unknown there.

Masks (all (H, W) bool on the canvas):

=====================  ================================================================================
``collide``            where the footprint must not be: truth cells that are not free (walls, rock,
                       cells without floor) when a truth grid is given, else built occupied cells.
                       Off the canvas counts as collision.
``plan_passable``      built free cells whose centre is at least ``inscribed + inflation`` from every
                       built occupied *or unknown* cell: where the planner may put the robot centre.
``truth_passable``     the same on the truth grid (from non-free cells), for the truth optimum and for
                       sampling (equal to ``plan_passable`` without a truth grid).
``reward_passable``    built free cells at least ``inscribed`` from built non-free cells: the domain of
                       the geodesic progress reward.
=====================  ================================================================================
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from legosm.errors import ConfigError, FormatError
from legosm.io.mapserver import FREE, OCCUPIED, UNKNOWN, OccupancyGrid, read_map_server

__all__ = ["CRAWLER_FOOTPRINT_M", "NavMaps", "load_nav_maps", "component_labels", "nearest_passable"]

#: The crawler's chassis, length x width (m), centred on the base frame (worlds/robots/crawler.xml).
CRAWLER_FOOTPRINT_M = (1.185, 0.765)

_EIGHT = np.ones((3, 3), dtype=bool)


@dataclass
class NavMaps:
    """Built (and truth) grid on one canvas plus the derived masks (see the module docstring)."""

    resolution: float
    origin_xy: np.ndarray
    built: np.ndarray                 # (H, W) int8, 100 / 0 / -1
    truth: np.ndarray | None          # (H, W) int8 or None
    footprint_m: tuple[float, float]
    inflation_m: float
    collide: np.ndarray
    plan_passable: np.ndarray
    truth_passable: np.ndarray
    reward_passable: np.ndarray
    plan_clearance_m: np.ndarray      # (H, W) float, distance of each cell centre to built non-free cells
    truth_clearance_m: np.ndarray
    map_yaml: Path
    truth_yaml: Path | None

    @property
    def shape(self) -> tuple[int, int]:
        return self.built.shape

    @property
    def inscribed_m(self) -> float:
        return 0.5 * min(self.footprint_m)

    @property
    def circumscribed_m(self) -> float:
        return 0.5 * math.hypot(*self.footprint_m)

    @property
    def plan_radius_m(self) -> float:
        """Clearance of ``plan_passable`` cells: inscribed radius + inflation margin."""
        return self.inscribed_m + self.inflation_m

    def cell_of(self, xy) -> tuple[int, int]:
        """(i, j) of a world point; may be off the canvas."""
        x, y = float(xy[0]), float(xy[1])
        return (int(math.floor((y - self.origin_xy[1]) / self.resolution)),
                int(math.floor((x - self.origin_xy[0]) / self.resolution)))

    def center_of(self, ij) -> np.ndarray:
        """World (x, y) of cell centres ``ij`` ((2,) or (N, 2) rows i, j)."""
        ij = np.asarray(ij, dtype=np.float64)
        return self.origin_xy + (ij[..., ::-1] + 0.5) * self.resolution

    def on_canvas(self, ij) -> bool:
        h, w = self.shape
        return 0 <= ij[0] < h and 0 <= ij[1] < w

    def footprint_samples(self) -> tuple[np.ndarray, np.ndarray]:
        """Base-frame (x, y) points covering the footprint rectangle, edges included, spaced at most
        half a cell: a cell the rectangle overlaps by more than a sliver holds one of them."""
        length, width = self.footprint_m
        step = 0.5 * self.resolution
        fx = np.linspace(-length / 2, length / 2, int(math.ceil(length / step)) + 1)
        fy = np.linspace(-width / 2, width / 2, int(math.ceil(width / step)) + 1)
        gx, gy = np.meshgrid(fx, fy, indexing="ij")
        return gx.ravel().copy(), gy.ravel().copy()

    def built_grid(self) -> OccupancyGrid:
        return OccupancyGrid(self.built.copy(), self.resolution, self.origin_xy.copy())


def _canvas(grids: list[OccupancyGrid]):
    res = grids[0].resolution
    lo = np.min([g.origin_xy for g in grids], axis=0)
    hi = np.max([g.extent_xy[1] for g in grids], axis=0)
    shape = np.round((hi - lo) / res).astype(int)[::-1]
    canvas = OccupancyGrid(np.full(tuple(shape), UNKNOWN, dtype=np.int8), res, lo)
    out = []
    for g in grids:
        di, dj = g.cell_offset(canvas)
        a = np.full(canvas.shape, UNKNOWN, dtype=np.int8)
        h, w = g.shape
        a[di:di + h, dj:dj + w] = g.data
        out.append(a)
    return canvas, out


def _clearance(blocked: np.ndarray, res: float) -> np.ndarray:
    """Distance (m) from each cell centre to the nearest blocked cell centre, minus half a cell (so a
    free cell next to a wall has clearance 0.5 cell: the wall's face, not its centre)."""
    if not blocked.any():
        return np.full(blocked.shape, np.inf)
    return (ndimage.distance_transform_edt(~blocked) - 0.5) * res


def _crop(canvas: OccupancyGrid, arrays: list[np.ndarray], margin_m: float):
    """Cut the canvas to the built grid's known cells (``arrays[0]`` not unknown) plus ``margin_m``: a truth
    grid of a whole world around the few metres a run mapped would make every reset's distance fields
    (and the memory of a many-map env) many times bigger for cells no episode can reach."""
    known = np.nonzero(arrays[0] != UNKNOWN)
    if len(known[0]) == 0:
        return canvas, arrays
    m = int(math.ceil(margin_m / canvas.resolution))
    h, w = canvas.shape
    i0, i1 = max(int(known[0].min()) - m, 0), min(int(known[0].max()) + m + 1, h)
    j0, j1 = max(int(known[1].min()) - m, 0), min(int(known[1].max()) + m + 1, w)
    origin = canvas.origin_xy + np.array([j0, i0]) * canvas.resolution
    return (OccupancyGrid(canvas.data[i0:i1, j0:j1].copy(), canvas.resolution, origin),
            [a[i0:i1, j0:j1].copy() for a in arrays])


def load_nav_maps(map_yaml, truth_yaml=None, *, footprint_m=CRAWLER_FOOTPRINT_M,
                  inflation_m: float = 0.1, crop_margin_m: float | None = 3.0) -> NavMaps:
    """Read the built grid (and the truth grid) and derive the masks; :class:`FormatError` naming
    the file and field on bad input. The canvas covers the built grid's known cells plus
    ``crop_margin_m`` (None: both grids whole); off the canvas is collision."""
    map_yaml = Path(map_yaml)
    try:
        fp = tuple(float(v) for v in footprint_m)
    except (TypeError, ValueError):
        raise ConfigError(f"footprint_m must be (length, width) in metres, got {footprint_m!r}") from None
    if len(fp) != 2 or not all(math.isfinite(v) and v > 0 for v in fp):
        raise ConfigError(f"footprint_m must be (length, width) > 0 in metres, got {footprint_m!r}")
    if not (isinstance(inflation_m, (int, float)) and math.isfinite(inflation_m) and inflation_m >= 0):
        raise FormatError(f"inflation_m must be a number >= 0 (metres), got {inflation_m!r}")
    if not map_yaml.is_file():
        raise FormatError(f"{map_yaml}: map YAML not found")
    built_g = read_map_server(map_yaml)
    grids = [built_g]
    if truth_yaml is not None:
        truth_yaml = Path(truth_yaml)
        if not truth_yaml.is_file():
            raise FormatError(f"{truth_yaml}: truth map YAML not found")
        truth_g = read_map_server(truth_yaml)
        if not math.isclose(truth_g.resolution, built_g.resolution, rel_tol=1e-9):
            raise FormatError(f"{truth_yaml}: field 'resolution' is {truth_g.resolution} m, the built grid "
                              f"{map_yaml} has {built_g.resolution} m; they must match")
        grids.append(truth_g)
    try:
        canvas, arrays = _canvas(grids)
    except FormatError as exc:
        raise FormatError(f"{truth_yaml}: field 'origin': {exc} (built grid {map_yaml})") from None
    if crop_margin_m is not None:
        canvas, arrays = _crop(canvas, arrays, float(crop_margin_m))
    res = canvas.resolution
    built = arrays[0]
    truth = arrays[1] if truth_yaml is not None else None

    inscribed = 0.5 * min(fp)
    plan_r = inscribed + float(inflation_m)
    built_nonfree = built != FREE
    plan_clear = _clearance(built_nonfree, res)
    plan_passable = (built == FREE) & (plan_clear >= plan_r)
    reward_passable = (built == FREE) & (plan_clear >= inscribed)
    if truth is not None:
        truth_clear = _clearance(truth != FREE, res)
        truth_passable = (truth == FREE) & (truth_clear >= plan_r)
        collide = truth != FREE
    else:
        truth_clear = plan_clear
        truth_passable = plan_passable
        collide = built == OCCUPIED
    if not plan_passable.any():
        raise FormatError(f"{map_yaml}: no free cell of the built grid has {plan_r:.3f} m clearance "
                          f"(footprint {fp[0]} x {fp[1]} m + inflation {inflation_m} m): the robot fits nowhere")
    if truth is not None and not (plan_passable & truth_passable).any():
        raise FormatError(f"{truth_yaml}: no cell is passable in both the built grid and the truth grid; "
                          "are they of the same world and frame?")
    return NavMaps(resolution=res, origin_xy=canvas.origin_xy, built=built, truth=truth, footprint_m=fp,
                   inflation_m=float(inflation_m), collide=collide, plan_passable=plan_passable,
                   truth_passable=truth_passable, reward_passable=reward_passable, plan_clearance_m=plan_clear,
                   truth_clearance_m=truth_clear, map_yaml=map_yaml, truth_yaml=truth_yaml)


def component_labels(mask: np.ndarray) -> np.ndarray:
    """8-connected component labels of ``mask`` (0 outside it)."""
    return ndimage.label(mask, structure=_EIGHT)[0]


def nearest_passable(mask: np.ndarray, ij, max_cells: int = 20):
    """The passable cell nearest to ``ij`` within ``max_cells`` (Chebyshev), or None."""
    h, w = mask.shape
    i, j = int(ij[0]), int(ij[1])
    if 0 <= i < h and 0 <= j < w and mask[i, j]:
        return i, j
    i0, i1 = max(i - max_cells, 0), min(i + max_cells + 1, h)
    j0, j1 = max(j - max_cells, 0), min(j + max_cells + 1, w)
    if i0 >= i1 or j0 >= j1:
        return None
    ii, jj = np.nonzero(mask[i0:i1, j0:j1])
    if len(ii) == 0:
        return None
    k = int(np.argmin((ii + i0 - i) ** 2 + (jj + j0 - j) ** 2))
    return int(ii[k] + i0), int(jj[k] + j0)
