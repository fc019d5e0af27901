"""Raw Velodyne UDP packets as Scans, decoded by the ``velodyne-decoder`` package.

Two inputs: ``.pcap`` captures (:class:`PcapSource`) and ROS ``velodyne_msgs/VelodyneScan``
messages (read by :class:`legosm.io.rosbag.RosbagSource` through :func:`scan_from_packets`).
All packet decoding (calibration, per-laser vertical offsets, azimuth interpolation, firing
times, dual returns) is velodyne-decoder's; this module only maps its output to a Scan.

Frames and units: points in the lidar frame (REP-103: x forward, y left, z up), metres.
``ring`` is the decoder's ring (0 = lowest beam). ``time`` is seconds since the scan stamp,
measured with the sensor's own clock (the microsecond stamps inside the packets). The stamp
is a host time in seconds: the capture time of the scan's first packet for pcaps, the
``header.stamp`` for VelodyneScan messages. ``intensity`` is the raw 0..255 return strength,
unscaled, as :mod:`legosm.io.rosbag` passes Velodyne PointCloud2 intensities.

Dual-return mode: velodyne-decoder emits the last and the strongest return of each firing,
and a single point when both have the same distance. A decoded scan therefore holds both
returns but no duplicate points (identical xyz) from them, and nothing is removed here.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import velodyne_decoder as vd

from legosm.errors import ConfigError, FormatError, SequenceError
from legosm.sensors import SensorSpec, sensor_preset
from legosm.types import SCAN_DTYPE, validate_scan

__all__ = ["PcapSource", "is_pcap", "scan_from_decoded", "scan_from_packets", "new_scan_decoder",
           "sensor_for_model", "register_velodyne_types", "VELODYNE_SCAN"]

VELODYNE_SCAN = "velodyne_msgs/msg/VelodyneScan"
_VELODYNE_PACKET = "velodyne_msgs/msg/VelodynePacket"
# The .msg definitions of velodyne_msgs (identical for ROS 1 and ROS 2).
_MSG_DEFS = {_VELODYNE_PACKET: "time stamp\nuint8[1206] data\n",
             VELODYNE_SCAN: "std_msgs/Header header\nVelodynePacket[] packets\n"}
_PRESETS = {"VLP16": "vlp16", "PuckLite": "vlp16", "HDL32E": "hdl32e"}  # decoder model -> legosm preset


def register_velodyne_types(typestore) -> None:
    """Add ``velodyne_msgs/msg/VelodyneScan`` and ``VelodynePacket`` to a rosbags typestore
    (ROS 1 or ROS 2) unless it already has them."""
    from rosbags.typesys import get_types_from_msg

    types = {}
    for name, text in _MSG_DEFS.items():
        if name not in typestore.fielddefs:
            types.update(get_types_from_msg(text, name))
    if types:
        typestore.register(types)


def sensor_for_model(model) -> SensorSpec | None:
    """The legosm sensor preset of a velodyne-decoder model (VLP-16, HDL-32E), else None."""
    name = _PRESETS.get(getattr(model, "name", str(model)))
    return None if name is None else sensor_preset(name)


def new_scan_decoder(model: str | None = None) -> "vd.ScanDecoder":
    """A ScanDecoder that stamps a scan with its first packet (so that times are >= 0).

    ``model``: a ``velodyne_decoder.Model`` name such as ``"VLP16"``; None detects it from
    the packets (then ``decoder.model_id`` tells it after the first decode).
    """
    return vd.ScanDecoder(_config(model, None, "velodyne-decoder"))


def _config(model, cut_angle_deg, name: str):
    if model is not None and model not in vd.Model.__members__:
        raise ConfigError(f"{name}: unknown Velodyne model {model!r}; valid: {', '.join(vd.Model.__members__)}")
    return vd.Config(model=None if model is None else vd.Model.__members__[model], timestamp_first_packet=True,
                     cut_angle=cut_angle_deg)


def scan_from_decoded(stamp, points: np.ndarray, stamp_s: float | None = None,
                      name: str = "Velodyne scan") -> tuple[np.ndarray, float]:
    """(Scan, stamp in s) from velodyne-decoder's output for one scan.

    ``stamp`` is the decoder's TimePair and ``points`` its cloud: the structured array of
    ``as_pcl_structs=True`` or the (N, 8) float32 array (columns ``velodyne_decoder.PointField``).
    The decoder times points from ``stamp`` (sensor clock); the Scan's stamp is ``stamp_s``
    (host time, e.g. a ROS header stamp), default ``stamp.host``, and ``time`` is shifted
    by ``stamp.host - stamp_s`` to count from it.
    """
    points = np.asarray(points)

    def col(field: str) -> np.ndarray:
        return points[field] if points.dtype.names else points[:, int(vd.PointField[field])]

    stamp_s = float(stamp.host) if stamp_s is None else float(stamp_s)
    scan = np.empty(len(points), dtype=SCAN_DTYPE)
    for field in ("x", "y", "z", "intensity", "ring"):
        scan[field] = col(field)
    scan["time"] = col("time").astype(np.float64) + (float(stamp.host) - stamp_s)
    return validate_scan(scan, source=name, allow_empty=True), stamp_s


def scan_from_packets(decoder, packets, stamp_s: float | None = None,
                      name: str = "Velodyne packets") -> tuple[np.ndarray, float]:
    """(Scan, stamp in s) of one scan's raw packets, decoded by ``decoder`` (a ScanDecoder).

    ``packets``: (host stamp in s, 1206 data bytes) pairs in arrival order, e.g. the
    packets of a VelodyneScan message. ``stamp_s`` as in :func:`scan_from_decoded`; with no
    packets the scan is empty and ``stamp_s`` is required.
    """
    vec = vd.PacketVector()
    for i, (host_s, data) in enumerate(packets):
        data = bytes(data)
        if len(data) != vd.PACKET_SIZE:
            raise FormatError(f"{name}: packet {i} has {len(data)} bytes, a Velodyne data packet {vd.PACKET_SIZE}")
        vec.append(vd.VelodynePacket(float(host_s), data))
    if not vec:  # ScanDecoder.decode segfaults on an empty packet list
        if stamp_s is None:
            raise FormatError(f"{name}: no packets and no stamp")
        return np.zeros(0, dtype=SCAN_DTYPE), float(stamp_s)
    try:
        stamp, points = decoder.decode(vec, True)
    except RuntimeError as e:  # unknown or changing model id
        raise FormatError(f"{name}: {e}") from None
    return scan_from_decoded(stamp, points, stamp_s, name)


def is_pcap(path) -> bool:
    """True for an existing file named ``*.pcap`` (libpcap format; pcapng is not read)."""
    path = Path(path)
    return path.is_file() and path.suffix.lower() == ".pcap"


class _Truncated(Exception):
    pass


class _StrictFile:
    """Read-only file wrapper whose short reads raise: dpkt would silently drop a truncated last packet."""

    def __init__(self, f):
        self._f = f

    def read(self, n: int = -1) -> bytes:
        at = self._f.tell()
        buf = self._f.read(n)
        if 0 < len(buf) < n:
            raise _Truncated(at)
        return buf

    def seek(self, *args):
        return self._f.seek(*args)

    def tell(self) -> int:
        return self._f.tell()


class PcapSource:
    """A ``.pcap`` capture of Velodyne packets (UDP over Ethernet) as a :class:`~legosm.io.source.ScanSource`.

    Scans are whole rotations batched by :func:`velodyne_decoder.read_pcap`: ``cut_angle_deg``
    ends each at that azimuth (degrees, Velodyne's clockwise count from +x, as the ROS
    driver's ``cut_angle``); None cuts a full turn after the capture's first packet.
    ``stamps`` are the capture times of each scan's first packet (s); ``time`` counts from
    them. ``model`` forces a ``velodyne_decoder.Model`` name (e.g. ``"VLP16"``), else it is
    detected; the attribute ``model`` holds the Model used. ``sensor`` defaults to the
    legosm preset of that model (VLP-16, HDL-32E), else None. ``ground_truth`` is None.

    The capture is decoded once, in ``__init__``, and every scan stays in memory: 22 bytes
    a point, about 0.3-0.7 MB a VLP-16 scan, 2-4 GB for 10 minutes at 10 Hz. Split longer
    captures (e.g. ``editcap -i 60``).
    """

    def __init__(self, path, sensor: SensorSpec | None = None, *, model: str | None = None,
                 cut_angle_deg: float | None = None):
        self.path = Path(path)
        if not self.path.is_file():
            raise SequenceError(f"{self.path}: no such pcap file")
        if self.path.stat().st_size < 24:
            raise FormatError(f"{self.path}: {self.path.stat().st_size} bytes, too short for a pcap file "
                              "(24-byte global header)")
        config = _config(model, cut_angle_deg, str(self.path))
        scans, stamps = [], []
        try:
            with open(self.path, "rb") as f:
                first = next((d for _, d in vd.util.iter_pcap(_StrictFile(f)) if len(d) == vd.PACKET_SIZE), None)
                if first is None:
                    raise SequenceError(f"{self.path}: no Velodyne data packets ({vd.PACKET_SIZE}-byte UDP "
                                        "payloads over Ethernet) in the capture")
                f.seek(0)
                for i, (stamp, points) in enumerate(vd.read_pcap(_StrictFile(f), config, as_pcl_structs=True)):
                    scan, stamp_s = scan_from_decoded(stamp, points, name=f"{self.path}: scan {i}")
                    scans.append(scan)
                    stamps.append(stamp_s)
            probe = vd.ScanDecoder(config)  # read_pcap has filled in an HDL-64E's model and calibration
            probe.decode(vd.PacketVector([vd.VelodynePacket(0.0, bytes(first))]), True)
        except _Truncated as e:
            raise FormatError(f"{self.path}: truncated pcap: the packet record read at byte {e.args[0]} is cut short "
                              f"by the end of the file ({self.path.stat().st_size} bytes)") from None
        except ValueError as e:  # dpkt: bad magic (not libpcap, e.g. pcapng); HDL-64E calibration
            raise FormatError(f"{self.path}: cannot read as a libpcap capture of Velodyne packets: {e}") from None
        except RuntimeError as e:  # velodyne-decoder: unsupported or changing model id
            raise FormatError(f"{self.path}: {e}") from None
        self.model = probe.model_id
        self.sensor: SensorSpec | None = sensor if sensor is not None else sensor_for_model(self.model)
        self.ground_truth = None
        self._scans = scans
        self.stamps = np.array(stamps, dtype=np.float64)
        # Stamps that repeat or go backwards (a clock fault) are kept: the SLAM's ingest orders them.

    def __len__(self) -> int:
        return len(self._scans)

    def __getitem__(self, i: int) -> np.ndarray:
        """Scan ``i`` (lidar frame), a copy."""
        i = int(i)
        if not -len(self) <= i < len(self):
            raise IndexError(f"scan index {i} out of range for {len(self)} scans in {self.path}")
        return self._scans[i].copy()

    def close(self) -> None:
        """Nothing to release: the file is read and closed in ``__init__``."""

    def __enter__(self) -> "PcapSource":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"PcapSource({str(self.path)!r}, model={getattr(self.model, 'name', None)}, n_scans={len(self)})"
