"""Sensor faults in the simulator (sim.sensor.faults): each family does what it says, against the clean run of the
same seed, and is recorded in faults.yaml; a faulted scenario is deterministic."""
from __future__ import annotations

import re

import numpy as np
import pytest

from legosm.errors import ScenarioError
from legosm.frontend.spurious import columns_with_returns, missing_sectors
from legosm.io.sequence import SequenceReader
from sim.bench.scenario import scenario_from_dict
from sim.bench.simulate import simulate

BASE = {"world": "loop_corridor", "seed": 3, "duration_s": 3.0,
        "robot": {"start": {"x": 0.0, "y": -11.35, "yaw_deg": 0.0}, "route": [[0.0, -11.35], [18.0, -11.35]],
                  "speed_mps": 0.8}}


def run(tmp_path, name, faults=None):
    sc = scenario_from_dict({**BASE, **({"faults": faults} if faults else {})})
    out = tmp_path / name
    simulate(sc, out, progress=False)
    return SequenceReader(out)


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    return run(tmp_path_factory.mktemp("clean"), "seq")


def beam_key(seq, scan):
    """(N,) beam id (column, ring) of each return: the same beam in a faulted and a clean sweep."""
    return seq.sensor.column_of_time(scan["time"]) * seq.sensor.rings + scan["ring"].astype(np.int64)


def ranges(scan):
    return np.sqrt(scan["x"].astype(float) ** 2 + scan["y"] ** 2 + scan["z"] ** 2)


def test_drops_lose_whole_scans(tmp_path, clean):
    seq = run(tmp_path, "seq", {"drops": {"bursts": [{"at_s": 1.0, "scans": 5}]}})
    assert len(seq) == len(clean) - 5
    assert seq.faults["counts"] == {"drop_burst": 5}
    gap = np.diff(seq.stamps)
    assert np.isclose(gap.max(), 0.6) and np.isclose(np.sort(gap)[-2], 0.1)
    np.testing.assert_array_equal(seq.true_stamps, seq.stamps)


def test_blackout_sends_empty_scans(tmp_path, clean):
    seq = run(tmp_path, "seq", {"blackouts": [{"at_s": 1.0, "duration_s": 0.5}]})
    n = [len(seq[i]) for i in range(len(seq))]
    assert len(seq) == len(clean) and sum(k == 0 for k in n) == 5
    assert n[10:15] == [0] * 5 and min(n[:10] + n[15:]) > 10000


def test_packet_loss_removes_whole_packets(tmp_path):
    seq = run(tmp_path, "seq", {"packet_loss": {"probability": 0.2, "columns_per_packet": 12}})
    lost = [missing_sectors(columns_with_returns(seq[i], seq.sensor.columns), 12)[1] for i in range(len(seq))]
    assert all(k % 12 == 0 for k in lost) and np.mean(lost) > 0.1 * seq.sensor.columns


def test_dust_returns_are_near_and_in_front_of_the_surface(tmp_path, clean):
    seq = run(tmp_path, "seq", {"dust": {"rate_per_m": 0.1, "min_range_m": 0.5, "max_range_m": 5.0}})
    i = 10
    s, lab = seq[i], seq.labels(i)
    dust = lab == -1
    assert dust.sum() > 1000
    r = ranges(s[dust])
    assert r.min() >= 0.5 and r.max() <= 5.0
    assert np.all(s["intensity"][dust] < 0.1)
    # every dust return replaced a return of the clean sweep that lay behind it (same beam: ring and column)
    c = clean[i]
    clean_r = dict(zip(beam_key(seq, c).tolist(), ranges(c).tolist()))
    behind = [clean_r.get(k, np.inf) for k in beam_key(seq, s[dust]).tolist()]
    assert np.all(np.asarray(behind) > r)


def test_multipath_puts_phantoms_behind_wet_walls(tmp_path, clean):
    seq = run(tmp_path, "seq", {"multipath": {"wet_fraction": 0.3, "probability": 0.5, "extra_m": [0.5, 3.0]}})
    i = 10
    s, lab = seq[i], seq.labels(i)
    ph = lab == -1
    assert ph.sum() > 500
    c = clean[i]
    clean_r = dict(zip(beam_key(seq, c).tolist(), ranges(c).tolist()))
    extra = ranges(s[ph]) - np.array([clean_r[k] for k in beam_key(seq, s[ph]).tolist()])
    assert extra.min() > 0.5 - 0.05 and extra.max() < 3.0 + 0.05


def test_stamp_faults_keep_the_truth_timed(tmp_path, clean):
    seq = run(tmp_path, "seq", {"stamps": {"jitter_ms": 2.0, "jumps": [{"at_s": 2.0, "offset_s": -5.0}],
                                           "duplicates_at_s": [0.5], "swaps_at_s": [1.0]}})
    assert len(seq) == len(clean)
    assert seq.faults["counts"]["stamp_duplicate"] == 1 and seq.faults["counts"]["stamp_swap"] == 1
    t, true = seq.stamps, seq.true_stamps
    assert np.any(np.diff(t) <= 0)  # the recorded clock repeats and goes back
    assert set(np.round(true, 6)) == set(np.round(clean.stamps, 6))  # every scan, at its true time
    assert true[10] > true[11]  # the swapped scan arrived after the next one
    # the truth of every scan is the clean run's pose at its true time (stamps do not touch the physics)
    poses = seq.true_poses()
    idx = np.searchsorted(clean.stamps, true - 1e-6)
    np.testing.assert_allclose(poses, clean.ground_truth.poses[idx], atol=1e-9)


def test_bump_moves_the_robot_sideways(tmp_path, clean):
    seq = run(tmp_path, "seq", {"bumps": [{"at_s": 1.5, "lateral_m": 0.4, "duration_s": 0.1}]})
    d = seq.ground_truth.positions_xyz - clean.ground_truth.positions_xyz
    before, after = d[:14], d[17:20]
    assert np.abs(before).max() < 1e-6
    assert 0.3 < after[:, 1].mean() < 0.45  # +y: the robot's left while driving +x
    assert seq.faults["faults"]["bumps"][0]["lateral_m"] == 0.4


def test_faulted_runs_are_deterministic(tmp_path):
    f = {"drops": {"probability": 0.2}, "dust": {"rate_per_m": 0.05}, "stamps": {"jitter_ms": 3.0}}
    a, b = run(tmp_path, "a", f), run(tmp_path, "b", f)
    np.testing.assert_array_equal(a.stamps, b.stamps)
    for i in range(len(a)):
        np.testing.assert_array_equal(a[i], b[i])


@pytest.mark.parametrize("faults, key", [
    ({"drops": {"probability": 1.0}}, "faults.drops.probability"),
    ({"blackouts": [{"at_s": 1.0}]}, "faults.blackouts[0].duration_s"),
    ({"dust": {"rate_per_m": 0.1, "min_range_m": 5.0, "max_range_m": 1.0}}, "faults.dust.max_range_m"),
    ({"bumps": [{"at_s": 1.0, "lateral_m": 0.0}]}, "faults.bumps[0].lateral_m"),
    ({"stamps": {"jumps": [{"at_s": 1.0, "offset_s": 0.0}]}}, "faults.stamps.jumps[0].offset_s"),
    ({"smoke": {}}, "faults.smoke"),
])
def test_bad_fault_blocks_name_the_key(faults, key):
    with pytest.raises(ScenarioError, match=re.escape(key)):
        scenario_from_dict({**BASE, "faults": faults})
