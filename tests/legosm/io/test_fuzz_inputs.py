"""Fuzzed inputs for every reader and ``legosm`` CLI entry (issue 23, hypothesis).

Contract on every generated input: either it is read (or run) fine, or the reader raises a
:class:`legosm.errors.LegosmError` whose message is one line naming the file, and the CLI exits 1 with one
``legosm: error:`` line on stderr, no traceback, and no output (nor temporary) folder left. Example counts per
test: ``pytest tests/legosm/io/test_fuzz_inputs.py --hypothesis-show-statistics``.
"""
from __future__ import annotations

import shutil
import uuid
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from legosm.cli import main
from legosm.errors import LegosmError
from legosm.io.pcd import read_pcd, write_pcd
from legosm.io.sequence import SequenceReader, SequenceWriter
from legosm.io.tum import read_tum
from legosm.sensors import sensor_preset
from legosm.types import make_scan

VLP16 = sensor_preset("vlp16")
FUZZ = settings(max_examples=150, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                                       HealthCheck.data_too_large])

# Values of every kind a YAML field or a text row may wrongly hold.
junk_scalar = st.one_of(st.none(), st.booleans(), st.integers(-10**12, 10**12),
                        st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
                        st.sampled_from(["nan", "inf", "-1", "1e999", "0x10", "", "~", "[]", "{}"]))
junk_value = st.recursive(junk_scalar, lambda inner: st.lists(inner, max_size=3)
                          | st.dictionaries(st.text(max_size=6), inner, max_size=3), max_leaves=6)


def _scan(rng, n=400):
    az = rng.uniform(-np.pi, np.pi, n)
    ring = rng.integers(0, 16, n)
    el = np.deg2rad(np.asarray(VLP16.elevations_deg))[ring]
    r = rng.uniform(2.0, 10.0, n)
    xyz = np.column_stack([r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az), r * np.sin(el)])
    return make_scan(xyz, intensity=rng.random(n), ring=ring, time=((az + np.pi) / (2 * np.pi) * 0.1))


@pytest.fixture(scope="module")
def good_sequence(tmp_path_factory) -> Path:
    rng = np.random.default_rng(0)
    path = tmp_path_factory.mktemp("fuzz") / "seq"
    with SequenceWriter(path, VLP16, {"world": "fuzz"}) as w:
        for i in range(3):
            T = np.eye(4)
            T[0, 3] = 0.05 * i
            w.add(_scan(rng), 0.1 * i, T_world_lidar=T)
    return path


def _fresh(base: Path, src: Path) -> Path:
    dst = base / f"case-{uuid.uuid4().hex[:8]}" / src.name
    shutil.copytree(src, dst) if src.is_dir() else (dst.parent.mkdir(parents=True), shutil.copy(src, dst))
    return dst


def check_cli(argv: list[str], capsys, names: Path, out: Path | None = None) -> int:
    """Run ``legosm`` in process; assert the error contract; return the exit code."""
    code = main(argv)
    err = capsys.readouterr().err
    assert code in (0, 1), (code, err)
    if code == 1:
        lines = [ln for ln in err.splitlines() if ln.startswith("legosm: error:")]
        assert len(lines) == 1, err
        assert "Traceback" not in err
        assert str(names) in lines[0] or names.name in lines[0], lines[0]
        if out is not None:
            assert not out.exists()
            assert not list(out.parent.glob(f".{out.name}.*")), "temporary output left behind"
    return code


def check_reader(fn, names: Path):
    """Call ``fn``; a LegosmError must be one line naming ``names``."""
    try:
        return fn()
    except LegosmError as e:
        msg = str(e)
        assert "\n" not in msg.strip(), msg
        assert str(names) in msg or names.name in msg, msg
        return None


# ----------------------------------------------------------------------------- sequence folders

def _mutate_sequence(seq: Path, kind: str, data) -> Path:
    """Apply one drawn corruption to the sequence folder ``seq``; returns the file it named."""
    if kind == "meta_field":
        meta = yaml.safe_load((seq / "sequence.yaml").read_text())
        key = data.draw(st.sampled_from(sorted(meta) + ["extra_key"]))
        meta[key] = data.draw(junk_value)
        (seq / "sequence.yaml").write_text(yaml.safe_dump(meta))
        return seq / "sequence.yaml"
    if kind == "meta_sensor":
        meta = yaml.safe_load((seq / "sequence.yaml").read_text())
        key = data.draw(st.sampled_from(sorted(meta["sensor"])))
        meta["sensor"][key] = data.draw(junk_value)
        (seq / "sequence.yaml").write_text(yaml.safe_dump(meta))
        return seq / "sequence.yaml"
    if kind == "meta_bytes":
        (seq / "sequence.yaml").write_bytes(data.draw(st.binary(max_size=200)))
        return seq / "sequence.yaml"
    if kind == "stamps":
        rows = data.draw(st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                                            st.text(max_size=8)), min_size=0, max_size=5))
        (seq / "stamps.txt").write_text("\n".join(rows) + "\n")
        return seq / "stamps.txt"
    if kind == "stamps_order":  # a clock fault: stamps that repeat or go back must still run
        vals = data.draw(st.lists(st.sampled_from([0.0, 0.1, 0.2, -5.0, 3.0]), min_size=3, max_size=3))
        (seq / "stamps.txt").write_text("".join(f"{v:.9f}\n" for v in vals))
        (seq / "ground_truth.tum").unlink()
        meta = yaml.safe_load((seq / "sequence.yaml").read_text())
        meta["has_ground_truth"] = False
        (seq / "sequence.yaml").write_text(yaml.safe_dump(meta))
        return seq / "stamps.txt"
    if kind == "scan_bytes":
        p = seq / "scans" / "000001.npy"
        raw = p.read_bytes()
        cut = data.draw(st.integers(0, len(raw) - 1))
        p.write_bytes(raw[:cut] + data.draw(st.binary(max_size=64)))
        return p
    if kind == "scan_array":
        p = seq / "scans" / "000001.npy"
        dtype = data.draw(st.sampled_from([
            np.float32, np.float64, np.int16, np.uint8,
            np.dtype([("x", "f4"), ("y", "f4")]),
            np.dtype([("x", "f4"), ("y", "f4"), ("z", "f4"), ("intensity", "f4"), ("ring", "f4"), ("time", "f4")]),
            np.dtype([("x", "U4"), ("y", "f4"), ("z", "f4")]),
            np.dtype([("x", "f8"), ("y", "f8"), ("z", "f8"), ("ring", "i8"), ("time", "f8")]),
        ]))
        shape = data.draw(st.sampled_from([(0,), (5,), (5, 3), (2, 2, 2), ()]))
        arr = np.zeros(shape, dtype=dtype)
        if arr.dtype.names and arr.size and data.draw(st.booleans()):
            name = arr.dtype.names[0]
            if arr.dtype[name].kind == "f":
                arr[name].flat[0] = data.draw(st.sampled_from([np.nan, np.inf, 1e30]))
        np.save(p, arr)
        return p
    if kind == "delete":
        name = data.draw(st.sampled_from(["sequence.yaml", "stamps.txt", "scans/000002.npy", "ground_truth.tum",
                                          "scans"]))
        p = seq / name
        shutil.rmtree(p) if p.is_dir() else p.unlink()
        return seq
    if kind == "gt_rows":
        rows = data.draw(st.lists(st.lists(junk_scalar.map(str), min_size=0, max_size=9).map(" ".join),
                                  min_size=1, max_size=4))
        (seq / "ground_truth.tum").write_text("\n".join(rows) + "\n")
        return seq / "ground_truth.tum"
    if kind == "faults":
        (seq / "faults.yaml").write_text(yaml.safe_dump({"true_stamps": data.draw(junk_value)}))
        return seq / "faults.yaml"
    raise AssertionError(kind)


SEQ_KINDS = ["meta_field", "meta_sensor", "meta_bytes", "stamps", "stamps_order", "scan_bytes", "scan_array",
             "delete", "gt_rows", "faults"]


@FUZZ
@given(data=st.data(), kind=st.sampled_from(SEQ_KINDS))
def test_fuzz_sequence_folder_reader(good_sequence, tmp_path, data, kind):
    seq = _fresh(tmp_path, good_sequence)
    named = _mutate_sequence(seq, kind, data)
    reader = check_reader(lambda: SequenceReader(seq), named if kind != "delete" else seq)
    if reader is not None:
        for i in range(len(reader)):
            check_reader(lambda: reader[i], seq)


@settings(FUZZ, max_examples=100)
@given(data=st.data(), kind=st.sampled_from(SEQ_KINDS))
def test_fuzz_sequence_folder_slam_cli(good_sequence, tmp_path, capsys, data, kind):
    seq = _fresh(tmp_path, good_sequence)
    _mutate_sequence(seq, kind, data)
    out = seq.parent / "out"
    code = check_cli(["slam", str(seq), "--out", str(out), "--quiet", "--no-maps"], capsys, seq, out)
    if code == 0:
        assert (out / "trajectory.tum").is_file()


@settings(FUZZ, max_examples=60)
@given(data=st.data(), kind=st.sampled_from(SEQ_KINDS))
def test_fuzz_sequence_folder_info_cli(good_sequence, tmp_path, capsys, data, kind):
    seq = _fresh(tmp_path, good_sequence)
    _mutate_sequence(seq, kind, data)
    check_cli(["info", str(seq)], capsys, seq)


# ----------------------------------------------------------------------------- PCD

@pytest.fixture(scope="module")
def good_pcd(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("pcd") / "map.pcd"
    write_pcd(p, np.random.default_rng(1).normal(size=(50, 3)))
    return p


@FUZZ
@given(cut=st.integers(0, 2000), tail=st.binary(max_size=80), header=st.booleans(), garbage=st.binary(max_size=300))
def test_fuzz_pcd_truncated_and_garbage(good_pcd, tmp_path, cut, tail, header, garbage):
    p = tmp_path / f"{uuid.uuid4().hex[:8]}.pcd"
    raw = good_pcd.read_bytes()
    p.write_bytes(raw[:cut] + tail if header else garbage)
    xyz = check_reader(lambda: read_pcd(p), p)
    if xyz is not None:
        assert xyz.ndim == 2 and xyz.shape[1] == 3


# ----------------------------------------------------------------------------- TUM / KITTI pose files

row = st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.text(max_size=5),
                         st.integers(-5, 5).map(str)), min_size=0, max_size=13).map(" ".join)


@FUZZ
@given(rows=st.lists(row, min_size=0, max_size=6), fmt=st.sampled_from(["tum", "kitti"]))
def test_fuzz_pose_files_eval_cli(tmp_path, capsys, rows, fmt):
    good = tmp_path / f"ref.{fmt}"
    good.write_text("".join(f"{0.1 * i:.3f} {i * 0.1} 0 0 0 0 0 1\n" if fmt == "tum" else
                            f"1 0 0 {i * 0.1} 0 1 0 0 0 0 1 0\n" for i in range(5)))
    bad = tmp_path / f"{uuid.uuid4().hex[:8]}.{'txt' if fmt == 'kitti' else 'tum'}"
    bad.write_text("\n".join(rows) + "\n")
    check_cli(["eval", "--gt", str(good), "--est", str(bad), "--format", fmt], capsys, bad)
    if fmt == "tum":
        check_reader(lambda: read_tum(bad), bad)


# ----------------------------------------------------------------------------- KITTI folders

@pytest.fixture(scope="module")
def good_kitti(tmp_path_factory) -> Path:
    rng = np.random.default_rng(2)
    root = tmp_path_factory.mktemp("kitti") / "00"
    (root / "velodyne").mkdir(parents=True)
    for i in range(3):
        s = _scan(rng, 2000)
        arr = np.column_stack([s["x"], s["y"], s["z"], s["intensity"]]).astype(np.float32)
        arr.tofile(root / "velodyne" / f"{i:06d}.bin")
    (root / "times.txt").write_text("".join(f"{0.1 * i:.6e}\n" for i in range(3)))
    (root / "poses.txt").write_text("".join(f"1 0 0 {0.05 * i} 0 1 0 0 0 0 1 0\n" for i in range(3)))
    (root / "calib.txt").write_text("Tr: 1 0 0 0 0 1 0 0 0 0 1 0\n")
    return root


@settings(FUZZ, max_examples=80)
@given(data=st.data(), kind=st.sampled_from(["delete", "bin_bytes", "times", "poses", "calib"]))
def test_fuzz_kitti_folder_slam_cli(good_kitti, tmp_path, capsys, data, kind):
    root = _fresh(tmp_path, good_kitti)
    if kind == "delete":
        p = root / data.draw(st.sampled_from(["velodyne/000001.bin", "times.txt", "velodyne", "calib.txt"]))
        shutil.rmtree(p) if p.is_dir() else p.unlink()
    elif kind == "bin_bytes":
        p = root / "velodyne" / "000001.bin"
        raw = p.read_bytes()
        p.write_bytes(raw[:data.draw(st.integers(0, len(raw)))] + data.draw(st.binary(max_size=7)))
    else:
        name = {"times": "times.txt", "poses": "poses.txt", "calib": "calib.txt"}[kind]
        (root / name).write_text("\n".join(data.draw(st.lists(row, min_size=0, max_size=4))) + "\n")
    out = root.parent / "out"
    code = check_cli(["slam", str(root), "--out", str(out), "--quiet", "--no-maps", "--sensor", "hdl64e"],
                     capsys, root, out)
    if code == 0:
        assert (out / "trajectory.tum").is_file()


# ----------------------------------------------------------------------------- ROS 1 / ROS 2 bags

@pytest.fixture(scope="module")
def good_bags(good_sequence, tmp_path_factory) -> dict[int, Path]:
    from legosm.io.rosbag import write_rosbag

    base = tmp_path_factory.mktemp("bags")
    return {v: write_rosbag(SequenceReader(good_sequence), base / f"seq{v}{'.bag' if v == 1 else ''}", version=v)
            for v in (1, 2)}


def _bag_file(bag: Path) -> Path:
    """The file holding the messages: the .bag itself, or the ROS 2 folder's storage file."""
    if bag.is_file():
        return bag
    return next(p for p in sorted(bag.iterdir()) if p.suffix in (".db3", ".mcap"))


@settings(FUZZ, max_examples=80)
@given(data=st.data(), version=st.sampled_from([1, 2]), kind=st.sampled_from(["truncate", "flip", "metadata"]))
def test_fuzz_rosbag_truncated_or_corrupt(good_bags, tmp_path, capsys, data, version, kind):
    bag = _fresh(tmp_path, good_bags[version])
    if kind == "metadata" and version == 2:
        (bag / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": data.draw(junk_value)}))
    else:
        f = _bag_file(bag)
        raw = bytearray(f.read_bytes())
        if kind == "truncate" or version == 1 and kind == "metadata":
            raw = raw[:data.draw(st.integers(0, len(raw) - 1))]
        else:
            for _ in range(data.draw(st.integers(1, 8))):
                raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
        f.write_bytes(bytes(raw))
    out = bag.parent / "out"
    check_cli(["slam", str(bag), "--out", str(out), "--quiet", "--no-maps"], capsys, bag, out)


@settings(FUZZ, max_examples=6)
@given(version=st.sampled_from([1, 2]), msgtype=st.sampled_from(["std_msgs/msg/String", "nav_msgs/msg/Odometry"]))
def test_fuzz_rosbag_wrong_message_type(tmp_path, capsys, version, msgtype):
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC if version == 1 else Stores.ROS2_HUMBLE)
    bag = tmp_path / f"{uuid.uuid4().hex[:8]}{'.bag' if version == 1 else ''}"
    cls = ts.types[msgtype]
    if msgtype.endswith("String"):
        msg = cls(data="not a cloud")
    else:
        msg = ts.types["nav_msgs/msg/Odometry"](
            header=ts.types["std_msgs/msg/Header"](stamp=ts.types["builtin_interfaces/msg/Time"](sec=1, nanosec=0),
                                                    frame_id="odom", **({"seq": 0} if version == 1 else {})),
            child_frame_id="base", pose=ts.types["geometry_msgs/msg/PoseWithCovariance"](
                pose=ts.types["geometry_msgs/msg/Pose"](position=ts.types["geometry_msgs/msg/Point"](x=0, y=0, z=0),
                                                        orientation=ts.types["geometry_msgs/msg/Quaternion"](
                                                            x=0, y=0, z=0, w=1)),
                covariance=np.zeros(36)),
            twist=ts.types["geometry_msgs/msg/TwistWithCovariance"](
                twist=ts.types["geometry_msgs/msg/Twist"](linear=ts.types["geometry_msgs/msg/Vector3"](x=0, y=0, z=0),
                                                          angular=ts.types["geometry_msgs/msg/Vector3"](x=0, y=0, z=0)),
                covariance=np.zeros(36)))
    if version == 1:
        with Writer1(bag) as w:
            conn = w.add_connection("/velodyne_points", msgtype, typestore=ts)
            w.write(conn, 1_000_000_000, ts.serialize_ros1(msg, msgtype))
    else:
        with Writer2(bag, version=8) as w:
            conn = w.add_connection("/velodyne_points", msgtype, typestore=ts)
            w.write(conn, 1_000_000_000, ts.serialize_cdr(msg, msgtype))
    out = tmp_path / "out"
    assert check_cli(["slam", str(bag), "--out", str(out), "--quiet", "--no-maps"], capsys, bag, out) == 1


# ----------------------------------------------------------------------------- SLAM config YAML

@pytest.fixture(scope="module")
def config_paths():
    from legosm.config import LegoSMConfig

    dump = LegoSMConfig().model_dump()
    paths = []

    def walk(d, pre):
        for k, v in d.items():
            if isinstance(v, dict):
                walk(v, pre + (k,))
            else:
                paths.append(pre + (k,))
    walk(dump, ())
    return paths


@settings(FUZZ, max_examples=200)
@given(data=st.data())
def test_fuzz_config_yaml(config_paths, good_sequence, tmp_path, capsys, data):
    from legosm.config import load_config

    path = data.draw(st.sampled_from(config_paths + [("mapping", "no_such_key"), ("no_section",)]))
    doc: dict = {}
    d = doc
    for k in path[:-1]:
        d = d.setdefault(k, {})
    d[path[-1]] = data.draw(junk_value)
    cfg = tmp_path / f"{uuid.uuid4().hex[:8]}.yaml"
    cfg.write_text(yaml.safe_dump(doc) if data.draw(st.booleans()) else yaml.safe_dump(doc)[:-3] + ": [")
    check_reader(lambda: load_config(cfg), cfg)
    if data.draw(st.integers(0, 4)) == 0:  # through the CLI too, now and then (a SLAM run is slower)
        out = tmp_path / f"out-{uuid.uuid4().hex[:6]}"
        check_cli(["slam", str(good_sequence), "--out", str(out), "--config", str(cfg), "--quiet", "--no-maps"],
                  capsys, cfg, out)
