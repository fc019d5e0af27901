"""Range-image fault checks (legosm.frontend.spurious): dust specks, multipath spikes, lost-packet sectors."""
import numpy as np

from legosm.config import ProjectionConfig
from legosm.frontend.projection import project
from legosm.frontend.spurious import columns_with_returns, despeckle, despike, missing_sectors
from legosm.sensors import sensor_preset
from legosm.types import make_scan

VLP16 = sensor_preset("vlp16")
EL = np.deg2rad(np.asarray(VLP16.elevations_deg))


def room(radius_of_az, rng=None):
    """A full sweep: every (ring, column) beam returns at ``radius_of_az(az)`` (horizontal distance)."""
    C = VLP16.columns
    az = (np.arange(C) - C // 2) * 2 * np.pi / C
    ring, col = np.meshgrid(np.arange(16), np.arange(C), indexing="ij")
    a, e = az[col].ravel(), EL[ring].ravel()
    d = radius_of_az(a)
    r = d / np.cos(e)
    xyz = np.column_stack([r * np.cos(e) * np.cos(a), r * np.cos(e) * np.sin(a), r * np.sin(e)])
    return make_scan(xyz, ring=ring.ravel(), time=(col.ravel() / C) * 0.1)


def image_of(scan):
    return project(scan, VLP16, ProjectionConfig())


def with_points(scan, xyz, ring):
    extra = make_scan(np.asarray(xyz, float), ring=np.asarray(ring), time=np.zeros(len(xyz)))
    return np.concatenate([scan, extra])


def test_despeckle_removes_isolated_near_returns_and_keeps_surfaces():
    base = room(lambda a: np.full_like(a, 4.0))
    img = image_of(base)
    out, k = despeckle(img, 6.0, 0.2)
    assert k == 0  # a wall at 4 m: every return has neighbours at its range
    # a dust speck at 1.5 m replaces one wall return (the last point of a pixel wins)
    e = EL[8]
    speck = [[1.5 * np.cos(e), 0.0, 1.5 * np.sin(e)]]
    img = image_of(with_points(base, speck, [8]))
    out, k = despeckle(img, 6.0, 0.2)
    assert k == 1 and out.valid.sum() == img.valid.sum() - 1
    # a thin pole at 2 m, 3 columns wide, all rings: kept
    C = VLP16.columns
    pole = []
    rings = []
    for dc in (-1, 0, 1):
        a = dc * 2 * np.pi / C
        for r_i in range(16):
            pole.append([2.0 * np.cos(a), 2.0 * np.sin(a), 2.0 * np.tan(EL[r_i])])
            rings.append(r_i)
    img = image_of(with_points(base, pole, rings))
    assert despeckle(img, 6.0, 0.2)[1] == 0


def test_despike_removes_returns_behind_the_surface_around_them():
    base = room(lambda a: np.full_like(a, 5.0))
    e = EL[5]
    phantom = [[6.5 * np.cos(e), 0.0, 6.5 * np.sin(e)]]  # 1.5 m behind the wall, among its returns
    img = image_of(with_points(base, phantom, [5]))
    out, k = despike(img, 0.3, 3)
    assert k == 1
    # a doorway 20 columns wide: the wall behind it is seen through it, nothing removed
    C = VLP16.columns
    door = room(lambda a: np.where(np.abs(a) < 10 * 2 * np.pi / C, 8.0, 5.0))
    assert despike(image_of(door), 0.3, 3)[1] == 0


def test_missing_sectors_counts_lost_packets_not_the_mount_shadow():
    C = VLP16.columns
    scan = room(lambda a: np.full_like(a, 4.0))
    has = columns_with_returns(scan, C)
    assert has.all() and missing_sectors(has, 8) == (0, 0)
    has[100:112] = False   # one lost 12-column packet
    has[500:524] = False   # two adjacent packets: one sector
    assert missing_sectors(has, 8) == (2, 36)
    shadow = np.zeros(C, bool)
    shadow[500:524] = True
    assert missing_sectors(has, 8, shadow) == (1, 12)
    # a gap at the wrap-around (columns C-6 .. 5) is one sector
    has = np.ones(C, bool)
    has[-6:] = has[:6] = False
    assert missing_sectors(has, 8) == (1, 12)
    assert missing_sectors(np.zeros(C, bool), 8) == (0, 0)  # an empty sweep is a blackout, not a sector
