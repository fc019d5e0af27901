"""Drift-aware navigation evaluation: navigation results per map against the SLAM ATE of the run that built it.

For every map of a map set (:mod:`sim.nav.map_set`): the A* + pure-pursuit baseline and, with a policy, the
trained policy on the same episodes (collisions judged on the truth grid), optionally the policy driving the
MuJoCo crawler (``CrawlerNav-v0``) on the first episodes. :func:`write_drift_report` writes ``nav.csv`` (one
row per map), ``nav.json`` (rows and per-episode results) and ``success_vs_ate.png`` (success rate over the
run's ATE: the cost of map error for navigation in one plot). Metres, rates in [0, 1].
"""
from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from legosm.errors import FormatError
from legosm.io.atomic import atomic_write_text
from sim.nav.evaluate import evaluate_baseline, evaluate_policy, evaluate_policy_crawler, path_vs_reference

__all__ = ["evaluate_map_set", "write_drift_report", "plot_success_vs_ate", "ROW_FIELDS"]

ROW_FIELDS = ("map", "world", "scenario", "seed", "config", "ate_rmse_m", "trained_on", "episodes",
              "astar_success", "astar_collision", "policy_success", "policy_collision", "policy_timeout",
              "policy_vs_astar_median", "policy_vs_astar_max", "crawler_episodes", "crawler_success", "crawler_grid_success",
              "error")


def _nan(v):
    return None if v is None or (isinstance(v, float) and math.isnan(v)) else v


def evaluate_map_set(entries, *, policy=None, episodes: int = 50, seed: int = 0, crawler_episodes: int = 0,
                     physics_timestep_s: float = 0.01, progress=None) -> tuple[list[dict], dict]:
    """Rows (:data:`ROW_FIELDS`) per map and the per-episode details ``{map: {...}}``. ``progress(k, n, name)``
    after each map."""
    rows, details = [], {}
    for k, e in enumerate(entries):
        trained = policy is not None and e.name in policy.meta.get("train_maps", ())
        head = {"map": e.name, "world": e.world, "scenario": e.scenario, "seed": e.seed, "config": e.config,
                "ate_rmse_m": e.ate_rmse_m, "trained_on": trained, "episodes": episodes}
        try:
            base = evaluate_baseline(e.grid, e.truth_grid, episodes=episodes, seed=seed)
        except FormatError as exc:  # a map too far from the truth to draw an episode on: recorded, not fatal
            rows.append({f: None for f in ROW_FIELDS} | head | {"episodes": None, "error": str(exc)})
            details[e.name] = {"error": str(exc)}
            if progress is not None:
                progress(k + 1, len(entries), e.name)
            continue
        row = head | {"astar_success": base.success_rate, "astar_collision": base.collision_rate}
        det = {"astar": base.to_dict()}
        if policy is not None:
            pol = evaluate_policy(e.grid, e.truth_grid, policy, episodes=episodes, seed=seed)
            r = path_vs_reference(pol, base)
            row.update({"policy_success": pol.success_rate, "policy_collision": pol.collision_rate,
                        "policy_timeout": pol.rate("timeout"),
                        "policy_vs_astar_median": float(np.median(r)) if len(r) else None,
                        "policy_vs_astar_max": float(r.max()) if len(r) else None})
            det["policy"] = pol.to_dict()
            if crawler_episodes:
                if not e.world or e.seed is None:
                    raise ValueError(f"map {e.name}: no world / seed recorded; CrawlerNav needs them")
                n = min(crawler_episodes, episodes)
                cr = evaluate_policy_crawler(e.world, e.seed, e.grid, e.truth_grid, policy, episodes=n, seed=seed,
                                             physics_timestep_s=physics_timestep_s)
                row.update({"crawler_episodes": n, "crawler_success": cr.success_rate,
                            "crawler_grid_success": sum(x.outcome == "success" for x in pol.episodes[:n]) / n})
                det["crawler"] = cr.to_dict()
        rows.append({f: _nan(row.get(f)) for f in ROW_FIELDS})
        details[e.name] = det
        if progress is not None:
            progress(k + 1, len(entries), e.name)
    return rows, details


def summarize(rows: list[dict]) -> dict:
    """Success over all maps' episodes (each map has the same number of episodes), and the crawler transfer;
    with a policy, also over the maps it did not train on (``held_out_*``)."""
    out = _summary(rows)
    held = [r for r in rows if not r.get("trained_on")]
    if any(r.get("trained_on") for r in rows) and held:
        out.update({f"held_out_{k}": v for k, v in _summary(held).items()})
    return out


def _summary(rows: list[dict]) -> dict:
    out = {"maps": len(rows), "maps_without_episodes": sum(r.get("error") is not None for r in rows)}
    rows = [r for r in rows if r.get("error") is None]
    for key in ("astar_success", "astar_collision", "policy_success", "policy_collision", "policy_timeout"):
        vals = [r[key] for r in rows if r.get(key) is not None]
        out[key] = float(np.mean(vals)) if vals else None
    med = [r["policy_vs_astar_median"] for r in rows if r.get("policy_vs_astar_median") is not None]
    out["policy_vs_astar_median"] = float(np.median(med)) if med else None
    cr = [r for r in rows if r.get("crawler_episodes")]
    if cr:
        n = sum(r["crawler_episodes"] for r in cr)
        out["crawler_success"] = sum(r["crawler_success"] * r["crawler_episodes"] for r in cr) / n
        out["crawler_grid_success"] = sum(r["crawler_grid_success"] * r["crawler_episodes"] for r in cr) / n
        out["crawler_retained"] = (out["crawler_success"] / out["crawler_grid_success"]
                                   if out["crawler_grid_success"] else None)
    return out


def plot_success_vs_ate(rows: list[dict], path, title: str = "") -> None:
    """Success rate of each map over its run's ATE (log x): A* (squares) and the policy (dots), a colour per
    world."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    worlds = sorted({r["world"] for r in rows})
    for c, w in enumerate(worlds):
        bad = [r["ate_rmse_m"] for r in rows if r["world"] == w and r.get("error") and r["ate_rmse_m"] is not None]
        if bad:
            ax.scatter(np.maximum(bad, 1e-3), np.zeros(len(bad)), marker="x", color=f"C{c}",
                       label=f"{w}: no episode can be drawn")
        rs = [r for r in rows if r["world"] == w and r["ate_rmse_m"] is not None and not r.get("error")]
        x = np.maximum([r["ate_rmse_m"] for r in rs], 1e-3)
        ax.scatter(x, [r["astar_success"] for r in rs], marker="s", facecolors="none", edgecolors=f"C{c}",
                   label=f"{w}: A*")
        for trained, marker, label in ((False, "o", "policy"), (True, "+", "policy, training map")):
            pol = [(xx, r["policy_success"]) for xx, r in zip(x, rs)
                   if r.get("policy_success") is not None and bool(r.get("trained_on")) == trained]
            if pol:
                ax.scatter(*zip(*pol), marker=marker, color=f"C{c}", label=f"{w}: {label}")
    ax.set_xscale("log")
    ax.set_xlabel("ATE RMSE of the run that built the map (m)")
    ax.set_ylabel("navigation success rate (truth-judged)")
    ax.set_ylim(-0.03, 1.03)
    ax.grid(alpha=0.3, which="both")
    ax.set_title(title or "Navigation success vs SLAM drift")
    ax.legend(fontsize=7, loc="lower left", ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_drift_report(rows: list[dict], details: dict, out, *, meta: dict | None = None) -> dict:
    """``nav.csv``, ``nav.json`` and ``success_vs_ate.png`` in ``out`` (each written to a temporary name, then
    renamed). Returns the summary."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summ = summarize(rows)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(ROW_FIELDS)
    for r in rows:
        w.writerow(["" if r[f] is None else (f"{r[f]:.6g}" if isinstance(r[f], float) else str(r[f]))
                    for f in ROW_FIELDS])
    atomic_write_text(out / "nav.csv", buf.getvalue())
    from sim.bench.run import json_safe

    atomic_write_text(out / "nav.json", json.dumps(json_safe({**(meta or {}), "summary": summ, "maps": rows,
                                                              "episodes": details}), indent=1) + "\n")
    tmp = out / ".success_vs_ate.tmp.png"
    plot_success_vs_ate(rows, tmp)
    tmp.replace(out / "success_vs_ate.png")
    return summ


