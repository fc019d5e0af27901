"""The metric registry (issue 20): one source of names, units, directions and the "worst" over seeds."""
import math

import pytest

from legosm.metrics.registry import METRICS, REPORT_SECTIONS, badness, expect_keys, higher_is_better, worst


def test_every_metric_is_described():
    for m in METRICS.values():
        assert m.better in ("lower", "higher", "zero", "none"), m
        assert m.doc and m.unit is not None, m
        assert m.group in (*REPORT_SECTIONS, "map_as_built", "dimensions", "peers", "unlisted", "run"), m
        assert not (m.timing and m.better in ("lower", "zero")) or m.name == "map_build_s", m


@pytest.mark.parametrize("name,values,expected", [
    ("ate_rmse_m", [0.1, 0.3, 0.2], 0.3),  # an error: the largest
    ("loop_recall", [1.0, 0.5, 0.75], 0.5),  # a recall: the smallest
    ("grid_iou_as_built", [0.8, 0.7], 0.7),
    ("length_deviation_m", [0.2, -0.5, 0.1], -0.5),  # signed: the largest magnitude, sign kept
    ("return_yaw_deg", [-1.0, 2.0], 2.0),
    ("unregistered_metric", [1.0, 3.0], 3.0),  # unknown: lower is better
])
def test_worst_follows_the_direction(name, values, expected):
    assert worst(name, values) == expected
    assert max(values, key=lambda v: badness(name, v)) == expected


def test_worst_of_nothing_or_nan_is_nan():
    assert math.isnan(worst("ate_rmse_m", []))
    assert math.isnan(worst("ate_rmse_m", [0.1, math.nan]))


def test_scenarios_and_regressions_read_the_registry():
    from sim.bench import regress
    from sim.bench.scenario import METRIC_KEYS, Threshold

    assert METRIC_KEYS == expect_keys() and regress.HIGHER_IS_BETTER == higher_is_better()
    assert regress.NOISE_MARGINS["ate_rmse_m"] == METRICS["ate_rmse_m"].noise
    assert "scans_per_s" in regress.TIMING_KEYS and "ate_rmse_m" not in regress.TIMING_KEYS
    # "worst" over seeds is the registry's for a metric with a direction, whatever the bound
    assert Threshold(min=0.9).judged([0.95, 0.91, 0.99], "grid_iou") == 0.91
    assert Threshold(max=0.3).judged([0.1, 0.25], "ate_rmse_pct") == 0.25
    assert Threshold(min=1).judged([3, 1, 2], "loops_accepted") == 1  # no direction: nearest failing
