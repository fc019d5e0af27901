"""Fuzzed bench inputs (issue 23, hypothesis): scenario YAML with every kind of wrong value, and the map_server
grid YAML/PGM pair the navigation env reads.

Contract: either the input is valid, or a one-line :class:`legosm.errors.LegosmError` naming the file (a
scenario error also names the line and the dotted key), and ``legosm-bench`` exits 1 with one line, no
traceback, no output folder. Counts: ``--hypothesis-show-statistics``.
"""
from __future__ import annotations

import copy
import uuid
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from legosm.errors import LegosmError
from sim.bench.cli import main as bench_main
from sim.bench.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
FUZZ = settings(max_examples=150, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

junk_scalar = st.one_of(st.none(), st.booleans(), st.integers(-10**12, 10**12),
                        st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
                        st.sampled_from(["nan", "inf", "-1", "1e999", "vlp16", "there_and_back", "", "~"]))
junk_value = st.recursive(junk_scalar, lambda inner: st.lists(inner, max_size=3)
                          | st.dictionaries(st.text(max_size=6), inner, max_size=3), max_leaves=6)

BASES = ["narrow_corridor_short.yaml", "loop_corridor_fault_stamps.yaml", "narrow_corridor_crowd_short.yaml",
         "loop_corridor_short_vehicle.yaml"]


def _leaves(d, pre=()):
    if isinstance(d, dict):
        for k, v in d.items():
            yield pre + (k,)
            yield from _leaves(v, pre + (k,))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield pre + (i,)
            yield from _leaves(v, pre + (i,))


def _set(d, path, value):
    for k in path[:-1]:
        d = d[k]
    if value is _DELETE:
        del d[path[-1]]
    else:
        d[path[-1]] = value


_DELETE = object()


def _one_line_naming(msg: str, path: Path) -> None:
    assert "\n" not in msg.strip(), msg
    assert str(path) in msg or path.name in msg, msg


@FUZZ
@given(data=st.data())
def test_fuzz_scenario_yaml(tmp_path, capsys, data):
    base = data.draw(st.sampled_from(BASES))
    doc = yaml.safe_load((ROOT / "scenarios" / base).read_text())
    for _ in range(data.draw(st.integers(1, 3))):
        paths = list(_leaves(doc)) + [("no_such_key",), ("robot", "no_such_key"), ("faults", "no_such_fault")]
        path = data.draw(st.sampled_from(paths))
        value = data.draw(st.one_of(junk_value, st.just(_DELETE)))
        try:
            _set(doc, path, value if value is _DELETE else copy.deepcopy(value))
        except (KeyError, IndexError, TypeError):
            pass
    p = tmp_path / f"{uuid.uuid4().hex[:8]}.yaml"
    text = yaml.safe_dump(doc)
    if data.draw(st.integers(0, 9)) == 0:
        text = text[:data.draw(st.integers(0, len(text)))] + data.draw(st.sampled_from(["", ": [", "\t- x", "}"]))
    p.write_text(text)
    try:
        load_scenario(p)
    except LegosmError as e:
        _one_line_naming(str(e), p)
        # ...and through the CLI: exit 1, one line, nothing written
        out = tmp_path / f"out-{p.stem}"
        code = bench_main(["run", str(p), "--out", str(out), "--quiet"])
        err = capsys.readouterr().err
        assert code == 1, err
        lines = [ln for ln in err.splitlines() if ln.startswith("legosm-bench: error:")]
        assert len(lines) == 1 and "Traceback" not in err, err
        assert not out.exists() and not list(tmp_path.glob(f".{out.name}.*"))


# ----------------------------------------------------------------------------- grid YAML / PGM for the env

@pytest.fixture(scope="module")
def good_grid(tmp_path_factory) -> Path:
    from legosm.io.mapserver import OccupancyGrid, write_map_server

    data = np.zeros((60, 80), dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    folder = tmp_path_factory.mktemp("grid")
    return write_map_server(OccupancyGrid(data=data, resolution=0.1, origin_xy=np.array([-4.0, -3.0])),
                            folder / "grid.yaml")


@FUZZ
@given(data=st.data(), kind=st.sampled_from(["yaml_field", "yaml_bytes", "pgm_bytes", "pgm_header", "delete"]))
def test_fuzz_grid_yaml_pgm_for_the_env(good_grid, tmp_path, data, kind):
    import shutil

    from legosm.io.mapserver import read_map_server
    from sim.nav.env import GridNavEnv

    folder = tmp_path / uuid.uuid4().hex[:8]
    shutil.copytree(good_grid.parent, folder)
    y = folder / good_grid.name
    meta = yaml.safe_load(y.read_text())
    pgm = folder / meta["image"]
    named = y
    if kind == "yaml_field":
        key = data.draw(st.sampled_from(sorted(meta) + ["negate", "occupied_thresh", "free_thresh", "mode"]))
        meta[key] = data.draw(junk_value)
        y.write_text(yaml.safe_dump(meta))
    elif kind == "yaml_bytes":
        y.write_bytes(data.draw(st.binary(max_size=120)))
    elif kind == "pgm_bytes":
        raw = pgm.read_bytes()
        pgm.write_bytes(raw[:data.draw(st.integers(0, len(raw)))] + data.draw(st.binary(max_size=20)))
        named = pgm
    elif kind == "pgm_header":
        raw = pgm.read_bytes()
        head = data.draw(st.sampled_from([b"P5\n80 60\n255\n", b"P2\n80 60\n255\n", b"P5\n-1 60\n255\n",
                                          b"P5\n80 60\n70000\n", b"P6\n80 60\n255\n", b"P5\n0 0\n255\n",
                                          b"P5 80 60 255 ", b"\x00\x00"]))
        pgm.write_bytes(head + raw[len(b"P5\n80 60\n255\n"):])
        named = pgm
    else:
        (pgm if data.draw(st.booleans()) else y).unlink()
        named = folder
    try:
        grid = read_map_server(y)
    except LegosmError as e:
        _one_line_naming(str(e), named if named.exists() else folder)
        grid = None
    if grid is not None:
        assert grid.data.ndim == 2
    try:
        env = GridNavEnv(map_yaml=y)
    except LegosmError as e:
        _one_line_naming(str(e), named if named.exists() else folder)
    else:
        env.close()
