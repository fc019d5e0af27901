"""The ingest plan (legosm.ingest): clock faults ordered, dropped and counted; a clean clock untouched."""
import numpy as np
import pytest

from legosm.config import IngestConfig
from legosm.ingest import plan_ingest

P = 0.1
CFG = IngestConfig()


def stamps(n=30, t0=100.0):
    return t0 + P * np.arange(n)


def test_clean_clock_is_the_identity():
    s = stamps()
    plan = plan_ingest(s, P, CFG)
    assert plan.order.tolist() == list(range(len(s)))
    np.testing.assert_array_equal(plan.stamps, s)
    assert plan.flags == {} and plan.counts["reordered"] == plan.counts["dropped_duplicate"] == 0
    assert plan.counts["stamp_jitter_ms_p95"] < 1e-6


def test_a_late_scan_is_put_back_in_order():
    s = stamps()
    s[[10, 11]] = s[[11, 10]]  # scan 10 arrives after scan 11
    plan = plan_ingest(s, P, CFG)
    assert plan.order.tolist()[:13] == [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 10, 12]
    assert np.all(np.diff(plan.stamps) > 0)
    assert plan.counts["reordered"] == 1 and plan.flags == {11: "reordered"}


def test_too_late_for_the_buffer_is_dropped():
    s = stamps()
    late = s[5]
    s = np.concatenate([np.delete(s, 5)[:15], [late], np.delete(s, 5)[15:]])  # arrives 10 scans late
    plan = plan_ingest(s, P, IngestConfig(reorder_window=5))
    assert plan.counts["dropped_late"] == 1 and 15 not in plan.order
    assert np.all(np.diff(plan.stamps) > 0)


def test_duplicated_stamps_keep_the_first_scan():
    s = stamps()
    s[8] = s[7]
    s[9] = s[7]
    plan = plan_ingest(s, P, CFG)
    assert 8 not in plan.order and 9 not in plan.order and 7 in plan.order
    assert plan.counts["dropped_duplicate"] == 2


def test_backward_clock_reset_is_rebased():
    s = stamps()
    s[20:] -= 5.0  # the clock steps back 5 s and runs on
    plan = plan_ingest(s, P, CFG)
    assert plan.counts["clock_resets"] == 1 and len(plan) == len(s)
    assert plan.order.tolist() == list(range(len(s)))
    np.testing.assert_allclose(np.diff(plan.stamps), P)  # continues one period after the latest


def test_forward_jump_is_a_gap_not_a_reorder():
    s = stamps()
    s[15:] += 3.0
    plan = plan_ingest(s, P, CFG)
    assert plan.order.tolist() == list(range(len(s))) and plan.counts["stamp_gaps"] == 1
    assert plan.counts["clock_resets"] == 0


def test_a_lone_glitched_stamp_is_dropped():
    s = stamps()
    s[12] += 40.0
    plan = plan_ingest(s, P, CFG)
    assert plan.counts["dropped_bad_stamp"] == 1 and 12 not in plan.order
    assert plan.counts["clock_resets"] == 0 and len(plan) == len(s) - 1


def test_jitter_is_measured():
    rng = np.random.default_rng(0)
    s = stamps(200) + rng.normal(0, 0.003, 200)
    plan = plan_ingest(s, P, CFG)
    assert 3.0 < plan.counts["stamp_jitter_ms_p95"] < 10.0
    assert len(plan) == 200


@pytest.mark.parametrize("n", [0, 1, 2])
def test_tiny_inputs(n):
    plan = plan_ingest(stamps(n), P, CFG)
    assert len(plan) == n
