"""OctoMap rays that stop before grazing endpoints (legosm.maps.octomap.grazing_stops) and the dynamic filters
side by side (legosm.maps.dynamic_filter), on a synthetic corridor: a wall at y = 1 m seen from a sensor driving
along y = 0, and a person 0.25 m off the wall in the first keyframes only."""
from __future__ import annotations

import numpy as np
import pytest

from legosm.config import MapsConfig, OctoMapConfig
from legosm.maps.dynamic_filter import filter_maps, occupied_near
from legosm.maps.octomap import POINT_GROUND, POINT_OBSTACLE, build_octomap
from legosm.maps.pointcloud import MapKeyframes


def _corridor(rng, n_kf=16):
    poses, clouds, person = [], [], []
    for k in range(n_kf):
        T = np.eye(4)
        T[:3, 3] = [0.5 * k, 0.0, 0.5]
        x = rng.uniform(-6, 14, 6000)
        z = rng.uniform(0.0, 2.2, 6000)  # the wall reaches above the person
        wall = np.column_stack([x, 1.0 + rng.normal(0, 0.01, 6000), z])
        floor = np.column_stack([rng.uniform(-6, 14, 3000), rng.uniform(-1, 1, 3000), rng.normal(0, 0.01, 3000)])
        far_wall = np.column_stack([x[:3000], -1.0 + rng.normal(0, 0.01, 3000), z[:3000]])
        parts = [wall, far_wall, floor]
        if k < 3:  # the person stands at x 2, 0.25 m off the wall
            a = rng.uniform(0, 2 * np.pi, 400)
            parts.append(np.column_stack([2.0 + 0.15 * np.cos(a), 0.75 + 0.1 * np.sin(a), rng.uniform(0.1, 1.6, 400)]))
        pts = np.concatenate(parts)
        r = np.linalg.norm(pts - T[:3, 3], axis=1)
        keep = (r > 1.0) & (r < 25.0)
        clouds.append(pts[keep] - T[:3, 3])
        person.append(np.arange(len(pts))[keep] >= sum(len(p) for p in parts[:3]) if k < 3 else np.zeros(keep.sum(), bool))
        poses.append(T)
    kf = MapKeyframes.from_clouds(np.arange(n_kf), np.arange(n_kf) * 1.0, poses, clouds)
    return kf, np.concatenate(person)


@pytest.fixture(scope="module")
def corridor():
    return _corridor(np.random.default_rng(0))


def _labels(kf):
    w = kf.world_points()
    return np.where(np.abs(w[:, 2]) < 0.04, POINT_GROUND, POINT_OBSTACLE).astype(np.int8)


def test_grazing_stops_keep_the_wall_that_octomaps_walk_wears_away(corridor):
    kf, person = corridor
    w, lab = kf.world_points(), _labels(kf)
    wall = (np.abs(w[:, 1] - 1.0) < 0.05) & ~person
    exact = build_octomap(kf, lab, OctoMapConfig(grazing_margin_m=0.0), world=w)
    stopped = build_octomap(kf, lab, OctoMapConfig(), world=w)
    kept_exact = (exact.log_odds(w[wall]) > 0).mean()
    kept_stopped = (stopped.log_odds(w[wall]) > 0).mean()
    assert kept_stopped > kept_exact + 0.05, (kept_exact, kept_stopped)
    assert occupied_near(stopped, w[wall]).mean() > 0.99
    # the person, 0.25 m off the wall, is crossed by the later keyframes' rays to the wall and cleared
    assert (stopped.log_odds(w[person]) > 0).mean() < 0.05


def test_filters_side_by_side(corridor):
    kf, person = corridor
    cfg = MapsConfig()
    maps = filter_maps(kf, cfg, ["none", "sor", "clearing", "sor+clearing"])
    assert maps["none"].kept.all()
    for name in ("clearing", "sor+clearing"):
        kept = maps[name].kept
        assert kept[~person].mean() > 0.99 and kept[person].mean() < 0.05, name
    with pytest.raises(ValueError, match="unknown dynamic filter"):
        filter_maps(kf, cfg, ["magic"])
