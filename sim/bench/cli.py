"""``legosm-bench``: the simulation bench's command line.

Commands: ``simulate`` (scenario -> sequence folder [+ ROS bag]), ``run`` (scenario -> simulate, SLAM,
maps, truth, metrics, report; exit 1 when an ``expect`` threshold fails), ``regress`` (scenarios x seeds,
median/worst checked), ``sweep`` (scenarios x seeds x SLAM-config grid, ranked; process pool or Ray), ``view`` (open a run's rerun recording), ``worlds`` (list bundled worlds),
``worlds truth NAME`` (truth grid, object boxes, loop pairs), ``nav`` (A* + pure pursuit, and a trained
policy, on a run's built grid or a map set, judged on the truth, optionally driven in MuJoCo), ``nav-maps``
(bench runs -> a map set), ``train-nav`` (PPO on a map set), ``train-segmatch`` (SegMatch's random
forest from simulated truth). Every known error is
printed as one line ``legosm-bench: error: ...`` and exits 1.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from legosm.errors import LegosmError
from legosm.metrics.registry import summary_keys
from legosm.presets import preset_names
from sim.bench.peers import PEERS

PRESET_NAMES = preset_names()

PROG = "legosm-bench"


def _cmd_simulate(args) -> int:
    from sim.bench.scenario import load_scenario
    from sim.bench.simulate import simulate

    overrides = {}
    if args.seed is not None:
        overrides["seed"] = args.seed
    if args.duration is not None:
        overrides["duration_s"] = args.duration
    scenario = load_scenario(args.scenario, overrides or None)
    out = Path(args.out)
    if out.exists() and not args.force:
        raise LegosmError(f"output folder exists: {out} (use --force to replace it)")
    summary = simulate(scenario, out, distortion=False if args.no_distortion else None,
                       rosbag=args.rosbag, rosbag_version=args.rosbag_version, overwrite=args.force,
                       progress=not args.quiet)
    _print_summary(scenario, summary, args.rosbag)
    return 0


def _print_summary(scenario, s, rosbag):
    import numpy as np
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"simulate {scenario.name}", show_header=False)
    ms = np.asarray(s.sweep_wall_ms) if s.sweep_wall_ms else np.zeros(1)
    rows = [
        ("sequence", str(s.out)),
        ("scans", str(s.n_scans)),
        ("simulated", f"{s.sim_seconds:.1f} s"),
        ("wall", f"{s.wall_seconds:.1f} s"),
        ("real-time factor", f"{s.realtime_factor:.2f}"),
        ("per sweep (physics + cast)", f"median {np.median(ms):.1f} ms, p95 {np.percentile(ms, 95):.1f} ms"),
        ("route", "done" if s.route_done else "not finished"),
    ]
    if rosbag:
        rows.append(("ROS bag", str(rosbag)))
    for k, v in rows:
        t.add_row(k, v)
    Console().print(t)


def _console():
    """A rich console; 160 columns when the output is not a terminal (logs, CI), so tables do not wrap."""
    from rich.console import Console

    return Console() if sys.stdout.isatty() else Console(width=160)


def _print_run(res, console) -> None:
    from rich.table import Table

    from sim.bench.run import fmt_value

    m = res.metrics
    console.print(f"bench run {m.get('scenario')} seed {m.get('seed')}: {res.out}")
    t = Table()
    peers = list(m.get("peers") or {})
    for c in ("metric", "LegoSM", *peers):
        t.add_column(c, justify="left" if c == "metric" else "right")
    keys = summary_keys()
    for k in keys:
        t.add_row(k, fmt_value(m.get(k)), *(fmt_value(m["peers"][p].get(k)) for p in peers))
    console.print(t)
    for c in res.checks:
        console.print(("[green]" if c.passed else "[red]") + c.line() + "[/]")
    if not res.checks:
        console.print("no expect thresholds in this scenario")


def _cmd_run(args) -> int:
    from sim.bench.run import run_bench

    console = _console()
    res = run_bench(args.scenario, args.out, seed=args.seed, rerun=args.rerun, peers=args.peer or (),
                    slam_overrides=slam_overrides(args),
                    progress=not args.quiet, overwrite=args.force)
    _print_run(res, console)
    failed = [c for c in res.checks if not c.passed]
    for c in failed:
        print(f"{PROG}: expect failed: {c.line()}", file=sys.stderr)
    return 1 if failed else 0


def _seeds(text: str) -> list[int]:
    try:
        if "," in text:
            seeds = [int(x) for x in text.split(",") if x.strip()]
        else:
            seeds = list(range(int(text)))
    except ValueError:
        raise LegosmError(f"--seeds: expected a count (3) or a list (0,1,2), got {text!r}") from None
    if not seeds or min(seeds) < 0:
        raise LegosmError(f"--seeds: need at least one non-negative seed, got {text!r}")
    return seeds


def _seed_filter(text: str, option: str = "--seeds") -> list[int]:
    """Seeds that select maps: a list (3 or 0,2) or a range (0-2); unlike ``--seeds`` of runs, '3' is seed 3."""
    try:
        out = []
        for part in (x.strip() for x in text.split(",") if x.strip()):
            if "-" in part:
                a, b = (int(v) for v in part.split("-", 1))
                out.extend(range(a, b + 1))
            else:
                out.append(int(part))
    except ValueError:
        raise LegosmError(f"{option}: expected seeds (3, 0,2 or 0-2), got {text!r}") from None
    if not out:
        raise LegosmError(f"{option}: no seed in {text!r}")
    return out


def _default_scenarios() -> list[Path]:
    from sim.bench.scenario import load_scenario

    found = [p for p in sorted(Path("scenarios").glob("*.yaml")) if load_scenario(p).expect]
    if not found:
        raise LegosmError("no scenarios given and none with expect thresholds in ./scenarios")
    return found


def set_overrides(items) -> dict:
    """``["a.b=1", ...]`` -> nested dict; values parsed as YAML. Errors name the item."""
    import yaml

    from legosm.errors import ConfigError
    from legosm.presets import nested_overrides

    flat, item_of = {}, {}
    for item in items or ():
        key, eq, val = item.partition("=")
        if not eq or not key or any(not k for k in key.split(".")):
            raise LegosmError(f"--set {item!r}: expected KEY=VALUE with a dotted config key, e.g. mapping.knn=8")
        flat[key], item_of[key] = yaml.safe_load(val), item
    try:
        return nested_overrides(flat)
    except ConfigError as exc:  # "<key>: <section> is set to a value and used as a section"
        key, _, why = str(exc).partition(": ")
        raise LegosmError(f"--set {item_of[key]!r}: {why}") from None


def slam_overrides(args) -> dict:
    """The SLAM overrides of a run: the ``--preset``'s fields, then every ``--set`` on top."""
    from legosm.presets import preset_overrides
    from legosm.strict_yaml import merge_into

    tree = preset_overrides(args.preset) if getattr(args, "preset", None) else {}
    merge_into(tree, set_overrides(args.set))
    return tree


def _cmd_paper(args) -> int:
    from sim.bench.paper import CONFIGS, SCENES, run_paper

    def pick(items, names, what):
        if not names:
            return items
        known = {i.key: i for i in items}
        bad = [n for n in names if n not in known]
        if bad:
            raise LegosmError(f"--{what}: unknown {', '.join(bad)}; valid: {', '.join(known)}")
        return tuple(known[n] for n in names)

    console = _console()
    rep = run_paper(args.out, _seeds(args.seeds), jobs=args.jobs, scenarios_dir=args.scenarios, force=args.force,
                    progress=not args.quiet, keep_sequences=args.keep_sequences, console=console,
                    peers=() if args.no_peers else ("kiss-icp", "genz-icp"),
                    scenes=pick(SCENES, args.scene, "scene"), configs=pick(CONFIGS, args.config, "config"),
                    engine=args.engine, address=args.address, max_retries=args.max_retries)
    print(f"wrote {Path(args.out) / 'paper.md'} ({len(rep['scenes'])} scenes, seeds "
          f"{', '.join(map(str, rep['seeds']))}; {rep['wall_s']:.0f} s)")
    return 0


def _cmd_regress(args) -> int:
    from rich.table import Table

    from sim.bench.regress import regress
    from sim.bench.run import fmt_value

    console = _console()
    scenarios = [Path(p) for p in args.scenarios] or _default_scenarios()
    res = regress(scenarios, _seeds(args.seeds), args.out, jobs=args.jobs, progress=not args.quiet,
                  peers=tuple(args.peer or ()), slam_overrides=slam_overrides(args),
                  baseline=args.baseline, write_baseline=args.write_baseline, engine=args.engine,
                  address=args.address, max_retries=args.max_retries)
    t = Table(title=f"regression over seeds {args.seeds}: {res.out}/summary.md")
    for c in ("scenario", "metric", "median", "worst", "bound", "result"):
        t.add_column(c, justify="left" if c in ("scenario", "metric", "bound") else "right")
    for name, s in res.scenarios.items():
        checks = {c["metric"]: c for c in s["checks"]}
        for k, st in s["metrics"].items():
            c = checks.get(k)
            bound = f"{c['bound']} ({c['over']})" if c else ""
            t.add_row(name, k, fmt_value(st["median"]), fmt_value(st["worst"]), bound,
                      ("[green]pass[/]" if c["passed"] else "[red]FAIL[/]") if c else "")
        for seed in s.get("errors") or {}:
            t.add_row(name, f"seed {seed}", "[red]run failed[/]", "", "(see below)", "[red]FAIL[/]")
    console.print(t)
    for name, s in res.scenarios.items():
        for c in s["checks"]:
            if not c["passed"]:
                v = "missing" if c["value"] is None else fmt_value(c["value"])
                print(f"{PROG}: expect failed: {name}: {c['metric']} = {v} ({c['over']} over seeds), "
                      f"bound {c['bound']}", file=sys.stderr)
        for seed, err in (s.get("errors") or {}).items():
            print(f"{PROG}: run failed: {name} seed {seed}: {err}", file=sys.stderr)
    for r in res.regressions:
        print(f"{PROG}: regression against {args.baseline}: {r.line()}", file=sys.stderr)
    if args.baseline and not res.regressions:
        print(f"baseline {args.baseline}: no metric worse than its tolerance")
    if args.write_baseline:
        print(f"baseline written: {args.write_baseline}")
    return 0 if res.passed and not res.regressions else 1


def _cmd_view(args) -> int:
    from sim.bench.recording import open_viewer

    cmd = open_viewer(args.run, dry_run=args.print_command)
    if args.print_command:
        print(" ".join(map(str, cmd)))
    return 0


def _cmd_nav(args) -> int:
    import json
    import math
    from dataclasses import asdict

    import numpy as np
    from rich.progress import Progress
    from rich.table import Table

    from legosm.errors import FormatError
    from legosm.io.atomic import atomic_write_text
    from sim.bench.run import json_safe
    from sim.nav.evaluate import closed_loop, evaluate_baseline, run_grids

    console = _console()
    policy = None
    if args.policy:
        from sim.nav.rl import NavPolicy

        policy = NavPolicy(args.policy)
    if args.crawler and policy is None:
        print(f"{PROG}: nav: --crawler needs --policy (the A* drive in MuJoCo is --closed-loop)", file=sys.stderr)
        return 2
    if not (Path(args.run) / "grid.yaml").is_file() and Path(args.run).exists():
        return _nav_map_set(args, policy, console)
    grid, truth, run_metrics = run_grids(args.run)
    if truth is None:
        console.print(f"[yellow]{args.run}: no truth_grid.yaml: collisions are judged on the built grid[/]")
    with Progress(console=console, transient=True, disable=args.quiet) as bar:
        task = bar.add_task("A* + pure pursuit", total=args.episodes)
        rep = evaluate_baseline(grid, truth, episodes=args.episodes, seed=args.seed,
                                max_episode_steps=args.max_steps, speed_mps=args.speed, inflation_m=args.inflation,
                                progress=lambda k, n, o: bar.update(task, completed=k))
        pol = crawl = None
        if policy is not None:
            from sim.nav.evaluate import evaluate_policy, evaluate_policy_crawler

            task_p = bar.add_task("policy", total=args.episodes)
            pol = evaluate_policy(grid, truth, policy, episodes=args.episodes, seed=args.seed,
                                  max_episode_steps=min(args.max_steps, 1000),
                                  progress=lambda k, n, o: bar.update(task_p, completed=k))
            if args.crawler:
                world, wseed = run_metrics.get("world"), run_metrics.get("seed")
                if not world or wseed is None:
                    raise FormatError(f"{Path(args.run) / 'metrics.json'}: needs the fields 'world' and 'seed' "
                                      "for --crawler")
                task_c = bar.add_task("policy in MuJoCo (CrawlerNav-v0)", total=args.crawler)
                crawl = evaluate_policy_crawler(world, int(wseed), grid, truth, policy, episodes=args.crawler,
                                                seed=args.seed, physics_timestep_s=args.physics_timestep,
                                                progress=lambda k, n, o: bar.update(task_c, completed=k))
        drives = []
        if args.closed_loop:
            task2 = bar.add_task("MuJoCo closed loop", total=args.closed_loop)
            drives = closed_loop(args.run, episodes=args.closed_loop, seed=args.seed, speed_mps=args.speed,
                                 inflation_m=args.inflation, progress=lambda k, n, o: bar.update(task2, completed=k))
    summ = rep.summary()
    console.print(f"nav {args.run}: {summ['episodes']} episodes, seed {args.seed}, collisions judged on the "
                  f"{'truth' if truth else 'built'} grid")
    t = Table(show_header=False)
    pct = lambda v: f"{100 * v:.1f} %"  # noqa: E731
    ratio = lambda v: "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.3f}"  # noqa: E731
    for label, value in (("success", pct(summ["success_rate"])), ("collision", pct(summ["collision_rate"])),
                         ("timeout", pct(summ["timeout_rate"])), ("no plan", pct(summ["no_plan_rate"])),
                         ("path / truth optimum, mean", ratio(summ["path_ratio_mean"])),
                         ("path / truth optimum, median", ratio(summ["path_ratio_median"])),
                         ("path / truth optimum, max", ratio(summ["path_ratio_max"])),
                         ("wall", f"{rep.wall_s:.1f} s")):
        t.add_row(label, value)
    if drives:
        ok = sum(d.ok for d in drives)
        t.add_row("MuJoCo: reached without contact", f"{ok} of {len(drives)}")
    if pol is not None:
        from sim.nav.evaluate import path_vs_reference

        r = path_vs_reference(pol, rep)
        for label, value in (("policy: success", pct(pol.success_rate)), ("policy: collision", pct(pol.collision_rate)),
                             ("policy: timeout", pct(pol.rate("timeout"))),
                             ("policy path / A* path, median", ratio(float(np.median(r)) if len(r) else None)),
                             ("policy path / A* path, max", ratio(float(r.max()) if len(r) else None)),
                             ("policy: wall", f"{pol.wall_s:.1f} s")):
            t.add_row(label, value)
    if crawl is not None:
        n = len(crawl.episodes)
        grid_ok = sum(e.outcome == "success" for e in pol.episodes[:n])
        t.add_row("policy in MuJoCo: success", f"{sum(e.outcome == 'success' for e in crawl.episodes)} of {n} "
                  f"(grid env, same episodes: {grid_ok} of {n})")
    console.print(t)
    for d in drives:
        if not d.ok:
            hit = ", ".join(f"{n}@{tt:.1f}s" for tt, n in d.contacts[:3]) or "none"
            console.print(f"MuJoCo drive {d.index}: goal error {d.goal_error_m:.2f} m, contacts {hit}")
    if args.json:
        out = rep.to_dict()
        out["closed_loop"] = [{**asdict(d), "ok": d.ok} for d in drives]
        if pol is not None:
            out["policy"] = {"path": str(policy.path), **pol.to_dict()}
        if crawl is not None:
            out["policy_crawler"] = crawl.to_dict()
        atomic_write_text(Path(args.json), json.dumps(json_safe(out), indent=1) + "\n")
    gated = pol.success_rate if pol is not None else summ["success_rate"]
    if args.min_success is not None and gated < args.min_success:
        who = "policy" if pol is not None else "A*"
        print(f"{PROG}: nav: {who} success rate {gated:.3f} is below --min-success {args.min_success}",
              file=sys.stderr)
        return 1
    if drives and not all(d.ok for d in drives) and args.min_success is not None:
        print(f"{PROG}: nav: {sum(not d.ok for d in drives)} MuJoCo drive(s) failed", file=sys.stderr)
        return 1
    return 0


def _nav_map_set(args, policy, console) -> int:
    """``nav`` on a map set (or a folder of bench runs): per map A* (and the policy), the drift-aware report."""
    from rich.progress import Progress
    from rich.table import Table

    from sim.nav.drift import evaluate_map_set, summarize, write_drift_report
    from sim.nav.map_set import load_map_set

    entries = load_map_set(args.run, seeds=_seed_filter(args.seeds) if args.seeds else None,
                           worlds=args.worlds.split(",") if args.worlds else None)
    console.print(f"nav {args.run}: {len(entries)} maps x {args.episodes} episodes, seed {args.seed}"
                  + (f", policy {policy.path}" if policy is not None else ""))
    with Progress(console=console, transient=True, disable=args.quiet) as bar:
        task = bar.add_task("maps", total=len(entries))
        rows, details = evaluate_map_set(entries, policy=policy, episodes=args.episodes, seed=args.seed,
                                         crawler_episodes=args.crawler, physics_timestep_s=args.physics_timestep,
                                         progress=lambda k, n, name: bar.update(task, completed=k))
    t = Table()
    cols = ["map", "ATE m", "A* success"] + (["policy success", "collision", "path / A*"] if policy else [])
    cols += ["MuJoCo (grid)"] if args.crawler else []
    for c in cols:
        t.add_column(c, justify="left" if c == "map" else "right")
    f = lambda v, fmt: "n/a" if v is None else format(v, fmt)  # noqa: E731
    for r in rows:
        cells = [r["map"], f(r["ate_rmse_m"], ".3f"), f(r["astar_success"], ".2f")]
        if policy:
            cells += [f(r["policy_success"], ".2f"), f(r["policy_collision"], ".2f"),
                      f(r["policy_vs_astar_median"], ".3f")]
        if args.crawler:
            cells += [f"{f(r['crawler_success'], '.2f')} ({f(r['crawler_grid_success'], '.2f')})"]
        t.add_row(*cells)
    console.print(t)
    meta = {"source": str(args.run), "episodes": args.episodes, "seed": args.seed,
            "policy": None if policy is None else str(policy.path)}
    summ = write_drift_report(rows, details, args.out, meta=meta) if args.out else summarize(rows)
    console.print("all maps: " + ", ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}"
                                            for k, v in summ.items() if v is not None))
    if args.out:
        console.print(f"wrote {args.out}/nav.csv, nav.json, success_vs_ate.png")
    gated = summ["policy_success"] if policy is not None else summ["astar_success"]
    if args.min_success is not None and gated < args.min_success:
        print(f"{PROG}: nav: success rate {gated:.3f} over {len(rows)} maps is below --min-success "
              f"{args.min_success}", file=sys.stderr)
        return 1
    return 0


def _cmd_nav_maps(args) -> int:
    from sim.nav.map_set import build_map_set

    entries = build_map_set(args.sources, args.out, seeds=_seed_filter(args.seeds) if args.seeds else None,
                            scenarios=args.scenarios.split(",") if args.scenarios else None,
                            worlds=args.worlds.split(",") if args.worlds else None,
                            configs=args.configs.split(",") if args.configs else None)
    worlds = sorted({e.world for e in entries})
    print(f"{args.out}: {len(entries)} maps ({', '.join(worlds)}); maps.yaml lists them with each run's ATE")
    return 0


def _cmd_train_nav(args) -> int:
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from sim.nav.map_set import load_map_set
    from sim.nav.rl import TrainSettings, train_policy

    console = _console()
    train = load_map_set(args.maps, seeds=_seed_filter(args.seeds) if args.seeds else None,
                         worlds=args.worlds.split(",") if args.worlds else None)
    held = None
    if args.eval_maps or args.eval_seeds or args.eval_worlds:
        eval_seeds = _seed_filter(args.eval_seeds, "--eval-seeds") if args.eval_seeds else None
        held = load_map_set(args.eval_maps or args.maps, seeds=eval_seeds,
                            worlds=args.eval_worlds.split(",") if args.eval_worlds else None)
        overlap = {e.name for e in train} & {e.name for e in held} if not args.eval_maps else set()
        if overlap:
            console.print(f"[yellow]{len(overlap)} evaluation map(s) are also training maps[/]")
    if args.steps < 1 or args.envs < 1:
        print(f"{PROG}: train-nav: --steps and --envs must be positive", file=sys.stderr)
        return 2
    s = TrainSettings(steps=args.steps, n_envs=args.envs, seed=args.seed, eval_every=args.eval_every,
                      eval_episodes=args.eval_episodes)
    console.print(f"train-nav: PPO, {args.steps} env steps on {len(train)} maps ({args.envs} envs), evaluated "
                  f"every {args.eval_every} steps on {len(held) if held else len(train)} "
                  f"{'held-out' if held else 'training'} maps")
    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                  TimeElapsedColumn(), TimeRemainingColumn(), console=console, transient=True,
                  disable=args.quiet) as bar:
        task = bar.add_task("env steps", total=args.steps)
        meta = train_policy(train, args.out, s, eval_entries=held,
                            progress=lambda n, tot: bar.update(task, completed=min(n, tot)),
                            log=lambda line: console.print(line))
    fe = meta["final_eval"]
    console.print(f"{args.out}: {meta['env_steps']} env steps in {meta['wall_s'] / 60:.1f} min "
                  f"({meta['steps_per_s']:.0f} steps/s); final evaluation: success {fe['eval_success']:.3f}, "
                  f"collision {fe['eval_collision']:.3f}, timeout {fe['eval_timeout']:.3f}; "
                  "learning_curve.png, learning_curve.csv, train.json, policy.zip")
    return 0


def _cmd_worlds(args) -> int:
    from rich.console import Console
    from rich.table import Table

    from sim.physics.world import bundled_world_names
    from sim.truth.grid import world_stats

    t = Table(title="bundled worlds (seed %d)" % args.seed)
    for col in ("world", "size x*y*z (m)", "geoms", "faces", "objects static/ground", "routes (m)"):
        t.add_column(col, justify="left" if col in ("world", "routes (m)") else "right")
    for name in bundled_world_names():
        st = world_stats(name, seed=args.seed)
        size = " x ".join(f"{v:.1f}" for v in st["size_m"])
        routes = ", ".join(f"{k} {v:.0f}" for k, v in st["routes"].items()) or "-"
        t.add_row(name, size, str(st["geoms"]), f"{st['faces']:,}",
                  f"{st['objects']['static']}/{st['objects']['ground']}", routes)
    Console(width=None if sys.stdout.isatty() else 160).print(t)
    return 0


def _cmd_worlds_truth(args) -> int:
    from sim.truth.grid import write_truth

    s = write_truth(args.name, args.out, seed=args.seed, resolution_m=args.resolution, band_m=tuple(args.band),
                    sequence=args.sequence, loop_radius_m=args.loop_radius, loop_min_gap_s=args.loop_gap)
    h, w = s["grid_shape"]
    print(f"{args.out}: truth_grid.yaml/.pgm {w} x {h} cells at {args.resolution} m "
          f"(occupied {s['occupied']}, free {s['free']}, unknown {s['unknown']}); objects.yaml {s['objects']} objects"
          + (f"; loop_pairs.csv {s['loop_pairs']} pairs over {s['loop_query_scans']} scans" if "loop_pairs" in s
             else ""))
    return 0


def _collect(job):
    """One scenario's training pairs (runs in a worker process)."""
    from legosm.config import LegoSMConfig, load_config
    from sim.bench.scenario import load_scenario
    from sim.bench.segmatch_training import collect_pairs
    from sim.bench.simulate import simulate_once

    path, seed, work, config = job
    scenario = load_scenario(path, {"seed": seed} if seed is not None else None)
    seq = simulate_once(scenario, Path(work) / f"{scenario.name}-seed{scenario.seed}")
    cfg = load_config(config) if config else LegoSMConfig()
    return f"{scenario.name} (seed {scenario.seed})", collect_pairs(seq, cfg, seed=scenario.seed, cache=True)


def _cmd_train_segmatch(args) -> int:
    from concurrent.futures import ProcessPoolExecutor

    from rich.console import Console
    from rich.table import Table

    from sim.bench.segmatch_training import train_segmatch, write_model

    out = Path(args.out)
    if out.exists() and not args.force:
        raise LegosmError(f"output file exists: {out} (use --force to replace it)")
    jobs = [(p, args.seed, args.work, args.config) for p in args.scenarios]
    jobs += [(p, None, args.work, args.config) for p in args.held_out]
    console = Console(stderr=True)
    console.print(f"train-segmatch: simulating and segmenting {len(jobs)} scenario(s) in {args.work} "
                  f"with {args.jobs} process(es) ...")
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(_collect, jobs))
    train = dict(results[:len(args.scenarios)])
    test = dict(results[len(args.scenarios):])
    model = train_segmatch(train, test, threshold=args.threshold, seed=args.seed, max_depth=args.max_depth,
                           min_samples_leaf=args.min_samples_leaf)
    model.meta["scenarios"] = {"train": [str(p) for p in args.scenarios], "held_out": [str(p) for p in args.held_out],
                               "train_seed": args.seed}
    write_model(model, out)
    t = Table(title=f"SegMatch random forest -> {out} ({model.n_trees} trees, {len(model.feature)} nodes, "
                    f"P >= {args.threshold})")
    for col in ("set", "scenario", "pairs", "positives", "accepted", "precision", "recall"):
        t.add_column(col)
    for kind in ("train", "test"):
        for name, r in model.meta[kind].items():
            t.add_row(kind, name, str(r["pairs"]), str(r["positives"]), str(r["accepted"]),
                      f"{r['precision']:.3f}", f"{r['recall']:.3f}")
    Console().print(t)
    return 0


def _add_engine(a) -> None:
    """``--engine``, ``--address``, ``--max-retries``: where the runs execute (sim.bench.executors)."""
    a.add_argument("--engine", choices=("process", "ray"), default="process",
                   help="process: --jobs local processes (default); ray: one Ray task per run (pip install -e "
                        "'.[cluster]'), on a local Ray instance with --jobs CPUs or the cluster at --address")
    a.add_argument("--address", metavar="auto|HOST:PORT",
                   help="with --engine ray: join this existing Ray cluster (auto: the one started on this machine "
                        "with `ray start --head`)")
    a.add_argument("--max-retries", type=int, default=3,
                   help="with --engine ray: re-run a run whose worker process died up to this many times (default 3)")


def _cmd_sweep(args) -> int:
    from rich.table import Table

    from sim.bench.sweep import run_sweep

    console = _console()
    res = run_sweep(args.sweep, args.out, engine=args.engine, jobs=args.jobs, address=args.address,
                    max_retries=args.max_retries, progress=not args.quiet, force=args.force)
    t = Table(title=f"sweep: {res.out}/summary.md ({res.computed} runs computed, {res.reused} reused, "
                    f"{res.wall_s:.0f} s)")
    for c in ("rank", "configuration", "objective", "goals met", "errors"):
        t.add_column(c, justify="left" if c == "configuration" else "right")
    from sim.bench.run import fmt_value

    for e in res.ranking:
        t.add_row(str(e["rank"]), e["config"], fmt_value(e["objective"]),
                  f"{e['scenarios_meeting_goals']}/{e['scenarios_with_goals']}", str(e["errors"]))
    console.print(t)
    for r in res.rows:
        if r["error"]:
            print(f"{PROG}: run failed: {r['config']} {r['scenario']} seed {r['seed']}: {r['error']}", file=sys.stderr)
    return 1 if res.errors else 0


def build_parser() -> argparse.ArgumentParser:
    from legosm import __version__

    p = argparse.ArgumentParser(prog=PROG, description="MuJoCo simulation bench for legosm (LeGO-LOAM-SM).")
    p.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("simulate", help="simulate a scenario into a sequence folder with ground truth",
                       description="Simulate SCENARIO and write a sequence folder (scans, stamps, ground truth, "
                                   "labels, objects). Example: legosm-bench simulate scenarios/simple_loop_short.yaml "
                                   "--out runs/demo")
    s.add_argument("scenario", help="scenario YAML file")
    s.add_argument("--out", required=True, help="output sequence folder (written atomically)")
    s.add_argument("--duration", type=float, help="recorded seconds (overrides duration_s)")
    s.add_argument("--seed", type=int, help="seed (overrides the scenario's)")
    s.add_argument("--no-distortion", action="store_true", help="cast every column from the stamp pose")
    s.add_argument("--rosbag", help="also write a ROS bag here (PointCloud2 + Odometry)")
    s.add_argument("--rosbag-version", type=int, choices=(1, 2), default=2, help="ROS 1 .bag or ROS 2 folder")
    s.add_argument("--force", action="store_true", help="replace an existing output folder")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=_cmd_simulate)

    r = sub.add_parser("run", help="simulate, SLAM, map, score against truth, report; exit 1 if an expect fails",
                       description="Run SCENARIO end to end into OUT: the sequence, every SLAM output, truth grid, "
                                   "metrics.json, report.md with trajectory.png, errors.png and grid.png (and run.rrd "
                                   "with --rerun). Exits 1 when a threshold of the scenario's expect fails, naming "
                                   "it. Example: legosm-bench run scenarios/narrow_corridor_short.yaml --out runs/nc")
    r.add_argument("scenario", help="scenario YAML file")
    r.add_argument("--out", required=True, help="output run folder (written atomically)")
    r.add_argument("--seed", type=int, help="seed (overrides the scenario's)")
    r.add_argument("--rerun", action="store_true", help="also write run.rrd for the rerun viewer")
    r.add_argument("--preset", choices=PRESET_NAMES, default=None,
                   help="SLAM preset under the --set overrides: default (ours), lego-loam (LeGO-LOAM's rules), "
                        "lego-loam-sm (the paper's: LeGO-LOAM + SegMatch); see legosm/presets.py")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="SLAM config override, dotted key, YAML value (e.g. mapping.keyframe_distance_m=1.0)")
    r.add_argument("--peer", action="append", choices=PEERS,
                   help="also run this odometry on the same scans and add its metrics as a column")
    r.add_argument("--force", action="store_true", help="replace an existing output folder")
    r.add_argument("--quiet", action="store_true", help="no progress display")
    r.set_defaults(func=_cmd_run)

    g = sub.add_parser("regress", help="bench-run scenarios x seeds in parallel; median/worst against expect",
                       description="Run every SCENARIO (default: the ./scenarios files with expect thresholds) for "
                                   "every seed in parallel processes, combine each metric over the seeds (median, "
                                   "worst) and check the expect thresholds on the statistic they name. Writes "
                                   "OUT/<scenario>/seed<k>/ runs, OUT/summary.json and OUT/summary.md; exits 1 on "
                                   "any failure. Example: legosm-bench regress scenarios/loop_corridor_short.yaml "
                                   "--seeds 3 --jobs 2 --out runs/regress")
    g.add_argument("scenarios", nargs="*", help="scenario YAML files")
    g.add_argument("--seeds", default="3", help="a count (3 = seeds 0,1,2) or a list (0,4,7); default 3")
    g.add_argument("--jobs", type=int, default=max(1, (os.cpu_count() or 2)), help="parallel runs (default: cores)")
    g.add_argument("--out", required=True, help="output folder")
    g.add_argument("--peer", action="append", choices=PEERS,
                   help="also run this peer odometry in every run (its ATE becomes peer_<name>_ate_rmse_m)")
    g.add_argument("--preset", choices=PRESET_NAMES, default=None,
                   help="SLAM preset under the --set overrides: default (ours), lego-loam (LeGO-LOAM's rules), "
                        "lego-loam-sm (the paper's: LeGO-LOAM + SegMatch); see legosm/presets.py")
    g.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="SLAM config override for every run, dotted key, YAML value (e.g. mapping.knn=8)")
    g.add_argument("--baseline", type=Path, metavar="SUMMARY_JSON",
                   help="fail (exit 1) when a metric is worse than this stored baseline by more than its tolerance "
                        "(the baseline's seed-to-seed spread or the metric's noise margin, whichever is larger)")
    g.add_argument("--write-baseline", type=Path, metavar="FILE",
                   help="store this regression's per-metric statistics as a baseline file")
    _add_engine(g)
    g.add_argument("--quiet", action="store_true", help="no progress display")
    g.set_defaults(func=_cmd_regress)

    sw = sub.add_parser("sweep", help="scenarios x seeds x SLAM-config grid as bench runs; ranked results",
                        description="Run every configuration of SWEEP.yaml (a grid of dotted SLAM-config keys and/or "
                                    "named configurations) on every scenario and seed it names, locally or on Ray, "
                                    "and write OUT/results.csv + results.parquet (one row per run), OUT/summary.md "
                                    "(median / worst per configuration, ranking by the objective, per scenario), "
                                    "OUT/figures/ and OUT/runs/. Runs already finished in OUT are reused (resume); "
                                    "exit 1 when a run failed. Example: legosm-bench sweep sweeps/corridors_short.yaml "
                                    "--out runs/sweep --jobs 2 --engine ray")
    sw.add_argument("sweep", help="sweep YAML file (see sim/bench/sweep.py)")
    sw.add_argument("--out", required=True, help="output folder")
    sw.add_argument("--jobs", type=int, default=max(1, (os.cpu_count() or 2)),
                    help="parallel runs: local processes, or the CPUs of a local Ray instance (default: cores)")
    _add_engine(sw)
    sw.add_argument("--force", action="store_true", help="recompute runs already finished in OUT")
    sw.add_argument("--quiet", action="store_true", help="no progress display")
    sw.set_defaults(func=_cmd_sweep)

    pp = sub.add_parser("paper", help="the seed paper's comparison: LeGO-LOAM vs LeGO-LOAM-SM, Tables 1-5 -> paper.md",
                        description="Bench-run the paper's scenes (reverse revisit, drift beyond the search radius, "
                                    "aliasing mine, garage, looped corridor, narrow corridor) with the presets "
                                    "lego-loam, lego-loam-sm and ours for every seed, in parallel, and write "
                                    "OUT/paper.md (Tables 1-5 beside the paper's values, the loop-closure "
                                    "comparison, a reading of every claim), OUT/figures/ and OUT/paper.json. Runs "
                                    "already in OUT/runs are reused (resume); --force recomputes. Example: "
                                    "legosm-bench paper --out runs/paper --seeds 3 --jobs 2")
    pp.add_argument("--out", required=True, help="output folder")
    pp.add_argument("--seeds", default="3", help="a count (3 = seeds 0,1,2) or a list (0,4,7); default 3")
    pp.add_argument("--jobs", type=int, default=max(1, (os.cpu_count() or 2)), help="parallel runs (default: cores)")
    pp.add_argument("--scenarios", default="scenarios", help="folder of the bundled scenario files")
    pp.add_argument("--scene", action="append", help="only this scene (repeatable; default: all)")
    pp.add_argument("--config", action="append", help="only this configuration (repeatable; default: all)")
    pp.add_argument("--no-peers", action="store_true", help="skip the KISS-ICP and GenZ-ICP rows")
    pp.add_argument("--keep-sequences", action="store_true",
                    help="keep each run's simulated scans and map keyframes (about 0.7 GB per 100 s simulated)")
    pp.add_argument("--force", action="store_true", help="recompute runs already in OUT/runs")
    _add_engine(pp)
    pp.add_argument("--quiet", action="store_true", help="no progress display")
    pp.set_defaults(func=_cmd_paper)

    v = sub.add_parser("view", help="open a bench run's rerun recording (run.rrd) in the rerun viewer",
                       description="Open OUT/run.rrd (written by legosm-bench run --rerun) in the rerun viewer.")
    v.add_argument("run", help="bench run folder or .rrd file")
    v.add_argument("--print-command", action="store_true", help="print the viewer command instead of running it")
    v.set_defaults(func=_cmd_view)

    n = sub.add_parser("nav", help="A* + pure pursuit on a bench run's built grid, collisions judged on its truth",
                       description="Navigate EPISODES start/goal pairs (drawn as legosm/GridNav-v0 draws them, first "
                                   "reset seeded with --seed) on RUN's grid.yaml with the reference planner (A*, "
                                   "8-connected, inflated) and pure pursuit; collisions are judged on RUN's "
                                   "truth_grid.yaml. Prints success, collision and timeout rates and the driven path "
                                   "over the truth-grid optimum. --closed-loop K also drives the MuJoCo crawler along "
                                   "K plans in RUN's world. Example: legosm-bench nav runs/demo --episodes 50 --seed 0")
    n.add_argument("run", help="bench run folder (grid.yaml, truth_grid.yaml, metrics.json)")
    n.add_argument("--episodes", type=int, default=50, help="episodes (default 50)")
    n.add_argument("--seed", type=int, default=0, help="seed of the first reset (default 0)")
    n.add_argument("--closed-loop", type=int, default=0, metavar="K", help="also drive K episodes in MuJoCo")
    n.add_argument("--max-steps", type=int, default=3000, help="steps (0.1 s) before a timeout (default 3000)")
    n.add_argument("--speed", type=float, default=0.8, help="pure pursuit speed, m/s (default 0.8)")
    n.add_argument("--inflation", type=float, default=0.1, help="clearance margin, metres (default 0.1)")
    n.add_argument("--min-success", type=float, help="exit 1 when the success rate (or a MuJoCo drive) falls short")
    n.add_argument("--json", help="also write the per-episode results here (one run)")
    n.add_argument("--policy", metavar="MODEL", help="also run this trained policy (legosm-bench train-nav) on the "
                                                     "same episodes; --min-success then gates the policy")
    n.add_argument("--crawler", type=int, default=0, metavar="K",
                   help="with --policy: also let the policy drive the MuJoCo crawler (CrawlerNav-v0) on the first K "
                        "episodes")
    n.add_argument("--physics-timestep", type=float, default=0.01,
                   help="CrawlerNav physics step, s (default 0.01; the bench drives at 0.002)")
    n.add_argument("--out", help="map set: write nav.csv, nav.json and success_vs_ate.png here")
    n.add_argument("--seeds", help="map set: only maps of these seeds (3, 0,2 or 0-2)")
    n.add_argument("--worlds", help="map set: only maps of these worlds (comma-separated globs)")
    n.add_argument("--quiet", action="store_true", help="no progress display")
    n.set_defaults(func=_cmd_nav)

    nm = sub.add_parser("nav-maps", help="collect the grids of bench runs (regress / sweep / run outputs) into a map "
                                         "set for train-nav and nav",
                        description="Copy grid.yaml/.pgm and truth_grid.yaml/.pgm of every bench run folder below "
                                    "SOURCES into OUT/<name>/ and list them, with each run's world, scenario, seed, "
                                    "configuration and ATE, in OUT/maps.yaml. Example: legosm-bench nav-maps "
                                    "runs/nav-sweep --out runs/navmaps")
    nm.add_argument("sources", nargs="+", help="regress / sweep output folders or run folders")
    nm.add_argument("--out", required=True, help="the map set folder (replaced)")
    nm.add_argument("--seeds", help="only runs of these seeds (3, 0,2 or 0-2)")
    nm.add_argument("--scenarios", help="only these scenarios (comma-separated globs)")
    nm.add_argument("--worlds", help="only these worlds (comma-separated globs)")
    nm.add_argument("--configs", help="only these sweep configurations (comma-separated globs)")
    nm.set_defaults(func=_cmd_nav_maps)

    tn = sub.add_parser("train-nav", help="train a PPO navigation policy (stable-baselines3) on a map set",
                        description="PPO on legosm/GridNav-v0 with one map of MAPS drawn per episode, evaluated "
                                    "every --eval-every steps on held-out maps (--eval-maps, or --eval-seeds / "
                                    "--eval-worlds of MAPS): the learning curve. Writes MODEL/ (policy.zip, "
                                    "train.json, learning_curve.csv, learning_curve.png). Example: legosm-bench "
                                    "train-nav --maps runs/navmaps --seeds 0,1,2 --eval-seeds 3,4 --steps 300000 "
                                    "--out runs/nav-ppo")
    tn.add_argument("--maps", required=True, help="map set (legosm-bench nav-maps) or folder of bench runs")
    tn.add_argument("--steps", type=int, required=True, help="env steps to train")
    tn.add_argument("--out", required=True, metavar="MODEL", help="the policy folder to write (replaced)")
    tn.add_argument("--seeds", help="train on the maps of these seeds only")
    tn.add_argument("--worlds", help="train on the maps of these worlds only (comma-separated globs)")
    tn.add_argument("--eval-maps", help="held-out map set (default: --maps with --eval-seeds / --eval-worlds)")
    tn.add_argument("--eval-seeds", help="held-out maps: these seeds")
    tn.add_argument("--eval-worlds", help="held-out maps: these worlds (comma-separated globs)")
    tn.add_argument("--envs", type=int, default=8, help="parallel env copies (default 8, one process)")
    tn.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    tn.add_argument("--eval-every", type=int, default=50_000, help="env steps between evaluations (default 50000)")
    tn.add_argument("--eval-episodes", type=int, default=60, help="episodes per evaluation (default 60)")
    tn.add_argument("--quiet", action="store_true", help="no progress display")
    tn.set_defaults(func=_cmd_train_nav)

    w = sub.add_parser("worlds", help="list the bundled worlds; 'worlds truth NAME' writes their ground truth",
                       description="List the bundled worlds with their sizes, geom and face counts and routes.")
    w.add_argument("--seed", type=int, default=0, help="world seed")
    w.set_defaults(func=_cmd_worlds)
    wsub = w.add_subparsers(dest="worlds_command")
    wt = wsub.add_parser("truth", help="write a world's truth grid, object boxes (and loop pairs)",
                         description="Write truth_grid.yaml/.pgm (ROS map_server, static world in the height band "
                                     "above the local floor), objects.yaml (object classes, boxes, footprints) and, "
                                     "with --sequence, loop_pairs.csv (true loop pairs of the sequence's ground "
                                     "truth). Example: legosm-bench worlds truth narrow_corridor --out runs/truth")
    wt.add_argument("name", help="bundled world name")
    wt.add_argument("--out", required=True, help="output folder")
    wt.add_argument("--seed", type=int, default=0, help="world seed")
    wt.add_argument("--resolution", type=float, default=0.05, help="grid cell size, metres (default 0.05)")
    wt.add_argument("--band", type=float, nargs=2, default=[0.1, 2.0], metavar=("LOW", "HIGH"),
                    help="height band above the local floor, metres (default 0.1 2.0)")
    wt.add_argument("--sequence", help="a simulated sequence folder: also write its true loop pairs")
    wt.add_argument("--loop-radius", type=float, default=3.0, help="loop pair radius, metres (default 3)")
    wt.add_argument("--loop-gap", type=float, default=30.0, help="loop pair minimum time gap, s (default 30)")
    wt.set_defaults(func=_cmd_worlds_truth)

    tr = sub.add_parser("train-segmatch", help="train SegMatch's random-forest matcher from simulated truth",
                        description="Simulate the training scenarios (world seed --seed) and the held-out ones (their "
                                    "own seed), segment them under truth poses, build positive pairs (the same "
                                    "segment seen >= 60 s apart) and negatives, fit a 25-tree random forest, report "
                                    "precision/recall on the held-out scenarios and write the model (.npz, plus a "
                                    ".json record). Example: legosm-bench train-segmatch --scenarios "
                                    "scenarios/loop_corridor.yaml --held-out scenarios/parking_garage.yaml "
                                    "--out runs/segmatch_rf.npz")
    tr.add_argument("--scenarios", nargs="+", required=True, help="training scenario YAML files")
    tr.add_argument("--held-out", nargs="*", default=[], help="held-out scenario YAML files (scored, not trained on)")
    tr.add_argument("--out", required=True, help="model file to write (.npz)")
    tr.add_argument("--seed", type=int, default=1, help="world/simulation seed of the training scenarios and the "
                                                        "forest's seed (default 1; evaluation scenarios use seed 0)")
    tr.add_argument("--work", default="runs/segmatch-train", help="folder for the simulated sequences (reused)")
    tr.add_argument("--config", help="SLAM config overrides (YAML) for the front end and the segmenter")
    tr.add_argument("--threshold", type=float, default=0.5, help="acceptance probability scored (default 0.5)")
    tr.add_argument("--max-depth", type=int, default=6, help="tree depth limit (default 6)")
    tr.add_argument("--min-samples-leaf", type=int, default=50, help="pairs per leaf at least (default 50)")
    tr.add_argument("--jobs", type=int, default=2, help="parallel processes (default 2)")
    tr.add_argument("--force", action="store_true", help="replace an existing model file")
    tr.set_defaults(func=_cmd_train_segmatch)
    return p


def main(argv=None) -> int:
    from legosm import signals

    parser = build_parser()
    args = parser.parse_args(argv)
    signals.install()
    try:
        return args.func(args)
    except LegosmError as exc:
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    except OSError as exc:  # permission denied, disk full, ...: still one line, no traceback
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    except (KeyboardInterrupt, SystemError) as exc:
        ki = signals.interruption(exc)
        if ki is None:
            raise
        print(signals.message(PROG, ki, "run the same command again to start over (`paper` and `sweep` reuse "
                                        "the runs they finished)"), file=sys.stderr)
        return signals.exit_code(ki)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


if __name__ == "__main__":
    sys.exit(main())
