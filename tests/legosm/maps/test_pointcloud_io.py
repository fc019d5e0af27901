"""map.pcd (legosm.io.pcd) against open3d, map keyframes (legosm.maps.pointcloud) save/load, and the global map."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from legosm.errors import FormatError
from legosm.io.pcd import read_pcd, write_pcd
from legosm.maps.pointcloud import MAP_KEYFRAMES_FORMAT, MapKeyframes, global_map

o3d = pytest.importorskip("open3d")


@pytest.fixture
def xyz():
    return np.random.default_rng(3).normal(size=(500, 3)) * np.array([20.0, 5.0, 2.0])


def test_write_read_round_trip_is_float32_exact(tmp_path, xyz):
    """read_pcd(write_pcd(p)) returns p rounded to float32, as float64 (N, 3); an empty cloud round-trips."""
    path = write_pcd(tmp_path / "map.pcd", xyz)
    back = read_pcd(path)
    assert back.dtype == np.float64 and back.shape == xyz.shape
    assert np.array_equal(back, xyz.astype(np.float32).astype(np.float64))
    head = path.read_bytes()[:300].decode("ascii", errors="replace")
    assert "FIELDS x y z\n" in head and "POINTS 500\n" in head and "DATA binary\n" in head
    assert read_pcd(write_pcd(tmp_path / "empty.pcd", np.zeros((0, 3)))).shape == (0, 3)


def test_open3d_reads_our_binary_pcd(tmp_path, xyz):
    """open3d.io.read_point_cloud gets the same points (float32) from our binary PCD."""
    path = write_pcd(tmp_path / "map.pcd", xyz)
    pc = o3d.io.read_point_cloud(str(path))
    assert np.array_equal(np.asarray(pc.points), xyz.astype(np.float32).astype(np.float64))


def test_read_pcd_reads_open3d_ascii_with_extra_fields(tmp_path, xyz):
    """An ascii PCD written by open3d (with normals and colours: more fields than x y z) reads back."""
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))
    pc.normals = o3d.utility.Vector3dVector(np.tile([0.0, 0.0, 1.0], (len(xyz), 1)))
    pc.colors = o3d.utility.Vector3dVector(np.random.default_rng(0).random((len(xyz), 3)))
    path = tmp_path / "o3d.pcd"
    assert o3d.io.write_point_cloud(str(path), pc, write_ascii=True)
    text = path.read_text()
    assert "DATA ascii" in text and "normal_x" in text
    assert np.allclose(read_pcd(path), xyz, rtol=1e-6, atol=1e-6)


def _header(n, data="binary", fields=True):
    lines = ["# .PCD v0.7", "VERSION 0.7"] + (["FIELDS x y z"] if fields else [])
    lines += ["SIZE 4 4 4", "TYPE F F F", "COUNT 1 1 1", f"WIDTH {n}", "HEIGHT 1", "VIEWPOINT 0 0 0 1 0 0 0",
              f"POINTS {n}", f"DATA {data}"]
    return ("\n".join(lines) + "\n").encode("ascii")


@pytest.mark.parametrize(("name", "fragment"), [
    ("truncated.pcd", "the file holds"),
    ("nofields.pcd", "misses FIELDS"),
    ("nan.pcd", "NaN or infinite"),
    ("nan_ascii.pcd", "NaN or infinite"),
    ("compressed.pcd", "binary_compressed is not supported"),
    ("noheader.pcd", "no DATA line"),
])
def test_corrupt_pcd_raises_format_error_naming_the_file(tmp_path, name, fragment):
    """Truncated body, missing FIELDS, NaN coordinates, binary_compressed: FormatError naming the file."""
    body = np.arange(30, dtype=np.float32).reshape(10, 3)
    nan = body.copy()
    nan[4, 1] = np.nan
    content = {
        "truncated.pcd": _header(10) + body.tobytes()[:-5],
        "nofields.pcd": _header(10, fields=False) + body.tobytes(),
        "nan.pcd": _header(10) + nan.tobytes(),
        "nan_ascii.pcd": _header(2, "ascii") + b"1 2 3\n4 nan 6\n",
        "compressed.pcd": _header(10, "binary_compressed") + body.tobytes(),
        "noheader.pcd": b"VERSION 0.7\nFIELDS x y z",
    }[name]
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(FormatError) as e:
        read_pcd(path)
    assert str(path) in str(e.value) and fragment in str(e.value)


def test_missing_pcd_raises_format_error(tmp_path):
    """A file that does not exist: FormatError naming it."""
    with pytest.raises(FormatError, match="absent.pcd: cannot read PCD"):
        read_pcd(tmp_path / "absent.pcd")


def _keyframes(seed=0):
    rng = np.random.default_rng(seed)
    poses = np.tile(np.eye(4), (3, 1, 1))
    poses[:, :3, :3] = Rotation.from_euler("zyx", [[0.3, 0.0, 0.0], [-1.2, 0.1, 0.05], [2.5, -0.2, 0.3]]).as_matrix()
    poses[:, :3, 3] = [[1.0, 2.0, 0.75], [10.0, -3.0, 1.0], [-4.0, 7.5, 0.5]]
    clouds = [rng.normal(size=(n, 3)) * 5 for n in (40, 0, 25)]
    return MapKeyframes.from_clouds([0, 7, 19], [0.0, 0.7, 1.9], poses, clouds), poses, clouds


def test_world_points_apply_each_keyframe_pose():
    """world_points = R_k p + t_k for every point of keyframe k (an empty keyframe included)."""
    kf, poses, clouds = _keyframes()
    assert len(kf) == 3 and kf.offsets.tolist() == [0, 40, 40, 65]
    assert kf.keyframe_of_point().tolist() == [0] * 40 + [2] * 25
    expect = [(poses[k][:3, :3] @ np.asarray(c, np.float32).astype(np.float64).T).T + poses[k][:3, 3]
              for k, c in enumerate(clouds) if len(c)]
    assert np.allclose(kf.world_points(), np.concatenate(expect), atol=1e-12)
    assert np.allclose(kf.origins, poses[:, :3, 3])
    assert len(kf.cloud(1)) == 0


def test_map_keyframes_save_load_round_trip(tmp_path):
    """save then load returns identical arrays (points float32, poses float64)."""
    kf, _, _ = _keyframes()
    back = MapKeyframes.load(kf.save(tmp_path / "map_keyframes.npz"))
    for name in ("scan_index", "stamp", "T_world_lidar", "offsets", "points"):
        a, b = getattr(kf, name), getattr(back, name)
        assert a.dtype == b.dtype and np.array_equal(a, b), name
    assert back.points.dtype == np.float32 and back.T_world_lidar.dtype == np.float64


def _arrays(kf):
    return {"format": np.array(MAP_KEYFRAMES_FORMAT), "scan_index": kf.scan_index, "stamp": kf.stamp,
            "T_world_lidar": kf.T_world_lidar, "offsets": kf.offsets, "points": kf.points}


@pytest.mark.parametrize(("change", "fragment"), [
    (lambda a: a.pop("offsets"), "lacks ['offsets']"),
    (lambda a: a.update(format=np.array("legosm-map-keyframes/2")), "format 'legosm-map-keyframes/2'"),
    (lambda a: a.update(offsets=np.array([0, 40, 40, 64])), "inconsistent shapes"),
    (lambda a: a.update(offsets=np.array([0, 41, 40, 65])), "inconsistent shapes"),
    (lambda a: a.update(stamp=np.zeros(2)), "inconsistent shapes"),
])
def test_bad_map_keyframes_files_raise_format_error(tmp_path, change, fragment):
    """A missing key, a wrong format string or inconsistent offsets: FormatError naming the file."""
    kf, _, _ = _keyframes()
    arrays = _arrays(kf)
    change(arrays)
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    with pytest.raises(FormatError) as e:
        MapKeyframes.load(path)
    assert str(path) in str(e.value) and fragment in str(e.value)


def test_missing_or_garbage_map_keyframes_file(tmp_path):
    """No file, or a file that is not an npz: FormatError naming it."""
    with pytest.raises(FormatError, match="absent.npz: no map keyframes"):
        MapKeyframes.load(tmp_path / "absent.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip file at all")
    with pytest.raises(FormatError, match="junk.npz: not a map keyframes file"):
        MapKeyframes.load(tmp_path / "junk.npz")


def test_global_map_centroids_and_point_voxel():
    """Two points in one 0.05 m voxel give their mean; point_voxel maps every point to its voxel's centroid."""
    pts = np.array([[0.01, 0.01, 0.01], [0.03, 0.04, 0.02],  # voxel (0, 0, 0)
                    [0.07, 0.01, 0.01],                       # voxel (1, 0, 0)
                    [-0.02, 1.23, -0.49], [-0.04, 1.21, -0.46]])  # voxel (-1, 24, -10)
    gm = global_map(pts, 0.05)
    assert gm.leaf_m == 0.05 and len(gm.xyz) == 3 and gm.point_voxel.shape == (5,)
    pv = gm.point_voxel
    assert pv[0] == pv[1] and pv[3] == pv[4] and len({pv[0], pv[2], pv[3]}) == 3
    assert np.allclose(gm.xyz[pv[0]], [0.02, 0.025, 0.015])
    assert np.allclose(gm.xyz[pv[2]], pts[2])
    assert np.allclose(gm.xyz[pv[3]], [-0.03, 1.22, -0.475])
    assert np.array_equal(np.floor(gm.xyz[pv] / 0.05), np.floor(pts / 0.05))
    empty = global_map(np.zeros((0, 3)), 0.05)
    assert empty.xyz.shape == (0, 3) and empty.point_voxel.shape == (0,)
