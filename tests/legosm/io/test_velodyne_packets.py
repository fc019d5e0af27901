"""Raw Velodyne packets through velodyne-decoder: a real VLP-16 bag against the nebula driver, and pcaps.

Data: ``shared/data/real/nebula_vlp16_packets`` (its README.md): a ROS 2 bag of 4 dual-return
VLP-16 scans of raw packets (151/151/151/150 packets) and tier4/nebula's decoding of the 4th
scan (binary PCD). How that reference relates to our 4th scan, as measured here:

* Scan boundaries. Each bag message ends with the packet whose last block passes azimuth 0.
  Nebula cuts at 0 deg itself, point by point: its cloud starts with the whole last packet of
  the 3rd message (95 points, azimuth 0.3..2.6 deg) and keeps of the 4th message's last
  packet only its first 15 points; the other 80 go to its next scan. Hence
  14831 = 95 + (14816 - 95) + 15, where 14816 is our 4th scan.
* Time. The reference ``time_stamp`` (ns) is not time since the scan stamp: nebula's test
  feeds packets with whole-second stamps (``pkt.stamp.sec``), so the packet term is 0, and
  times firings with the single-return table although the packets are dual-return. It is
  ``55.296 us * (2 * block + firing) + 2.304 us * laser``, which names the firing: block pair
  ``block // 2``, firing, laser. Its true time since the scan stamp is the packet's sensor
  clock minus the first packet's, plus ``55.296 us * (2 * pair + firing) + 2.304 us * laser``.
* Positions. velodyne-decoder applies the VLP-16 per-laser vertical offsets (z only,
  +11.2 mm for the lowest beam to -11.2 mm for the highest); nebula does not, so they are
  subtracted. Nebula's azimuth is also off for two groups of points: a dual pair's second
  block (the distinct strongest return, blocks 1, 3, .., 9) gets the next pair's azimuth
  (+0.05..0.4 deg), and the last pair of a packet (blocks 10, 11) no interpolation over
  firings and lasers (-0.01..-0.33 deg). Those are checked on range and azimuth (within
  one block pair, 0.4 deg); all others on xyz within 1 cm.
"""
from __future__ import annotations

import os
import re
import struct
from pathlib import Path

import numpy as np
import pytest
import velodyne_decoder as vd
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from scipy.spatial import cKDTree

from legosm.errors import FormatError, SequenceError
from legosm.io.rosbag import RosbagSource, bag_topics
from legosm.io.source import ScanSource
from legosm.io.velodyne_packets import VELODYNE_SCAN, PcapSource, is_pcap, register_velodyne_types


def _real_data() -> Path:
    """The recording's folder: $LEGOSM_REAL_DATA, else shared/data/real beside the checkout, else /work/shared (the
    recordings are not committed: the repo stays small)."""
    roots = [Path(os.environ["LEGOSM_REAL_DATA"])] if os.environ.get("LEGOSM_REAL_DATA") else []
    roots += [Path(__file__).resolve().parents[3].parent / "shared" / "data" / "real", Path("/work/shared/data/real")]
    for root in roots:
        if (root / "nebula_vlp16_packets").is_dir():
            return root / "nebula_vlp16_packets"
    return roots[0] / "nebula_vlp16_packets"


DATA = _real_data()
BAG = DATA / "rosbag2"
REF_PCD = DATA / "nebula_reference_1673400472138016708.pcd"
TOPIC = "/velodyne_packets"
pytestmark = pytest.mark.skipif(not DATA.is_dir(), reason=f"real-data folder {DATA} is absent")

CYCLE_S, FIRING_S = 55.296e-6, 2.304e-6  # VLP-16 firing sequence and single laser firing
# VLP-16 manual: vertical offset (m) of each laser id; ring r is laser 2r (r < 8) or 2(r - 8) + 1.
_VERT_OFFSET_BY_LASER = 1e-3 * np.array([11.2, -0.7, 9.7, -2.2, 8.1, -3.7, 6.6, -5.1,
                                         5.1, -6.6, 3.7, -8.1, 2.2, -9.7, 0.7, -11.2])
_LASER_OF_RING = np.array([2 * r if r < 8 else 2 * (r - 8) + 1 for r in range(16)])
VERT_OFFSET_BY_RING = _VERT_OFFSET_BY_LASER[_LASER_OF_RING]


@pytest.fixture(scope="module")
def messages():
    """[((sec, nanosec) header stamp, [((sec, nanosec) packet stamp, 1206 bytes), ...]), ...] of the 4 messages."""
    ts = get_typestore(Stores.LATEST)
    register_velodyne_types(ts)
    out = []
    with AnyReader([BAG], default_typestore=ts) as r:
        for c, _, raw in r.messages([c for c in r.connections if c.topic == TOPIC]):
            m = r.deserialize(raw, c.msgtype)
            out.append(((m.header.stamp.sec, m.header.stamp.nanosec),
                        [((p.stamp.sec, p.stamp.nanosec), p.data.tobytes()) for p in m.packets]))
    return out


@pytest.fixture(scope="module")
def bag_scans():
    with RosbagSource(BAG, points_topic=TOPIC) as src:
        return [src[i] for i in range(len(src))], src.stamps.copy(), src.sensor


def read_reference() -> np.ndarray:
    """The nebula PCD with all its fields (legosm.io.pcd.read_pcd returns x y z only)."""
    raw = REF_PCD.read_bytes()
    head, body = raw.split(b"DATA binary\n", 1)
    h = {ln.split()[0]: ln.split()[1:] for ln in head.decode().splitlines() if ln and not ln.startswith("#")}
    kinds = {"F": "f", "U": "u", "I": "i"}
    dt = np.dtype([(n, f"<{kinds[t]}{s}") for n, s, t in zip(h["FIELDS"], h["SIZE"], h["TYPE"])])
    return np.frombuffer(body, dtype=dt, count=int(h["POINTS"][0]))


def packet_starts(packets) -> np.ndarray:
    """(P,) sensor-clock start of each packet since the first one, s (velodyne-decoder's TimePair.device)."""
    dec = vd.ScanDecoder(vd.Config())
    dev = [dec.decode(vd.PacketVector([vd.VelodynePacket(s + ns * 1e-9, d)]), True)[0].device
           for (s, ns), d in packets]
    return np.array(dev) - dev[0]


def firings_of(scan: np.ndarray, starts: np.ndarray):
    """Per point of our scan: packet index, firing sequence in the packet, laser, and the time residual (s)."""
    t = scan["time"].astype(np.float64)
    k = np.searchsorted(starts, t + 1e-7, side="right") - 1
    o = t - starts[k]
    seq = np.floor(o / CYCLE_S + 1e-3).astype(int)
    laser = np.rint((o - seq * CYCLE_S) / FIRING_S).astype(int)
    return k, seq, laser, o - seq * CYCLE_S - laser * FIRING_S


def range_m(x, y, z):
    return np.sqrt(np.square(x, dtype=np.float64) + np.square(y, dtype=np.float64) + np.square(z, dtype=np.float64))


def match(ref: np.ndarray, scan: np.ndarray, starts: np.ndarray):
    """Index into ``scan`` of each reference point (-1: none): the same firing (sequence, laser),
    the same range within 1 mm, nearest in azimuth within 1 deg. Also our (packet, time residual)."""
    t_ns = ref["time_stamp"].astype(np.int64)
    single = t_ns // 55296  # nebula's single-return sequence 2 * block + firing
    ref_laser = np.rint((t_ns - single * 55296) / 2304).astype(int)
    ref_seq = 2 * (single // 4) + single % 2  # dual return: block pair, then firing
    k, seq, laser, resid = firings_of(scan, starts)
    z0 = scan["z"] - VERT_OFFSET_BY_RING[scan["ring"]]
    mm_ours = np.rint(range_m(scan["x"], scan["y"], z0) / 1e-3)
    mm_ref = np.rint(ref["distance"].astype(np.float64) / 1e-3)

    def features(s, las, mm, x, y):
        az = np.arctan2(y, x)
        code = (s * 16 + las) * 100_000.0 + mm  # distinct codes lie >= 1 apart, scaled to 1000 deg
        return np.column_stack([code * 1000.0, np.degrees(1.0) * np.cos(az), np.degrees(1.0) * np.sin(az)])

    tree = cKDTree(features(seq, laser, mm_ours, scan["x"], scan["y"]))
    dist, idx = tree.query(features(ref_seq, ref_laser, mm_ref, ref["x"], ref["y"]), distance_upper_bound=1.0)
    idx = np.where(np.isfinite(dist), idx, -1)
    return idx, k, resid


def test_bag_of_packets_is_a_scan_source(bag_scans, messages):
    scans, stamps, sensor = bag_scans
    assert len(scans) == 4 and [len(p) for _, p in messages] == [151, 151, 151, 150]
    assert sensor is not None and sensor.name == "vlp16"
    np.testing.assert_allclose(stamps, [s + ns * 1e-9 for (s, ns), _ in messages], rtol=0, atol=1e-9)
    for scan in scans:
        assert 14000 < len(scan) < 15000
        # first packet = header stamp here; 151 packets of 0.663 ms span a little over 0.1 s
        assert scan["time"].min() >= 0 and scan["time"].max() < 0.101
        assert set(np.unique(scan["ring"])) == set(range(1, 16))  # the -15 deg beam sees nothing
        xyz = np.column_stack([scan["x"], scan["y"], scan["z"]])
        assert len(np.unique(xyz, axis=0)) == len(scan)  # dual returns: no duplicate points
    with RosbagSource(BAG, points_topic=TOPIC) as src:
        assert isinstance(src, ScanSource)
        for a, b in zip(src, scans):  # iteration and indexing agree
            assert all(np.array_equal(a[f], b[f]) for f in a.dtype.names)


def test_fourth_scan_matches_nebula_reference(bag_scans, messages):
    scans, _, _ = bag_scans
    ref = read_reference()
    ours, prev = scans[3], scans[2]
    assert (len(ref), len(ours)) == (14831, 14816)

    starts = packet_starts(messages[3][1])
    idx, k, resid = match(ref, ours, starts)
    assert np.all(np.abs(resid) < 1e-6)  # our times lie on the firing grid of their packet
    hit = idx >= 0
    assert len(np.unique(idx[hit])) == hit.sum()  # one to one
    assert np.array_equal(np.flatnonzero(~hit), np.arange(95))  # only nebula's first 95 points are not ours
    leftover = np.setdiff1d(np.arange(len(ours)), idx[hit])
    assert len(leftover) == 80 and np.all(k[leftover] == len(starts) - 1)  # beyond nebula's cut, last packet
    assert np.sum(k[idx[hit]] == len(starts) - 1) == 15
    assert len(ref) == len(ours) - 80 + 95

    # The first 95 are the whole last packet of the 3rd message.
    starts_prev = packet_starts(messages[2][1])
    idx_prev, k_prev, _ = match(ref[:95], prev, starts_prev)
    assert np.all(idx_prev >= 0) and np.all(k_prev[idx_prev] == len(starts_prev) - 1)
    assert np.sum(k_prev == len(starts_prev) - 1) == 95

    groups = ((ref[95:], ours, starts, k, idx[95:]), (ref[:95], prev, starts_prev, k_prev, idx_prev))
    for r, s, pkt_starts, kk, i in groups:
        m = s[i]
        assert np.array_equal(m["ring"], r["channel"])
        assert np.array_equal(m["intensity"], r["intensity"].astype(np.float32))
        # Time: the reference's firing at our packet's sensor-clock start.
        t_ns = r["time_stamp"].astype(np.int64)
        single, laser = t_ns // 55296, np.rint((t_ns % 55296) / 2304)
        t_ref = pkt_starts[kk[i]] + (2 * (single // 4) + single % 2) * CYCLE_S + laser * FIRING_S
        time_err = np.abs(m["time"] - t_ref)
        assert time_err.max() < 1e-6, time_err.max()
        # Range and position, with the vertical offsets removed.
        z0 = m["z"] - VERT_OFFSET_BY_RING[m["ring"]]
        assert np.abs(range_m(m["x"], m["y"], z0) - r["distance"]).max() < 1e-4
        err = np.sqrt((m["x"] - r["x"]) ** 2 + (m["y"] - r["y"]) ** 2 + (z0 - r["z"]) ** 2)
        blk = (r["time_stamp"] // 55296) // 2
        plain = ~np.isin(blk, [1, 3, 5, 7, 9, 10, 11])  # where nebula's azimuth is right
        assert err[plain].max() < 0.01, err[plain].max()
        daz = np.degrees(np.angle(np.exp(1j * (np.arctan2(m["y"], m["x"]) - np.arctan2(r["y"], r["x"])))))
        assert np.abs(daz[plain]).max() < 0.03 and np.abs(daz).max() < 0.42


def test_bag_topics_and_missing_topic_list_types():
    assert bag_topics(BAG) == {TOPIC: (VELODYNE_SCAN, 4)}
    with pytest.raises(SequenceError, match=r"no points topic '/velodyne_points'; topics in the bag: "
                                            r"/velodyne_packets \(velodyne_msgs/msg/VelodyneScan, 4 msgs\)"):
        RosbagSource(BAG)


def test_ros1_bag_of_packets(tmp_path, messages, bag_scans):
    from rosbags.rosbag1 import Writer

    ts = get_typestore(Stores.ROS1_NOETIC)
    register_velodyne_types(ts)
    T = ts.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    Packet, Scan = T["velodyne_msgs/msg/VelodynePacket"], T[VELODYNE_SCAN]
    out = tmp_path / "packets.bag"
    with Writer(out) as w:
        conn = w.add_connection(TOPIC, VELODYNE_SCAN, typestore=ts)
        for i, ((sec, ns), pkts) in enumerate(messages):
            msg = Scan(header=Header(seq=i, stamp=Time(sec=sec, nanosec=ns), frame_id="velodyne"),
                       packets=[Packet(stamp=Time(sec=s, nanosec=n), data=np.frombuffer(d, np.uint8))
                                for (s, n), d in pkts])
            w.write(conn, sec * 10**9 + ns, ts.serialize_ros1(msg, VELODYNE_SCAN))
    scans, stamps, _ = bag_scans
    with RosbagSource(out, points_topic=TOPIC) as src:
        assert src.sensor.name == "vlp16" and np.array_equal(src.stamps, stamps)
        for a, b in zip(src, scans):
            assert all(np.array_equal(a[f], b[f]) for f in a.dtype.names)


# ------------------------------------------------------------------ pcap


def write_pcap(path: Path, packets, model_byte: int | None = None) -> Path:
    """A libpcap file (Ethernet link type) of UDP datagrams to port 2368 holding ``packets``."""
    out = bytearray(struct.pack("<IHHiIII", 0xA1B2C3D4, 2, 4, 0, 0, 65535, 1))
    for (sec, ns), data in packets:
        if model_byte is not None:
            data = data[:-1] + bytes([model_byte])
        udp = struct.pack(">HHHH", 2368, 2368, 8 + len(data), 0) + data
        ip = struct.pack(">BBHHHBBH4s4s", 0x45, 0, 20 + len(udp), 0, 0x4000, 64, 17, 0,
                         bytes([192, 168, 1, 201]), bytes([255, 255, 255, 255]))
        frame = b"\xff" * 6 + bytes.fromhex("60768800002a") + b"\x08\x00" + ip + udp
        out += struct.pack("<IIII", sec, ns // 1000, len(frame), len(frame)) + frame
    path.write_bytes(bytes(out))
    return path


@pytest.fixture
def pcap(tmp_path, messages):
    return write_pcap(tmp_path / "vlp16.pcap", [p for _, pkts in messages for p in pkts])


def test_pcap_gives_the_bag_scans(pcap, bag_scans):
    scans, stamps, _ = bag_scans
    assert is_pcap(pcap) and not is_pcap(BAG)
    with PcapSource(pcap, cut_angle_deg=0.0) as src:  # the bag's driver cut at azimuth 0 too
        assert isinstance(src, ScanSource) and src.ground_truth is None
        assert src.sensor.name == "vlp16" and src.model == vd.Model.VLP16
        assert len(src) == 4
        np.testing.assert_allclose(src.stamps, stamps, rtol=0, atol=1e-6)  # pcap stamps are microseconds
        for i in range(4):
            assert all(np.array_equal(src[i][f], scans[i][f]) for f in scans[i].dtype.names)
    default = PcapSource(pcap)  # no cut angle: whole turns from the first packet, same points overall
    assert sum(len(default[i]) for i in range(len(default))) == sum(len(s) for s in scans)


def test_corrupt_pcaps_raise_one_line_naming_the_file(tmp_path, pcap, messages):
    raw = pcap.read_bytes()
    for cut in (len(raw) - 100, 24 + 5 * (16 + 1248) + 7):  # inside a packet, inside a record header
        bad = tmp_path / f"cut{cut}.pcap"
        bad.write_bytes(raw[:cut])
        with pytest.raises(FormatError, match=rf"^{re.escape(str(bad))}: truncated pcap: [^\n]*$"):
            PcapSource(bad)
    (tmp_path / "text.pcap").write_bytes(b"not a capture at all, just text" * 4)
    with pytest.raises(FormatError, match=r"text\.pcap: cannot read as a libpcap capture"):
        PcapSource(tmp_path / "text.pcap")
    (tmp_path / "tiny.pcap").write_bytes(raw[:10])
    with pytest.raises(FormatError, match=r"tiny\.pcap: 10 bytes, too short"):
        PcapSource(tmp_path / "tiny.pcap")
    (tmp_path / "header_only.pcap").write_bytes(raw[:24])
    with pytest.raises(SequenceError, match=r"header_only\.pcap: no Velodyne data packets"):
        PcapSource(tmp_path / "header_only.pcap")
    unknown = write_pcap(tmp_path / "unknown.pcap", messages[0][1][:20], model_byte=0x99)
    with pytest.raises(FormatError, match=r"unknown\.pcap: .*unsupported Velodyne model.* 153"):
        PcapSource(unknown)
    with pytest.raises(SequenceError, match=r"missing\.pcap: no such pcap file"):
        PcapSource(tmp_path / "missing.pcap")


def test_cli_reads_pcap_and_packet_bags(pcap, tmp_path, capsys):
    """`legosm info` / `legosm slam` take a .pcap and a VelodyneScan topic like any other source."""
    from legosm.cli import main

    assert main(["info", str(pcap)]) == 0
    out = capsys.readouterr().out
    assert "kind:" in out and "pcap" in out and "vlp16" in out
    assert main(["slam", str(BAG), "--topic", "/velodyne_packets", "--out", str(tmp_path / "s"), "--no-maps",
                 "--quiet"]) == 0
    assert len((tmp_path / "s" / "trajectory.tum").read_text().splitlines()) == 1 + 4
