"""Sensor faults end to end (issue 23), the CI subset of the fault scenarios through ``legosm-bench run``:

* ``loop_corridor_fault_stamps``: host-clock faults (jitter, a +2 s jump, a -5 s reset, duplicated stamps, late
  scans): the ingest reorders, drops and rebases them, the SLAM re-localises after the jump's gap;
* ``narrow_corridor_fault_blackout``: the LiDAR returns nothing for 2 s and 1 s while the crawler drives on: the
  pose is re-found against the map and the blackout's poses interpolated.

Each must meet its scenario's goals (ATE at most twice its clean twin's, no false loop, grid recall >= 0.95) and
count what it detected.
"""
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _bench(tmp_path_factory, name):
    from sim.bench.run import run_bench

    return run_bench(ROOT / "scenarios" / f"{name}.yaml", tmp_path_factory.mktemp(name) / "run", progress=False)


@pytest.fixture(scope="module")
def stamps_run(tmp_path_factory):
    return _bench(tmp_path_factory, "loop_corridor_fault_stamps")


@pytest.fixture(scope="module")
def blackout_run(tmp_path_factory):
    return _bench(tmp_path_factory, "narrow_corridor_fault_blackout")


def _verdict(res):
    return {c.metric: (c.value, c.bound, c.passed) for c in res.checks}


@pytest.mark.slow
@pytest.mark.xdist_group("bench_fault_stamps")
def test_clock_faults_are_ordered_counted_and_survived(stamps_run):
    m = stamps_run.metrics
    assert {"ate_vs_clean", "loops_false", "grid_recall"} <= {c.metric for c in stamps_run.checks}
    assert stamps_run.passed, _verdict(stamps_run)
    ev = m["fault_events"]
    assert ev["stamp_swap"] == 2 and ev["stamp_duplicate"] == 2 and ev["stamp_jump"] == 2
    assert m["ingest_reordered"] == 2 and m["ingest_dropped"] == 2 and m["ingest_clock_resets"] == 1
    assert m["stamp_gaps"] >= 1 and m["relocalised"] >= 1 and 2.0 < m["stamp_jitter_ms_p95"] < 12.0
    scans = (stamps_run.out / "scans.csv").read_text().splitlines()
    assert len(scans) - 1 == m["scans"] - 2  # every scan but the two duplicates processed
    assert sum(",reordered" in row for row in scans) == 2 and sum(",rebased" in row for row in scans) == 1


@pytest.mark.slow
@pytest.mark.xdist_group("bench_fault_blackout")
def test_blackouts_are_bridged_by_relocalisation(blackout_run):
    m = blackout_run.metrics
    assert blackout_run.passed, _verdict(blackout_run)
    assert m["fault_events"]["blackout"] == 30 and m["scans_skipped"] == 30
    assert m["relocalised"] >= 2 and m["relocalise_failed"] == 0 and m["gap_s"] > 3.0
    assert (blackout_run.out / "clean" / "trajectory.tum").is_file()
    assert not (blackout_run.out / "clean" / "sequence").exists()  # the twin's scans are not kept
