"""Report figures: each plot writes a valid, non-uniform PNG; grid categories on a hand-built grid pair."""
from __future__ import annotations

import numpy as np
import pytest
from matplotlib.image import imread

from legosm.io.loops import LoopRecords
from legosm.io.mapserver import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from legosm.types import Trajectory
from sim.bench.report import CATEGORIES, grid_categories, plot_errors, plot_grid, plot_trajectory

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
CODE = {key: code for code, key, _, _ in CATEGORIES}
RES = 0.05


def _check_png(path):
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    img = imread(path)
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
    assert np.ptp(img[..., :3]) > 0.2  # not a blank image
    assert not list(path.parent.glob("*.tmp.png"))  # the temporary file was renamed away


def _trajectories(n=200):
    s = np.arange(n) * 0.1
    gt = np.tile(np.eye(4), (n, 1, 1))
    gt[:, 0, 3] = np.linspace(0, 20, n)
    gt[:, 1, 3] = 2.0 * np.sin(s / 3)
    est = gt.copy()
    est[:, 1, 3] += 0.002 * np.arange(n)  # linear drift: unaligned error grows
    odo = gt.copy()
    odo[:, 1, 3] += 0.01 * np.arange(n)
    return Trajectory(s, gt), Trajectory(s, est), Trajectory(s, odo)


def _loops(q, m):
    n = len(q)
    z = np.zeros(n)
    return LoopRecords(np.array(q), np.array(m), np.array(["euclidean"] * n), z, z, z, z, np.tile(np.eye(4), (n, 1, 1)))


def _truth_grid():
    data = np.full((80, 120), FREE, dtype=np.int8)
    data[[0, -1], :] = OCCUPIED
    data[:, [0, -1]] = OCCUPIED
    return OccupancyGrid(data, RES, (-1.0, -2.0))


def test_plot_trajectory_writes_png(tmp_path):
    gt, est, odo = _trajectories()
    out = plot_trajectory(tmp_path / "traj.png", gt, est, odom=odo, loops=_loops([150, 180], [10, 20]),
                          loop_true=[True, False], peers={"other": odo}, truth_grid=_truth_grid())
    assert out == tmp_path / "traj.png"
    _check_png(out)


def test_plot_trajectory_minimal_and_unscored_loops(tmp_path):
    gt, est, _ = _trajectories()
    _check_png(plot_trajectory(tmp_path / "a.png", gt, est))
    _check_png(plot_trajectory(tmp_path / "b.png", gt, est, loops=_loops([150], [10])))


def test_plot_errors_writes_png(tmp_path):
    gt, est, _ = _trajectories()
    _check_png(plot_errors(tmp_path / "err.png", gt, est))


def test_plot_errors_with_a_shorter_estimate(tmp_path):
    gt, est, _ = _trajectories(50)
    _check_png(plot_errors(tmp_path / "err.png", gt, Trajectory(est.stamps[5:40], est.poses[5:40])))


def _pair():
    """A truth grid with a horizontal wall, and a built grid (offset lattice) with one of each category."""
    t = np.full((20, 30), FREE, dtype=np.int8)
    t[10, 2:28] = OCCUPIED  # a wall at row 10
    t[:2, :] = UNKNOWN
    truth = OccupancyGrid(t, RES, (0.0, 0.0))
    b = np.full((22, 32), FREE, dtype=np.int8)  # built grid origin 1 cell lower-left: truth (i, j) = built (i+1, j+1)
    b[11, 3:15] = OCCUPIED  # agreement on truth row 10, columns 2..13; columns 14..27 are missed
    b[11, 20] = OCCUPIED  # agreement inside the missed part, splitting it
    b[4, 6] = OCCUPIED  # ghost at truth (3, 5)
    b[5, 21] = OCCUPIED  # dynamic ghost at truth (4, 20)
    b[16:, 25:] = UNKNOWN  # unknown at truth rows 15.., columns 24..
    built = OccupancyGrid(b, RES, (-RES, -RES))
    visible = np.zeros(t.shape, dtype=bool)
    visible[10, :] = True
    dynamic = np.zeros(t.shape, dtype=bool)
    dynamic[4, 20] = True
    return built, truth, visible, dynamic


def test_grid_categories_known_cells():
    built, truth, visible, dynamic = _pair()
    codes, counts = grid_categories(built, truth, visible, dynamic, tol_cells=1)
    assert codes.shape == truth.shape and codes.dtype == np.uint8
    assert codes[10, 5] == CODE["agreement"]
    assert codes[10, 20] == CODE["agreement"]
    assert codes[10, 17] == CODE["miss"]  # no built-occupied cell within 1 cell
    assert codes[10, 14] == CODE["agreement"]  # one cell from the built wall's end (truth column 13)
    assert codes[10, 15] == CODE["miss"]  # two cells from it
    assert codes[3, 5] == CODE["ghost"]
    assert codes[4, 20] == CODE["dynamic_ghost"]
    assert codes[18, 28] == CODE["unknown"]
    assert codes[6, 6] == CODE["free"]
    assert counts["ghost"] == 1 and counts["dynamic_ghost"] == 1
    assert sum(counts.values()) == truth.data.size
    assert counts["agreement"] == int((codes == CODE["agreement"]).sum())


def test_grid_categories_tolerance_zero_and_no_masks():
    built, truth, _, _ = _pair()
    codes, counts = grid_categories(built, truth, tol_cells=0)
    assert codes[4, 20] == CODE["ghost"]  # no dynamic mask: a plain ghost
    assert counts["dynamic_ghost"] == 0
    assert codes[10, 17] == CODE["miss"]  # fallback visibility: wall cells facing built-known free space


def test_plot_grid_colours_present(tmp_path):
    from sim.bench.report import _PALETTE

    built, truth, visible, dynamic = _pair()
    out = plot_grid(tmp_path / "grid.png", built, truth, visible, dynamic)
    _check_png(out)
    img = (imread(out)[:-110, :, :3] * 255).round().astype(int)  # without the legend (bottom inch at 110 dpi)
    for key in ("agreement", "miss", "ghost", "dynamic_ghost"):
        rgb = _PALETTE[CODE[key]].astype(int)
        assert (np.abs(img - rgb).max(axis=-1) <= 2).any(), key


@pytest.mark.parametrize("shape", [(40, 600), (600, 40)])
def test_plot_grid_long_maps_use_panels(tmp_path, shape):
    t = np.full(shape, FREE, dtype=np.int8)
    t[[0, -1], :] = OCCUPIED
    t[:, [0, -1]] = OCCUPIED
    g = OccupancyGrid(t, RES, (0.0, 0.0))
    _check_png(plot_grid(tmp_path / "long.png", g, g))
