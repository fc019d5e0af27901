"""Sensor and system faults injected into simulated sweeps (a scenario's ``faults:`` block).

Each fault is a failure seen on real LiDAR robots underground:

- ``drops``: whole scans lost (a driver or computer falling behind): random with ``probability``, and
  ``bursts`` of N consecutive scans from a time on;
- ``blackouts``: the sensor returns nothing for ``duration_s`` (stalled head, lens covered) while the robot
  keeps moving; the scans are still stamped and sent, empty;
- ``packet_loss``: lost UDP packets, each taking ``columns_per_packet`` consecutive azimuth columns
  (a VLP-16 packet holds 12 firing blocks), with ``probability`` per packet;
- ``dust``: spurious first returns from airborne dust or water spray near the sensor: along every beam, dust
  returns occur at ``rate_per_m`` per metre of beam path between ``min_range_m`` and ``max_range_m``
  (a Poisson process; the first one, if before the true surface, replaces the return), low intensity;
- ``multipath``: wet, mirror-like wall patches (a world-fixed ``wet_fraction`` of ``patch_m`` squares of
  static surface): a return on a wet patch comes back, with ``probability``, as a phantom ``extra_m`` behind
  the wall (the patch's own mirror path length, fixed per patch);
- ``stamps``: host-clock faults: Gaussian ``jitter_ms``, ``jumps`` (every stamp from ``at_s`` on shifted by
  ``offset_s``, forwards or back), ``duplicates_at_s`` (the scan there repeats the previous stamp),
  ``swaps_at_s`` (the scan there arrives after the next one);
- ``bumps``: the robot slips or is knocked sideways ``lateral_m`` (robot frame, + = left) within
  ``duration_s`` (physics, :mod:`sim.bench.simulate`), no motion model sees it.

Times ``at_s`` count from the first recorded sweep. Faults draw from their own seeded stream
(``SeedSequence(seed).spawn(3)[2]``), so a faulted run is reproducible and a clean one unchanged. Every fault
that hit a scan is an event in ``faults.yaml`` of the sequence folder (see :class:`FaultLog`), with the true
stamp of every scan, so the truth knows what happened.
"""
from __future__ import annotations

import numpy as np
from pydantic import Field, model_validator

from legosm.strict_yaml import Float, Int, StrictModel, cross_error
from legosm.types import SCAN_DTYPE

__all__ = ["Faults", "FaultInjector", "FaultLog", "Bump", "FAULT_FAMILIES"]

FAULT_FAMILIES = ("drops", "blackouts", "packet_loss", "dust", "multipath", "stamps", "bumps")

_DUST_INTENSITY = (0.01, 0.08)


class Burst(StrictModel):
    """``scans`` consecutive scans lost from ``at_s`` on."""

    at_s: Float = Field(ge=0)
    scans: Int = Field(ge=1)


class Drops(StrictModel):
    """Lost scans: each with ``probability``, plus the ``bursts``."""

    probability: Float = Field(0.0, ge=0, lt=1)
    bursts: tuple[Burst, ...] = ()


class Blackout(StrictModel):
    """No returns from ``at_s`` for ``duration_s`` seconds (the scans still arrive, empty)."""

    at_s: Float = Field(ge=0)
    duration_s: Float = Field(gt=0)


class PacketLoss(StrictModel):
    """Each packet of ``columns_per_packet`` consecutive columns lost with ``probability``."""

    probability: Float = Field(gt=0, lt=1)
    columns_per_packet: Int = Field(12, ge=1)


class Dust(StrictModel):
    """Dust or spray: ``rate_per_m`` spurious returns per metre of beam within [``min_range_m``, ``max_range_m``]."""

    rate_per_m: Float = Field(gt=0, le=5.0)
    min_range_m: Float = Field(0.5, ge=0)
    max_range_m: Float = Field(5.0, gt=0)

    @model_validator(mode="after")
    def _check(self):
        if self.min_range_m >= self.max_range_m:
            raise cross_error("max_range_m", f"must be > min_range_m ({self.min_range_m}) (got {self.max_range_m})")
        return self


class Multipath(StrictModel):
    """Wet walls: ``wet_fraction`` of ``patch_m`` squares mirror a return ``extra_m`` behind the wall."""

    wet_fraction: Float = Field(gt=0, le=1)
    probability: Float = Field(0.5, gt=0, le=1)
    patch_m: Float = Field(1.0, gt=0)
    extra_m: tuple[Float, Float] = (0.5, 3.0)

    @model_validator(mode="after")
    def _check(self):
        lo, hi = self.extra_m
        if not 0 < lo <= hi:
            raise cross_error("extra_m", f"needs 0 < lo <= hi (got [{lo}, {hi}])")
        return self


class Jump(StrictModel):
    """Every stamp from ``at_s`` on is shifted by ``offset_s`` (a clock step, forwards or backwards)."""

    at_s: Float = Field(ge=0)
    offset_s: Float

    @model_validator(mode="after")
    def _check(self):
        if self.offset_s == 0:
            raise cross_error("offset_s", "must not be 0")
        return self


class StampFaults(StrictModel):
    """Host-clock faults on the scan stamps."""

    jitter_ms: Float = Field(0.0, ge=0, le=20.0)
    jumps: tuple[Jump, ...] = ()
    duplicates_at_s: tuple[Float, ...] = ()
    swaps_at_s: tuple[Float, ...] = ()


class Bump(StrictModel):
    """A sideways slip or knock of ``lateral_m`` (robot frame, + left) spread over ``duration_s``."""

    at_s: Float = Field(ge=0)
    lateral_m: Float = Field(ge=-1.0, le=1.0)
    duration_s: Float = Field(0.1, gt=0, le=1.0)

    @model_validator(mode="after")
    def _check(self):
        if self.lateral_m == 0:
            raise cross_error("lateral_m", "must not be 0")
        return self


class Faults(StrictModel):
    """A scenario's ``faults:`` block; every family optional (none = a clean run)."""

    drops: Drops | None = None
    blackouts: tuple[Blackout, ...] = ()
    packet_loss: PacketLoss | None = None
    dust: Dust | None = None
    multipath: Multipath | None = None
    stamps: StampFaults | None = None
    bumps: tuple[Bump, ...] = ()

    @property
    def active(self) -> bool:
        return any(getattr(self, f) for f in FAULT_FAMILIES)

    @property
    def families(self) -> list[str]:
        return [f for f in FAULT_FAMILIES if getattr(self, f)]


class FaultLog:
    """What the faults did, for ``faults.yaml``: the faults, counts per kind and the events (the sequence writer
    adds the true stamp of every scan)."""

    def __init__(self, faults: Faults):
        self.faults = faults
        self.events: list[dict] = []

    def event(self, kind: str, t: float, scan: int | None = None, **info) -> None:
        e = {"kind": kind, "t": round(float(t), 6)}
        if scan is not None:
            e["scan"] = int(scan)
        e.update({k: (round(float(v), 6) if isinstance(v, (float, np.floating)) else v) for k, v in info.items()})
        self.events.append(e)

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for e in self.events:
            out[e["kind"]] = out.get(e["kind"], 0) + 1
        return out

    def as_dict(self) -> dict:
        return {"faults": self.faults.model_dump(mode="json", exclude_defaults=True),
                "counts": self.counts(), "events": self.events}


class FaultInjector:
    """Applies :class:`Faults` to finished sweeps, in order; one per simulation.

    ``apply(sweep, t_rel)`` returns the scans to write now as ``(scan, labels, recorded_stamp, true_stamp,
    T_world_lidar)`` (none for a lost scan or while a swapped one is held back); the sweep's true per-column poses
    fix wet patches to the world; ``static_ids`` are the object ids of static surfaces (which can be wet).
    """

    def __init__(self, faults: Faults, sensor, rng: np.random.Generator, static_ids=()):
        self.f, self.sensor, self.rng = faults, sensor, rng
        self._static_ids = np.asarray(sorted(static_ids), dtype=np.int32)
        self.log = FaultLog(faults)
        self._n_written = 0
        self._held = None  # a swapped scan waiting for the next one
        self._bursts = [(b.at_s, b.scans) for b in (faults.drops.bursts if faults.drops else ())]
        self._burst_left = 0
        self._dups = sorted(faults.stamps.duplicates_at_s) if faults.stamps else []
        self._swaps = sorted(faults.stamps.swaps_at_s) if faults.stamps else []
        self._last_recorded = None
        self._jumps_logged: set[int] = set()
        mp = faults.multipath
        self._patch_seed = int(rng.integers(2**31)) if mp else 0

    # ---------------------------------------------------------------- per family
    def _lost(self, t: float) -> str | None:
        f = self.f
        for i, (at, n) in enumerate(self._bursts):
            if t >= at - 1e-9:
                self._burst_left += n
                self._bursts.pop(i)
                break
        if self._burst_left > 0:
            self._burst_left -= 1
            return "drop_burst"
        if f.drops and f.drops.probability > 0 and self.rng.random() < f.drops.probability:
            return "drop"
        return None

    def _blackout(self, t: float) -> bool:
        return any(b.at_s - 1e-9 <= t < b.at_s + b.duration_s - 1e-9 for b in self.f.blackouts)

    def _packets(self, scan, labels):
        pl = self.f.packet_loss
        s = self.sensor
        n_packets = -(-s.columns // pl.columns_per_packet)
        lost = self.rng.random(n_packets) < pl.probability
        if not lost.any():
            return scan, labels, 0
        col = s.column_of_time(scan["time"])
        keep = ~lost[col // pl.columns_per_packet]
        return scan[keep], labels[keep], int(lost.sum())

    def _dust(self, scan, labels):
        d = self.f.dust
        s = self.sensor
        n = s.columns * s.rings
        # The true range of every beam (ring, column); inf where it returned nothing.
        true_r = np.full(n, np.inf)
        col = s.column_of_time(scan["time"])
        beam = col * s.rings + scan["ring"].astype(np.int64)
        rng_m = np.sqrt(scan["x"].astype(np.float64) ** 2 + scan["y"] ** 2 + scan["z"] ** 2)
        true_r[beam] = rng_m
        # First dust return along each beam: exponential from min_range at rate_per_m.
        first = d.min_range_m + self.rng.exponential(1.0 / d.rate_per_m, n)
        hit = (first < d.max_range_m) & (first < true_r - 0.05)
        if not hit.any():
            return scan, labels, 0
        hb = np.flatnonzero(hit)
        dirs = s.beam_directions().reshape(-1, 3)[hb]  # (C*R) in column-major order: beam = c * R + r
        r = first[hb]
        dust = np.zeros(len(hb), dtype=SCAN_DTYPE)
        dust["x"], dust["y"], dust["z"] = (dirs * r[:, None]).T.astype(np.float32)
        dust["intensity"] = self.rng.uniform(*_DUST_INTENSITY, len(hb)).astype(np.float32)
        dust["ring"] = (hb % s.rings).astype(np.uint16)
        dust["time"] = s.column_times()[hb // s.rings].astype(np.float32)
        replaced = np.isin(beam, hb)
        out = np.concatenate([scan[~replaced], dust])
        lab = np.concatenate([labels[~replaced], np.full(len(hb), -1, dtype=np.int32)])
        order = np.lexsort((out["ring"], out["time"]))
        return out[order], lab[order], len(hb)

    def _multipath(self, scan, labels, column_pos, column_rot):
        m = self.f.multipath
        s = self.sensor
        static = np.isin(labels, self._static_ids)
        if not static.any():
            return scan, labels, 0
        col = s.column_of_time(scan["time"])
        p = np.stack([scan["x"], scan["y"], scan["z"]], axis=1).astype(np.float64)
        w = np.einsum("nij,nj->ni", column_rot[col], p) + column_pos[col]
        cell = np.floor(w / m.patch_m).astype(np.int64)
        h = _hash3(cell, self._patch_seed)
        u = (h & 0xFFFFFF) / float(0x1000000)
        wet = static & (u < m.wet_fraction)
        hit = wet & (self.rng.random(len(scan)) < m.probability)
        if not hit.any():
            return scan, labels, 0
        lo, hi = m.extra_m
        extra = lo + (hi - lo) * (((h[hit] >> 24) & 0xFFFF) / float(0x10000))
        r = np.linalg.norm(p[hit], axis=1)
        scale = ((r + extra) / np.maximum(r, 1e-9)).astype(np.float32)
        out = scan.copy()
        for k in ("x", "y", "z"):
            out[k][hit] *= scale
        out["intensity"][hit] *= np.float32(0.3)
        lab = labels.copy()
        lab[hit] = -1
        keep = np.sqrt(out["x"].astype(np.float64) ** 2 + out["y"] ** 2 + out["z"] ** 2) <= s.max_range_m
        return out[keep], lab[keep], int(hit.sum())

    def _stamp(self, t_true: float, t_rel: float) -> float:
        sf = self.f.stamps
        t = t_true
        if sf is None:
            return t
        if sf.jitter_ms > 0:
            t += self.rng.normal(0.0, sf.jitter_ms * 1e-3)
        for j in sf.jumps:
            if t_rel >= j.at_s - 1e-9:
                t += j.offset_s
        return t

    # ---------------------------------------------------------------- main
    def apply(self, sweep, t_rel: float):
        """One sweep (:class:`sim.sensor.lidar.SweepResult`, ``t_rel`` s after the first) through the faults -> the
        list of ``(scan, labels, recorded_stamp, true_stamp, T_world_lidar)`` to write now: empty for a lost scan
        and while a swapped one is held back, two when it is released."""
        f = self.f
        scan, labels, stamp = sweep.scan, sweep.labels, sweep.stamp
        why = self._lost(t_rel)
        if why is not None:
            self.log.event(why, t_rel)
            return []
        nxt = self._n_written + (1 if self._held is None else 2) - 1
        labels = np.asarray(labels, dtype=np.int32)
        if self._blackout(t_rel):
            self.log.event("blackout", t_rel, nxt, points=len(scan))
            scan, labels = scan[:0], labels[:0]
        else:
            if f.multipath is not None:
                scan, labels, k = self._multipath(scan, labels, sweep.column_pos, sweep.column_rot)
                if k:
                    self.log.event("multipath", t_rel, nxt, points=k)
            if f.dust is not None:
                scan, labels, k = self._dust(scan, labels)
                if k:
                    self.log.event("dust", t_rel, nxt, points=k)
            if f.packet_loss is not None:
                scan, labels, k = self._packets(scan, labels)
                if k:
                    self.log.event("packets_lost", t_rel, nxt, packets=k)
        recorded = self._stamp(stamp, t_rel)
        if self._dups and t_rel >= self._dups[0] - 1e-9 and self._last_recorded is not None:
            self._dups.pop(0)
            recorded = self._last_recorded
            self.log.event("stamp_duplicate", t_rel, nxt)
        for k, j in enumerate(f.stamps.jumps if f.stamps else ()):
            if t_rel >= j.at_s - 1e-9 and k not in self._jumps_logged:
                self._jumps_logged.add(k)
                self.log.event("stamp_jump", t_rel, nxt, offset_s=j.offset_s)
        self._last_recorded = recorded
        item = (scan, labels, recorded, stamp, sweep.T_world_lidar)
        if self._swaps and t_rel >= self._swaps[0] - 1e-9 and self._held is None:
            self._swaps.pop(0)
            self._held = item
            return []
        out = [item]
        if self._held is not None:
            held, self._held = self._held, None
            self.log.event("stamp_swap", t_rel, self._n_written)
            out.append(held)
        self._n_written += len(out)
        return out

    def flush(self):
        """A scan still held back at the end of the run (to write last)."""
        if self._held is None:
            return []
        held, self._held = self._held, None
        self._n_written += 1
        return [held]


def _hash3(cell: np.ndarray, seed: int) -> np.ndarray:
    """A 64-bit integer hash of integer 3-D cells (world-fixed patches)."""
    c = cell.astype(np.uint64)
    h = np.uint64(seed) ^ (c[:, 0] * np.uint64(0x9E3779B97F4A7C15))
    h ^= c[:, 1] * np.uint64(0xC2B2AE3D27D4EB4F) + (h << np.uint64(6)) + (h >> np.uint64(2))
    h ^= c[:, 2] * np.uint64(0x165667B19E3779F9) + (h << np.uint64(6)) + (h >> np.uint64(2))
    h ^= h >> np.uint64(33)
    h *= np.uint64(0xFF51AFD7ED558CCD)
    h ^= h >> np.uint64(33)
    return h
