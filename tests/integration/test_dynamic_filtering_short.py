"""Dynamic-object filtering as a bench output (issue 22), on the CI-size crowd: the narrow corridor one way
through 8 walking people (``scenarios/narrow_corridor_crowd_short.yaml``), end to end through ``legosm-bench run``.

Checked against the simulator's labels: the per-point KTH DynamicMap metrics of every filter side by side (none,
SOR, OctoMap clearing, SOR + clearing, DUFOMap), the figure, Table 5's four sizes, and the visibility model the
grid scores count on, against the simulator's own scans of the same run.
"""
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def crowd(tmp_path_factory):
    from sim.bench.run import run_bench

    out = tmp_path_factory.mktemp("crowd") / "run"
    return run_bench(ROOT / "scenarios" / "narrow_corridor_crowd_short.yaml", out, progress=False)


def _verdict(res):
    return {c.metric: (c.value, c.bound, c.passed) for c in res.checks}


@pytest.mark.slow
@pytest.mark.xdist_group("bench_crowd_short")
def test_the_papers_chain_meets_the_filtering_goals(crowd):
    assert {"dynamic_sa", "dynamic_da"} <= {c.metric for c in crowd.checks}
    assert crowd.passed, _verdict(crowd)


@pytest.mark.slow
@pytest.mark.xdist_group("bench_crowd_short")
def test_every_filter_side_by_side_with_dufomap(crowd):
    m = crowd.metrics
    rows = m["dynamic_filtering"]
    assert list(rows) == ["none", "sor", "clearing", "sor+clearing", "dufomap"]
    assert m["dynamic_filter"] == "sor+clearing" and m["dynamic_sa"] == rows["sor+clearing"]["SA"]
    assert rows["none"]["SA"] == 1.0 and rows["none"]["DA"] == 0.0
    assert rows["sor+clearing"]["dynamic_points"] > 1000  # eight people are in the map before filtering
    for name in ("clearing", "sor+clearing"):
        assert rows[name]["ghost_cells"] < 0.1 * rows["none"]["ghost_cells"], rows
    assert 0.0 < rows["dufomap"]["DA"] < 1.0 and m["dufomap_aa"] == rows["dufomap"]["AA"]
    report = (crowd.out / "report.md").read_text()
    assert "Dynamic-object filters side by side" in report and "| dufomap |" in report
    assert (crowd.out / "dynamic.png").stat().st_size > 10_000


@pytest.mark.slow
@pytest.mark.xdist_group("bench_crowd_short")
def test_table5_has_all_four_sizes(crowd):
    m = crowd.metrics
    assert m["bytes_raw_cloud"] > m["bytes_pcd"] > m["bytes_octomap"] > m["bytes_grid"] > 0, m
    assert m["bytes_raw_cloud"] >= 12 * 28000 * m["scans"] * 0.8  # ~28 k returns of 12 bytes per VLP-16 scan


@pytest.mark.slow
@pytest.mark.xdist_group("bench_crowd_short")
def test_visibility_model_matches_the_simulators_own_scans(crowd):
    """Every in-band static return of a map keyframe scan (true pose at its own time, within the map's range
    cuts) lies within a cell of an observable cell, and every observable cell within a cell of such a return but
    for the few the people hid in every keyframe that could see them (the model casts through the static world
    only; measured 11 of 2112 cells here, 0 in the corridor with 2 people)."""
    from legosm.io.mapserver import OCCUPIED
    from legosm.io.sequence import SequenceReader
    from legosm.maps.pointcloud import MapKeyframes
    from legosm.metrics.maps import _dilate
    from legosm.types import interpolate_poses
    from sim.physics.world import compile_static, load_world
    from sim.truth.grid import truth_grid
    from sim.truth.visibility import column_poses, observable_cells

    seq = SequenceReader(crowd.out / "sequence")
    kf = MapKeyframes.load(crowd.out / "map_keyframes.npz")
    world = compile_static(load_world(seq.source["world"], seed=int(seq.source["seed"])))
    band, lo_r, hi_r = (0.1, 1.0), 1.0, 25.0
    grid, floor = truth_grid(world, 0.05, band, with_floor=True)
    model = observable_cells(world, grid, floor, seq.sensor, column_poses(seq.ground_truth, kf.stamp, seq.sensor),
                             band, hi_r, lo_r)
    static = [oid for oid, o in seq.objects.items() if o["class"] == "static"]
    hit = np.zeros(grid.shape, dtype=bool)
    h, w = grid.shape
    gt = seq.ground_truth
    for si in kf.scan_index:
        scan, lab = seq[int(si)], seq.labels(int(si))
        p = np.column_stack([scan["x"], scan["y"], scan["z"]]).astype(np.float64)
        r = np.linalg.norm(p, axis=1)
        ok = np.isfinite(p).all(axis=1) & np.isin(lab, static) & (r >= lo_r) & (r <= hi_r)
        T = interpolate_poses(gt.stamps, gt.poses, float(seq.stamps[int(si)]) + scan["time"][ok].astype(np.float64))
        q = np.einsum("nij,nj->ni", T[:, :3, :3], p[ok]) + T[:, :3, 3]
        ij = grid.world_to_cell(q[:, :2])
        inside = (ij[:, 0] >= 0) & (ij[:, 0] < h) & (ij[:, 1] >= 0) & (ij[:, 1] < w)
        ij, q = ij[inside], q[inside]
        rel = q[:, 2] - floor[ij[:, 0], ij[:, 1]]
        b = (rel >= band[0]) & (rel <= band[1])
        hit[ij[b, 0], ij[b, 1]] = True
    occ = grid.data == OCCUPIED
    hit_occ, model_occ = hit & occ, model & occ
    assert model_occ.sum() > 500
    assert (hit_occ & ~_dilate(model, 1)).sum() == 0
    assert (model_occ & ~_dilate(hit, 1)).sum() <= 0.01 * model_occ.sum()
