"""Multi-seed regressions: every scenario x seed as a bench run, metrics combined per seed set, checked.

``regress(scenarios, seeds, out, jobs)`` runs :func:`sim.bench.run.run_bench` for each (scenario, seed) into
``OUT/<scenario>/seed<k>/`` on an executor of :mod:`sim.bench.executors` (``jobs`` local worker processes, one
thread each, or Ray tasks), then per scenario and metric
takes the median and the worst value over the seeds ("worst" = the largest error, or the smallest
recall / precision / IoU / speed) and checks the scenario's ``expect`` thresholds, each on the statistic it
names (``over: median | worst``). Writes ``OUT/summary.json`` and ``OUT/summary.md``. A run that raises
counts as a failure of its scenario. The scans and trajectories are deterministic per seed, so re-running
gives the same numbers except the timing metrics (``scans_per_s``, ``sim_realtime_factor``).

``expect`` states goals (what a user needs); regression detection against the last measured state is a
separate check: ``baseline=`` a stored summary (``write_baseline=`` writes one, format ``legosm-baseline/1``;
a ``summary.json`` works too). A metric **regresses** when its median or its worst over the seeds is worse
than the baseline's by more than its tolerance, the largest of: the baseline's seed-to-seed spread (sample
standard deviation of the per-seed values), the metric's absolute noise margin and its relative margin times
the baseline value (:data:`NOISE_MARGINS`, default 0 and 5 %). Timing metrics are not compared (machine
dependent). "Worse" follows each metric's direction in :mod:`legosm.metrics.registry`; signed errors compare by
magnitude.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from legosm.errors import LegosmError
from legosm.metrics.registry import METRICS, badness, higher_is_better, summary_keys, timing_keys, worst
from sim.bench.executors import BenchJob, make_executor, run_with_progress
from sim.bench.run import METRICS_FILE, Check, check_expect, fmt_value, json_safe
from sim.bench.scenario import load_scenario

__all__ = ["RegressResult", "Regression", "regress", "compare_baseline", "baseline_doc", "SUMMARY_KEYS",
           "HIGHER_IS_BETTER", "NOISE_MARGINS", "BASELINE_FORMAT"]

BASELINE_FORMAT = "legosm-baseline/1"
#: metric -> (absolute margin, relative margin) of the baseline comparison; others: (0, 0.05).
NOISE_MARGINS = {k: m.noise for k, m in METRICS.items()}
#: Metrics never compared against a baseline (they measure the machine, not the SLAM).
TIMING_KEYS = timing_keys()
#: Metrics summarised for every scenario, besides those its ``expect`` names.
SUMMARY_KEYS = summary_keys()
#: Metrics where larger is better (their worst value over seeds is the smallest).
HIGHER_IS_BETTER = higher_is_better()


@dataclass
class RegressResult:
    """Per scenario: the seeds' metrics, their median/worst and the checks; ``passed`` over everything."""

    out: Path
    scenarios: dict
    passed: bool
    regressions: list = None  # Regression rows against the baseline (empty without one)

    def __post_init__(self):
        self.regressions = list(self.regressions or [])


@dataclass(frozen=True)
class Regression:
    """One metric of one scenario worse than the baseline by more than its tolerance."""

    scenario: str
    metric: str
    stat: str  # 'median' or 'worst'
    value: float
    baseline: float
    tolerance: float

    def line(self) -> str:
        return (f"{self.scenario}: {self.metric} {self.stat} = {fmt_value(self.value)}, baseline "
                f"{fmt_value(self.baseline)} (tolerance {fmt_value(self.tolerance)})")


_badness = badness


def _finite(vals) -> list[float]:
    return [float(v) for v in vals or () if v is not None and not (isinstance(v, float) and math.isnan(v))]


def compare_baseline(doc: dict, base: dict) -> list[Regression]:
    """Regressions of summary ``doc`` against baseline ``base`` (see the module doc); scenarios or metrics
    missing from either side are not compared."""
    out = []
    for name, s in doc.get("scenarios", {}).items():
        b = base.get("scenarios", {}).get(name)
        if not b:
            continue
        for metric, st in s.get("metrics", {}).items():
            bst = b.get("metrics", {}).get(metric)
            if metric in TIMING_KEYS or not bst:
                continue
            bvals = _finite(bst.get("values"))
            spread = float(np.std(bvals, ddof=1)) if len(bvals) > 1 else 0.0
            abs_m, rel_m = NOISE_MARGINS.get(metric, (0.0, 0.05))
            for stat in ("median", "worst"):
                v, bv = st.get(stat), bst.get(stat)
                if v is None or bv is None:
                    continue
                tol = max(spread, abs_m, rel_m * abs(bv))
                if _badness(metric, v) - _badness(metric, bv) > tol + 1e-12:
                    out.append(Regression(name, metric, stat, float(v), float(bv), tol))
    return out


def baseline_doc(doc: dict) -> dict:
    """The baseline file content of a regression summary: seeds and per-scenario metric statistics."""
    return {"format": BASELINE_FORMAT, "seeds": doc.get("seeds"),
            "scenarios": {n: {"metrics": s["metrics"]} for n, s in doc.get("scenarios", {}).items()}}


def load_baseline(path) -> dict:
    """A baseline (or summary.json) file; one-line errors naming the file."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise LegosmError(f"{path}: no such baseline file") from None
    except (OSError, ValueError) as exc:
        raise LegosmError(f"{path}: not a JSON baseline ({exc})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("scenarios"), dict):
        raise LegosmError(f"{path}: field 'scenarios': expected a mapping of scenario -> metrics "
                          f"(a {BASELINE_FORMAT} file or a regress summary.json)")
    return doc


_worst = worst


def _stats(metric: str, raw: list) -> dict:
    vals = [float(v) for v in raw if v is not None and not (isinstance(v, float) and math.isnan(v))]
    if not vals:
        return {"median": None, "worst": None, "values": list(raw)}
    return {"median": float(np.median(vals)), "worst": _worst(metric, vals), "values": list(raw)}


def regress(scenarios: list, seeds: list[int], out: str | Path, *, jobs: int = 1, progress: bool = True,
            console=None, peers: tuple = (), slam_overrides: dict | None = None, baseline=None,
            write_baseline=None, engine: str = "process", address: str | None = None,
            max_retries: int = 3) -> RegressResult:
    """Run and check every scenario (paths) x seed; see the module doc. ``peers`` run in every bench run;
    ``slam_overrides`` (nested dict) changes the SLAM config of every run; ``baseline`` (path) compares;
    ``write_baseline`` (path) stores this regression as a baseline. ``engine`` / ``address`` / ``max_retries``
    choose where the runs execute (:mod:`sim.bench.executors`: ``jobs`` local processes, or Ray)."""
    from rich.console import Console

    from legosm.io.atomic import atomic_write_text

    console = console or Console(stderr=True, soft_wrap=True)  # a log line per run is not wrapped
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    loaded = {Path(p): load_scenario(p) for p in scenarios}  # bad files fail before any run starts
    base = load_baseline(baseline) if baseline is not None else None
    names = {p: sc.name for p, sc in loaded.items()}
    if len(set(names.values())) != len(names):
        raise ValueError("two scenarios share a name; their run folders would collide")
    for sc in loaded.values():  # the scenario's slam: block and the overrides together, before any run
        sc.slam_config(slam_overrides)
    jobs_list = [BenchJob(sc.model_copy(update={"seed": s}), str(out / sc.name / f"seed{s}"), tuple(peers),
                          slam_overrides or None) for sc in loaded.values() for s in seeds]
    results: dict[tuple[str, int], tuple[dict | None, str | None]] = {}
    t0 = time.perf_counter()
    with make_executor(engine, jobs, address, max_retries) as ex:
        for r in run_with_progress(ex, jobs_list, label="regress", console=console, progress=progress,
                                   header=f"regress: {len(jobs_list)} runs on {ex.describe()}",
                                   done=lambda r: "error" if r.error else f"ATE {fmt_value(r.metrics['ate_rmse_m'])} m"):
            results[(r.job.scenario.name, r.job.scenario.seed)] = (r.metrics, r.error)
    summary = {}
    for p, sc in loaded.items():
        runs = {s: results[(sc.name, s)] for s in seeds}
        ok_runs = [m for m, e in runs.values() if m is not None]
        errors = {s: e for s, (m, e) in runs.items() if e is not None}
        checks = check_expect(sc.expect, ok_runs) if not errors else \
            [Check(k, th.over, None, "", False) for k, th in sc.expect.items()]
        keys = list(dict.fromkeys([*sc.expect, *SUMMARY_KEYS, *(f"peer_{n}_ate_rmse_m" for n in peers)]))
        summary[sc.name] = {
            "scenario_file": str(p), "seeds": list(seeds), "errors": errors,
            "metrics": {k: _stats(k, [m.get(k) for m in ok_runs]) for k in keys},
            "checks": [asdict(c) for c in checks],
            "passed": not errors and all(c.passed for c in checks)}
    passed = all(v["passed"] for v in summary.values())
    doc = json_safe({"passed": passed, "seeds": list(seeds), "wall_s": time.perf_counter() - t0,
                     "slam_overrides": slam_overrides or {}, "peers": list(peers), "scenarios": summary})
    regressions = compare_baseline(doc, base) if base is not None else []
    if base is not None:
        doc["baseline"] = {"file": str(baseline), "regressions": [asdict(r) for r in regressions]}
    atomic_write_text(out / "summary.json", json.dumps(doc, indent=1) + "\n")
    atomic_write_text(out / "summary.md", summary_md(doc))
    if write_baseline is not None:
        Path(write_baseline).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(Path(write_baseline), json.dumps(baseline_doc(doc), indent=1) + "\n")
    return RegressResult(out=out, scenarios=doc["scenarios"], passed=passed, regressions=regressions)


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
    if "baseline" in doc:
        regs = doc["baseline"]["regressions"]
        lines += [f"## Baseline `{doc['baseline']['file']}`: {len(regs)} regression(s)", ""]
        lines += [f"- {Regression(**r).line()}" for r in regs] or ["- none: no metric worse than its tolerance"]
        lines.append("")
    return "\n".join(lines)
