"""Packaging (issue 20): the core install runs the SLAM library without the bench's dependencies, and a
non-editable install (a built wheel, not the checkout) runs the README's main job.

Core only: a child process in which MuJoCo, gymnasium, trimesh, embreex, matplotlib, rerun and the bench's
own packages cannot be imported runs ``legosm slam`` and ``examples/slam_on_a_recording.py`` on a recording.
Non-editable: the wheel built from the tracked files is installed into a folder (no dependencies: they are
this environment's), and a child process that imports only from there (the editable finder removed, the
checkout not on the path, another working directory) runs ``legosm-bench run`` on the main job's scenario.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BENCH_ONLY = ("mujoco", "gymnasium", "trimesh", "embreex", "matplotlib", "rerun", "sim", "worlds")

_BLOCK = textwrap.dedent(f"""
    import importlib.abc, sys
    class _Block(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in {BENCH_ONLY!r}:
                raise ModuleNotFoundError(f"No module named {{name!r}} (core install: bench dependency blocked)")
    sys.meta_path.insert(0, _Block())
""")


def _child(code: str, cwd: Path, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=900,
                          env={**os.environ, **(env or {})})


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A short simulated sequence folder (with ground truth) to run the library on."""
    from sim.bench.scenario import load_scenario
    from sim.bench.simulate import simulate

    out = tmp_path_factory.mktemp("rec") / "seq"
    simulate(load_scenario(ROOT / "scenarios" / "simple_loop_short.yaml"), out, duration_s=8.0)
    return out


@pytest.mark.xdist_group("install_core")
def test_core_install_runs_slam_and_the_example_without_the_bench(recording, tmp_path):
    out = tmp_path / "slam"
    p = _child(_BLOCK + textwrap.dedent(f"""
        import legosm
        from legosm.cli import main
        code = main(["slam", {str(recording)!r}, "--out", {str(out)!r}, "--quiet"])
        assert code == 0, code
        import runpy
        sys.argv = ["slam_on_a_recording.py", {str(recording)!r}]
        runpy.run_path({str(ROOT / "examples" / "slam_on_a_recording.py")!r}, run_name="__main__")
        leaked = sorted(m for m in sys.modules if m.split(".")[0] in {BENCH_ONLY!r})
        assert not leaked, leaked
    """), tmp_path)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "ATE" in p.stdout and "scans/s" in p.stdout, p.stdout
    for f in ("trajectory.tum", "map.pcd", "octomap.bt", "grid.yaml"):
        assert (out / f).is_file(), f


def _tracked_copy(dst: Path) -> Path:
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True,
                           text=True, check=True).stdout.split()
    for f in files:
        if (ROOT / f).is_file():
            (dst / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, dst / f)
    return dst


@pytest.mark.slow
@pytest.mark.xdist_group("install_wheel")
def test_non_editable_install_runs_the_main_job(tmp_path):
    src = _tracked_copy(tmp_path / "src")
    site = tmp_path / "site"
    p = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                        "--target", str(site), str(src)], capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    assert (site / "worlds" / "robots" / "crawler.xml").is_file()
    assert list((site / "legosm" / "loops" / "segmatch" / "models").glob("*.npz"))
    work = tmp_path / "elsewhere"
    work.mkdir()
    scenario = shutil.copy(ROOT / "scenarios" / "narrow_corridor_short.yaml", work / "main_job.yaml")
    out = work / "demo"
    p = _child(textwrap.dedent(f"""
        import sys
        sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in getattr(f, "__module__", "")
                            and "editable" not in getattr(f, "__name__", "")]
        sys.path[:] = [{str(site)!r}] + [p for p in sys.path if p and p.rstrip("/") != {str(ROOT)!r}]
        import legosm, sim, worlds
        for m in (legosm, sim, worlds):
            assert m.__file__.startswith({str(site)!r}), m.__file__
        from sim.bench.cli import main
        sys.exit(main(["run", {str(scenario)!r}, "--out", {str(out)!r}, "--quiet"]))
    """), work, env={"PYTHONPATH": "", "LEGOSM_CACHE_DIR": str(tmp_path / "cache")})
    assert p.returncode == 0, (p.stdout + p.stderr)[-3000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["ate_rmse_pct"] < 0.3 and (out / "report.md").is_file()
