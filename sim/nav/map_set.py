"""Sets of built / truth grid pairs for training and evaluating navigation on many maps.

A *map set* is a folder holding ``maps.yaml`` (:data:`MAP_SET_FORMAT`) and, per map, a sub-folder with
the built grid (``grid.yaml`` + ``.pgm``) and the truth grid (``truth_grid.yaml`` + ``.pgm``) of one bench
run, copied from it::

    format: legosm-navmaps/1
    maps:
      - name: default-narrow_corridor_short-seed0      # sub-folder, unique
        grid: default-narrow_corridor_short-seed0/grid.yaml
        truth_grid: default-narrow_corridor_short-seed0/truth_grid.yaml
        world: narrow_corridor
        scenario: narrow_corridor_short
        seed: 0
        config: default                                # the sweep configuration ('' from regress)
        ate_rmse_m: 0.0123                             # SLAM ATE of the run that built the grid
        source: /abs/path/of/the/run

:func:`build_map_set` makes one from ``legosm-bench regress`` / ``sweep`` / ``run`` output folders (every
run folder below them with a ``grid.yaml`` and a ``metrics.json``); :func:`load_map_set` reads a map set,
or, without ``maps.yaml``, any folder of bench runs directly. Grids are in the world frame of their
run (REP-103, metres).
"""
from __future__ import annotations

import fnmatch
import json
import math
import os
import shutil
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import yaml

from legosm.errors import FormatError

__all__ = ["MAP_SET_FORMAT", "MapEntry", "run_grids", "find_runs", "build_map_set", "load_map_set", "load_map_list"]

MAP_SET_FORMAT = "legosm-navmaps/1"
_GRID_FILES = ("grid.yaml", "grid.pgm", "truth_grid.yaml", "truth_grid.pgm")


@dataclass
class MapEntry:
    """One built / truth grid pair and the run that made it (paths absolute once loaded)."""

    name: str
    grid: Path
    truth_grid: Path | None
    world: str = ""
    scenario: str = ""
    seed: int | None = None
    config: str = ""
    ate_rmse_m: float | None = None
    source: str = ""


def run_grids(run_dir) -> tuple[Path, Path | None, dict]:
    """(grid.yaml, truth_grid.yaml or None, metrics.json dict or {}) of a bench run folder."""
    run = Path(run_dir)
    if not run.is_dir():
        raise FormatError(f"{run}: not a bench run folder")
    grid = run / "grid.yaml"
    if not grid.is_file():
        raise FormatError(f"{run}: no grid.yaml (was the run made with maps on?)")
    truth = run / "truth_grid.yaml"
    metrics = {}
    if (run / "metrics.json").is_file():
        try:
            metrics = json.loads((run / "metrics.json").read_text())
        except json.JSONDecodeError as exc:
            raise FormatError(f"{run / 'metrics.json'}: malformed JSON ({exc.msg}, line {exc.lineno})") from None
    return grid, (truth if truth.is_file() else None), metrics


def _is_run(folder: Path) -> bool:
    return (folder / "grid.yaml").is_file() and (folder / "metrics.json").is_file()


def find_runs(roots) -> list[Path]:
    """Every bench run folder (``grid.yaml`` + ``metrics.json``) at or below each of ``roots``, sorted.
    Temporary folders of unfinished runs (``.tmp`` in the name) are skipped."""
    found: set[Path] = set()
    for root in (roots if isinstance(roots, (list, tuple)) else [roots]):
        root = Path(root)
        if not root.exists():
            raise FormatError(f"{root}: no such folder")
        if _is_run(root):
            found.add(root.resolve())
            continue
        for dirpath, dirnames, filenames in os.walk(root):
            dirnames[:] = sorted(d for d in dirnames if ".tmp" not in d and not d.startswith("."))
            p = Path(dirpath)
            if "grid.yaml" in filenames and "metrics.json" in filenames:
                found.add(p.resolve())
                dirnames[:] = []
    return sorted(found)


def _entry_of_run(run: Path) -> MapEntry:
    try:
        metrics = json.loads((run / "metrics.json").read_text())
    except json.JSONDecodeError as exc:
        raise FormatError(f"{run / 'metrics.json'}: malformed JSON ({exc.msg}, line {exc.lineno})") from None
    config = ""
    if (run / "job.json").is_file():
        try:
            config = str(json.loads((run / "job.json").read_text()).get("tag") or "")
        except json.JSONDecodeError:
            config = ""
    ate = metrics.get("ate_rmse_m")
    seed = metrics.get("seed")
    scenario = str(metrics.get("scenario") or run.name)
    name = "-".join(p for p in (config, scenario, f"seed{seed}" if seed is not None else "") if p)
    truth = run / "truth_grid.yaml"
    return MapEntry(name=name, grid=run / "grid.yaml", truth_grid=truth if truth.is_file() else None,
                    world=str(metrics.get("world") or ""), scenario=scenario,
                    seed=int(seed) if isinstance(seed, int) else None, config=config,
                    ate_rmse_m=float(ate) if isinstance(ate, (int, float)) and math.isfinite(ate) else None,
                    source=str(run))


def _unique_names(entries: list[MapEntry]) -> None:
    seen: dict[str, int] = {}
    for e in entries:
        k = seen.get(e.name, 0)
        seen[e.name] = k + 1
        if k:
            e.name = f"{e.name}-{k}"


def _select(entries, seeds, scenarios, worlds, configs):
    def keep(e: MapEntry) -> bool:
        return ((seeds is None or e.seed in seeds)
                and (scenarios is None or any(fnmatch.fnmatchcase(e.scenario, p) for p in scenarios))
                and (worlds is None or any(fnmatch.fnmatchcase(e.world, p) for p in worlds))
                and (configs is None or any(fnmatch.fnmatchcase(e.config, p) for p in configs)))
    return [e for e in entries if keep(e)]


def build_map_set(sources, out, *, seeds=None, scenarios=None, worlds=None, configs=None,
                  require_truth: bool = True) -> list[MapEntry]:
    """Copy the grids of every bench run under ``sources`` into the map set ``out`` (written whole to a
    temporary folder, then renamed; an existing ``out`` is replaced). Filters: ``seeds`` (ints),
    ``scenarios`` / ``worlds`` / ``configs`` (glob patterns). Returns the entries written."""
    out = Path(out)
    runs = find_runs(sources)
    entries = [_entry_of_run(r) for r in runs]
    entries = _select(entries, None if seeds is None else set(seeds), scenarios, worlds, configs)
    if require_truth:
        missing = [e for e in entries if e.truth_grid is None]
        if missing:
            raise FormatError(f"{missing[0].source}: no truth_grid.yaml (collisions are judged on it); "
                              "was the run made by legosm-bench?")
    if not entries:
        names = ", ".join(str(s) for s in (sources if isinstance(sources, (list, tuple)) else [sources]))
        raise FormatError(f"{names}: no bench run folder (grid.yaml + metrics.json) matches")
    _unique_names(entries)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    try:
        rows = []
        for e in entries:
            dst = tmp / e.name
            dst.mkdir()
            src = Path(e.source)
            for f in _GRID_FILES:
                if (src / f).is_file():
                    shutil.copy2(src / f, dst / f)
            row = asdict(e)
            row["grid"] = f"{e.name}/grid.yaml"
            row["truth_grid"] = f"{e.name}/truth_grid.yaml" if e.truth_grid is not None else None
            rows.append(row)
        (tmp / "maps.yaml").write_text(yaml.safe_dump({"format": MAP_SET_FORMAT, "maps": rows}, sort_keys=False))
        if out.exists():
            old = out.with_name(f".{out.name}.old-{os.getpid()}")
            out.rename(old)
            tmp.rename(out)
            shutil.rmtree(old)
        else:
            tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return load_map_set(out)


def _read_manifest(path: Path) -> list[MapEntry]:
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise FormatError(f"{path}: malformed YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(doc, dict) or doc.get("format") != MAP_SET_FORMAT:
        raise FormatError(f"{path}: field 'format' must be {MAP_SET_FORMAT!r}")
    rows = doc.get("maps")
    if not isinstance(rows, list) or not rows:
        raise FormatError(f"{path}: field 'maps' must be a non-empty list")
    base = path.parent
    fields = set(MapEntry.__dataclass_fields__)
    out = []
    for k, row in enumerate(rows):
        if not isinstance(row, dict) or not isinstance(row.get("name"), str) or not isinstance(row.get("grid"), str):
            raise FormatError(f"{path}: maps[{k}]: needs 'name' and 'grid' (strings)")
        unknown = sorted(set(row) - fields)
        if unknown:
            raise FormatError(f"{path}: maps[{k}].{unknown[0]}: unknown field; valid: {', '.join(sorted(fields))}")
        grid = base / row["grid"]
        if not grid.is_file():
            raise FormatError(f"{path}: maps[{k}].grid: {grid} not found")
        truth = row.get("truth_grid")
        truth_p = None if truth is None else base / str(truth)
        if truth_p is not None and not truth_p.is_file():
            raise FormatError(f"{path}: maps[{k}].truth_grid: {truth_p} not found")
        ate = row.get("ate_rmse_m")
        if ate is not None and not isinstance(ate, (int, float)):
            raise FormatError(f"{path}: maps[{k}].ate_rmse_m: must be a number or null, got {ate!r}")
        seed = row.get("seed")
        if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool)):
            raise FormatError(f"{path}: maps[{k}].seed: must be an integer or null, got {seed!r}")
        out.append(MapEntry(name=row["name"], grid=grid, truth_grid=truth_p, world=str(row.get("world") or ""),
                            scenario=str(row.get("scenario") or ""), seed=seed, config=str(row.get("config") or ""),
                            ate_rmse_m=None if ate is None else float(ate), source=str(row.get("source") or "")))
    return out


def load_map_set(path, *, seeds=None, scenarios=None, worlds=None, configs=None) -> list[MapEntry]:
    """The entries of a map set (a folder with ``maps.yaml``, or the file itself), or of every bench run
    found under a folder without one; filtered like :func:`build_map_set`. ``FormatError`` naming the file
    and field on bad input, or when nothing is left."""
    path = Path(path)
    if path.is_file():
        entries = _read_manifest(path)
    elif (path / "maps.yaml").is_file():
        entries = _read_manifest(path / "maps.yaml")
    elif path.is_dir():
        entries = [_entry_of_run(r) for r in find_runs(path)]
        _unique_names(entries)
    else:
        raise FormatError(f"{path}: no such map set or folder")
    entries = _select(entries, None if seeds is None else set(seeds), scenarios, worlds, configs)
    if not entries:
        raise FormatError(f"{path}: no maps (no maps.yaml, no bench run folder below, or none passes the filters)")
    return entries


def load_map_list(entries, *, footprint_m=None, inflation_m: float = 0.1):
    """:class:`~sim.nav.maps.NavMaps` of each entry (the argument: map-set entries, or (built, truth) path
    pairs)."""
    from sim.nav.maps import CRAWLER_FOOTPRINT_M, load_nav_maps

    fp = CRAWLER_FOOTPRINT_M if footprint_m is None else footprint_m
    out = []
    for e in entries:
        built, truth = (e.grid, e.truth_grid) if isinstance(e, MapEntry) else (e[0], e[1] if len(e) > 1 else None)
        out.append(load_nav_maps(built, truth, footprint_m=fp, inflation_m=inflation_m))
    return out
