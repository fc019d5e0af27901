"""ROS map_server grids: round trip, the origin/row convention, and clear errors on bad files."""
from __future__ import annotations

import numpy as np
import pytest

from legosm.errors import FormatError
from legosm.io.mapserver import FREE, OCCUPIED, UNKNOWN, OccupancyGrid, read_map_server, snap_origin, write_map_server


def _grid():
    rng = np.random.default_rng(0)
    data = rng.choice(np.array([OCCUPIED, FREE, UNKNOWN], dtype=np.int8), size=(7, 11))
    return OccupancyGrid(data=data, resolution=0.05, origin_xy=np.array([-1.25, 2.5]))


def test_round_trip_and_pgm_layout(tmp_path):
    g = _grid()
    write_map_server(g, tmp_path / "m.yaml")
    back = read_map_server(tmp_path / "m.yaml")
    assert np.array_equal(back.data, g.data) and np.allclose(back.origin_xy, g.origin_xy) and back.resolution == 0.05
    raw = (tmp_path / "m.pgm").read_bytes()
    img = np.frombuffer(raw[-7 * 11:], dtype=np.uint8).reshape(7, 11)
    # Top image row = the highest-y grid row; 0 = occupied, 254 = free, 205 = unknown.
    lut = {OCCUPIED: 0, FREE: 254, UNKNOWN: 205}
    assert np.array_equal(img, np.vectorize(lut.get)(g.data[::-1]))
    meta = (tmp_path / "m.yaml").read_text()
    assert "image: m.pgm" in meta and "mode: trinary" in meta and "negate: 0" in meta


def test_cell_lookup_and_lattice_offsets():
    g = _grid()
    assert g.world_to_cell([[-1.25, 2.5], [-1.2001, 2.549]]).tolist() == [[0, 0], [0, 0]]
    assert g.world_to_cell([[-1.1999, 2.551]]).tolist() == [[1, 1]]
    X, Y = g.cell_centers()
    assert X[0, 0] == pytest.approx(-1.225) and Y[0, 0] == pytest.approx(2.525)
    other = OccupancyGrid(data=np.zeros((3, 3), np.int8), resolution=0.05, origin_xy=snap_origin([-1.36, 2.31], 0.05))
    assert np.allclose(other.origin_xy, [-1.4, 2.3])
    assert g.cell_offset(other) == (4, 3)
    off = OccupancyGrid(data=np.zeros((3, 3), np.int8), resolution=0.05, origin_xy=[0.01, 0])
    with pytest.raises(FormatError, match="common lattice"):
        g.cell_offset(off)


@pytest.mark.parametrize(
    ("yaml_text", "fragment"),
    [
        ("image: m.pgm\nresolution: 0.05\n", "missing field 'origin'"),
        ("image: m.pgm\nresolution: abc\norigin: [0, 0, 0]\n", "'resolution' must be a finite number"),
        ("image: m.pgm\nresolution: 0.05\norigin: [0, 0]\n", "'origin' must be [x, y, yaw]"),
        ("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0.3]\n", "rotated maps"),
        ("image: nothere.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n", "cannot read map image"),
        ("image: [m.pgm\n", "malformed YAML"),
    ],
)
def test_bad_yaml_is_a_one_line_error(tmp_path, yaml_text, fragment):
    write_map_server(_grid(), tmp_path / "m.yaml")
    (tmp_path / "bad.yaml").write_text(yaml_text)
    with pytest.raises(FormatError) as e:
        read_map_server(tmp_path / "bad.yaml")
    assert fragment in str(e.value) and "\n" not in str(e.value)


def test_pgm_of_the_wrong_size_or_kind(tmp_path):
    write_map_server(_grid(), tmp_path / "m.yaml")
    pgm = tmp_path / "m.pgm"
    raw = pgm.read_bytes()
    pgm.write_bytes(raw[:-5])
    with pytest.raises(FormatError, match=r"PGM says 11 x 7 = 77 pixels, the file holds 72 bytes"):
        read_map_server(tmp_path / "m.yaml")
    pgm.write_bytes(b"P2\n11 7\n255\n" + b"0 " * 77)
    with pytest.raises(FormatError, match="not a binary PGM"):
        read_map_server(tmp_path / "m.yaml")
    with pytest.raises(FormatError, match="cannot read map YAML"):
        read_map_server(tmp_path / "none.yaml")


def test_invalid_grid_values_are_rejected():
    with pytest.raises(FormatError, match="100, 0 or -1"):
        OccupancyGrid(data=np.full((2, 2), 50, np.int8), resolution=0.05, origin_xy=[0, 0])
