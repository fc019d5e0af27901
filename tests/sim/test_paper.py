"""`legosm-bench paper` on a tiny scene: every table and figure written, numbers from the runs, byte-stable."""
import json

import yaml

from sim.bench.cli import main
from sim.bench.paper import CONFIGS, Scene, revisit_separation, run_paper

# 3 s of the narrow corridor: the world with Table 4's targets, short enough for CI.
TINY = {"description": "tiny paper scene", "world": "narrow_corridor", "seed": 0, "duration_s": 3.0,
        "robot": {"route": "there_and_back_short", "speed_mps": 0.8, "lidar_height_m": 0.35},
        "lidar": {"model": "vlp16"}}


def _setup(tmp_path):
    d = tmp_path / "scenarios"
    d.mkdir()
    (d / "tiny.yaml").write_text(yaml.safe_dump(TINY))
    scenes = (Scene("reverse", "tiny.yaml", "tiny loop scene", "loops"),
              Scene("narrow", "tiny.yaml", "tiny narrow corridor", "dimensions", "Scene 3"))
    configs = tuple(c for c in CONFIGS if c.key in ("lego-loam", "lego-loam-sm"))
    return d, scenes, configs


def test_paper_report_is_complete_resumable_and_byte_stable(tmp_path):
    d, scenes, configs = _setup(tmp_path)
    a, b = tmp_path / "a", tmp_path / "b"
    rep = run_paper(a, [0], jobs=2, scenarios_dir=d, progress=False, peers=(), scenes=scenes, configs=configs)
    md = (a / "paper.md").read_text()
    for heading in ("## Reading", "## Loop closure", "## Table 1", "## Table 2", "## Table 3", "## Table 4",
                    "## Table 5", "## Figures"):
        assert heading in md
    assert "46.803 x 1.822" in md  # the paper's Table 4 truth beside ours
    for f in ("figures/trajectories_reverse.png", "figures/trajectories_narrow.png",
              "figures/grid_narrow_lego-loam-sm.png"):
        assert (a / f).stat().st_size > 1000 and f in md
    # the numbers are the runs' own
    m = json.loads((a / "runs" / "narrow" / "lego-loam-sm" / "seed0" / "metrics.json").read_text())
    st = rep["scenes"]["narrow"]["configs"]["lego-loam-sm"]
    assert st["ate_rmse_m"]["values"] == [m["ate_rmse_m"]]
    assert st["dimensions"]["corridor"]["length_m"]["values"] == [m["dimensions"]["corridor"]["length_m"]]
    cfg = yaml.safe_load((a / "runs" / "narrow" / "lego-loam" / "seed0" / "config.yaml").read_text())
    assert cfg["slam"]["mapping"]["interval_s"] == 0.3 and cfg["slam"]["loop"]["method"] == "euclidean"
    # resume: nothing recomputed, the same report
    run_paper(a, [0], jobs=1, scenarios_dir=d, progress=False, peers=(), scenes=scenes, configs=configs)
    assert json.loads((a / "timing.json").read_text())["runs_computed"] == 0
    assert (a / "paper.md").read_text() == md
    # a fresh folder: the same bytes (report, numbers and figures)
    run_paper(b, [0], jobs=2, scenarios_dir=d, progress=False, peers=(), scenes=scenes, configs=configs)
    for f in ("paper.md", "paper.json", "figures/trajectories_narrow.png", "figures/grid_narrow_lego-loam-sm.png"):
        assert (a / f).read_bytes() == (b / f).read_bytes(), f


def test_revisit_separation_counts_pairs_beyond_the_radius(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "truth_loops.csv").write_text("query_scan,match_scan,distance_m,dt_s\n2,0,0.5,31.0\n3,1,0.5,31.0\n")
    (run / "trajectory.tum").write_text("".join(f"{i} {x} 0 0 0 0 0 1\n" for i, x in enumerate((0, 0, 1, 9))))
    r = revisit_separation(run)
    assert r["revisit_pairs"] == 2 and r["revisit_separation_max_m"] == 9.0 and r["revisit_beyond_radius"] == 0.5


def test_paper_cli_rejects_unknown_scenes_and_missing_folders(tmp_path, capsys):
    assert main(["paper", "--out", str(tmp_path / "o"), "--scene", "nowhere", "--quiet"]) == 1
    assert "--scene: unknown nowhere; valid: reverse" in capsys.readouterr().err
    assert main(["paper", "--out", str(tmp_path / "o"), "--scenarios", str(tmp_path / "none"), "--quiet"]) == 1
    assert "no scenarios folder" in capsys.readouterr().err
