"""``legosm-bench sweep`` (issue 24): a tiny sweep (2 configurations x 2 seeds of a 2 s scenario) on the local
process pool and on a real Ray cluster started with ``ray start --head`` on the loopback address, where one
worker is killed mid-run (SIGKILL) and its task retried; the numbers must be identical. Plus resume, and bad
sweep files in one line."""
from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml

from legosm.metrics.registry import timing_keys
from sim.bench.cli import main

pytestmark = pytest.mark.xdist_group("ray_sweep")

# The crawler driving 3 m across the calibration room; the sweep cuts it to 2 s.
MOVING = {"world": "calibration_room", "seed": 0, "duration_s": 4.0, "lidar": {"model": "vlp16"},
          "robot": {"start": {"x": -1.5, "y": 0.0, "yaw_deg": 0.0}, "route": [[-1.5, 0.0], [1.5, 0.0]],
                    "speed_mps": 0.8},
          "slam": {"loop_method": "none"}, "expect": {"ate_rmse_m": {"max": 0.2}}}
# Two configurations whose numbers differ: one solver iteration per mapping step, or the default ten.
SWEEP = {"scenarios": ["moving.yaml"], "seeds": [0, 1], "duration_s": 2.0,
         "grid": {"mapping.max_iterations": [1, 10]}, "objective": {"metric": "ate_rmse_m", "over": "worst"}}
RAY = [str(Path(sys.executable).with_name("ray"))]


def _sweep_file(folder: Path, **changes) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "moving.yaml").write_text(yaml.safe_dump(MOVING))
    p = folder / "tiny_sweep.yaml"
    p.write_text(yaml.safe_dump({**SWEEP, **changes}, sort_keys=False))
    return p


def _numbers(out: Path) -> pd.DataFrame:
    df = pd.read_csv(out / "results.csv")
    return df.drop(columns=[c for c in df.columns if c in timing_keys()])


@pytest.fixture(scope="module")
def pool_sweep(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep")
    sweep = _sweep_file(root)
    out = root / "pool"
    assert main(["sweep", str(sweep), "--out", str(out), "--jobs", "2", "--quiet"]) == 0
    return sweep, out


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def ray_cluster(tmp_path_factory):
    """A one-node Ray cluster on 127.0.0.1 with 2 CPUs, stopped afterwards."""
    port = _free_port()
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    start = subprocess.run([*RAY, "start", "--head", "--node-ip-address=127.0.0.1", f"--port={port}",
                            "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats"], env=env,
                           capture_output=True, text=True, timeout=120)
    if start.returncode:  # say why: a bare CalledProcessError hides Ray's message
        subprocess.run([*RAY, "stop", "--force"], env=env, capture_output=True, timeout=120)
        pytest.fail(f"ray start --head exited {start.returncode}: {(start.stderr or start.stdout)[-2000:]}")
    try:
        yield f"127.0.0.1:{port}"
    finally:
        subprocess.run([*RAY, "stop", "--force"], env=env, capture_output=True, timeout=120)


def _task_workers() -> list[int]:
    """PIDs of Ray workers running a bench run (Ray titles a busy worker ``ray::run_job``)."""
    import psutil

    out = []
    for p in psutil.process_iter(["pid", "cmdline"]):
        cmd = p.info.get("cmdline") or []
        if cmd and cmd[0].startswith("ray::run_job"):
            out.append(p.info["pid"])
    return out


def test_the_pool_sweep_writes_ranked_results(pool_sweep):
    sweep, out = pool_sweep
    df = pd.read_csv(out / "results.csv")
    assert len(df) == 4 and set(df["seed"]) == {0, 1} and set(df["param.mapping.max_iterations"]) == {1, 10}
    assert (df["error"].isna()).all() and df["ate_rmse_m"].notna().all()
    assert pd.read_parquet(out / "results.parquet").shape == df.shape
    s = json.loads((out / "summary.json").read_text())
    assert [e["rank"] for e in s["ranking"]] == [1, 2] and s["computed"] == 4 and s["errors"] == 0
    best, second = s["ranking"]
    assert best["objective"] <= second["objective"]  # ranked by the worst ATE, lower first
    worst_ate = {c: df[df["config"] == c]["ate_rmse_m"].max() for c in df["config"].unique()}
    assert best["objective"] == pytest.approx(worst_ate[best["config"]])
    md = (out / "summary.md").read_text()
    assert "| 1 | `" in md and "figures/ate_rmse_m_vs_max_iterations.png" in md
    assert (out / "figures" / "ate_rmse_m_vs_max_iterations.png").stat().st_size > 5000
    # every run folder: the resolved config with the sweep's override, and no simulated scans kept
    for _, r in df.iterrows():
        run = out / "runs" / r["config"] / "moving" / f"seed{r['seed']}"
        cfg = yaml.safe_load((run / "config.yaml").read_text())
        assert cfg["slam"]["mapping"]["max_iterations"] == r["param.mapping.max_iterations"]
        assert cfg["slam"]["loop"]["method"] == "none"  # the scenario's own slam: block under it
        assert not (run / "sequence" / "scans").exists() and (run / "job.json").is_file()


def test_a_resumed_sweep_recomputes_only_what_is_missing(pool_sweep, tmp_path):
    sweep, out = pool_sweep
    import shutil

    copy = tmp_path / "resume"
    shutil.copytree(out, copy)
    gone = next((copy / "runs").glob("*/moving/seed1"))
    shutil.rmtree(gone)  # an interrupted sweep: one run never finished
    assert main(["sweep", str(sweep), "--out", str(copy), "--jobs", "1", "--quiet"]) == 0
    s = json.loads((copy / "summary.json").read_text())
    assert s["computed"] == 1 and s["reused"] == 3
    pd.testing.assert_frame_equal(_numbers(copy), _numbers(out))
    # a changed configuration is not taken for a finished run: its key differs
    changed = _sweep_file(tmp_path / "changed", grid={"mapping.max_iterations": [1, 10]}, duration_s=1.5)
    for f in ("moving.yaml",):
        shutil.copy(sweep.parent / f, changed.parent / f)
    assert main(["sweep", str(changed), "--out", str(copy), "--jobs", "2", "--quiet"]) == 0
    assert json.loads((copy / "summary.json").read_text())["computed"] == 4


@pytest.mark.slow
def test_ray_cluster_gives_the_pool_numbers_and_retries_a_killed_worker(pool_sweep, ray_cluster, tmp_path):
    sweep, pool_out = pool_sweep
    out = tmp_path / "ray"
    cmd = [sys.executable, "-m", "sim.bench.cli", "sweep", str(sweep), "--out", str(out), "--engine", "ray",
           "--address", ray_cluster, "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    killed = None
    deadline = time.monotonic() + 180
    while killed is None and proc.poll() is None and time.monotonic() < deadline:
        # a run under way: its temporary folder .seed<k>.tmp-<pid>-<hex> names the worker that writes it
        for tmp in out.glob("runs/*/moving/.seed*.tmp-*"):
            pid = int(tmp.name.split(".tmp-", 1)[1].split("-", 1)[0])
            if pid in _task_workers():
                time.sleep(0.5)  # well into the run: simulating, or the SLAM
                os.kill(pid, signal.SIGKILL)
                killed = pid
                break
        time.sleep(0.05)
    stdout, stderr = proc.communicate(timeout=300)
    assert killed is not None, "no Ray worker ran a bench run"
    assert proc.returncode == 0, stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["engine"] == "ray" and s["errors"] == 0 and s["computed"] == 4
    assert s["recovered_attempts"] >= 1  # the retried task found the killed attempt's temporary folder
    pd.testing.assert_frame_equal(_numbers(out), _numbers(pool_out))
    assert not list(out.glob("runs/*/moving/.seed*"))  # no temporary left behind


@pytest.mark.slow
def test_a_local_ray_instance_gives_the_pool_numbers(pool_sweep, tmp_path):
    sweep, pool_out = pool_sweep
    out = tmp_path / "ray_local"
    assert main(["sweep", str(sweep), "--out", str(out), "--engine", "ray", "--jobs", "2", "--quiet"]) == 0
    pd.testing.assert_frame_equal(_numbers(out), _numbers(pool_out))
    # regress runs on the same executors: the sweep's first configuration, as a regression on Ray
    short = tmp_path / "moving_2s.yaml"
    short.write_text(yaml.safe_dump({**MOVING, "duration_s": 2.0}))
    assert main(["regress", str(short), "--seeds", "0,1", "--engine", "ray", "--jobs", "2", "--set",
                 "mapping.max_iterations=1", "--out", str(tmp_path / "reg"), "--quiet"]) == 0
    reg = json.loads((tmp_path / "reg" / "summary.json").read_text())["scenarios"]["moving_2s"]["metrics"]
    df = pd.read_csv(pool_out / "results.csv")
    one = df[df["param.mapping.max_iterations"] == 1].sort_values("seed")
    assert reg["ate_rmse_m"]["values"] == one["ate_rmse_m"].tolist()


@pytest.mark.parametrize("change, fragment", [
    ({"grid": {"mapping.keyframe_distanc_m": [1.0]}}, "grid: mapping.keyframe_distanc_m[0]: "
                                                      "mapping.keyframe_distanc_m: unknown key"),
    ({"grid": {"mapping.keyframe_distance_m": [0.3, -1.0]}}, "grid: mapping.keyframe_distance_m[1]: "
                                                             "mapping.keyframe_distance_m: must be > 0"),
    ({"grid": {"mapping.knn": []}}, "grid.mapping.knn: must have at least 1 items"),
    ({"scenarios": ["nope.yaml"]}, "scenarios[0]: scenario file not found"),
    ({"seeds": []}, "seeds"),
    ({"objective": {"metric": "ate"}}, "objective.metric: 'ate' is not a metric with a direction"),
    ({"gird": {"mapping.knn": [5]}}, "gird: unknown key; valid keys:"),
    ({"configs": [{"name": "a", "set": {"odometry": 3}}]}, "configs[0] (a): odometry: must be a mapping"),
    ({"scenarios": ["moving.yaml", "moving.yaml"]}, "two scenarios named 'moving'"),
])
def test_a_bad_sweep_file_is_one_line_naming_it(tmp_path, capsys, change, fragment):
    sweep = _sweep_file(tmp_path, **change)
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("legosm-bench: error: ") and fragment in err[0], err
    assert re.search(r"tiny_sweep\.yaml:\d+: ", err[0]), err  # the file and the line
    assert not out.exists()


def test_sweep_needs_ray_only_for_the_ray_engine(tmp_path, capsys):
    sweep = _sweep_file(tmp_path)
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "o"), "--address", "auto", "--quiet"]) == 1
    assert "--address needs --engine ray" in capsys.readouterr().err


def test_the_bundled_sweeps_load():
    from sim.bench.sweep import load_sweep

    root = Path(__file__).resolve().parents[2] / "sweeps"
    plans = {p.stem: load_sweep(p) for p in sorted(root.glob("*.yaml"))}
    assert {"keyframe_distance", "corridors_short"} <= set(plans)
    kd = plans["keyframe_distance"]
    assert len(kd.configs) == 2 and len(kd.file.seed_list) == 3 and all(s.expect for s in kd.scenarios)


def test_a_result_from_a_worker_without_the_shared_folder_is_recorded_here(tmp_path):
    """A worker on another machine wrote its run folder on its own disk: the driver keeps the metrics it got back
    through the object store, so the sweep's tables and its resume work."""
    from sim.bench.executors import BenchJob, JobResult, finished_metrics, record_result
    from sim.bench.scenario import scenario_from_dict

    sc = scenario_from_dict({k: v for k, v in MOVING.items()}, source="moving")
    job = BenchJob(sc, str(tmp_path / "runs" / "c" / "moving" / "seed0"), (), {"mapping": {"knn": 6}}, tag="c")
    assert finished_metrics(job) is None
    record_result(JobResult(job, {"ate_rmse_m": 0.01, "scenario": "moving"}, None, host="far-away"))
    assert finished_metrics(job) == {"ate_rmse_m": 0.01, "scenario": "moving"}
    doc = json.loads((Path(job.out) / "job.json").read_text())
    assert doc["remote"] and doc["host"] == "far-away" and doc["key"] == job.key()
    other = BenchJob(sc, job.out, (), {"mapping": {"knn": 7}}, tag="c")  # another configuration, same folder
    assert finished_metrics(other) is None
