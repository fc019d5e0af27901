"""``legosm-bench paper``: the seed paper's comparison (LeGO-LOAM vs LeGO-LOAM-SM, Tables 1-5) on the bench.

:func:`run_paper` bench-runs every (scene, configuration, seed) of :data:`SCENES` x :data:`CONFIGS` in parallel
processes (the regression machinery: :mod:`sim.bench.executors`), into ``OUT/runs/<scene>/<config>/seed<k>/``,
then writes ``OUT/paper.md`` (the tables in the paper's layout beside its published values, the loop-closure
comparison and an honest reading of every claim), ``OUT/figures/*.png`` (trajectories of every configuration
per scene with their loops; the narrow corridor's grid with Table 4's rectangles) and ``OUT/paper.json`` (every
number of the report). ``paper.md``, ``paper.json`` and the figures depend only on the seeds (the runs are
deterministic); wall times go to ``OUT/timing.json``. A run folder whose ``job.json`` key (scenario, seed, peers,
overrides) matches is reused (an interrupted report resumes); ``force=True`` recomputes everything.
Each finished run drops its simulated scans and map keyframes (1.4 GB for the 215 s garage) unless
``keep_sequences``; everything the report reads stays.

Configurations (:mod:`legosm.presets`): ``lego-loam`` and ``lego-loam-sm`` (the paper's two methods, LeGO-LOAM's
own rules with and without SegMatch) on every scene; ``ours`` (the default) on every scene, and ``ours-radius``
(the default with the radius search only) on the loop scenes, so SegMatch's effect is measured on a front end
that holds as well as on LeGO-LOAM's.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from legosm.errors import LegosmError
from legosm.presets import nested_overrides, preset_overrides
from legosm.strict_yaml import merge_into

__all__ = ["Scene", "Config", "SCENES", "CONFIGS", "PAPER", "run_paper", "paper_md", "revisit_separation"]

SEARCH_RADIUS_M = 7.0  # LeGO-LOAM's historyKeyframeSearchRadius


@dataclass(frozen=True)
class Scene:
    """A bench scenario in the report: ``key`` (folder name), scenario file (relative to the scenarios folder),
    title and role (``loops``: the loop-closure comparison; ``return``: Table 3; ``dimensions``: Table 4)."""

    key: str
    file: str
    title: str
    role: str
    paper_scene: str | None = None  # the paper's scene it stands for (Tables 3 and 5)


@dataclass(frozen=True)
class Config:
    """A SLAM configuration: a preset plus dotted overrides, and the roles of the scenes it runs on."""

    key: str
    label: str
    preset: str
    overrides: dict = field(default_factory=dict)
    roles: tuple = ("loops", "return", "dimensions")

    def slam_overrides(self) -> dict:
        tree = preset_overrides(self.preset)
        merge_into(tree, nested_overrides(self.overrides))
        return tree


SCENES: tuple[Scene, ...] = (
    Scene("reverse", "loop_corridor_reverse.yaml", "Reverse revisit (loop corridor out and back)", "loops"),
    Scene("beyond_radius", "loop_corridor_lap_dust.yaml", "Drift beyond 7 m (loop corridor lap, thick dust)", "loops"),
    Scene("aliasing", "mine_roadway_small_loop.yaml", "Aliasing (mine west loop, steel arches)", "loops"),
    Scene("garage", "parking_garage.yaml", "Underground parking garage, perimeter loop", "return", "Scene 1"),
    Scene("corridor", "loop_corridor_lap.yaml", "Looped corridor, one lap and 10 m past the start", "return",
          "Scene 2"),
    Scene("narrow", "narrow_corridor.yaml", "Narrow corridor with obstacles A, B, C", "dimensions", "Scene 3"),
)

CONFIGS: tuple[Config, ...] = (
    Config("lego-loam", "LeGO-LOAM", "lego-loam"),
    Config("lego-loam-sm", "LeGO-LOAM-SM", "lego-loam-sm"),
    Config("ours-radius", "ours, radius search only", "default", {"loop.method": "euclidean"}, roles=("loops",)),
    Config("ours", "ours (radius + SegMatch)", "default"),
)

#: The seed paper's published values (Energies 2022, 15, 6256), as printed.
PAPER = {
    "table1": {"gt_length_m": 3724.19, "lego-loam": {"length_m": 3733.44, "deviation_m": 9.25},
               "lego-loam-sm": {"length_m": 3719.69, "deviation_m": 4.50}},
    "table2": {"lego-loam": {"ate": (11.11, 1.16, 5.37, 2.74, 6.03), "rpe": (6.174, 0.005, 0.061, 0.146, 0.159)},
               "lego-loam-sm": {"ate": (5.67, 0.20, 2.04, 1.04, 2.21), "rpe": (2.312, 0.005, 0.060, 0.055, 0.084)}},
    "table3": {"Scene 1": {"lego-loam": (-0.75, 0.15, 13.89, 13.91, -2.35, 0.64, 6.31, 6.76),
                           "lego-loam-sm": (0.15, 0.06, 12.42, 12.42, 0.92, -6.25, -0.61, 6.35)},
               "Scene 2": {"lego-loam": (0.76, 0.20, 7.49, 7.53, 10.28, 8.03, 1.02, 13.08),
                           "lego-loam-sm": (0.47, -0.21, 6.52, 6.54, 9.92, 7.68, 0.99, 12.58)}},
    "table4": {"corridor": (46.803, 1.822, 46.81, 1.82), "obstacle_A": (0.765, 0.411, 0.77, 0.42),
               "obstacle_B": (0.567, 0.378, 0.56, 0.37), "obstacle_C": (0.688, 0.210, 0.68, 0.22)},
    "table5": {"Scene 1": (24.3, 62.3, 16.3), "Scene 2": (35.6, 73.8, 26.7), "Scene 3": (17.8, 54.5, 13.4)},
}


def _jobs(scenarios_dir: Path, out: Path, seeds, scenes, configs, peers_scene: str | None, peers: tuple,
          keep_sequences: bool):
    """A :class:`sim.bench.executors.BenchJob` per run (tag ``scene/config``), longest scenario first."""
    from sim.bench.executors import BULKY, BenchJob
    from sim.bench.scenario import load_scenario

    jobs = []
    for sc in scenes:
        base = load_scenario(scenarios_dir / sc.file)  # a missing or bad scenario fails before any run
        for cfg in configs:
            if sc.role not in cfg.roles:
                continue
            p = tuple(peers) if (sc.key == peers_scene and cfg.key == "ours") else ()
            for s in seeds:
                jobs.append(BenchJob(base.model_copy(update={"seed": s}),
                                     str(out / "runs" / sc.key / cfg.key / f"seed{s}"), p, cfg.slam_overrides(),
                                     tag=f"{sc.key}/{cfg.key}", prune=() if keep_sequences else BULKY))
    jobs.sort(key=lambda j: -j.scenario.duration_s)
    return jobs


def run_paper(out, seeds, *, jobs: int = 2, scenarios_dir="scenarios", force: bool = False, progress: bool = True,
              keep_sequences: bool = False, console=None, peers: tuple = ("kiss-icp", "genz-icp"),
              peers_scene: str | None = "corridor", scenes=SCENES, configs=CONFIGS, engine: str = "process",
              address: str | None = None, max_retries: int = 3) -> dict:
    """Run the report's bench runs and write ``OUT/paper.md`` (see the module doc); returns the report dict.
    ``engine`` / ``address`` / ``max_retries``: where the runs execute (:mod:`sim.bench.executors`)."""
    from rich.console import Console

    from legosm.io.atomic import atomic_write_text
    from sim.bench.executors import finished_metrics, make_executor, run_with_progress

    console = console or Console(stderr=True)
    out, scenarios_dir = Path(out), Path(scenarios_dir)
    if not scenarios_dir.is_dir():
        raise LegosmError(f"{scenarios_dir}: no scenarios folder (pass --scenarios DIR)")
    all_jobs = _jobs(scenarios_dir, out, list(seeds), scenes, configs, peers_scene, peers, keep_sequences)
    out.mkdir(parents=True, exist_ok=True)
    metrics: dict = {}
    todo = []
    for job in all_jobs:
        done = None if force else finished_metrics(job)
        if done is not None:
            metrics[(*job.tag.split("/"), job.scenario.seed)] = done
        else:
            todo.append(job)
    t0 = time.perf_counter()
    errors = {}
    if todo:
        with make_executor(engine, jobs, address, max_retries) as ex:
            for r in run_with_progress(ex, todo, label="paper", console=console, progress=progress,
                                       done=lambda r: "error" if r.error else f"ATE {r.metrics['ate_rmse_m']:.3g} m"):
                key = (*r.job.tag.split("/"), r.job.scenario.seed)
                if r.error:
                    errors[key] = r.error
                else:
                    metrics[key] = r.metrics
    wall = time.perf_counter() - t0
    if errors:
        lines = "; ".join(f"{s}/{c} seed {k}: {e}" for (s, c, k), e in sorted(errors.items()))
        raise LegosmError(f"paper: {len(errors)} run(s) failed: {lines}")
    extra = {}
    for key in metrics:
        run = out / "runs" / key[0] / key[1] / f"seed{key[2]}"
        extra[key] = {**revisit_separation(run), **loop_sources(run)}
    report = _report(metrics, extra, list(seeds), scenes, configs)
    figs = _figures(out, report, list(seeds), scenes, configs)
    atomic_write_text(out / "paper.json", json.dumps(_json_report(report), indent=1, sort_keys=True) + "\n")
    atomic_write_text(out / "paper.md", paper_md(report, figs))
    atomic_write_text(out / "timing.json", json.dumps({"wall_s": wall, "runs_computed": len(todo),
                                                       "runs_reused": len(all_jobs) - len(todo), "jobs": jobs},
                                                      indent=1) + "\n")
    report["wall_s"] = wall
    return report


# ------------------------------------------------------------------------------------------------ numbers

def revisit_separation(run: Path) -> dict:
    """Over the truth loop pairs of a run (``truth_loops.csv``: scans < 3 m and > 30 s apart): the median and the
    maximum of the *estimated* distance between the two scans (``trajectory.tum``), and the share of pairs
    estimated farther apart than LeGO-LOAM's 7 m search radius. Without accepted loops the estimate is what the
    radius search saw; with loops it is after their corrections."""
    from legosm.io.tum import read_tum

    lines = (Path(run) / "truth_loops.csv").read_text().splitlines()[1:]
    rows = np.array([[float(x) for x in ln.split(",")] for ln in lines if ln.strip()]).reshape(-1, 4)
    if len(rows) == 0:
        return {"revisit_pairs": 0, "revisit_separation_median_m": None, "revisit_separation_max_m": None,
                "revisit_beyond_radius": None}
    est = read_tum(Path(run) / "trajectory.tum").positions_xyz
    q, m = rows[:, 0].astype(int), rows[:, 1].astype(int)
    ok = (q < len(est)) & (m < len(est))
    d = np.linalg.norm(est[q[ok]] - est[m[ok]], axis=1)
    return {"revisit_pairs": int(ok.sum()), "revisit_separation_median_m": float(np.median(d)),
            "revisit_separation_max_m": float(d.max()), "revisit_beyond_radius": float(np.mean(d > SEARCH_RADIUS_M))}


def loop_sources(run: Path) -> dict:
    """Accepted and true loops of a run by the detector that proposed them (``loops.csv`` ``method``), judged as
    the bench judges them (within 0.5 m / 2 deg of the truth relative pose): what SegMatch added."""
    from legosm.io.loops import read_loops_csv
    from legosm.io.tum import read_tum
    from legosm.metrics.loops import loop_errors

    loops = read_loops_csv(Path(run) / "loops.csv")
    out = {f"loops_{m}_{k}": 0 for m in ("euclidean", "segmatch") for k in ("accepted", "true")}
    if len(loops) == 0:
        return out
    err_m, err_deg = loop_errors(loops, read_tum(Path(run) / "ground_truth.tum"))
    ok = (err_m <= 0.5) & (err_deg <= 2.0)
    method = np.asarray(loops.method)
    for m in ("euclidean", "segmatch"):
        sel = method == m
        out[f"loops_{m}_accepted"], out[f"loops_{m}_true"] = int(sel.sum()), int((sel & ok).sum())
    return out


def _num(v):
    return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else float(v)


def _stat(values, worst: str = "max") -> dict:
    """Median and worst (largest, or smallest with ``worst='min'``; by magnitude with 'abs') of the finite values."""
    vals = [float(v) for v in values if _num(v) is not None]
    if not vals:
        return {"median": None, "worst": None, "mean": None, "values": list(values)}
    w = {"max": max(vals), "min": min(vals), "abs": max(vals, key=abs)}[worst]
    return {"median": float(np.median(vals)), "worst": w, "mean": float(np.mean(vals)), "values": list(values)}


def _report(metrics: dict, extra: dict, seeds, scenes, configs) -> dict:
    """Every number of the report, per scene and configuration (medians, worsts and per-seed values)."""
    rep = {"seeds": seeds, "scenes": {}, "configs": {c.key: {"label": c.label, "preset": c.preset,
                                                            "overrides": c.overrides} for c in configs}}
    keys = {"ate_rmse_m": "max", "ate_max_m": "max", "ate_min_m": "max", "ate_mean_m": "max", "ate_std_m": "max",
            "rpe_trans_max_m": "max", "rpe_trans_min_m": "max", "rpe_trans_mean_m": "max", "rpe_trans_std_m": "max",
            "rpe_trans_rmse_m": "max", "length_gt_m": "max", "length_est_m": "max", "length_deviation_m": "abs",
            "length_error_pct": "max", "odometry_length_error_pct": "max", "loops_accepted": "max",
            "loops_true": "min", "loops_false": "max", "loop_recall": "min", "loop_windows": "max",
            "return_x_m": "abs", "return_y_m": "abs", "return_z_m": "abs", "end_drift_m": "max",
            "return_roll_deg": "abs", "return_pitch_deg": "abs", "return_yaw_deg": "abs", "end_drift_deg": "max",
            "bytes_pcd": "max", "bytes_octomap": "max", "bytes_grid": "max", "dimension_error_max_m": "max",
            "revisit_separation_median_m": "max", "revisit_separation_max_m": "max", "revisit_beyond_radius": "max",
            "dimensions_unmeasured": "max", "loops_euclidean_accepted": "max", "loops_euclidean_true": "min",
            "loops_segmatch_accepted": "max", "loops_segmatch_true": "min",
            **{f"peer_{n}_{k}": ("abs" if k == "length_deviation_m" else "max") for n in ("kiss-icp", "genz-icp")
               for k in PEER_KEYS}}
    for sc in scenes:
        per = {}
        for c in configs:
            runs = [metrics.get((sc.key, c.key, s)) for s in seeds]
            if any(r is None for r in runs):
                continue
            ex = [extra[(sc.key, c.key, s)] for s in seeds]
            merged = [{**r, **e, **_peer_keys(r)} for r, e in zip(runs, ex)]
            st = {k: _stat([r.get(k) for r in merged], w) for k, w in keys.items()}
            st["dimensions"] = _dimensions([r.get("dimensions") or {} for r in runs])
            per[c.key] = st
        rep["scenes"][sc.key] = {"title": sc.title, "role": sc.role, "file": sc.file, "paper_scene": sc.paper_scene,
                                 "configs": per}
    return rep


def _peer_keys(m: dict) -> dict:
    out = {}
    for n, p in (m.get("peers") or {}).items():
        out.update({f"peer_{n}_{k}": p.get(k) for k in PEER_KEYS})
    return out


#: Peer metrics the report shows (Tables 1 and 2): odometry only, no loop closure.
PEER_KEYS = ("ate_rmse_m", "ate_max_m", "ate_mean_m", "rpe_trans_rmse_m", "length_est_m", "length_deviation_m")


def _dimensions(per_seed: list[dict]) -> dict:
    out = {}
    for name in sorted({n for d in per_seed for n in d}):
        rows = [d.get(name) or {} for d in per_seed]
        first = next((r for r in rows if r), {})
        out[name] = {"true_length_m": first.get("true_length_m"), "true_width_m": first.get("true_width_m"),
                     "length_m": _stat([r.get("length_m") for r in rows]),
                     "width_m": _stat([r.get("width_m") for r in rows]),
                     "length_error_m": _stat([r.get("length_error_m") for r in rows], "abs"),
                     "width_error_m": _stat([r.get("width_error_m") for r in rows], "abs")}
    return out


def _json_report(rep: dict) -> dict:
    from sim.bench.run import json_safe

    return json_safe({k: v for k, v in rep.items() if k != "wall_s"})


# ------------------------------------------------------------------------------------------------ figures

_COLOURS = {"lego-loam": "tab:orange", "lego-loam-sm": "tab:blue", "ours-radius": "tab:olive", "ours": "tab:purple"}


def _figures(out: Path, rep: dict, seeds, scenes, configs) -> dict:
    """Per scene, one panel per configuration (first seed): truth, estimate, accepted loops (green true, red
    false); for the dimensions scene the grid with Table 4's rectangles. Returns scene -> figure path (relative)."""
    from matplotlib.collections import LineCollection

    from legosm.io.loops import read_loops_csv
    from legosm.io.tum import read_tum
    from legosm.metrics.loops import loop_errors
    from sim.bench.report import new_figure, save_png

    figs = {}
    seed = seeds[0]
    for sc in scenes:
        cfgs = [c for c in configs if c.key in rep["scenes"][sc.key]["configs"]]
        if not cfgs:
            continue
        fig = new_figure(5.0 * len(cfgs), 4.6)
        axes = fig.subplots(1, len(cfgs), squeeze=False)[0]
        for ax, c in zip(axes, cfgs):
            run = out / "runs" / sc.key / c.key / f"seed{seed}"
            gt, est = read_tum(run / "ground_truth.tum"), read_tum(run / "trajectory.tum")
            g, e = gt.positions_xyz, est.positions_xyz
            ax.plot(g[:, 0], g[:, 1], color="black", lw=1.4, label="truth")
            ax.plot(e[:, 0], e[:, 1], color=_COLOURS.get(c.key, "tab:blue"), lw=1.1, label="estimate")
            loops = read_loops_csv(run / "loops.csv")
            title = c.label
            if len(loops):
                err_m, err_deg = loop_errors(loops, gt)
                ok = (err_m <= 0.5) & (err_deg <= 2.0)
                q, m = np.asarray(loops.query_scan), np.asarray(loops.match_scan)
                inside = (q < len(e)) & (m < len(e))
                q, m, ok = q[inside], m[inside], ok[inside]
                segs = np.stack([e[q, :2], e[m, :2]], axis=1)
                ax.add_collection(LineCollection(segs[ok], colors="tab:green", lw=1.0, label="true loop"))
                ax.add_collection(LineCollection(segs[~ok], colors="tab:red", lw=1.0, label="false loop"))
                title += f": {int(ok.sum())} true, {int((~ok).sum())} false loops"
            else:
                title += ": no loops"
            ax.set_title(title, fontsize=9)
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(True, lw=0.4, alpha=0.5)
            ax.set_xlabel("x (m, world)")
            ax.tick_params(labelsize=8)
        axes[0].set_ylabel("y (m, world)")
        handles, labels = axes[0].get_legend_handles_labels()
        for ax in axes[1:]:
            for h, lab in zip(*ax.get_legend_handles_labels()):
                if lab not in labels:
                    handles.append(h)
                    labels.append(lab)
        fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)
        fig.suptitle(f"{sc.title} - seed {seed}", fontsize=10)
        fig.tight_layout(rect=(0, 0.06, 1, 0.97))
        name = f"figures/trajectories_{sc.key}.png"
        save_png(fig, out / name)
        figs[sc.key] = name
        if sc.role == "dimensions":  # the paper's method and ours, each on its own grid
            figs[f"{sc.key}_grid"] = [
                _grid_figure(out, out / "runs" / sc.key / c.key / f"seed{seed}",
                             rep["scenes"][sc.key]["configs"][c.key]["dimensions"],
                             f"figures/grid_{sc.key}_{c.key}.png", seed, c.label)
                for c in cfgs if c.key in ("lego-loam-sm", "ours")]
    return figs


def _grid_figure(out: Path, run: Path, dims: dict, name: str, seed: int, label: str) -> str:
    """The run's grid (as written) with each Table 4 target: truth rectangle black, measured (seed ``seed``)
    red dashed, centred on the truth centre (the dimensions are sizes, not positions)."""
    import yaml
    from matplotlib.patches import Rectangle
    from matplotlib.transforms import Affine2D

    from legosm.io.mapserver import OCCUPIED, read_map_server
    from sim.bench.report import new_figure, save_png
    from sim.physics.world import compile_static, load_world
    from sim.truth.grid import object_boxes
    from sim.truth.map_scoring import dimension_targets

    source = (yaml.safe_load((run / "sequence" / "sequence.yaml").read_text()) or {}).get("source") or {}
    desc = load_world(source["world"], seed=int(source.get("seed", 0)))
    targets = {t["name"]: t for t in dimension_targets(desc, object_boxes(compile_static(desc)))}
    grid = read_map_server(run / "grid.yaml")
    occ = np.asarray(grid.data) == OCCUPIED
    res, (ox, oy) = grid.resolution, grid.origin_xy
    names = [n for n in targets if n in dims]
    fig = new_figure(11.0, 2.2 + 2.6 * ((len(names) + 1) // 2))
    axes = fig.subplots((len(names) + 1) // 2, 2, squeeze=False).ravel()
    k = 0
    for ax, n in zip(axes, names):
        t, d = targets[n], dims[n]
        L, W = t["length_m"], t["width_m"]
        cx, cy = t["center"]
        pad = 1.0 if t["kind"] == "cavity" else 0.6
        half = max(L, W) / 2 + pad if t["kind"] == "solid" else None
        x0, x1 = (cx - half, cx + half) if half else (cx - L / 2 - pad, cx + L / 2 + pad)
        y0, y1 = (cy - half, cy + half) if half else (cy - W / 2 - pad, cy + W / 2 + pad)
        j0, j1 = int(np.floor((x0 - ox) / res)), int(np.ceil((x1 - ox) / res))
        i0, i1 = int(np.floor((y0 - oy) / res)), int(np.ceil((y1 - oy) / res))
        img = np.zeros((i1 - i0, j1 - j0), dtype=bool)
        si0, si1, sj0, sj1 = max(i0, 0), min(i1, occ.shape[0]), max(j0, 0), min(j1, occ.shape[1])
        if si1 > si0 and sj1 > sj0:
            img[si0 - i0:si1 - i0, sj0 - j0:sj1 - j0] = occ[si0:si1, sj0:sj1]
        ax.imshow(np.where(img, 0.25, 1.0), cmap="gray", vmin=0, vmax=1, origin="lower", interpolation="nearest",
                  extent=(ox + j0 * res, ox + j1 * res, oy + i0 * res, oy + i1 * res))
        for (ll, ww), style in (((L, W), dict(ec="black", lw=1.4)),
                                ((d["length_m"]["values"][0], d["width_m"]["values"][0]),
                                 dict(ec="tab:red", lw=1.2, ls="--"))):
            if ll is None or ww is None:
                continue
            r = Rectangle((-ll / 2, -ww / 2), ll, ww, fill=False, **style)
            r.set_transform(Affine2D().rotate(t["yaw"]).translate(cx, cy) + ax.transData)
            ax.add_patch(r)
        le, we = d["length_error_m"]["values"][0], d["width_error_m"]["values"][0]
        ax.set_title(f"{n}: true {L:.3f} x {W:.3f} m, error {_signed(le)} / {_signed(we)} m", fontsize=9)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=8)
        k += 1
    for ax in axes[k:]:
        ax.set_visible(False)
    fig.suptitle(f"Table 4 on the built grid ({label}, seed {seed}): truth black, measured red dashed; "
                 f"occupied cells grey", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    save_png(fig, out / name)
    return name


def _signed(v) -> str:
    return "—" if v is None else f"{v:+.3f}"


# ------------------------------------------------------------------------------------------------ markdown

def _f(v, digits: int = 2) -> str:
    return "—" if v is None else f"{v:.{digits}f}"


def _mw(st: dict, digits: int = 2, scale: float = 1.0) -> str:
    """'median (worst)' of a stat."""
    if st is None or st.get("median") is None:
        return "—"
    return f"{st['median'] * scale:.{digits}f} ({st['worst'] * scale:.{digits}f})"


def _improvement(a, b) -> str:
    if a is None or b is None or a == 0:
        return "—"
    return f"{100.0 * (abs(a) - abs(b)) / abs(a):+.1f} %"


def _seed_values(st: dict, digits: int = 0) -> str:
    return ", ".join("—" if v is None else f"{v:.{digits}f}" for v in st["values"])


def paper_md(rep: dict, figs: dict) -> str:
    """The report (see the module doc); depends only on the numbers of ``rep``."""
    seeds = rep["seeds"]
    scenes, cfgs = rep["scenes"], rep["configs"]
    L = [f"# LeGO-LOAM vs LeGO-LOAM-SM on the legosm bench (seeds {', '.join(map(str, seeds))})", "",
         "Regenerate: `legosm-bench paper --out OUT --seeds " + ",".join(map(str, seeds)) + "`. Every cell is the "
         f"**median (worst)** over the {len(seeds)} seeds unless it says otherwise; worst = the largest error, or the "
         "smallest recall. The paper's values are from KITTI 00 (Tables 1, 2) and its own garage / corridor / "
         "obstacle corridor (Tables 3-5); ours are simulated scenes with ground truth, so the values compare in "
         "kind, not in number.", "",
         "Configurations (`legosm/presets.py` lists each LeGO-LOAM rule with the line of LeGO-LOAM's source):", ""]
    for k, c in cfgs.items():
        extra = f" with `{', '.join(f'{a}={b}' for a, b in c['overrides'].items())}`" if c["overrides"] else ""
        L.append(f"- **{c['label']}** (`{k}`): preset `{c['preset']}`{extra}")
    L += ["", "Scenes:", ""]
    for k, s in scenes.items():
        L.append(f"- `{k}`: {s['title']} (`scenarios/{s['file']}`)" + (f", the paper's {s['paper_scene']}"
                                                                         if s["paper_scene"] else ""))
    L += ["", *_reading(rep), "", *_loop_table(rep), "", *_table1(rep), "", *_table2(rep), "", *_table3(rep), "",
          *_table4(rep), "", *_table5(rep), "", "## Figures", ""]
    for k, s in scenes.items():
        if k in figs:
            L += [f"![{s['title']}]({figs[k]})", ""]
        for g in figs.get(f"{k}_grid", ()):
            L += [f"![Table 4 rectangles]({g})", ""]
    return "\n".join(L).rstrip() + "\n"


def _cfg(rep, scene, key):
    return rep["scenes"].get(scene, {}).get("configs", {}).get(key)


def _loop_table(rep) -> list[str]:
    L = ["## Loop closure: when SegMatch matters", "",
         "Per scene and configuration: true / false loops accepted, loop recall (share of revisit windows closed) "
         "per seed, ATE RMSE, and the estimated distance between the two scans of each truth revisit pair "
         f"(median; share beyond LeGO-LOAM's {SEARCH_RADIUS_M:g} m search radius). Without accepted loops that "
         "distance is what the radius search saw; with loops it is after their corrections. SegMatch true / "
         "accepted: per seed, the loops SegMatch proposed that passed the ICP check, and how many were true.", "",
         "| scene | configuration | true loops | false loops | SegMatch true / accepted | recall per seed | ATE RMSE m "
         "| odometry length error % | revisit separation m | beyond 7 m |", "|---|---|---|---|---|---|---|---|---|---|"]
    for sk, s in rep["scenes"].items():
        if s["role"] != "loops":
            continue
        for ck, st in s["configs"].items():
            L.append(f"| {sk} | {rep['configs'][ck]['label']} | {_mw(st['loops_true'], 0)} | "
                     f"{_mw(st['loops_false'], 0)} | {_seed_values(st['loops_segmatch_true'])} / "
                     f"{_seed_values(st['loops_segmatch_accepted'])} | {_seed_values(st['loop_recall'], 2)} | "
                     f"{_mw(st['ate_rmse_m'], 3)} "
                     f"| {_mw(st['odometry_length_error_pct'], 1)} | {_mw(st['revisit_separation_median_m'], 2)} | "
                     f"{_mw(st['revisit_beyond_radius'], 2)} |")
    return L


def _table1(rep) -> list[str]:
    p = PAPER["table1"]
    L = ["## Table 1: trajectory length and its deviation", "",
         f"Paper (KITTI 00, truth {p['gt_length_m']:.2f} m): LeGO-LOAM {p['lego-loam']['length_m']:.2f} m, deviation "
         f"{p['lego-loam']['deviation_m']:.2f} m; LeGO-LOAM-SM {p['lego-loam-sm']['length_m']:.2f} m, deviation "
         f"{p['lego-loam-sm']['deviation_m']:.2f} m (improvement 51.4 %).", "",
         "| scene | truth m | LeGO-LOAM length m | deviation m | LeGO-LOAM-SM length m | deviation m | improvement "
         "(median) | ours length m | deviation m |", "|---|---|---|---|---|---|---|---|---|"]
    for sk, s in rep["scenes"].items():
        a, b, o = (s["configs"].get(k) for k in ("lego-loam", "lego-loam-sm", "ours"))
        if not (a and b):
            continue
        dev = {k: _abs(st["length_deviation_m"]) for k, st in (("a", a), ("b", b), ("o", o)) if st}
        L.append(f"| {sk} | {_f(a['length_gt_m']['median'])} | {_mw(a['length_est_m'])} | {_mw(dev['a'])} | "
                 f"{_mw(b['length_est_m'])} | {_mw(dev['b'])} | {_improvement(dev['a']['median'], dev['b']['median'])}"
                 f" | {_mw(o['length_est_m']) if o else '—'} | {_mw(dev['o']) if o else '—'} |")
        for n in ("kiss-icp", "genz-icp"):
            st = o.get(f"peer_{n}_length_est_m") if o else None
            if st and st.get("median") is not None:
                d = o[f"peer_{n}_length_deviation_m"]
                L.append(f"| {sk}, peer {n} (odometry) | | | | | | | {_mw(st)} | "
                         f"{_mw(_abs(d))} |")
    return L


def _abs(st: dict) -> dict:
    """Median and worst of the magnitudes of a signed stat's per-seed values (None when it has none)."""
    vals = [abs(v) for v in st["values"] if v is not None]
    return {"median": float(np.median(vals)), "worst": max(vals)} if vals else {"median": None, "worst": None}


def _table2(rep) -> list[str]:
    sk = "corridor"
    rows = [("Maximum error", "ate_max_m", "rpe_trans_max_m", 0), ("Minimum error", "ate_min_m", "rpe_trans_min_m", 1),
            ("Average error", "ate_mean_m", "rpe_trans_mean_m", 2), ("Standard deviation", "ate_std_m",
                                                                    "rpe_trans_std_m", 3),
            ("Mean square error (RMSE)", "ate_rmse_m", "rpe_trans_rmse_m", 4)]
    a, b, o = (_cfg(rep, sk, k) for k in ("lego-loam", "lego-loam-sm", "ours"))
    L = ["## Table 2: ATE and RPE", "",
         f"Scene `{sk}` (one lap and 10 m on, standing in for KITTI 00). ATE after SE(3) alignment "
         "(`evo_ape -a`), RPE translation over one scan, metres. Paper columns: KITTI 00.", "",
         "| | paper LeGO-LOAM ATE | paper LeGO-LOAM-SM ATE | LeGO-LOAM ATE | LeGO-LOAM-SM ATE | ours ATE | "
         "paper LeGO-LOAM RPE | paper LeGO-LOAM-SM RPE | LeGO-LOAM RPE | LeGO-LOAM-SM RPE | ours RPE |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
    if not (a and b):
        return L[:2] + ["(scene not run)"]
    pa, pb = PAPER["table2"]["lego-loam"], PAPER["table2"]["lego-loam-sm"]
    for label, ak, rk, i in rows:
        L.append(f"| {label} | {pa['ate'][i]:.2f} | {pb['ate'][i]:.2f} | {_mw(a[ak], 3)} | {_mw(b[ak], 3)} | "
                 f"{_mw(o[ak], 3) if o else '—'} | {pa['rpe'][i]:.3f} | {pb['rpe'][i]:.3f} | {_mw(a[rk], 4)} | "
                 f"{_mw(b[rk], 4)} | {_mw(o[rk], 4) if o else '—'} |")
    if o:
        peers = [(n, o.get(f"peer_{n}_ate_rmse_m"), o.get(f"peer_{n}_ate_max_m"), o.get(f"peer_{n}_rpe_trans_rmse_m"))
                 for n in ("kiss-icp", "genz-icp")]
        peers = [f"{n}: ATE RMSE {_mw(a_, 3)} m, max {_mw(b_, 3)} m, RPE RMSE {_mw(c_, 4)} m"
                 for n, a_, b_, c_ in peers if a_ and a_.get("median") is not None]
        if peers:
            L += ["", "Peers on the same scans (odometry only, no loop closure): " + "; ".join(peers) + "."]
    return L


def _table3(rep) -> list[str]:
    comps = [("Panning X/m", "return_x_m"), ("Panning Y/m", "return_y_m"), ("Panning Z/m", "return_z_m"),
             ("Total panning/m", "end_drift_m"), ("Pitch angle/deg", "return_pitch_deg"),
             ("Declination (yaw) angle/deg", "return_yaw_deg"), ("Rolling angle/deg", "return_roll_deg"),
             ("Total rotation/deg", "end_drift_deg")]
    L = ["## Table 3: pose error on return to the start", "",
         "As the paper: the pose estimated when the robot is back at its start, relative to the true pose, **mean "
         "over the runs** (here the seeds), then its worst run in brackets. The paper's Scene 1 / Scene 2 are its "
         "garage and looped corridor.", ""]
    for sk, s in rep["scenes"].items():
        if s["role"] != "return":
            continue
        ps = PAPER["table3"].get(s["paper_scene"], {})
        L += [f"### {s['paper_scene']}: {s['title']} (`{sk}`)", "",
              "| | paper LeGO-LOAM | paper LeGO-LOAM-SM | LeGO-LOAM | LeGO-LOAM-SM | ours |", "|---|---|---|---|---|---|"]
        for i, (label, k) in enumerate(comps):
            cells = []
            for ck in ("lego-loam", "lego-loam-sm", "ours"):
                st = s["configs"].get(ck, {}).get(k)
                cells.append("—" if not st or st["mean"] is None else f"{st['mean']:+.3f} ({st['worst']:+.3f})")
            L.append(f"| {label} | {ps['lego-loam'][i]:+.2f} | {ps['lego-loam-sm'][i]:+.2f} | " + " | ".join(cells)
                     + " |")
        L.append("")
    return L


def _table4(rep) -> list[str]:
    L = ["## Table 4: map dimensions on the 2-D grid", "",
         "Scene `narrow`: the corridor's free length and width and the footprints of obstacles A, B, C measured on "
         "the built grid's obstacle points (the map rebuilt after the trajectory's SE(3) alignment), against the "
         "world's truth. Paper: laser-rangefinder truth and its grid estimate, claim within 0.01 m. Ours: median "
         "estimate (worst absolute error over the seeds).", "",
         "| target | truth L x W m | paper truth L x W | paper estimate L x W | LeGO-LOAM-SM L x W (worst error) | "
         "ours L x W (worst error) |", "|---|---|---|---|---|---|"]
    s = rep["scenes"].get("narrow")
    if not s:
        return L[:2] + ["(scene not run)"]
    dims_b = (s["configs"].get("lego-loam-sm") or {}).get("dimensions", {})
    dims_o = (s["configs"].get("ours") or {}).get("dimensions", {})
    for n in sorted(set(dims_b) | set(dims_o)):
        d0 = dims_b.get(n) or dims_o.get(n)
        p = PAPER["table4"].get(n)
        cells = []
        for d in (dims_b.get(n), dims_o.get(n)):
            if not d or d["length_m"]["median"] is None:
                cells.append("—")
                continue
            cells.append(f"{d['length_m']['median']:.3f} x {d['width_m']['median']:.3f} "
                         f"({_signed(d['length_error_m']['worst'])} / {_signed(d['width_error_m']['worst'])})")
        L.append(f"| {n} | {d0['true_length_m']:.3f} x {d0['true_width_m']:.3f} | "
                 + (f"{p[0]:.3f} x {p[1]:.3f} | {p[2]:.2f} x {p[3]:.2f}" if p else "— | —") + " | "
                 + " | ".join(cells) + " |")
    return L


def _table5(rep) -> list[str]:
    L = ["## Table 5: map storage", "",
         "Bytes of the products as written: `map.pcd` (binary PCD of the 0.05 m voxel map), `octomap.bt`, the grid "
         "(`grid.pgm` + `grid.yaml`); median over seeds, configuration ours (whose maps are right; LeGO-LOAM-SM's "
         "wrecked garage map spans a larger area and stores more). The paper's point cloud is its "
         "raw accumulated map (MB), ours a voxel map: the ratio pcd : grid is not the paper's (issue 22 adds the raw "
         "cloud).", "",
         "| scene | paper cloud MB | paper octomap KB | paper grid KB | map.pcd MB | octomap.bt KB | grid KB | "
         "pcd / grid |", "|---|---|---|---|---|---|---|---|"]
    for sk, s in rep["scenes"].items():
        if not s["paper_scene"]:
            continue
        st = s["configs"].get("ours") or s["configs"].get("lego-loam-sm")
        p = PAPER["table5"][s["paper_scene"]]
        if not st:
            continue
        pcd, bt, grid = (st[k]["median"] for k in ("bytes_pcd", "bytes_octomap", "bytes_grid"))
        ratio = f"{pcd / grid:.0f}x" if pcd and grid else "—"
        L.append(f"| {s['paper_scene']} `{sk}` | {p[0]} | {p[1]} | {p[2]} | {_f(pcd and pcd / 1e6)} | "
                 f"{_f(bt and bt / 1e3, 1)} | {_f(grid and grid / 1e3, 1)} | {ratio} |")
    return L


def _reading(rep) -> list[str]:
    """The claims, each with the measured verdict and the measured reason."""
    L = ["## Reading: what this bench reproduces", ""]
    for a_key, b_key, who in (("lego-loam", "lego-loam-sm", "LeGO-LOAM-SM over LeGO-LOAM"),
                              ("ours-radius", "ours", "SegMatch on our front end")):
        for sk in ("reverse", "beyond_radius"):
            a, b = _cfg(rep, sk, a_key), _cfg(rep, sk, b_key)
            if not (a and b):
                continue
            ra, rb = a["loop_recall"]["values"], b["loop_recall"]["values"]
            higher = all(y is not None and (x is None or y > x) for x, y in zip(ra, rb))
            verdict = "**reproduced**" if higher else "**not reproduced**"
            why = _why(a, b, rep["configs"][a_key]["label"], rep["configs"][b_key]["label"])
            L.append(f"- {who}, `{sk}`: loop recall strictly higher at every seed? {verdict} "
                     f"({rep['configs'][a_key]['label']} {_seed_values(a['loop_recall'], 2)}; "
                     f"{rep['configs'][b_key]['label']} {_seed_values(b['loop_recall'], 2)}). {why}")
    for keys in (("lego-loam", "lego-loam-sm"), ("ours",)):
        for k in keys:
            st = _cfg(rep, "aliasing", k)
            if not st:
                continue
            zero = st["loops_false"]["worst"] == 0
            L.append(f"- Aliasing (`aliasing`), {rep['configs'][k]['label']}: zero false loops at every seed? "
                     f"{'**yes**' if zero else '**no**'} (false loops per seed {_seed_values(st['loops_false'])}; "
                     f"true {_seed_values(st['loops_true'])}; ATE RMSE median {_f(st['ate_rmse_m']['median'], 3)} m).")
    a, b = _cfg(rep, "aliasing", "lego-loam"), _cfg(rep, "aliasing", "lego-loam-sm")
    if a and b:
        lower = b["ate_rmse_m"]["median"] < a["ate_rmse_m"]["median"]
        L.append(f"- Aliasing: LeGO-LOAM-SM's median ATE lower than LeGO-LOAM's? {'**yes**' if lower else '**no**'} "
                 f"({_f(b['ate_rmse_m']['median'], 3)} vs {_f(a['ate_rmse_m']['median'], 3)} m).")
    for k in ("lego-loam-sm", "ours"):
        st = _cfg(rep, "narrow", k)
        if not st:
            continue
        errs = st["dimension_error_max_m"]["values"]
        ok = all(e is not None and e <= 0.01 for e in errs)
        L.append(f"- Table 4 within 0.01 m at every seed, {rep['configs'][k]['label']}: {'**yes**' if ok else '**no**'} "
                 f"(largest dimension error per seed {_seed_values(st['dimension_error_max_m'], 3)} m; "
                 f"unmeasured sides per seed {_seed_values(st['dimensions_unmeasured'])}).")
    for sk in ("garage", "corridor"):
        a, b = _cfg(rep, sk, "lego-loam"), _cfg(rep, sk, "lego-loam-sm")
        if a and b:
            better = b["end_drift_m"]["mean"] < a["end_drift_m"]["mean"]
            L.append(f"- Table 3, `{sk}`: LeGO-LOAM-SM's mean return error below LeGO-LOAM's? "
                     f"{'**yes**' if better else '**no**'} ({_f(b['end_drift_m']['mean'], 3)} vs "
                     f"{_f(a['end_drift_m']['mean'], 3)} m; loops true {_seed_values(b['loops_true'])} vs "
                     f"{_seed_values(a['loops_true'])}; LeGO-LOAM's odometry length error "
                     f"{_mw(a['odometry_length_error_pct'], 1)} %).")
    return L


def _why(a: dict, b: dict, la: str, lb: str) -> str:
    """The measured reason behind a recall comparison (``a`` radius search only, ``b`` with SegMatch)."""
    ra = [x or 0.0 for x in a["loop_recall"]["values"]]
    rb = [x or 0.0 for x in b["loop_recall"]["values"]]
    sm = f"SegMatch loops true / accepted per seed under {lb}: {_seed_values(b['loops_segmatch_true'])} / " \
         f"{_seed_values(b['loops_segmatch_accepted'])}"
    no_loops = a["loops_accepted"]["worst"] == 0
    sep = a["revisit_separation_median_m"]
    beyond = a["revisit_beyond_radius"]
    if max(ra + rb) == 0:
        where = ""
        if no_loops and sep["median"] is not None:
            where = (f" The revisit pairs are {_f(sep['median'])} m apart in {la}'s estimate (median; "
                     f"{_f(beyond['median'])} of them beyond {SEARCH_RADIUS_M:g} m).")
        return (f"Neither closes a loop.{where} {sm}. Front-end drift under {la}: odometry length error "
                f"{_mw(a['odometry_length_error_pct'], 1)} %, ATE {_mw(a['ate_rmse_m'], 2)} m.")
    if rb == ra:
        return (f"Both close the same revisit windows: SegMatch adds no window the radius search misses ({sm}).")
    if all(y >= x for x, y in zip(ra, rb)):
        return f"SegMatch adds windows at some seeds but not at every one ({sm})."
    return f"SegMatch loses windows at some seeds ({sm}; a SegMatch loop can move the map away from later revisits)."
