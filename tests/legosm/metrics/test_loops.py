"""Loop scoring against truth, and the loops.csv format."""
import numpy as np
import pytest

from legosm.errors import FormatError
from legosm.io.loops import LOOPS_HEADER, LoopRecords, loops_csv_text, read_loops_csv
from legosm.lie import se3_exp
from legosm.metrics.loops import revisit_windows, score_loops
from legosm.types import Trajectory, se3_inverse


def _ring(n=400, radius=10.0, laps=2.0):
    """Truth: a circle driven ``laps`` times at 0.1 s per scan."""
    a = np.linspace(0, 2 * np.pi * laps, n)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, 0, 3], T[:, 1, 3] = radius * np.cos(a), radius * np.sin(a)
    c, s = np.cos(a + np.pi / 2), np.sin(a + np.pi / 2)
    T[:, 0, 0], T[:, 0, 1], T[:, 1, 0], T[:, 1, 1] = c, -s, s, c
    return Trajectory(np.arange(n) * 0.1, T)


def _loops(gt, pairs, perturb):
    rows = []
    for (q, m), xi in zip(pairs, perturb):
        T = se3_inverse(gt.poses[q]) @ gt.poses[m] @ se3_exp(np.asarray(xi, dtype=float))
        rows.append((q, m, "segmatch", 7.0, 0.02, gt.stamps[q], gt.stamps[m], T))
    return rows


def test_true_false_and_recall(tmp_path):
    gt = _ring()
    pairs = [(250, 50), (260, 60), (300, 100), (390, 190)]
    perturb = [[0.1, 0, 0, 0, 0, 0.01],        # 0.1 m, 0.6 deg: true
               [0.6, 0, 0, 0, 0, 0],           # 0.6 m: false
               [0, 0, 0, 0, 0, np.radians(3)],  # 3 deg: false
               [0, 0, 0, 0, 0, 0]]             # exact: true
    (tmp_path / "loops.csv").write_text(loops_csv_text(_loops(gt, pairs, perturb)))
    loops = read_loops_csv(tmp_path / "loops.csv")
    revisit = np.arange(200, 400)  # the second lap revisits the first
    s = score_loops(loops, gt, revisit, window_m=10.0)
    assert (s.accepted, s.true, s.false) == (4, 2, 2)
    assert list(s.per_loop_true) == [True, False, False, True]
    assert s.per_loop_error_m[1] == pytest.approx(0.6, abs=1e-6)
    assert s.per_loop_error_deg[2] == pytest.approx(3.0, abs=1e-6)
    # The second lap is 62.8 m: 7 windows of 10 m; true loops at scans 250 and 390 close 2 of them.
    assert s.windows == 7 and s.windows_closed == 2 and s.recall == pytest.approx(2 / 7)
    d = s.as_dict()
    assert d["loops_false"] == 2 and d["loop_precision"] == 0.5


def test_no_loops_and_no_revisits():
    gt = _ring(laps=0.5)
    s = score_loops(LoopRecords.empty(), gt, np.zeros(0, dtype=int))
    assert (s.accepted, s.false, s.precision) == (0, 0, 1.0) and np.isnan(s.recall)


def test_revisit_windows_restart_at_gaps():
    pos = np.c_[np.arange(100) * 1.0, np.zeros(100), np.zeros(100)]
    w = revisit_windows(np.r_[np.arange(10, 35), np.arange(60, 65)], pos, window_m=10.0)
    assert len(np.unique(w[:25])) == 3 and len(np.unique(w[25:])) == 1 and w[25] not in w[:25]


def test_malformed_loops_csv_is_a_clear_error(tmp_path):
    p = tmp_path / "loops.csv"
    p.write_text("query_scan,match_scan\n1,2\n")
    with pytest.raises(FormatError, match="line 1"):
        read_loops_csv(p)
    p.write_text(",".join(LOOPS_HEADER) + "\n1,2,segmatch,7,0.1,0,0,0,0,0,0,0,0,x\n")
    with pytest.raises(FormatError, match="line 2: field 'qw'"):
        read_loops_csv(p)
    p.write_text(",".join(LOOPS_HEADER) + "\n1,2,segmatch,7,0.1,0,0,0,0,0,0,0,0,2\n")
    with pytest.raises(FormatError, match="unit quaternion"):
        read_loops_csv(p)
