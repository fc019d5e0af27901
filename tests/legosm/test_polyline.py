"""legosm.polyline against brute force."""
import numpy as np

from legosm.polyline import Polyline, arc_length, distance_to_polyline


def test_arc_length_and_distance_match_brute_force():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(20, 2))
    s = arc_length(pts)
    assert s[0] == 0 and np.allclose(s[1:], [sum(np.hypot(*(pts[k + 1] - pts[k])) for k in range(i + 1))
                                             for i in range(19)])
    line = Polyline(pts)
    assert line.length == s[-1] and len(line) == 20
    q = rng.normal(size=(30, 2))
    dense = np.concatenate([a + np.linspace(0, 1, 2001)[:, None] * (b - a) for a, b in zip(pts[:-1], pts[1:])])
    brute = np.min(np.linalg.norm(q[:, None] - dense[None], axis=2), axis=1)
    assert np.allclose(distance_to_polyline(q, pts), brute, atol=2e-3) and np.array_equal(line.distance_to(q),
                                                                                            distance_to_polyline(q, pts))
    assert arc_length(np.zeros((1, 3))).tolist() == [0.0] and Polyline(np.zeros((0, 2))).length == 0.0
