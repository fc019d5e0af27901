"""LeGO-LOAM on CI-short bench sequences, scored against the simulator's ground truth.

Each case simulates a bundled ``*_short`` scenario (seeded, so the scans are the same every
run), runs ``legosm slam``'s pipeline without loop closure and checks translation ATE after
SE(3) alignment, the end-point error and the path length. Thresholds are the values measured
when this test was written (2026-12-15) plus a small margin, never loosened to pass:

| scenario | ATE rmse | end drift | path est / true | thresholds (ATE, end drift, length) |
|---|---|---|---|---|
| loop_corridor_short | 0.022 m | 0.18 m | 38.16 / 38.09 m | 0.04 m, 0.25 m, 1 % |
| mine_roadway_short | 0.016 m | 0.17 m | 38.01 / 38.04 m | 0.03 m, 0.22 m, 1 % |

(First measured 0.066 m / 0.32 m and 0.018 m / 0.16 m; re-measured after the grazing-beam and
degeneracy changes of issue 6, and the loop corridor's bounds tightened from 0.09 m / 0.40 m.) The loop
corridor (its out-and-back variant) and the narrow corridor run through the whole bench, with loop closure
and maps, in test_bench_short.py against their scenario's ``expect``; the loop corridor case was dropped
here in issue 7 to keep CI under 20 minutes (its bounds are in scenarios/loop_corridor_short.yaml).
"""
from pathlib import Path

import pytest

from legosm.config import LegoSMConfig
from legosm.io.sequence import SequenceReader
from legosm.metrics.trajectory import ate, end_drift
from legosm.runner import run_slam

ROOT = Path(__file__).resolve().parents[2]

CASES = {
    "mine_roadway_short": dict(ate_m=0.03, end_m=0.22, length_rel=0.01),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_lego_loam_tracks_a_short_bench_sequence(name, tmp_path):
    from sim.bench.scenario import load_scenario
    from sim.bench.simulate import simulate

    bound = CASES[name]
    seq_dir = tmp_path / "sequence"
    simulate(load_scenario(ROOT / "scenarios" / f"{name}.yaml"), seq_dir, progress=False)
    seq = SequenceReader(seq_dir)
    res = run_slam(seq, tmp_path / "slam", LegoSMConfig().with_overrides({"loop": {"method": "none"}}),
                   progress=False)
    gt = seq.ground_truth
    a = ate(gt, res.trajectory)
    drift_m, _ = end_drift(gt, res.trajectory)
    length_dev = abs(res.trajectory.path_length() - gt.path_length()) / gt.path_length()
    summary = f"{name}: ATE {a.rmse:.3f} m, end drift {drift_m:.3f} m, length deviation {100 * length_dev:.1f} %"
    assert a.rmse < bound["ate_m"], summary
    assert drift_m < bound["end_m"], summary
    assert length_dev < bound["length_rel"], summary
    assert res.counters["skipped_scans"] == 0
    for f in ("trajectory.tum", "odometry.tum", "loops.csv", "scans.csv", "timing.json", "config.yaml"):
        assert (tmp_path / "slam" / f).is_file()
