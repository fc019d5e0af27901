"""Parameter sweeps: scenarios x seeds x SLAM configurations as bench runs, combined and ranked.

A sweep file (YAML, strict; paths relative to the file or absolute)::

    name: keyframes                        # optional; default: the file's stem
    scenarios: [../scenarios/loop_corridor_short.yaml, ../scenarios/narrow_corridor_short.yaml]
    seeds: [0, 1, 2]                       # or a count: 3
    duration_s: 30.0                       # optional: every scenario's duration
    preset: default                        # optional: the base of every configuration (legosm.presets)
    grid:                                  # every combination of these dotted SLAM-config keys
      mapping.keyframe_distance_m: [0.3, 1.0]
      odometry.max_iterations: [10, 25]
    configs:                               # and/or a list of named configurations (x the grid)
      - {name: no-loops, set: {loop.method: none}}
    objective: {metric: ate_rmse_m, over: worst}   # the ranking: a metrics.json key, median | worst
    keep_sequences: false                  # drop each run's simulated scans once it finished (default)

Each configuration's overrides go on top of each scenario's own ``slam:`` block. Every configuration is
validated against every scenario before any run (one line: ``<file>:<line>: <key>: <problem>``).

:func:`run_sweep` writes ``OUT/runs/<config>/<scenario>/seed<k>/`` (bench run folders with ``job.json``; a
folder that already holds the finished run of the same job is reused, so an interrupted sweep resumes),
``OUT/results.csv`` and ``OUT/results.parquet`` (one row per run: configuration, its parameters, scenario, seed,
error, whether the run met its scenario's ``expect``, every summary metric), ``OUT/summary.json`` and
``OUT/summary.md`` (per configuration: median / worst of each metric over seeds and scenarios, the scenarios
whose goals hold over the seeds, the ranking by the objective; per scenario: the objective per configuration),
``OUT/figures/<metric>_vs_<parameter>.png`` (per scenario: median over seeds with the min-max band, a line per
combination of the other parameters), and ``OUT/sweep.yaml`` (the resolved sweep: each configuration's
overrides). Numbers do not depend on the executor (:mod:`sim.bench.executors`); wall times do.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import Field, ValidationError, model_validator

from legosm.errors import ConfigError, LegosmError, ScenarioError
from legosm.metrics.registry import METRICS, badness, summary_keys, timing_keys, worst
from legosm.presets import nested_overrides, preset_names, preset_overrides
from legosm.strict_yaml import (
    Bool,
    Float,
    Int,
    Str,
    StrictModel,
    cross_error,
    first_line,
    format_errors,
    line_of,
    merge_into,
    read_yaml_file,
)
from sim.bench.peers import PEERS

__all__ = ["SweepError", "SweepFile", "SweepConfig", "load_sweep", "run_sweep", "SweepResult"]


class SweepError(LegosmError):
    """A bad sweep file (one line naming the file, line and key)."""


class NamedConfig(StrictModel):
    """One configuration of ``configs:``: a name and dotted SLAM-config overrides."""

    name: Annotated[Str, Field(min_length=1)]
    set: dict[Str, Any] = Field(default_factory=dict)


class Objective(StrictModel):
    """The ranking: a ``metrics.json`` key with a direction, combined over every run by ``over``."""

    metric: Str = "ate_rmse_m"
    over: Literal["median", "worst"] = "worst"

    @model_validator(mode="after")
    def _known(self):
        m = METRICS.get(self.metric)
        if m is None or m.better == "none":
            ranked = ", ".join(k for k, v in METRICS.items() if v.better != "none")
            raise cross_error("metric", f"{self.metric!r} is not a metric with a direction; one of: {ranked}")
        return self


class SweepFile(StrictModel):
    """The sweep file's schema (see the module doc)."""

    name: Str | None = None
    scenarios: Annotated[tuple[Str, ...], Field(min_length=1)]
    seeds: Annotated[tuple[Annotated[Int, Field(ge=0)], ...], Field(min_length=1)] | Annotated[Int, Field(ge=1)]
    duration_s: Annotated[Float, Field(gt=0)] | None = None
    preset: Literal[tuple(preset_names())] | None = None  # type: ignore[valid-type]
    grid: dict[Str, Annotated[tuple[Any, ...], Field(min_length=1)]] = Field(default_factory=dict)
    configs: tuple[NamedConfig, ...] = ()
    objective: Objective = Objective()
    peers: tuple[Literal[PEERS], ...] = ()  # type: ignore[valid-type]
    keep_sequences: Bool = False

    @property
    def seed_list(self) -> list[int]:
        return list(range(self.seeds)) if isinstance(self.seeds, int) else list(self.seeds)


@dataclass(frozen=True)
class SweepConfig:
    """One configuration: ``name`` (its folder), ``params`` (dotted key -> value, the grid's and the named
    config's), ``overrides`` (the nested dict: preset, named config, grid values)."""

    name: str
    params: dict
    overrides: dict


@dataclass
class SweepPlan:
    """A loaded sweep: the file's model, its path, the scenarios (resolved) and the configurations."""

    file: SweepFile
    path: Path
    scenarios: list  # Scenario models, duration applied, seed 0
    configs: list[SweepConfig]

    @property
    def name(self) -> str:
        return self.file.name or self.path.stem


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.=+-]+", "_", text).strip("_") or "config"


def _show(v) -> str:
    return json.dumps(v) if not isinstance(v, str) else v


def _configs(sf: SweepFile) -> list[tuple[str, dict]]:
    """(name, params: dotted key -> value) of every configuration, named configs x grid combinations."""
    keys = list(sf.grid)
    leaves = [k.rsplit(".", 1)[-1] for k in keys]
    short = leaves if len(set(leaves)) == len(leaves) else keys
    named = [(c.name, dict(c.set)) for c in sf.configs] or [("", {})]
    out = []
    for (cname, cset), combo in itertools.product(named, itertools.product(*(sf.grid[k] for k in keys))):
        grid = dict(zip(keys, combo))
        parts = ([cname] if cname else []) + [f"{s}={_show(v)}" for s, v in zip(short, combo)]
        out.append((",".join(parts) or "default", {**cset, **grid}))
    return out


def load_sweep(path) -> SweepPlan:
    """Read and check a sweep file and everything it names; :class:`SweepError` with one line on a problem."""
    from sim.bench.scenario import load_scenario

    path = Path(path)
    label = str(path)
    root, data = read_yaml_file(path, SweepError, what="sweep file",
                                empty="empty sweep file; expected a mapping with at least 'scenarios' and 'seeds'")
    try:
        sf = SweepFile.model_validate(data)
    except ValidationError as exc:
        raise SweepError(format_errors(exc, label, root, [], SweepFile)) from None

    def where(*loc, anchor="value") -> str:
        return f"{label}:{line_of(root, loc, anchor)}" if root is not None else label

    scenarios = []
    for i, rel in enumerate(sf.scenarios):
        p = Path(rel).expanduser()
        p = p if p.is_absolute() else path.resolve().parent / p
        over = {"duration_s": sf.duration_s} if sf.duration_s is not None else None
        try:
            scenarios.append(load_scenario(p, over))
        except ScenarioError as exc:
            raise SweepError(f"{where('scenarios', i)}: scenarios[{i}]: {first_line(str(exc))}") from None
    names = [s.name for s in scenarios]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SweepError(f"{where('scenarios')}: scenarios: two scenarios named {dup[0]!r}; their run folders "
                         f"would collide")
    base = preset_overrides(sf.preset) if sf.preset else {}
    configs, seen = [], {}
    for key, values in sf.grid.items():  # each value alone first: the error names its line
        for i, v in enumerate(values):
            _check(base, {key: v}, scenarios, f"{where('grid', key, i)}: grid: {key}[{i}]")
    for j, c in enumerate(sf.configs):
        _check(base, c.set, scenarios, f"{where('configs', j, 'set', anchor='key')}: configs[{j}] ({c.name})")
    for name, params in _configs(sf):
        tree = _check(base, params, scenarios, f"{label}: configuration {name}")
        folder = _slug(name)
        if len(folder) > 100 or folder in seen:
            folder = folder[:80] + "-" + hashlib.sha256(name.encode()).hexdigest()[:8]
        seen[folder] = name
        configs.append(SweepConfig(folder, params, tree))
    return SweepPlan(sf, path, scenarios, configs)


def _nested(flat: dict, where: str) -> dict:
    try:
        return nested_overrides(flat)
    except ConfigError as exc:
        raise SweepError(f"{where}: {exc}") from None


def _check(base: dict, flat: dict, scenarios, where: str) -> dict:
    """The nested overrides ``base`` + ``flat`` (dotted keys), checked to give a valid SLAM config with every
    scenario's ``slam:``."""
    tree = json.loads(json.dumps(base))  # a deep copy
    merge_into(tree, _nested(flat, where))
    for sc in scenarios:
        try:
            sc.slam_config(tree, source=where)
        except ConfigError as exc:
            raise SweepError(first_line(str(exc))) from None
    return tree


# ----------------------------------------------------------------------------------------------------------
# Running


@dataclass
class SweepResult:
    """The written sweep: its folder, the result rows, the per-configuration summary (ranked) and counts."""

    out: Path
    rows: list[dict]
    ranking: list[dict]
    computed: int
    reused: int
    errors: int
    wall_s: float


def _jobs(plan: SweepPlan, out: Path):
    from sim.bench.executors import BULKY, BenchJob

    prune = () if plan.file.keep_sequences else BULKY
    jobs = []
    for cfg in plan.configs:
        for sc in plan.scenarios:
            for s in plan.file.seed_list:
                jobs.append(BenchJob(sc.model_copy(update={"seed": s}), str(out / "runs" / cfg.name / sc.name /
                                                                          f"seed{s}"),
                                     tuple(plan.file.peers), cfg.overrides or None, tag=cfg.name, prune=prune))
    jobs.sort(key=lambda j: -j.scenario.duration_s)  # longest first: the pool ends together
    return jobs


def run_sweep(sweep, out, *, engine: str = "process", jobs: int = 1, address: str | None = None,
              max_retries: int = 3, progress: bool = True, console=None, force: bool = False) -> SweepResult:
    """Run the sweep (a path or a :class:`SweepPlan`) into ``out``; see the module doc. Runs already finished
    in ``out`` are reused unless ``force``."""
    from rich.console import Console

    from legosm.io.atomic import atomic_write_text
    from sim.bench.executors import finished_metrics, make_executor, run_with_progress

    plan = sweep if isinstance(sweep, SweepPlan) else load_sweep(sweep)
    executor = make_executor(engine, jobs, address, max_retries)  # a bad choice fails before anything is written
    console = console or Console(stderr=True, soft_wrap=True)  # a log line per run is not wrapped
    out = Path(out)
    all_jobs = _jobs(plan, out)
    results, todo = {}, []
    for j in all_jobs:
        m = None if force else finished_metrics(j)
        if m is not None:
            results[j.out] = (m, None)
        else:
            todo.append(j)
    t0 = time.perf_counter()
    recovered = 0
    obj = plan.file.objective.metric
    if todo:
        with executor as ex:
            header = (f"sweep {plan.name}: {len(all_jobs)} runs ({len(plan.configs)} configurations x "
                      f"{len(plan.scenarios)} scenarios x {len(plan.file.seed_list)} seeds), "
                      f"{len(all_jobs) - len(todo)} already finished; {ex.describe()}")
            for r in run_with_progress(ex, todo, label="sweep", console=console, progress=progress, header=header,
                                       done=lambda r: f"error: {r.error[:80]}" if r.error
                                       else f"{obj} {_fmt(r.metrics.get(obj))}"):
                recovered += r.recovered
                results[r.job.out] = (r.metrics, r.error)
    wall = time.perf_counter() - t0
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "sweep.yaml", _resolved_yaml(plan))
    rows = _rows(plan, all_jobs, results)
    ranking, per_scenario = _summarise(plan, rows)
    _write_tables(out, rows)
    figures = _figures(out, plan, rows)
    doc = {"name": plan.name, "sweep_file": str(plan.path), "engine": engine, "wall_s": wall,
           "runs": len(all_jobs), "computed": len(todo), "reused": len(all_jobs) - len(todo),
           "recovered_attempts": recovered, "errors": sum(1 for r in rows if r["error"]),
           "objective": plan.file.objective.model_dump(), "ranking": ranking, "scenarios": per_scenario,
           "figures": figures}
    from sim.bench.run import json_safe

    atomic_write_text(out / "summary.json", json.dumps(json_safe(doc), indent=1) + "\n")
    atomic_write_text(out / "summary.md", summary_md(doc, plan))
    return SweepResult(out, rows, ranking, len(todo), len(all_jobs) - len(todo), doc["errors"], wall)


def _resolved_yaml(plan: SweepPlan) -> str:
    doc = {"name": plan.name, "sweep_file": str(plan.path), "scenarios": [s.name for s in plan.scenarios],
           "seeds": plan.file.seed_list, "duration_s": plan.file.duration_s,
           "objective": plan.file.objective.model_dump(),
           "configs": [{"name": c.name, "params": c.params, "overrides": c.overrides} for c in plan.configs]}
    return "# resolved sweep\n" + yaml.safe_dump(doc, sort_keys=False)


def _metric_keys(plan: SweepPlan) -> list[str]:
    keys = [plan.file.objective.metric, *summary_keys()]
    for sc in plan.scenarios:
        keys += list(sc.expect)
    return list(dict.fromkeys([*keys, "wall_s"]))


def _rows(plan: SweepPlan, jobs, results) -> list[dict]:
    """One row per run: configuration, parameters, scenario, seed, error, goals met, metrics (by job order:
    configuration, scenario, seed)."""
    from sim.bench.run import check_expect

    keys = _metric_keys(plan)
    by_cfg = {c.name: c for c in plan.configs}
    order = {c.name: i for i, c in enumerate(plan.configs)}
    by_name = {s.name: s for s in plan.scenarios}
    rows = []
    for j in sorted(jobs, key=lambda j: (order[j.tag], j.scenario.name, j.scenario.seed)):
        m, err = results.get(j.out, (None, "not run"))
        sc = by_name[j.scenario.name]
        row = {"config": j.tag, **{f"param.{k}": _cell(v) for k, v in by_cfg[j.tag].params.items()},
               "scenario": sc.name, "seed": j.scenario.seed, "error": err or "",
               "goals_met": (all(c.passed for c in check_expect(sc.expect, [m])) if sc.expect else None)
               if m is not None else False}
        for k in keys:
            v = (m or {}).get(k)
            row[k] = float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None
        rows.append(row)
    return rows


def _cell(v):
    return v if isinstance(v, (int, float, str, bool)) or v is None else json.dumps(v)


def _finite(vals) -> list[float]:
    return [float(v) for v in vals if v is not None and not (isinstance(v, float) and math.isnan(v))]


def _stat(metric: str, vals, over: str):
    vals = _finite(vals)
    if not vals:
        return None
    return float(np.median(vals)) if over == "median" else worst(metric, vals)


def _summarise(plan: SweepPlan, rows: list[dict]) -> tuple[list[dict], dict]:
    """(ranking: per configuration, best objective first; per scenario: objective per configuration)."""
    from sim.bench.run import check_expect

    obj = plan.file.objective
    keys = _metric_keys(plan)
    ranking = []
    for c in plan.configs:
        mine = [r for r in rows if r["config"] == c.name]
        ok = [r for r in mine if not r["error"]]
        goals = {}
        for sc in plan.scenarios:
            runs = [r for r in ok if r["scenario"] == sc.name]
            n_seeds = len(plan.file.seed_list)
            goals[sc.name] = bool(sc.expect) and len(runs) == n_seeds and \
                all(ch.passed for ch in check_expect(sc.expect, runs))
        ranking.append({
            "config": c.name, "params": c.params, "runs": len(mine), "errors": len(mine) - len(ok),
            "objective": _stat(obj.metric, [r[obj.metric] for r in ok], obj.over) if len(ok) == len(mine) else None,
            "scenarios_meeting_goals": sum(goals.values()),
            "scenarios_with_goals": sum(1 for sc in plan.scenarios if sc.expect),
            "goals": goals,
            "metrics": {k: {"median": _stat(k, [r[k] for r in ok], "median"),
                            "worst": _stat(k, [r[k] for r in ok], "worst")} for k in keys}})
    ranking.sort(key=lambda e: (e["objective"] is None,
                                badness(obj.metric, e["objective"]) if e["objective"] is not None else 0.0,
                                -e["scenarios_meeting_goals"]))
    for i, e in enumerate(ranking, 1):
        e["rank"] = i
    per_scenario = {}
    for sc in plan.scenarios:
        per_scenario[sc.name] = {c.name: {st: _stat(obj.metric, [r[obj.metric] for r in rows if r["config"] == c.name
                                                                and r["scenario"] == sc.name and not r["error"]], st)
                                          for st in ("median", "worst")} for c in plan.configs}
    return ranking, per_scenario


def _write_tables(out: Path, rows: list[dict]) -> None:
    import pandas as pd

    from legosm.io.atomic import atomic_write_bytes, atomic_write_text

    df = pd.DataFrame(rows)
    atomic_write_text(out / "results.csv", df.to_csv(index=False))
    try:
        import io

        buf = io.BytesIO()
        df.to_parquet(buf, index=False)
        atomic_write_bytes(out / "results.parquet", buf.getvalue())
    except ImportError:  # pyarrow missing: the CSV holds the same
        pass


def _fmt(v) -> str:
    from sim.bench.run import fmt_value

    return fmt_value(v)


def _figures(out: Path, plan: SweepPlan, rows: list[dict]) -> list[str]:
    """``figures/<metric>_vs_<param>.png`` per grid parameter (numeric or not) and ranked metric."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from legosm.io.atomic import atomic_write_bytes

    params = list(plan.file.grid) or ["config"]
    metrics = list(dict.fromkeys([plan.file.objective.metric, "ate_rmse_m", "rpe_trans_pct", "scans_per_s"]))
    metrics = [m for m in metrics if any(r.get(m) is not None for r in rows)]
    written = []
    (out / "figures").mkdir(exist_ok=True)
    scen = [s.name for s in plan.scenarios]
    for metric in metrics:
        for p in params:
            col = "config" if p == "config" else f"param.{p}"
            others = [f"param.{q}" for q in plan.file.grid if q != p] + (["config"] if plan.file.configs and p !=
                                                                        "config" else [])
            xs = list(dict.fromkeys(r[col] for r in rows))
            numeric = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in xs)
            ncol = min(3 if len(scen) <= 9 else 5, len(scen))
            nrow = math.ceil(len(scen) / ncol)
            fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.2 * nrow), squeeze=False)
            for ax, name in zip(axes.flat, scen):
                mine = [r for r in rows if r["scenario"] == name and not r["error"]]
                groups = sorted({tuple(str(r[o]) for o in others) for r in mine})
                for g in groups:
                    sel = [r for r in mine if tuple(str(r[o]) for o in others) == g]
                    pts = []
                    for x in xs:
                        v = _finite(r[metric] for r in sel if r[col] == x)
                        if v:
                            pts.append((x, np.median(v), min(v), max(v)))
                    if not pts:
                        continue
                    px = [q[0] for q in pts] if numeric else [xs.index(q[0]) for q in pts]
                    lab = ", ".join(f"{o.removeprefix('param.').rsplit('.', 1)[-1]}={v}" for o, v in zip(others, g))
                    ax.plot(px, [q[1] for q in pts], "o-", label=lab or None)
                    ax.fill_between(px, [q[2] for q in pts], [q[3] for q in pts], alpha=0.15)
                ax.set_title(name, fontsize=9)
                ax.set_xlabel(p.rsplit(".", 1)[-1], fontsize=8)
                ax.set_ylabel(metric, fontsize=8)
                if not numeric:
                    ax.set_xticks(range(len(xs)), [str(x) for x in xs], rotation=30, fontsize=7)
                if len(groups) > 1:
                    ax.legend(fontsize=6)
                ax.grid(alpha=0.3)
            for ax in list(axes.flat)[len(scen):]:
                ax.axis("off")
            fig.suptitle(f"{metric} vs {p} (median over seeds, band: min-max)", fontsize=10)
            fig.tight_layout(rect=(0, 0, 1, 0.97))  # room for the title
            import io

            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=90)
            plt.close(fig)
            rel = f"figures/{_slug(metric)}_vs_{_slug(p.rsplit('.', 1)[-1])}.png"
            atomic_write_bytes(out / rel, buf.getvalue())
            written.append(rel)
    return written


def summary_md(doc: dict, plan: SweepPlan) -> str:
    """The sweep's report: the ranking, per-configuration medians / worsts, per-scenario objective, figures."""
    obj = doc["objective"]
    lines = [f"# Sweep `{doc['name']}`", "",
             f"{doc['runs']} runs ({len(plan.configs)} configurations x {len(plan.scenarios)} scenarios x seeds "
             f"{', '.join(map(str, plan.file.seed_list))}"
             + (f", every scenario cut to {plan.file.duration_s:g} s" if plan.file.duration_s else "")
             + f"); {doc['computed']} computed, {doc['reused']} reused, {doc['errors']} failed; engine "
             f"`{doc['engine']}`, wall {doc['wall_s']:.0f} s.", "",
             f"Ranking by `{obj['metric']}` ({obj['over']} over every seed and scenario; "
             f"{METRICS[obj['metric']].better} is better). *Goals*: scenarios whose `expect` holds over the seeds.",
             "", "| rank | configuration | " + f"{obj['metric']} ({obj['over']}) | goals | errors |",
             "|---|---|---|---|---|"]
    for e in doc["ranking"]:
        lines.append(f"| {e['rank']} | `{e['config']}` | {_fmt(e['objective'])} | "
                     f"{e['scenarios_meeting_goals']}/{e['scenarios_with_goals']} | {e['errors']} |")
    keys = [k for k in _metric_keys(plan) if k not in timing_keys() or k == "scans_per_s"]
    keys = [k for k in keys if any(e["metrics"][k]["median"] is not None for e in doc["ranking"])]
    lines += ["", "## Per configuration: median / worst over seeds and scenarios", "",
              "| metric | " + " | ".join(f"`{e['config']}`" for e in doc["ranking"]) + " |",
              "|---|" + "---|" * len(doc["ranking"])]
    for k in keys:
        lines.append(f"| `{k}` | " + " | ".join(f"{_fmt(e['metrics'][k]['median'])} / {_fmt(e['metrics'][k]['worst'])}"
                                               for e in doc["ranking"]) + " |")
    lines += ["", f"## Per scenario: `{obj['metric']}` median / worst over seeds", "",
              "| scenario | " + " | ".join(f"`{e['config']}`" for e in doc["ranking"]) + " |",
              "|---|" + "---|" * len(doc["ranking"])]
    for name, per in doc["scenarios"].items():
        lines.append(f"| {name} | " + " | ".join(
            f"{_fmt(per[e['config']]['median'])} / {_fmt(per[e['config']]['worst'])}"
            + ("" if e["goals"].get(name) or not next(s for s in plan.scenarios if s.name == name).expect
               else " (goals missed)") for e in doc["ranking"]) + " |")
    if doc["figures"]:
        lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in doc["figures"]]
    return "\n".join(lines) + "\n"
