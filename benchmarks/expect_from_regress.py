"""Propose each scenario's ``expect`` block from a measured regression (``legosm-bench regress`` summary.json).

Run: ``.venv/bin/python benchmarks/expect_from_regress.py runs/regress/summary.json``. Prints YAML to paste
into the scenario files, with a comment naming the seeds and the measured median / worst. The margins are
fixed rules, the same for every scenario, so a threshold says what was measured, not what was hoped for:

* errors (``ate_rmse_m``, ``ate_max_m``, ``end_drift_m``): max = worst x 1.25, rounded up (2 significant digits);
* ``loops_false`` and ``dynamic_ghost_cells``: max = worst (0 stays 0: one false loop or ghost fails);
* ``loops_true``: min = 1 when every seed closed a true loop;
* ``loop_recall``: min = worst - 0.1 (revisit windows are few, one window is 0.25-0.5 of recall);
* ``grid_iou``, ``grid_precision``, ``grid_recall``, ``static_obstacle_recall``, ``nav_success_rate``:
  min = worst - 0.03, rounded down.

All bind the worst seed (``over: worst``). Timing metrics get no threshold (machine dependent).
"""
from __future__ import annotations

import argparse
import json
import math

ERRORS = ("ate_rmse_m", "ate_max_m", "end_drift_m")
SCORES = ("grid_iou", "grid_precision", "grid_recall", "static_obstacle_recall", "nav_success_rate")


def _up(x: float) -> float:
    if x <= 0:
        return 0.0
    e = math.floor(math.log10(x)) - 1
    return math.ceil(x / 10**e) * 10**e


def propose(metrics: dict) -> dict:
    """metric -> {min|max: value} from one scenario's summary ``metrics`` (median/worst per metric)."""
    out = {}
    w = {k: v.get("worst") for k, v in metrics.items()}
    for k in ERRORS:
        if w.get(k) is not None:
            out[k] = {"max": round(_up(1.25 * w[k]), 6)}
    for k in ("loops_false", "dynamic_ghost_cells"):
        if w.get(k) is not None:
            out[k] = {"max": int(w[k])}
    vals = metrics.get("loops_accepted", {}).get("values") or []
    if w.get("loop_recall") is not None and all(v and v > 0 for v in vals):
        out["loops_true"] = {"min": 1}
        out["loop_recall"] = {"min": max(0.0, math.floor(100 * (w["loop_recall"] - 0.1)) / 100)}
    for k in SCORES:
        if w.get(k) is not None:
            out[k] = {"min": max(0.0, math.floor(100 * (w[k] - 0.03) + 1e-9) / 100)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("summary", help="summary.json of legosm-bench regress")
    doc = json.loads(open(ap.parse_args().summary).read())
    for name, s in doc["scenarios"].items():
        print(f"# {name}: seeds {doc['seeds']}" + (f", errors {s['errors']}" if s.get("errors") else ""))
        m = s["metrics"]
        print("# measured median / worst: " + ", ".join(
            f"{k} {m[k]['median']:.4g} / {m[k]['worst']:.4g}" for k in m if m[k]["median"] is not None
            and k != "scans_per_s"))
        print("expect:")
        for k, th in propose(m).items():
            b = ", ".join(f"{a}: {v}" for a, v in th.items())
            print(f"  {k}: {{{b}}}")
        print()


if __name__ == "__main__":
    main()
