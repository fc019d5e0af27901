"""Multi-seed regressions: every scenario x seed as a bench run, metrics combined per seed set, checked.

``regress(scenarios, seeds, out, jobs)`` runs :func:`sim.bench.run_bench` for each (scenario, seed) into
``OUT/<scenario>/seed<k>/`` in ``jobs`` worker processes (one thread each), then per scenario and metric
takes the median and the worst value over the seeds ("worst" = the largest error, or the smallest
recall / precision / IoU / speed) and checks the scenario's ``expect`` thresholds, each on the statistic it
names (``over: median | worst``). Writes ``OUT/summary.json`` and ``OUT/summary.md``. A run that raises
counts as a failure of its scenario. The scans and trajectories are deterministic per seed, so re-running
gives the same numbers except the timing metrics (``scans_per_s``, ``sim_realtime_factor``).
"""
from __future__ import annotations

import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from sim.bench import METRICS_FILE, Check, check_expect, fmt_value, json_safe

__all__ = ["RegressResult", "regress", "SUMMARY_KEYS", "HIGHER_IS_BETTER"]

#: Metrics summarised for every scenario, besides those its ``expect`` names.
SUMMARY_KEYS = ("ate_rmse_m", "ate_max_m", "rpe_trans_rmse_m", "end_drift_m", "length_deviation_m",
                "loops_accepted", "loops_false", "loop_recall", "grid_iou", "grid_precision", "grid_recall",
                "dynamic_ghost_cells", "static_obstacle_recall", "nav_success_rate", "nav_collision_rate",
                "scans_per_s")
#: Metrics where larger is better (their worst value over seeds is the smallest).
HIGHER_IS_BETTER = frozenset({"loop_recall", "loop_precision", "loops_true", "grid_iou", "grid_precision",
                              "grid_recall", "grid_f1", "static_obstacle_recall", "scans_per_s",
                              "sim_realtime_factor", "nav_success_rate"})
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


@dataclass
class RegressResult:
    """Per scenario: the seeds' metrics, their median/worst and the checks; ``passed`` over everything."""

    out: Path
    scenarios: dict
    passed: bool


def _one(job) -> tuple[str, int, dict | None, str | None]:
    path, seed, run_out = job
    from sim.bench import run_bench
    from sim.scenario import load_scenario

    try:
        sc = load_scenario(path)
        res = run_bench(sc, run_out, seed=seed, progress=False, overwrite=True)
        return sc.name, seed, res.metrics, None
    except Exception as exc:  # a failed run is a failed regression, reported with its cause
        return Path(path).stem, seed, None, f"{type(exc).__name__}: {exc}"


def _worst(metric: str, vals: list[float]) -> float:
    if metric in HIGHER_IS_BETTER:
        return min(vals)
    if metric.endswith("deviation_m") or metric.startswith("return_"):  # signed errors
        return max(vals, key=abs)
    return max(vals)


def _stats(metric: str, raw: list) -> dict:
    vals = [float(v) for v in raw if v is not None and not (isinstance(v, float) and math.isnan(v))]
    if not vals:
        return {"median": None, "worst": None, "values": list(raw)}
    return {"median": float(np.median(vals)), "worst": _worst(metric, vals), "values": list(raw)}


def regress(scenarios: list, seeds: list[int], out: str | Path, *, jobs: int = 1, progress: bool = True,
            console=None) -> RegressResult:
    """Run and check every scenario (paths) x seed; see the module doc."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from legosm.io.atomic import atomic_write_text
    from sim.scenario import load_scenario

    console = console or Console(stderr=True)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    loaded = {Path(p): load_scenario(p) for p in scenarios}  # bad files fail before any run starts
    names = {p: sc.name for p, sc in loaded.items()}
    if len(set(names.values())) != len(names):
        raise ValueError("two scenarios share a name; their run folders would collide")
    jobs_list = [(str(p), s, out / names[p] / f"seed{s}") for p in loaded for s in seeds]
    results: dict[tuple[str, int], tuple[dict | None, str | None]] = {}
    t0 = time.perf_counter()
    saved = {k: os.environ.get(k) for k in _THREAD_VARS}
    os.environ.update({k: "1" for k in _THREAD_VARS})  # inherited by the workers: one core per run
    try:
        import multiprocessing as mp

        with ProcessPoolExecutor(max_workers=max(1, jobs), mp_context=mp.get_context("spawn")) as pool, \
                Progress(TextColumn("regress"), BarColumn(), MofNCompleteColumn(), TextColumn("runs"),
                         TextColumn("{task.fields[last]}"), TimeElapsedColumn(), console=console,
                         disable=not progress, transient=True) as bar:
            task = bar.add_task("runs", total=len(jobs_list), last="")
            futures = [pool.submit(_one, j) for j in jobs_list]
            for f in as_completed(futures):
                name, seed, metrics, err = f.result()
                results[(name, seed)] = (metrics, err)
                done = "error" if err else f"ATE {fmt_value(metrics['ate_rmse_m'])} m"
                bar.update(task, advance=1, last=f"{name} seed {seed}: {done}")
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    summary = {}
    for p, sc in loaded.items():
        runs = {s: results[(sc.name, s)] for s in seeds}
        ok_runs = [m for m, e in runs.values() if m is not None]
        errors = {s: e for s, (m, e) in runs.items() if e is not None}
        checks = check_expect(sc.expect, ok_runs) if not errors else \
            [Check(k, th.over, None, "", False) for k, th in sc.expect.items()]
        keys = list(dict.fromkeys([*sc.expect, *SUMMARY_KEYS]))
        summary[sc.name] = {
            "scenario_file": str(p), "seeds": list(seeds), "errors": errors,
            "metrics": {k: _stats(k, [m.get(k) for m in ok_runs]) for k in keys},
            "checks": [asdict(c) for c in checks],
            "passed": not errors and all(c.passed for c in checks)}
    passed = all(v["passed"] for v in summary.values())
    doc = json_safe({"passed": passed, "seeds": list(seeds), "wall_s": time.perf_counter() - t0,
                     "scenarios": summary})
    atomic_write_text(out / "summary.json", json.dumps(doc, indent=1) + "\n")
    atomic_write_text(out / "summary.md", summary_md(doc))
    return RegressResult(out=out, scenarios=doc["scenarios"], passed=passed)


def summary_md(doc: dict) -> str:
    """Markdown tables: per scenario, each metric's median and worst over the seeds, bound and result."""
    lines = [f"# Regression: {'PASS' if doc['passed'] else 'FAIL'}", "",
             f"Seeds {', '.join(map(str, doc['seeds']))}; wall {doc['wall_s']:.0f} s. Metrics as in each run's "
             f"`{METRICS_FILE}`; worst = largest error or smallest recall/precision/IoU/speed.", ""]
    for name, s in doc["scenarios"].items():
        lines += [f"## {name}: {'pass' if s['passed'] else 'FAIL'}", ""]
        for seed, err in (s.get("errors") or {}).items():
            lines.append(f"- seed {seed} failed to run: {err}")
        checks = {c["metric"]: c for c in s["checks"]}
        lines += ["| metric | median | worst | bound | result |", "|---|---|---|---|---|"]
        for k, st in s["metrics"].items():
            c = checks.get(k)
            bound = f"{c['bound']} ({c['over']})" if c else ""
            res = ("pass" if c["passed"] else "**FAIL**") if c else ""
            lines.append(f"| `{k}` | {fmt_value(st['median'])} | {fmt_value(st['worst'])} | {bound} | {res} |")
        lines.append("")
    return "\n".join(lines)
