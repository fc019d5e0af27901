"""The map-keyframe recorder skips scans while the sensor tilts fast (legosm.map_recorder)."""
from __future__ import annotations

import numpy as np

from legosm.config import MapsConfig
from legosm.map_recorder import MapKeyframeRecorder


class _Store:
    """The two calls the recorder makes of a KeyframeStore: anchors are the poses themselves."""

    def anchor_of(self, T):
        return T.copy()

    def resolve(self, anchors):
        return np.asarray(anchors)


def _pose(x, pitch_deg):
    c, s = np.cos(np.radians(pitch_deg)), np.sin(np.radians(pitch_deg))
    T = np.eye(4)
    T[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    T[0, 3] = x
    return T


def _run(cfg):
    rec, store = MapKeyframeRecorder(cfg), _Store()
    for i in range(80):  # 10 Hz at 0.8 m/s; a bump between scans 36 and 42 pitches the sensor by up to 6 deg
        pitch = 6.0 * np.sin(np.pi * (i - 36) / 6) if 36 <= i <= 42 else 0.0
        rec.offer(i, 0.1 * i, _pose(0.08 * i, pitch), lambda: np.zeros((10, 3)), store)
    return rec.map_keyframes(store, np.eye(4)).scan_index


def test_no_map_keyframe_while_the_sensor_pitches_over_a_bump():
    kept = _run(MapsConfig())
    assert not np.any((kept >= 36) & (kept <= 42)), kept
    assert len(kept) >= 6 and np.all(np.diff(kept) >= 12)  # still every 1 m (12.5 scans) elsewhere
    assert np.any((kept > 42) & (kept <= 46))  # the next calm scan is taken


def test_without_the_check_the_bump_scans_are_kept():
    kept = _run(MapsConfig(keyframe_max_tilt_rate_dps=None))
    assert np.any((kept >= 35) & (kept <= 43)), kept  # scan 39 on the bump
