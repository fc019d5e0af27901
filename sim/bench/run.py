"""One bench run end to end: simulate -> SLAM -> map products -> truth -> metrics -> report (ARCHITECTURE §6).

``run_bench(scenario, OUT)`` writes the folder ``OUT`` (under a temporary name, renamed when complete):

* everything of a ``legosm slam`` run (§5): trajectory.tum, odometry.tum, loops.csv, scans.csv, timing.json,
  config.yaml, map.pcd, octomap.bt, grid.yaml/.pgm, map_keyframes.npz; the SLAM is anchored at the true
  first pose (``--initial-pose gt``), so its outputs are in the world frame;
* ``sequence/`` (the simulated scans), ``ground_truth.tum``, ``truth_grid.yaml/.pgm`` (the world's grid in the
  map's height band and resolution), ``truth_loops.csv`` (scan pairs < 3 m and > 30 s apart);
* ``metrics.json`` (flat, SI units; keys below), ``report.md`` with ``trajectory.png``, ``errors.png`` and
  ``grid.png``; ``run.rrd`` with ``rerun``; ``peer_<name>.tum`` per peer.

Metrics (see :func:`run_metrics`): the trajectory keys of
:func:`legosm.metrics.trajectory.trajectory_metrics` (ATE after SE(3) Umeyama alignment as ``evo_ape -a``,
unaligned ATE, RPE over 1 scan, lengths, end drift, return-to-start components, KITTI protocol);
``odometry_ate_rmse_m``; the loop scores of :func:`legosm.metrics.loops.score_loops`; ``scans_per_s``
(SLAM, one process) and ``sim_realtime_factor``; the map scores of :mod:`sim.truth.map_scoring` for the map rebuilt
from the run's map keyframes after the trajectory's SE(3) alignment (the transform comes from the
trajectory, never the map: ``grid_iou grid_precision grid_recall grid_f1 dynamic_ghost_cells
static_obstacle_recall`` and ``dimensions``), the same for the map as built (``*_as_built``), and
``bytes_raw_cloud bytes_pcd bytes_octomap bytes_grid`` (Table 5); ``nav_*`` (:func:`nav_metrics`: the A* +
pure-pursuit navigator on the built grid as written, 50 episodes, collisions judged on the truth grid); the
``faults`` section (:func:`fault_metrics`, the clean twin's ``ate_vs_clean``). A product the run did not make (maps
disabled, no revisit to recall) is ``null``, never invented; a threshold on a ``null`` metric fails.

``expect`` thresholds of the scenario are checked with :func:`check_expect`; ``legosm-bench run`` exits 1
when one fails, naming the metric, its value and the bound.
"""
from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from legosm.errors import LegosmError
from legosm.io.pcd import pcd_bytes
from legosm.metrics.registry import REPORT_SECTIONS, section_keys
from sim.bench.peers import run_peer
from sim.bench.recording import write_recording
from sim.bench.report import plot_errors, plot_grid, plot_trajectory
from sim.bench.scenario import load_scenario
from sim.bench.simulate import simulate
from sim.nav.evaluate import evaluate_baseline
from sim.truth.dynamic_scoring import plot_dynamic_filters, score_dynamic_filters
from sim.truth.loops import true_loop_pairs
from sim.truth.map_scoring import aligned_products, map_truth, score_maps, storage_bytes

__all__ = ["Check", "BenchResult", "run_bench", "run_metrics", "dynamic_metrics", "check_expect", "report_md",
           "fmt_value", "json_safe", "METRICS_FILE"]

METRICS_FILE = "metrics.json"
ALIGNMENT_NOTE = "SE(3) Umeyama alignment of the trajectory onto the truth, as evo_ape -a"


@dataclass(frozen=True)
class Check:
    """One ``expect`` threshold against one metric (``value``: the run's value, or the seeds' median/worst)."""

    metric: str
    over: str
    value: float | None
    bound: str
    passed: bool
    values: tuple = ()

    def line(self) -> str:
        v = "missing" if self.value is None else fmt_value(self.value)
        return f"{self.metric} = {v} ({self.over}), bound {self.bound}: {'pass' if self.passed else 'FAIL'}"


@dataclass
class BenchResult:
    """A finished bench run: its folder, metrics and the scenario's checks."""

    out: Path
    metrics: dict
    checks: list[Check] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)


def fmt_value(v) -> str:
    """A metric value for tables: ints as is, floats to 4 significant digits, None as a dash."""
    if v is None:
        return "—"
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    v = float(v)
    if math.isnan(v):
        return "nan"
    if v != 0 and (abs(v) >= 1e5 or abs(v) < 1e-3):
        return f"{v:.3g}"
    return f"{v:.4g}" if abs(v) < 10 else f"{v:.1f}"


def _signed(v) -> str:
    return "—" if v is None else f"{v:+.3f}"


def json_safe(v):
    """JSON-safe: numpy scalars to Python, NaN/inf to None."""
    if isinstance(v, dict):
        return {k: json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_safe(x) for x in v]
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return None if not math.isfinite(float(v)) else float(v)
    return v


# --- expect -------------------------------------------------------------------------------------------------------

def _bound_text(th) -> str:
    parts = []
    if th.min is not None:
        parts.append(f">= {fmt_value(th.min)}")
    if th.max is not None:
        parts.append(f"<= {fmt_value(th.max)}")
    return " and ".join(parts)


def check_expect(expect: dict, runs: list[dict]) -> list[Check]:
    """Check each threshold of ``expect`` (metric -> :class:`sim.bench.scenario.Threshold`) over the metrics of ``runs``
    (one dict per seed). A metric missing or null in any run fails."""
    checks = []
    for metric, th in expect.items():
        raw = [r.get(metric) for r in runs]
        if not raw or any(v is None or (isinstance(v, float) and math.isnan(v)) for v in raw):
            checks.append(Check(metric, th.over, None, _bound_text(th), False, tuple(raw)))
            continue
        vals = [float(v) for v in raw]
        checks.append(Check(metric, th.over, th.judged(vals, metric), _bound_text(th), bool(th.passes(vals, metric)),
                            tuple(vals)))
    return checks


# --- scoring ------------------------------------------------------------------------------------------------------

def _loop_metrics(loops_csv: Path, gt, rows_of_scan: np.ndarray, true_stamps: np.ndarray
                  ) -> tuple[dict, np.ndarray, object]:
    """Loops scored against ``gt`` (one pose per trajectory row); ``rows_of_scan`` maps the source scan indices
    of loops.csv to rows, ``true_stamps`` (per row) time the truth loop pairs."""
    from dataclasses import replace

    from legosm.io.loops import read_loops_csv
    from legosm.metrics.loops import score_loops

    loops = read_loops_csv(loops_csv)
    loops = replace(loops, query_scan=rows_of_scan[loops.query_scan], match_scan=rows_of_scan[loops.match_scan])
    pairs = true_loop_pairs(true_stamps, gt.positions_xyz)
    score = score_loops(loops, gt, pairs.query_scans)
    return score.as_dict(), score.per_loop_true, (loops, pairs)


def truth_of_run(seq, slam_result):
    """(truth per trajectory row at the SLAM's stamps, true stamps per row, row of each source scan (-1: not
    processed)). Without faults that is the sequence's ground truth; with them every row takes the true pose of
    the source scan it came from (the ingest may have reordered, dropped or rebased scans)."""
    from legosm.types import Trajectory

    est = slam_result.trajectory
    idx = slam_result.source_index
    if idx is None:
        idx = np.arange(len(est))
    rows = np.full(len(seq), -1, dtype=np.int64)
    rows[idx] = np.arange(len(idx))
    return Trajectory(est.stamps, seq.true_poses()[idx]), np.asarray(seq.true_stamps)[idx], rows


def run_metrics(seq, slam_result, out: Path, sim_summary=None, truth=None) -> tuple[dict, dict]:
    """(metrics.json dict, artefacts for the figures) of a finished SLAM run on a simulated sequence."""
    from legosm.metrics.trajectory import ate, trajectory_metrics

    est = slam_result.trajectory
    if seq.ground_truth is None:
        raise LegosmError(f"{seq.path}: the sequence has no ground_truth.tum: a bench run needs truth")
    gt, true_stamps, rows = truth_of_run(seq, slam_result)
    m: dict = {"alignment": ALIGNMENT_NOTE}
    m.update(trajectory_metrics(gt, est))
    m["odometry_ate_rmse_m"] = ate(gt, slam_result.odometry).rmse
    L = gt.path_length()
    m["odometry_length_error_pct"] = 100.0 * abs(slam_result.odometry.path_length() - L) / L if L > 0 else None
    loop_m, loop_true, (loops, pairs) = _loop_metrics(out / "loops.csv", gt, rows, true_stamps)
    m.update(loop_m)
    m["truth_loop_pairs"] = len(pairs)
    m["scans"] = len(seq)
    m["scans_per_s"] = float(slam_result.timing.get("scans_per_s", 0.0))
    m["sim_realtime_factor"] = float(sim_summary.realtime_factor) if sim_summary is not None else None
    art = {"loops": loops, "loop_true": loop_true, "pairs": pairs, "gt": gt}
    m.update(fault_metrics(seq, slam_result))
    m.update(_map_metrics(seq, slam_result, out, truth, art, gt))
    return m, art


def fault_metrics(seq, slam_result) -> dict:
    """The ``faults`` section: what the sequence's faults did (``faults.yaml``) and what the SLAM counted."""
    c = slam_result.counters
    counts = (seq.faults or {}).get("counts", {})
    m = {k: None for k in section_keys("faults")}
    # the counters of the same name, and those the pipeline and the ingest name otherwise
    m.update({k: c[k] for k in m if k in c})
    m.update({k: c[src] for k, src in _FAULT_COUNTERS.items() if src in c})
    m.update({"fault_scans_lost": int(counts.get("drop", 0) + counts.get("drop_burst", 0)),
              "fault_bumps": len((seq.faults or {}).get("faults", {}).get("bumps", [])),
              "ingest_dropped": sum(c.get(f"ingest_dropped_{k}", 0) for k in ("late", "duplicate", "bad_stamp"))})
    m["fault_events"] = counts
    return m


#: faults-section metric <- SLAM counter, where the names differ
_FAULT_COUNTERS = {"stamp_gaps": "ingest_stamp_gaps", "stamp_jitter_ms_p95": "ingest_stamp_jitter_ms_p95",
                   "scans_skipped": "skipped_scans"}


_MAP_KEYS = tuple(section_keys("map"))


def _map_metrics(seq, slam_result, out: Path, truth, art: dict, gt) -> dict:

    m = {k: None for k in _MAP_KEYS}
    m.update({f"{k}_as_built": None for k in _MAP_KEYS})
    m.update({k: None for k in section_keys("dynamic")})
    m.update(storage_bytes(out))
    m["bytes_raw_cloud"] = pcd_bytes(slam_result.counters.get("points_in", 0))
    m["dimensions"] = {}
    m["dimension_error_max_m"] = None
    m["dimensions_unmeasured"] = None
    products = slam_result.maps
    if products is None:
        return m
    cfg = slam_result.config.maps
    if truth is None:
        truth = map_truth(seq, cfg.grid.band_m, cfg.grid.resolution_m, products.keyframes, cfg.max_range_m,
                          slam_result.config.projection.min_range_m)
    art["truth"] = truth
    t0 = time.perf_counter()
    aligned = aligned_products(products.keyframes, slam_result.trajectory, gt, cfg)
    s = score_maps(aligned, truth, cfg.grid.band_m)
    built = score_maps(products, truth, cfg.grid.band_m)
    m.update({k: s[k] for k in _MAP_KEYS})
    m.update({f"{k}_as_built": built[k] for k in _MAP_KEYS})
    m["dimensions"] = s["dimensions"]
    m["objects_missing_names"] = s["objects_missing_names"]
    # A side the map never showed is no small error: the maximum is null unless every dimension was measured.
    vals = [d.get(k) for d in s["dimensions"].values() for k in ("length_error_m", "width_error_m")]
    errs = [abs(float(v)) for v in vals if v is not None and math.isfinite(float(v))]
    m["dimensions_unmeasured"] = len(vals) - len(errs) if vals else None
    m["dimension_error_max_m"] = max(errs) if errs and len(errs) == len(vals) else None
    m["map_build_s"] = float(sum(products.timing_s.values()))
    m["map_score_s"] = time.perf_counter() - t0
    art["aligned_grid"] = aligned.grid
    art["map_xyz"] = products.map_xyz
    m.update(dynamic_metrics(seq, aligned.keyframes, slam_result.config, truth, art))
    return m


def _run_filter(cfg) -> str:
    """The :data:`legosm.maps.dynamic_filter.FILTERS` name of a run's own map config."""
    sor, clearing = cfg.maps.outliers.enabled, cfg.maps.octomap.clearing
    return {(True, True): "sor+clearing", (False, True): "clearing", (True, False): "sor"}.get((sor, clearing), "none")


def dynamic_metrics(seq, keyframes, cfg, truth, art: dict | None = None) -> dict:
    """``dynamic_sa/da/aa`` of the run's own filter, ``dufomap_aa`` and the ``dynamic_filtering`` table (every
    filter side by side, :mod:`sim.truth.dynamic_scoring`), on the map of ``keyframes`` (the bench passes the
    SE(3)-aligned ones); nulls when the scene has no dynamic object. ``art`` gets what the figure needs."""
    m = {k: None for k in section_keys("dynamic")}
    if not any(o["class"] == "dynamic" for o in (seq.objects or {}).values()):
        return m
    t0 = time.perf_counter()
    rows, dyn_art = score_dynamic_filters(seq, keyframes, cfg.maps, truth, reference=cfg.deskew.reference)
    own = rows[_run_filter(cfg)]
    m.update({"dynamic_sa": own["SA"], "dynamic_da": own["DA"], "dynamic_aa": own["AA"],
              "dufomap_aa": rows["dufomap"]["AA"], "dynamic_filtering": rows,
              "dynamic_filter": _run_filter(cfg), "dynamic_score_s": time.perf_counter() - t0})
    if art is not None:
        art["dynamic"] = (keyframes, dyn_art)
    return m


NAV_EPISODES = 50


def nav_metrics(run: Path, seed: int, episodes: int = NAV_EPISODES) -> dict:
    """``nav_*`` metrics: the reference navigator (:func:`sim.nav.evaluate.evaluate_baseline`) on the run's built
    ``grid.yaml`` (as written: the map the robot would use), collisions judged on ``truth_grid.yaml``;
    ``episodes`` episodes, the env's first reset seeded with the scenario ``seed``. Null without the grids, or
    (with ``nav_error`` saying why) when no episode can be drawn on them."""
    from legosm.errors import FormatError

    keys = tuple(k for k in section_keys("nav") if k != "nav_episodes")
    grid, truth = run / "grid.yaml", run / "truth_grid.yaml"
    if not (grid.is_file() and truth.is_file()):
        return {"nav_episodes": 0, **{k: None for k in keys}}
    try:
        s = evaluate_baseline(grid, truth, episodes=episodes, seed=seed).summary()
    except FormatError as exc:  # e.g. a grid where the robot fits nowhere: no episodes, say why
        return {"nav_episodes": 0, **{k: None for k in keys}, "nav_error": str(exc)}
    return {"nav_episodes": s["episodes"], "nav_success_rate": s["success_rate"],
            "nav_collision_rate": s["collision_rate"], "nav_timeout_rate": s["timeout_rate"],
            "nav_path_ratio_median": s["path_ratio_median"]}


# --- the run ------------------------------------------------------------------------------------------------------

class _Phases:
    """Prints one line per finished phase (the phases' own rich progress bars run in between)."""

    def __init__(self, console, quiet: bool):
        self.console, self.quiet, self.times = console, quiet, {}

    def __call__(self, name: str, spinner: bool = True):
        """A context timing phase ``name``; ``spinner=False`` for phases that show their own progress bar."""
        import contextlib

        @contextlib.contextmanager
        def phase():
            t0 = time.perf_counter()
            status = None
            if not self.quiet and spinner:
                status = self.console.status(f"[bold]{name}[/] ...")
                status.__enter__()
            try:
                yield
            finally:
                if status is not None:
                    status.__exit__(None, None, None)
            self.times[name] = time.perf_counter() - t0
            if not self.quiet:
                self.console.print(f"[green]✓[/] {name:<10} {self.times[name]:6.1f} s")
        return phase()


def _move_up(src: Path, dst: Path) -> None:
    for p in src.iterdir():
        os.rename(p, dst / p.name)
    src.rmdir()


def run_bench(scenario, out: str | Path, *, seed: int | None = None, rerun: bool = False, peers=(),
              progress: bool = True, overwrite: bool = False, console=None,
              slam_overrides: dict | None = None) -> BenchResult:
    """Run ``scenario`` (a path or a :class:`sim.bench.scenario.Scenario`) end to end into ``out``; see the module doc.

    ``slam_overrides`` (nested dict of SLAM config sections) is merged over the scenario's SLAM settings."""
    from rich.console import Console

    from legosm.io.atomic import atomic_dir, atomic_write_text
    from legosm.io.mapserver import write_map_server
    from legosm.io.sequence import SequenceReader
    from legosm.io.tum import write_tum
    from legosm.runner import run_slam

    if not isinstance(scenario, (str, Path)):
        sc = scenario if seed is None else scenario.model_copy(update={"seed": seed})
    else:
        sc = load_scenario(scenario, {"seed": seed} if seed is not None else None)
    out = Path(out)
    if os.path.lexists(out) and not overwrite:
        raise LegosmError(f"output folder exists: {out} (use --force to replace it)")
    console = console or Console(stderr=True)
    phase = _Phases(console, quiet=not progress)
    out.parent.mkdir(parents=True, exist_ok=True)
    wall0 = time.perf_counter()
    with atomic_dir(out, overwrite=overwrite) as tmp:
        with phase("simulate", spinner=False):
            summary = simulate(sc, tmp / "sequence", progress=progress)
        seq = SequenceReader(tmp / "sequence")
        gt = seq.ground_truth
        cfg = sc.slam_config(slam_overrides)
        with phase("slam", spinner=False):
            res = run_slam(seq, tmp / "slam", cfg, progress=progress, initial_pose=gt.poses[0],
                           extra_config={"initial_pose": "ground truth (bench)", "scenario": sc.name,
                                         "seed": sc.seed, "overrides": {"scenario": sc.slam.overrides(),
                                                                        "command_line": slam_overrides or {}}})
            _move_up(tmp / "slam", tmp)
        with phase("truth"):
            truth = None
            if res.maps is not None:

                mc = cfg.maps
                truth = map_truth(seq, mc.grid.band_m, mc.grid.resolution_m, res.maps.keyframes, mc.max_range_m,
                                  cfg.projection.min_range_m)
                write_map_server(truth.grid, tmp / "truth_grid.yaml")
        with phase("metrics"):
            metrics, art = run_metrics(seq, res, tmp, summary, truth)
            write_tum(tmp / "ground_truth.tum", art["gt"])  # the truth of every trajectory row
            atomic_write_text(tmp / "truth_loops.csv", art["pairs"].to_csv())
            metrics.update({"scenario": sc.name, "world": sc.world, "seed": sc.seed,
                            "sim_seconds": summary.sim_seconds, "loop_method": cfg.loop.method})
        if sc.faults.active:
            with phase("clean twin"):
                metrics.update(clean_twin_metrics(sc, tmp / "clean", cfg, metrics["ate_rmse_m"]))
        with phase("nav"):
            metrics.update(nav_metrics(tmp, sc.seed))
        peer_rows = {}
        for name in peers:
            from legosm.metrics.trajectory import trajectory_metrics

            with phase(name):
                traj, sps = run_peer(name, seq, gt.poses[0])
                write_tum(tmp / f"peer_{name}.tum", traj)
                peer_rows[name] = {**trajectory_metrics(gt, traj), "scans_per_s": sps}
                metrics[f"peer_{name}_ate_rmse_m"] = peer_rows[name]["ate_rmse_m"]
                art.setdefault("peers", {})[name] = traj
        if peer_rows:
            metrics["peers"] = peer_rows
        with phase("figures"):
            figures = _figures(tmp, art["gt"], res, art)
        if rerun:

            with phase("rerun"):
                write_recording(tmp / "run.rrd", seq, res.trajectory, odometry=res.odometry, loops=art["loops"],
                                loop_true=art["loop_true"], map_xyz=art.get("map_xyz"),
                                grid=res.maps.grid if res.maps is not None else None,
                                truth_grid=truth.grid if truth is not None else None)
        checks = check_expect(sc.expect, [metrics])
        metrics["phase_s"] = dict(phase.times)
        metrics["wall_s"] = time.perf_counter() - wall0
        metrics = json_safe(metrics)
        atomic_write_text(tmp / METRICS_FILE, json.dumps(metrics, indent=1) + "\n")
        atomic_write_text(tmp / "report.md", report_md(sc, metrics, checks, figures))
    result = BenchResult(out=out, metrics=metrics, checks=checks)
    return result


def clean_twin_metrics(sc, out: Path, cfg, ate_rmse_m: float) -> dict:
    """``clean_ate_rmse_m`` and ``ate_vs_clean``: the same scenario and seed without its faults, simulated and
    run (no map products) in ``out``, which keeps its trajectory and metrics (the twin's scans are removed)."""
    import shutil

    from legosm.io.sequence import SequenceReader
    from legosm.io.tum import write_tum
    from legosm.metrics.trajectory import ate
    from legosm.runner import run_slam
    from sim.sensor.faults import Faults

    clean = sc.model_copy(update={"faults": Faults()})
    out.mkdir(parents=True, exist_ok=True)
    simulate(clean, out / "sequence", progress=False)
    seq = SequenceReader(out / "sequence")
    res = run_slam(seq, None, cfg.with_overrides({"maps": {"enabled": False}}), progress=False,
                   initial_pose=seq.ground_truth.poses[0])
    gt = truth_of_run(seq, res)[0]
    rmse = ate(gt, res.trajectory).rmse
    write_tum(out / "trajectory.tum", res.trajectory)
    write_tum(out / "ground_truth.tum", gt)
    shutil.rmtree(out / "sequence")
    ratio = ate_rmse_m / rmse if rmse > 0 else None
    return {"clean_ate_rmse_m": rmse, "ate_vs_clean": ratio}


def _figures(out: Path, gt, res, art: dict) -> list[str]:

    truth = art.get("truth")
    plot_trajectory(out / "trajectory.png", gt, res.trajectory, odom=res.odometry, loops=art["loops"],
                    loop_true=art["loop_true"], peers=art.get("peers"),
                    truth_grid=truth.grid if truth is not None else None)
    plot_errors(out / "errors.png", gt, res.trajectory)
    names = ["trajectory.png", "errors.png"]
    if truth is not None:
        plot_grid(out / "grid.png", art["aligned_grid"], truth.grid, visible=truth.visible, dynamic=truth.dynamic)
        names.append("grid.png")
    if "dynamic" in art:
        plot_dynamic_filters(*art["dynamic"], out / "dynamic.png")
        names.append("dynamic.png")
    return names


# --- report -------------------------------------------------------------------------------------------------------

#: (title, metric keys) of the report's tables, from the metric registry.
REPORT_ROWS = [(title, section_keys(group)) for group, title in REPORT_SECTIONS.items()]


def report_md(sc, metrics: dict, checks: list[Check], figures: list[str]) -> str:
    """The run's report: verdict, metric tables (with peers as columns), Table 4 dimensions, figures."""
    verdict = "PASS" if all(c.passed for c in checks) else "FAIL"
    lines = [f"# Bench run: {sc.name} (seed {sc.seed})", "", sc.description or "", "",
             f"World `{sc.world}`, loop method `{metrics.get('loop_method')}`, {metrics.get('scans')} scans, "
             f"{fmt_value(metrics.get('sim_seconds'))} s simulated. Trajectory and map scores use the "
             f"{ALIGNMENT_NOTE}; unaligned ATE and the `_as_built` map scores use the map as built, anchored at the "
             "true first pose.", ""]
    if checks:
        lines += [f"## Verdict: {verdict}", "", "| metric | value | over | bound | result |", "|---|---|---|---|---|"]
        lines += [f"| `{c.metric}` | {'missing' if c.value is None else fmt_value(c.value)} | {c.over} | {c.bound} | "
                  f"{'pass' if c.passed else '**FAIL**'} |" for c in checks]
    else:
        lines += ["## Verdict: no `expect` thresholds in this scenario"]
    peers = metrics.get("peers") or {}
    for title, keys in REPORT_ROWS:
        head = ["metric", "LegoSM", *peers]
        lines += ["", f"## {title}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for k in keys:
            if k not in metrics and not any(k in p for p in peers.values()):
                continue
            v = fmt_value(metrics.get(k))
            if k in _MAP_KEYS:
                v += f" / {fmt_value(metrics.get(k + '_as_built'))}"
            cells = [f"`{k}`", v, *(fmt_value(p.get(k)) for p in peers.values())]
            lines.append("| " + " | ".join(cells) + " |")
    rows = metrics.get("dynamic_filtering") or {}
    if rows:
        lines += ["", "## Dynamic-object filters side by side (per map point; grid scores on each filter's grid)", "",
                  f"{rows[next(iter(rows))]['static_points']} static and "
                  f"{rows[next(iter(rows))]['dynamic_points']} dynamic map points; this run's filter: "
                  f"`{metrics.get('dynamic_filter')}`.", "",
                  "| filter | SA | DA | AA | ghost cells | static obstacle recall |", "|---|---|---|---|---|---|"]
        for name, r in rows.items():
            lines.append(f"| {name} | {fmt_value(r['SA'])} | {fmt_value(r['DA'])} | {fmt_value(r['AA'])} | "
                         f"{fmt_value(r['ghost_cells'])} | {fmt_value(r['static_obstacle_recall'])} |")
    missing = metrics.get("objects_missing_names") or []
    if missing:
        lines += ["", f"Objects the sensor could see but the grid lacks: {', '.join(missing)}."]
    dims = metrics.get("dimensions") or {}
    if dims:
        lines += ["", "## Dimensions (Table 4, m)", "", "| object | true L | est L | err L | true W | est W | err W |",
                  "|---|---|---|---|---|---|---|"]
        for n, d in dims.items():
            cells = [n, fmt_value(d["true_length_m"]), fmt_value(d["length_m"]), _signed(d["length_error_m"]),
                     fmt_value(d["true_width_m"]), fmt_value(d["width_m"]), _signed(d["width_error_m"])]
            lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "## Figures", ""]
    captions = {"trajectory.png": "Top view: truth, estimate, odometry, accepted loops (green true, red false).",
                "errors.png": "Translation error along the path after SE(3) alignment, and unaligned.",
                "grid.png": "Built grid (SE(3)-aligned) over truth: agreement, misses, ghosts, dynamic ghosts.",
                "dynamic.png": "Map points per filter: static kept (grey) / removed (orange), dynamic kept (red) / "
                               "removed (green)."}
    for f in figures:
        lines += [f"![{f}]({f})", "", captions.get(f, ""), ""]
    ph = metrics.get("phase_s") or {}
    lines += ["## Timing", "", ", ".join(f"{k} {v:.1f} s" for k, v in ph.items()) + f"; total "
              f"{fmt_value(metrics.get('wall_s'))} s.", ""]
    return "\n".join(lines)
