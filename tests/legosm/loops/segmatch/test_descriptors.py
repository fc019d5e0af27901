"""Eigenvalue descriptors on synthetic shapes: a line, a plane and a ball reach the expected extremes."""
import numpy as np
import pytest

from legosm.loops.segmatch.descriptors import FEATURE_NAMES, N_EIGEN, describe_segments

rng = np.random.default_rng(0)
LINE = np.c_[rng.uniform(-2, 2, 2000), rng.normal(0, 1e-4, 2000), rng.normal(0, 1e-4, 2000)]
_g = np.linspace(-2, 2, 61)
PLANE = np.c_[np.repeat(_g, 61), np.tile(_g, 61), np.zeros(61 * 61)]  # a regular square grid: e1 = e2
_b = rng.normal(size=(20000, 3))
BALL = _b / np.linalg.norm(_b, axis=1, keepdims=True) * rng.uniform(0, 1, (20000, 1)) ** (1 / 3)


def _features(*clouds):
    xyz = np.concatenate(clouds)
    labels = np.concatenate([np.full(len(c), i) for i, c in enumerate(clouds)])
    feats, cents = describe_segments(xyz, labels, len(clouds))
    return {name: feats[:, k] for k, name in enumerate(FEATURE_NAMES)}, cents


def test_line_plane_ball_extremes():
    f, cents = _features(LINE, PLANE, BALL)
    line, plane, ball = 0, 1, 2
    assert f["linearity"][line] == pytest.approx(1.0, abs=1e-6)
    assert f["planarity"][plane] == pytest.approx(1.0, abs=1e-9)
    assert f["linearity"][plane] == pytest.approx(0.0, abs=0.05)
    assert f["scattering"][ball] == pytest.approx(1.0, abs=0.05)
    assert f["anisotropy"][ball] == pytest.approx(0.0, abs=0.05)
    assert f["omnivariance"][ball] == pytest.approx(1 / 3, abs=0.01)
    assert f["eigenentropy"][ball] == pytest.approx(np.log(3), abs=0.01)
    assert f["change_of_curvature"][ball] == pytest.approx(1 / 3, abs=0.01)
    assert f["eigenentropy"][line] == pytest.approx(0.0, abs=1e-3)
    assert f["change_of_curvature"][line] < 1e-6 and f["change_of_curvature"][plane] < 1e-6
    # Sizes (metres) and orientation: the line is 4 m long, horizontal; the plane's normal is vertical.
    assert f["extent_1_m"][line] == pytest.approx(4.0, abs=0.02)
    assert f["extent_z_m"][plane] < 1e-2 and f["extent_z_m"][ball] == pytest.approx(2.0, abs=0.05)
    assert f["verticality_axis"][line] < 1e-3 and f["verticality_normal"][plane] == pytest.approx(1.0, abs=1e-6)
    assert f["log10_points"][ball] == pytest.approx(np.log10(20000))
    assert np.allclose(cents[line], LINE.mean(axis=0))


def test_invariant_to_yaw_and_translation():
    c, s = np.cos(0.7), np.sin(0.7)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    rect = PLANE * [1.5, 1.0, 1.0]  # distinct in-plane axes (a square's are arbitrary)
    a, _ = _features(rect, LINE)
    b, _ = _features(rect @ R.T + [5, -3, 1], LINE @ R.T + [1, 2, 3])
    for name in FEATURE_NAMES:
        assert np.allclose(a[name], b[name], atol=1e-9), name


def test_too_small_segments_are_nan_and_ignored_points_do_not_count():
    xyz = np.concatenate([PLANE[:100], [[0, 0, 0], [1, 1, 1]], [[9, 9, 9]]])
    labels = np.r_[np.zeros(100, int), [1, 1], [-1]]
    feats, _ = describe_segments(xyz, labels, 2)
    assert np.all(np.isfinite(feats[0])) and np.all(np.isnan(feats[1]))
    assert feats.shape == (2, len(FEATURE_NAMES)) and N_EIGEN == 7
