"""`legosm-bench simulate` end to end: sequence folder, determinism, ROS bag, bad input."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from legosm.io.sequence import SequenceReader
from legosm.types import scan_xyz, transform_points
from sim.bench.cli import main

REPO = Path(__file__).resolve().parents[2]
SHORT = REPO / "scenarios" / "simple_loop_short.yaml"


def run_cli(*args) -> int:
    return main([str(a) for a in args])


@pytest.fixture(scope="module")
def seq_a(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "a"
    assert run_cli("simulate", SHORT, "--out", out, "--duration", 1.0, "--quiet") == 0
    return out


def test_sequence_folder_contents(seq_a):
    seq = SequenceReader(seq_a)
    assert len(seq) == 10
    assert seq.sensor.rings == 16 and seq.sensor.columns == 1800
    assert np.allclose(np.diff(seq.stamps), 0.1, atol=1e-9)
    assert seq.ground_truth is not None and len(seq.ground_truth) == 10
    classes = {o["class"] for o in seq.objects.values()}
    assert {"ground", "static", "dynamic"} <= classes
    scan = seq[3]
    labels = seq.labels(3)
    assert len(labels) == len(scan) and labels.dtype == np.int32
    assert 20000 < len(scan) <= 28800
    # Every labelled ground point lies on the floor (z = 0) in the world frame, per the truth pose.
    ground_ids = [i for i, o in seq.objects.items() if o["class"] == "ground"]
    on_ground = np.isin(labels, ground_ids)
    T = seq.ground_truth.poses[3]
    # Points are in the lidar frame at their firing time; the robot moves < 0.1 m per sweep.
    z = transform_points(T, scan_xyz(scan[on_ground]))[:, 2]
    assert np.percentile(np.abs(z), 95) < 0.05


def test_same_seed_same_bytes_other_seed_differs(seq_a, tmp_path):
    b = tmp_path / "b"
    c = tmp_path / "c"
    assert run_cli("simulate", SHORT, "--out", b, "--duration", 1.0, "--quiet") == 0
    assert run_cli("simulate", SHORT, "--out", c, "--duration", 1.0, "--seed", 7, "--quiet") == 0
    for f in sorted((seq_a / "scans").glob("*.npy")):
        assert f.read_bytes() == (b / "scans" / f.name).read_bytes(), f.name
    assert (seq_a / "ground_truth.tum").read_bytes() == (b / "ground_truth.tum").read_bytes()
    a0, c0 = SequenceReader(seq_a)[5], SequenceReader(c)[5]
    n = min(len(a0), len(c0))
    assert not np.array_equal(scan_xyz(a0)[:n], scan_xyz(c0)[:n])


@pytest.mark.parametrize("version", [1, 2])
def test_rosbag_written_and_read_back(tmp_path, version):
    from rosbags.highlevel import AnyReader

    out = tmp_path / "seq"
    bag = tmp_path / ("run.bag" if version == 1 else "run_bag")
    assert run_cli("simulate", SHORT, "--out", out, "--duration", 0.3, "--rosbag", bag,
                   "--rosbag-version", version, "--quiet") == 0
    seq = SequenceReader(out)
    with AnyReader([bag]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert conns["/velodyne_points"].msgtype == "sensor_msgs/msg/PointCloud2"
        assert conns["/ground_truth"].msgtype == "nav_msgs/msg/Odometry"
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages([conns["/velodyne_points"]])]
    assert len(msgs) == len(seq)
    names = [f.name for f in msgs[0].fields]
    assert names == ["x", "y", "z", "intensity", "ring", "time"]
    for msg, i in zip(msgs, range(len(seq))):
        assert msg.width * msg.height == len(seq[i])


BAD = {
    "unknown_key": ("world: simple_loop\nduration_s: 1\nrobot:\n  sped_mps: 1\n", "robot.sped_mps", ":4:"),
    "wrong_type": ("world: simple_loop\nduration_s: fast\n", "duration_s", ":2:"),
    "unknown_world": ("world: moon_base\nduration_s: 1\n", "world", ":1:"),
    "missing_mjcf": ("world: nowhere/world.xml\nduration_s: 1\n", "world", ":1:"),
    "negative_speed": ("world: simple_loop\nduration_s: 1\nrobot:\n  speed_mps: -0.5\n", "robot.speed_mps", ":4:"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenarios_fail_cleanly(tmp_path, case):
    text, key, line = BAD[case]
    scenario = tmp_path / f"{case}.yaml"
    scenario.write_text(text)
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "sim.bench.cli", "simulate", str(scenario), "--out", str(out), "--quiet"],
                          capture_output=True, text=True, cwd=REPO)
    assert proc.returncode == 1
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1, proc.stderr
    assert f"{case}.yaml{line}" in err[0] and key in err[0]
    assert not out.exists()
    assert not any(p.name.startswith(".out") for p in tmp_path.iterdir())


def test_existing_output_needs_force(seq_a):
    assert run_cli("simulate", SHORT, "--out", seq_a, "--duration", 0.2, "--quiet") == 1


def test_user_mjcf_world(tmp_path):
    xml = tmp_path / "shed.xml"
    xml.write_text("""<mujoco model="shed"><worldbody>
      <geom name="floor" type="plane" size="20 20 0.1"/>
      <body name="crate" pos="3 0 0.5"><geom type="box" size="0.5 0.5 0.5"/></body>
    </worldbody></mujoco>""")
    scenario = tmp_path / "shed.yaml"
    scenario.write_text("world: shed.xml\nduration_s: 0.3\n")
    out = tmp_path / "seq"
    assert run_cli("simulate", scenario, "--out", out, "--quiet") == 0
    seq = SequenceReader(out)
    names = {o["name"]: o["class"] for o in seq.objects.values()}
    assert names == {"floor": "ground", "crate": "static"}
    crate = [i for i, o in seq.objects.items() if o["name"] == "crate"][0]
    scan, labels = seq[1], seq.labels(1)
    pts = transform_points(seq.ground_truth.poses[1], scan_xyz(scan[labels == crate]))
    assert len(pts) > 100
    assert np.percentile(pts[:, 0], 1) > 2.45  # the crate's near face is x = 2.5


def test_pipelined_run_equals_serial_sweeps():
    """`simulate` overlaps sweep k's cast with sweep k+1's physics; the scans must not change."""
    from sim.bench.scenario import load_scenario
    from sim.bench.simulate import Simulation

    sc = load_scenario(SHORT, {"duration_s": 0.5})
    piped = []
    Simulation(sc).run(lambda res, sim: piped.append(res.scan.tobytes()))
    sim = Simulation(sc)
    sim.warmup()
    serial = [sim.sweep().scan.tobytes() for _ in range(len(piped))]
    assert len(piped) == 5 and piped == serial
