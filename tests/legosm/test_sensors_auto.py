"""Sensor presets from datasheets and ``--sensor auto`` (issue 18): the geometry inferred from a few scans."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from legosm.cli import main
from legosm.config import LegoSMConfig
from legosm.frontend.projection import decimated
from legosm.lie import se3_exp
from legosm.sensors import SENSOR_PRESETS, infer_sensor, sensor_preset

_spec = importlib.util.spec_from_file_location("synthetic", Path(__file__).parent / "synthetic.py")
synthetic = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(synthetic)

STEP = se3_exp(np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.003]))


def test_presets_follow_the_datasheets():
    hdl64 = np.asarray(sensor_preset("hdl64e").elevations_deg)
    assert hdl64[-1] == 2.0 and hdl64[0] == pytest.approx(-24.33)
    gaps = np.diff(hdl64)
    assert np.allclose(gaps[-31:], 1 / 3, atol=2e-3) and np.allclose(gaps[:31], 0.5, atol=2e-3)  # two blocks
    v32 = sensor_preset("VLP-32C")
    assert v32.rings == 32 and v32.elevations_deg[0] == -25.0 and v32.elevations_deg[-1] == 15.0
    assert sensor_preset("pandar_xt32").columns == 2000 and sensor_preset("os1-128").rings == 128


@pytest.mark.parametrize("name", sorted(SENSOR_PRESETS))
@pytest.mark.parametrize("with_ring", [True, False])
def test_auto_finds_every_preset(name, with_ring):
    spec = SENSOR_PRESETS[name]
    scans = [synthetic.cast(spec, np.eye(4), STEP, noise_m=0.01, seed=i) for i in range(2)]
    if not with_ring:
        for s in scans:
            s["ring"] = 0
    found, why = infer_sensor(scans, [0.0, 0.1])
    assert found == spec, why
    assert f"preset {name}" in why and ("ring field" if with_ring else "elevation histogram") in why


def test_auto_describes_an_unknown_sensor():
    spec = SENSOR_PRESETS["vlp16"].model_copy(update={"name": "x", "rings": 12,
                                                       "elevations_deg": tuple(np.linspace(-20, 4, 12))})
    scans = [synthetic.cast(spec, np.eye(4), STEP, noise_m=0.01, seed=i) for i in range(2)]
    found, why = infer_sensor(scans, [0.0, 0.05])
    assert "custom" in why and found.rings == 12 and found.rate_hz == 20.0
    assert np.allclose(found.elevations_deg, spec.elevations_deg, atol=0.05)


def test_decimated_processing_sensor():
    cfg = LegoSMConfig().projection
    s, k, m = decimated(sensor_preset("hdl64e"), cfg)
    assert (s.rings, s.columns, k, m) == (32, 2048, 2, 1) and s.elevations_deg[0] == -24.33
    assert decimated(sensor_preset("vlp16"), cfg)[0] == sensor_preset("vlp16")


def _kitti_folder(folder: Path, spec, n=3):
    (folder / "velodyne").mkdir(parents=True)
    T = np.eye(4)
    for i in range(n):
        s = synthetic.cast(spec, T, STEP, noise_m=0.01, seed=i)
        np.column_stack([s["x"], s["y"], s["z"], s["intensity"]]).astype("<f4").tofile(
            folder / "velodyne" / f"{i:06d}.bin")
        T = T @ STEP
    (folder / "times.txt").write_text("".join(f"{0.1 * i:.6f}\n" for i in range(n)))
    return folder


def test_cli_sensor_auto_on_a_kitti_folder(tmp_path, capsys):
    """A KITTI-layout folder recorded by a VLP-32C (no ring, no time): auto picks vlp32c and says so."""
    folder = _kitti_folder(tmp_path / "seq", sensor_preset("vlp32c"))
    out = tmp_path / "out"
    assert main(["slam", str(folder), "--out", str(out), "--sensor", "auto", "--no-deskew", "--no-maps",
                 "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "--sensor auto: preset vlp32c" in err
    import yaml

    doc = yaml.safe_load((out / "config.yaml").read_text())
    assert doc["sensor"]["name"] == "vlp32c" and doc["slam"]["deskew"]["enabled"] is False
