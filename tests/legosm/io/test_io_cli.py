"""The `legosm` command line: info, convert, one-line errors."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from legosm.cli import main
from legosm.io.sequence import SequenceReader


def test_convert_round_trip_and_info(make_sequence, tmp_path, capsys):
    seq, scans, traj, _ = make_sequence()
    assert main(["convert", str(seq), "--out", str(tmp_path / "b.bag")]) == 0
    assert main(["convert", str(seq), "--out", str(tmp_path / "b2"), "--to", "rosbag2", "--topic", "/points"]) == 0
    assert main(["convert", str(tmp_path / "b.bag"), "--out", str(tmp_path / "s1")]) == 0
    assert main(["convert", str(tmp_path / "b2"), "--out", str(tmp_path / "s2"), "--topic", "/points"]) == 0
    for name in ("s1", "s2"):
        r = SequenceReader(tmp_path / name)
        assert [s.tobytes() for s in r] == [s.tobytes() for s in scans]
        np.testing.assert_allclose(r.ground_truth.poses, traj.poses, atol=1e-9)
    capsys.readouterr()
    assert main(["info", str(seq)]) == 0
    out = capsys.readouterr().out
    assert "scans:" in out and " 4\n" in out and "vlp16" in out and "ground truth:    yes" in out
    assert "labels:          yes" in out
    assert main(["info", str(tmp_path / "b2"), "--topic", "/points"]) == 0
    out = capsys.readouterr().out
    assert "rosbag2" in out and "/points (sensor_msgs/msg/PointCloud2, 4 msgs)" in out


def test_errors_are_one_line(tmp_path, make_sequence, capsys):
    assert main(["info", str(tmp_path / "missing")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("legosm: error: ") and "missing" in err and err.count("\n") == 1
    seq, *_ = make_sequence()
    (seq / "scans" / "000000.npy").unlink()
    assert main(["convert", str(seq), "--out", str(tmp_path / "x.bag")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("legosm: error: ") and "scan counts disagree" in err and err.count("\n") == 1
    assert not (tmp_path / "x.bag").exists()
    assert main(["info", str(seq.parent / "x.bag")]) == 1
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and "legosm" in capsys.readouterr().out


def test_console_script(tmp_path, make_sequence):
    exe = Path(sys.executable).parent / "legosm"
    if not exe.exists():
        pytest.skip("console script not installed (pip install -e .)")
    seq, *_ = make_sequence()
    ok = subprocess.run([str(exe), "info", str(seq)], capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0 and "scans:" in ok.stdout
    bad = subprocess.run([str(exe), "info", str(tmp_path / "nope")], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 1 and bad.stderr.startswith("legosm: error: ") and bad.stderr.count("\n") == 1
