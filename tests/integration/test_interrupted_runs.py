"""Interrupted runs (issue 23): a real ``legosm slam`` / ``legosm-bench run`` process killed mid-way with SIGTERM or
SIGINT leaves no output folder and no temporary folder, and says how to resume; after a SIGKILL (which no process
can catch) the next run to the same folder removes the dead process's temporaries."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from legosm.io.atomic import remove_stale
from sim.bench.scenario import scenario_from_dict
from sim.bench.simulate import simulate

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable

SCENARIO = {"world": "loop_corridor", "seed": 0, "duration_s": 14.0,
            "robot": {"start": {"x": 0.0, "y": -11.35, "yaw_deg": 0.0}, "route": [[0.0, -11.35], [18.0, -11.35]],
                      "speed_mps": 0.8}}


@pytest.fixture(scope="module")
def sequence(tmp_path_factory):
    out = tmp_path_factory.mktemp("seq") / "sequence"
    simulate(scenario_from_dict(SCENARIO), out, progress=False)
    return out


def _temps(folder: Path, name: str) -> list[Path]:
    return sorted(folder.glob(f".{name}.*"))


def _start(args: list[str]) -> subprocess.Popen:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env)


def _wait_for(pred, timeout_s: float) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if pred():
            return True
        time.sleep(0.05)
    return False


@pytest.mark.xdist_group("interrupt")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_slam_killed_midway_leaves_nothing(sequence, tmp_path, sig):
    out = tmp_path / "slam_out"
    proc = _start([PY, "-m", "legosm.cli", "slam", str(sequence), "--out", str(out)])
    # Mid-way: the SLAM is processing (its progress is on stderr after the imports); 140 scans take ~7 s.
    time.sleep(4.0)
    assert proc.poll() is None, f"finished before the kill: {proc.communicate()}"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, err
    assert f"interrupted by {signal.Signals(sig).name}" in err and "run the same command again" in err
    assert "Traceback" not in err
    assert not out.exists() and _temps(tmp_path, out.name) == []


@pytest.mark.xdist_group("interrupt")
def test_bench_run_killed_midway_leaves_nothing(tmp_path):
    import yaml

    sc = tmp_path / "short.yaml"
    sc.write_text(yaml.safe_dump(SCENARIO))
    out = tmp_path / "run_out"
    proc = _start([PY, "-m", "sim.bench.cli", "run", str(sc), "--out", str(out)])
    # The run's temporary folder exists from the start (the simulation writes into it).
    assert _wait_for(lambda: bool(_temps(tmp_path, out.name)), 60), proc.communicate()
    time.sleep(2.0)
    assert proc.poll() is None
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "interrupted by SIGTERM" in err and "Traceback" not in err
    assert not out.exists() and _temps(tmp_path, out.name) == []


@pytest.mark.xdist_group("interrupt")
def test_stale_temporaries_of_a_killed_process_go_with_the_next_run(sequence, tmp_path):
    out = tmp_path / "slam_out"
    # SIGKILL during the writing of the outputs leaves the temporary folder; make one as that process would.
    proc = _start([PY, "-c", "import time; time.sleep(30)"])
    stale = tmp_path / f".{out.name}.tmp-{proc.pid}-deadbeef"
    stale.mkdir()
    (stale / "trajectory.tum").write_text("half written\n")
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    # A live process's temporary is never touched.
    live = tmp_path / f".{out.name}.tmp-{os.getpid()}-cafecafe"
    live.mkdir()
    assert remove_stale(out) == [stale] and live.exists()
    live.rmdir()
    stale.mkdir()
    res = subprocess.run([PY, "-m", "legosm.cli", "slam", str(sequence), "--out", str(out), "--limit", "20"],
                         capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    assert out.is_dir() and _temps(tmp_path, out.name) == []
