"""Retrieval + geometric verification on synthetic segment maps with a known transform."""
import numpy as np
import pytest

from legosm.config import SegMatchConfig
from legosm.lie import pose_distance
from legosm.loops.segmatch import match_segments
from legosm.loops.segmatch.descriptors import describe_segments
from legosm.loops.segmatch.verification import consistent_set, fit_yaw_translation

T_KNOWN = np.eye(4)
T_KNOWN[:3, :3] = [[np.cos(0.4), -np.sin(0.4), 0], [np.sin(0.4), np.cos(0.4), 0], [0, 0, 1]]
T_KNOWN[:3, 3] = [3.0, -2.0, 0.1]


def _shapes(rng, n):
    """n random boxes / rods / slabs, as point sets in their own frame."""
    out = []
    for _ in range(n):
        size = rng.uniform([0.1, 0.1, 0.1], [2.5, 1.5, 2.0])
        pts = rng.uniform(-0.5, 0.5, (400, 3)) * size
        out.append(pts)
    return out


def _segment_map(shapes, positions, yaws, T, rng, noise=0.01):
    xyz, labels = [], []
    for i, (pts, p, yaw) in enumerate(zip(shapes, positions, yaws)):
        c, s = np.cos(yaw), np.sin(yaw)
        R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        w = pts @ R.T + p
        w = w @ T[:3, :3].T + T[:3, 3] + rng.normal(0, noise, w.shape)
        xyz.append(w)
        labels.append(np.full(len(w), i))
    feats, cents = describe_segments(np.concatenate(xyz), np.concatenate(labels), len(shapes))
    return feats, cents


@pytest.fixture(scope="module")
def maps():
    rng = np.random.default_rng(3)
    shapes = _shapes(rng, 40)
    pos = np.c_[rng.uniform(-20, 20, 40), rng.uniform(-4, 4, 40), rng.uniform(0, 2, 40)]
    yaws = rng.uniform(-np.pi, np.pi, 40)
    src_f, src_c = _segment_map(shapes[:30], pos[:30], yaws[:30], np.eye(4), rng)  # 30 of the 40 seen now
    tgt_f, tgt_c = _segment_map(shapes, pos, yaws, T_KNOWN, rng)  # the old map, moved by T_KNOWN
    return src_f, src_c, tgt_f, tgt_c, rng


@pytest.mark.parametrize("model", [None, "default"])
def test_recovers_known_transform(maps, model):
    from legosm.loops.segmatch.classifier import load_model

    src_f, src_c, tgt_f, tgt_c, _ = maps
    cfg = SegMatchConfig(model=model)
    si, ti, _ = match_segments(src_f, tgt_f, cfg, load_model(model))
    cons = consistent_set(src_c, tgt_c, si, ti, resolution_m=cfg.consistency_m, min_size=cfg.min_cluster_size)
    assert cons is not None and len(cons.members) >= 10
    assert np.all(si[cons.members] == ti[cons.members])  # every consistent match is a true one
    dm, dd = pose_distance(cons.T_target_source, T_KNOWN)
    assert dm < 0.05 and dd < 0.5


def test_rejects_a_shuffled_map(maps):
    src_f, src_c, tgt_f, tgt_c, rng = maps
    cfg = SegMatchConfig(model=None)
    shuffled = tgt_c[rng.permutation(len(tgt_c))]  # same segments, wrong places
    si, ti, _ = match_segments(src_f, tgt_f, cfg, None)
    assert len(si) > 0
    assert consistent_set(src_c, shuffled, si, ti, resolution_m=cfg.consistency_m,
                          min_size=cfg.min_cluster_size) is None


def test_fit_yaw_translation_exact():
    rng = np.random.default_rng(1)
    src = rng.uniform(-10, 10, (8, 3))
    dst = src @ T_KNOWN[:3, :3].T + T_KNOWN[:3, 3]
    assert np.allclose(fit_yaw_translation(src, dst), T_KNOWN, atol=1e-12)
