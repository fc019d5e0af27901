"""The fault x scenario table (issue 23) from finished bench runs: clean vs faulted ATE, loops, recoveries, recall.

    python benchmarks/fault_table.py RUNS [RUNS ...]     # regress folders (RUNS/<scenario>/seed<k>/metrics.json)

Prints one markdown row per scenario: the worst over its seeds of ``ate_vs_clean`` (with the faulted and clean
ATE of that seed), loops true / false (worst), re-localisations, the fault counters, static-obstacle recall
(worst), and the goals met or not (``ate_vs_clean <= 2``, ``loops_false == 0``, ``grid_recall >= 0.95``).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path


def rows(folders: list[Path]) -> list[dict]:
    out = []
    for base in folders:
        for sc in sorted(p for p in base.iterdir() if p.is_dir()):
            runs = [json.loads(m.read_text()) for m in sorted(sc.glob("seed*/metrics.json"))]
            runs = [r for r in runs if r.get("ate_vs_clean") is not None]
            if runs:
                out.append({"scenario": sc.name, "runs": runs})
    return out


def fmt(v, nd=3) -> str:
    if v is None:
        return "-"
    return f"{v:.{nd}f}" if isinstance(v, float) else str(v)


def table(entries: list[dict]) -> str:
    head = ("| scenario | seeds | ATE faulted / clean (m), worst ratio | ratio median | loops true / false | "
            "relocalised | gaps (s) | skipped | sectors missing | despeckled | reordered / dropped / resets | "
            "grid recall (worst) | goals |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for e in entries:
        r = e["runs"]
        w = max(r, key=lambda m: m["ate_vs_clean"])
        ratios = sorted(m["ate_vs_clean"] for m in r)
        med = ratios[len(ratios) // 2] if len(ratios) % 2 else 0.5 * (ratios[len(ratios) // 2 - 1] +
                                                                        ratios[len(ratios) // 2])
        lt = min(m["loops_true"] for m in r)
        lf = max(m["loops_false"] for m in r)
        rec = min((m["grid_recall"] for m in r if m.get("grid_recall") is not None),
                  default=None)
        ok = [w["ate_vs_clean"] <= 2.0, lf == 0, rec is not None and rec >= 0.95]
        goals = "met" if all(ok) else "NOT met: " + ", ".join(
            n for n, g in zip(("ATE", "false loops", "recall"), ok) if not g)
        s = lambda k: sum(m.get(k) or 0 for m in r)  # noqa: E731
        lines.append(
            f"| {e['scenario']} | {len(r)} | {fmt(w['ate_rmse_m'])} / {fmt(w['clean_ate_rmse_m'])}, "
            f"**{fmt(w['ate_vs_clean'], 2)}** | {med:.2f} | {lt} / {lf} | {s('relocalised')} | {s('gap_s'):.1f} | "
            f"{s('scans_skipped')} | {s('sectors_missing')} | {s('despeckled_points')} | "
            f"{s('ingest_reordered')} / {s('ingest_dropped')} / {s('ingest_clock_resets')} | {fmt(rec)} | {goals} |")
    return "\n".join(lines)


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    print(table(rows([Path(a) for a in sys.argv[1:]])))
