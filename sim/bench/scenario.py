"""Scenario files (``scenarios/*.yaml``): the strict schema and its loader.

A scenario names a world, a seed, a duration, the robot's route, the LiDAR model
and its imperfections, the pedestrians, the sensor faults, the SLAM configuration (any field of
:class:`legosm.config.LegoSMConfig`) and the pass
thresholds on ``metrics.json`` keys (ARCHITECTURE.md §6, §7).

Every model forbids unknown keys and is frozen, at every level; cross-field
checks raise and never fix values. Every problem raises
:class:`legosm.errors.ScenarioError` with one line
``<file>:<line>: <dotted.key.path>: <problem>``, the line being the one of the
offending key (unknown keys) or value (bad values), read from the YAML node marks.

Example::

    sc = load_scenario("scenarios/corridor_loop.yaml", overrides={"seed": 3})
    spec = sc.sensor_spec()          # legosm.sensors.SensorSpec with the overrides applied
    (out / "scenario.yaml").write_text(sc.to_yaml())
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal, Union, get_args

import yaml
from pydantic import (
    Field,
    PrivateAttr,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from legosm.config import LegoSMConfig
from legosm.errors import ConfigError, ScenarioError
from legosm.metrics.registry import expect_keys, worst
from legosm.metrics.registry import metric as _metric
from legosm.presets import preset_names, preset_overrides
from legosm.sensors import SENSOR_PRESETS, SensorSpec, sensor_preset
from legosm.strict_yaml import Float, Int, Str, apply_overrides, format_errors, read_yaml_file
from legosm.strict_yaml import StrictModel as _Strict
from legosm.strict_yaml import cross_error as _cross
from legosm.strict_yaml import first_line as _first_line
from legosm.strict_yaml import kind as _kind
from legosm.strict_yaml import num as _num
from legosm.strict_yaml import show as _show
from sim.physics import world as _world
from sim.sensor.faults import Faults
from sim.sensor.lidar import LidarImperfections

__all__ = [
    "METRIC_KEYS",
    "LIDAR_MODELS",
    "Pose2D",
    "RobotConfig",
    "ScenarioLidar",
    "PedestrianGroup",
    "SlamConfig",
    "Threshold",
    "Scenario",
    "load_scenario",
    "scenario_from_dict",
]

#: Keys of ``metrics.json`` that ``expect`` may put thresholds on (:mod:`legosm.metrics.registry`).
METRIC_KEYS: tuple[str, ...] = expect_keys()

#: LiDAR models a scenario may name: the presets of legosm.sensors.
LIDAR_MODELS: tuple[str, ...] = tuple(SENSOR_PRESETS)

MetricKey = Literal[METRIC_KEYS]  # type: ignore[valid-type]
LidarModel = Literal["vlp16", "vlp32c", "hdl32e", "hdl64e", "os1-64", "os1-32", "os1-128", "pandar-xt32"]
assert get_args(LidarModel) == LIDAR_MODELS, "LidarModel must list the presets of legosm.sensors"

XY = tuple[Float, Float]
"""A waypoint [x, y] in metres, world frame."""

_SPEED_MIN, _SPEED_MAX = 0.1, 3.0


class Pose2D(_Strict):
    """Start pose of the robot on the floor: position (m) and heading (deg, CCW from +x)."""

    x: Float = 0.0
    y: Float = 0.0
    yaw_deg: Float = 0.0


class RobotConfig(_Strict):
    """The sensor carrier: the crawler robot (physics) or a moving-sensor rig (kinematic).

    ``route`` is either waypoints ``[[x, y], ...]`` (m, world frame) or the name of one of
    the world's own routes (e.g. ``there_and_back``), which then follows the world's seed (a
    seed that moves an obstacle moves the route around it). ``start`` defaults to the
    world's start pose.

    ``kind: crawler`` drives the tracked robot with the route controller (at most 1.5 m/s).
    ``kind: rig`` carries the same LiDAR mount along the route at vehicle speed (up to 40
    m/s; ``sim.physics.rig``): corners rounded to ``corner_radius_m``, speed limited there by
    ``max_yaw_rate_deg_s``, ``max_accel_mps2`` to speed up and brake, pitch/roll vibration
    of ``vibration_deg``; it starts already moving, and the run ends at the route's end.
    """

    kind: Literal["crawler", "rig"] = "crawler"
    start: Pose2D | None = None
    route: tuple[XY, ...] | str = ()
    speed_mps: Float = Field(0.8, gt=0, le=40.0)
    lookahead_m: Float = Field(1.0, gt=0)
    lidar_height_m: Float = Field(0.35, ge=0.05, le=2.0)
    """Height of the LiDAR mast above the chassis top."""
    corner_radius_m: Float = Field(1.0, gt=0)
    max_yaw_rate_deg_s: Float = Field(90.0, gt=0)
    max_accel_mps2: Float = Field(3.0, gt=0)
    vibration_deg: Float = Field(0.3, ge=0, le=5.0)

    @model_validator(mode="after")
    def _check_kind(self):
        if self.kind == "crawler" and self.speed_mps > 1.5:
            raise _cross("speed_mps", f"the crawler drives at most 1.5 m/s (got {_num(self.speed_mps)}); "
                                      "use kind: rig for vehicle speeds")
        return self


class ScenarioLidar(LidarImperfections):
    """The scenario's ``lidar``: a preset (``model``) with rate and range overrides (``None`` = the preset's
    value), plus the measurement model (:class:`sim.sensor.lidar.LidarImperfections`)."""

    model: LidarModel = "vlp16"
    rate_hz: Float | None = Field(None, gt=0)
    min_range_m: Float | None = Field(None, ge=0)
    max_range_m: Float | None = Field(None, gt=0)

    @model_validator(mode="after")
    def _check_ranges(self):
        preset = SENSOR_PRESETS[self.model]
        lo = preset.min_range_m if self.min_range_m is None else self.min_range_m
        hi = preset.max_range_m if self.max_range_m is None else self.max_range_m
        if lo >= hi:
            if self.min_range_m is not None and self.max_range_m is not None:
                raise _cross("max_range_m", f"must be > min_range_m ({lo}) (got {hi})")
            if self.max_range_m is not None:
                raise _cross("max_range_m", f"must be > the {self.model} min_range_m ({lo}) (got {hi})")
            raise _cross("min_range_m", f"must be < the {self.model} max_range_m ({hi}) (got {lo})")
        return self


SpeedRange = Union[Float, tuple[Float, Float]]


class PedestrianGroup(_Strict):
    """``count`` people (or vehicles, ``kind``) moving along ``path``; a [lo, hi] speed is drawn per person from
    the seed. ``wait_s``: seconds each stands still at its start first (a semi-static object); ``mode: once``
    travels the path once, then leaves the scene, the group's members setting off ``spacing_s`` apart."""

    path: tuple[XY, ...] = Field(min_length=2)
    speed_mps: SpeedRange = (0.8, 1.6)
    count: Int = Field(1, ge=1)
    mode: Literal["loop", "back_and_forth", "once"] = "back_and_forth"
    height_m: Float = Field(1.75, ge=1.0, le=2.2)
    kind: Literal["person", "vehicle"] = "person"
    wait_s: Float = Field(0.0, ge=0.0)
    spacing_s: Float = Field(0.0, ge=0.0)

    @field_validator("speed_mps", mode="before")
    @classmethod
    def _check_speed(cls, v: Any) -> Any:
        def number(x: Any) -> bool:
            return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)

        def in_range(x: float, what: str) -> None:
            if not _SPEED_MIN <= x <= _SPEED_MAX:
                raise PydanticCustomError(
                    "speed", "{what} must be in [{lo}, {hi}] m/s (got {x})",
                    {"what": what, "lo": _SPEED_MIN, "hi": _SPEED_MAX, "x": x})

        if number(v):
            in_range(v, "speed")
        elif isinstance(v, (list, tuple)) and len(v) == 2 and all(number(x) for x in v):
            in_range(v[0], "lo")
            in_range(v[1], "hi")
            if v[0] > v[1]:
                raise PydanticCustomError("speed", "range [lo, hi] needs lo <= hi (got [{lo}, {hi}])",
                                          {"lo": v[0], "hi": v[1]})
        else:
            raise PydanticCustomError(
                "speed", "must be a speed in m/s or a [lo, hi] range of two speeds (got {got})",
                {"got": _show(v)})
        return v

    @property
    def speed_range_mps(self) -> tuple[float, float]:
        """(lo, hi) speed range; lo == hi for a fixed speed."""
        if isinstance(self.speed_mps, tuple):
            return self.speed_mps
        return (self.speed_mps, self.speed_mps)


class SlamConfig(LegoSMConfig):
    """The scenario's SLAM configuration: any subset of :class:`legosm.config.LegoSMConfig` (same sections,
    keys and checks), a ``preset`` under it, and ``loop_method``, a shorthand for ``loop.method``.

    Only what the file sets counts (:meth:`overrides`); the rest is the default. The command line's
    ``--preset`` / ``--set`` go on top (:meth:`Scenario.slam_config`)."""

    loop_method: Literal["none", "euclidean", "segmatch", "both"] | None = None
    preset: Literal[tuple(preset_names())] | None = None  # type: ignore[valid-type]

    @model_validator(mode="after")
    def _check_resolved(self):
        over = self.overrides()
        if self.loop_method is not None and "loop" in self.model_fields_set and \
                "method" in self.loop.model_fields_set and self.loop.method != self.loop_method:
            raise _cross("loop_method", f"{self.loop_method!r} contradicts loop.method {self.loop.method!r}; "
                                        "give one of them")
        try:
            LegoSMConfig().with_overrides(over, source="slam")
        except ConfigError as exc:  # a check across sections, with the preset's fields in
            raise _cross("", _first_line(str(exc)).removeprefix("slam: ")) from None
        return self

    def overrides(self) -> dict:
        """The nested override dict the scenario sets: the preset's fields, ``loop_method``, then every key
        the file gives."""
        from legosm.strict_yaml import merge_into

        tree = preset_overrides(self.preset) if self.preset else {}
        if self.loop_method is not None:
            merge_into(tree, {"loop": {"method": self.loop_method}})
        given = self.model_dump(exclude_unset=True, mode="json")
        given.pop("loop_method", None)
        given.pop("preset", None)
        merge_into(tree, given)
        return tree


class Threshold(_Strict):
    """Pass threshold on one metric; ``over`` says how values of several runs/seeds combine."""

    min: Float | None = None
    max: Float | None = None
    over: Literal["median", "worst"] = "worst"

    @model_validator(mode="after")
    def _check(self):
        if self.min is None and self.max is None:
            raise _cross("", "give min, max or both")
        if self.min is not None and self.max is not None and self.min > self.max:
            raise _cross("max", f"must be >= min ({self.min}) (got {self.max})")
        return self

    def judged(self, values: float | list[float], metric: str | None = None) -> float:
        """The one value the bounds judge: the median of ``values`` (runs/seeds), or with ``over: worst`` the
        worst by the metric's direction (:func:`legosm.metrics.registry.worst`); for a metric without one, the
        value nearest failing (the largest under a max, the smallest over a min, with both the one furthest from
        the band's middle). NaN when any value is NaN or there is none."""
        vals = [float(values)] if isinstance(values, (int, float)) else [float(v) for v in values]
        if not vals or any(math.isnan(v) for v in vals):
            return math.nan
        if self.over == "median":
            s = sorted(vals)
            n = len(s)
            return s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])
        m = _metric(metric) if metric else None
        if m is not None and m.better != "none":
            return worst(metric, vals)
        if self.min is None:
            return max(vals)
        if self.max is None:
            return min(vals)
        mid = 0.5 * (self.min + self.max)
        return max(vals, key=lambda v: abs(v - mid))

    def passes(self, values: float | list[float], metric: str | None = None) -> bool:
        """Whether a value (or the values of several runs, combined by ``over``) is within bounds."""
        v = self.judged(values, metric)
        if math.isnan(v):
            return False
        return (self.min is None or v >= self.min) and (self.max is None or v <= self.max)


class Scenario(_Strict):
    """A bench scenario (ARCHITECTURE.md §7). Build it with :func:`load_scenario`.

    ``world`` is a bundled world name, or the *absolute* path of a user MJCF file
    (a relative path is resolved against the scenario file's folder, or the current
    directory when the scenario is built from a dict without a file).
    Equality compares content only, not the file it was read from.
    """

    name: Str = Field("scenario", min_length=1)
    description: Str = ""
    world: Str
    seed: Int = Field(0, ge=0)
    duration_s: Float = Field(gt=0)
    """Cap on simulated seconds; the run also ends when the route is done."""
    robot: RobotConfig = RobotConfig()
    lidar: ScenarioLidar = ScenarioLidar()
    pedestrians: tuple[PedestrianGroup, ...] = ()
    slam: SlamConfig = SlamConfig()
    faults: Faults = Faults()
    """Sensor and system faults injected into the run (:mod:`sim.sensor.faults`); none by default."""
    expect: dict[MetricKey, Threshold] = Field(default_factory=dict)

    _source_file: Path | None = PrivateAttr(default=None)

    @field_validator("world")
    @classmethod
    def _check_world(cls, v: str, info: ValidationInfo) -> str:
        names = _world.bundled_world_names()
        if v in names:
            return v
        p = Path(v).expanduser()
        looks_like_path = p.suffix != "" or "/" in v or "\\" in v or p.is_absolute()
        if not looks_like_path:
            listed = ", ".join(names) if names else "(none)"
            raise PydanticCustomError(
                "world", "unknown world {v}; bundled worlds: {listed}; or give a path to an MJCF .xml file",
                {"v": repr(v), "listed": listed})
        base = (info.context or {}).get("base_dir")
        if not p.is_absolute():
            p = Path(base if base is not None else Path.cwd()) / p
        p = p.resolve()
        if p.suffix.lower() != ".xml":
            raise PydanticCustomError("world", "a user world must be an MJCF .xml file (got {p})", {"p": str(p)})
        if not p.is_file():
            raise PydanticCustomError("world", "MJCF file not found: {p}", {"p": str(p)})
        return str(p)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scenario):
            return NotImplemented
        return type(self) is type(other) and self.__dict__ == other.__dict__

    __hash__ = None  # type: ignore[assignment]  # expect is a dict

    @property
    def world_path(self) -> Path | None:
        """Absolute path of the user MJCF file, or None for a bundled world."""
        p = Path(self.world)
        return p if p.is_absolute() else None

    @property
    def source_file(self) -> Path | None:
        """The scenario file this was loaded from (None when built from a dict)."""
        return self._source_file

    def sensor_spec(self) -> SensorSpec:
        """The LiDAR geometry: the ``lidar.model`` preset with rate and range overrides applied."""
        over = {k: getattr(self.lidar, k) for k in ("rate_hz", "min_range_m", "max_range_m")
                if getattr(self.lidar, k) is not None}
        try:
            return sensor_preset(self.lidar.model, **over)
        except (ConfigError, ValidationError, ValueError) as exc:  # guarded by ScenarioLidar already
            where = str(self._source_file) if self._source_file else "<scenario>"
            raise ScenarioError(f"{where}: lidar: {_first_line(str(exc))}") from exc

    def slam_config(self, overrides: dict | None = None, source: str = "--set") -> LegoSMConfig:
        """The SLAM config of a run: defaults, the ``slam:`` block (:meth:`SlamConfig.overrides`), then
        ``overrides`` (a nested dict: the command line's preset and ``--set``), validated strictly."""
        where = f"{self._source_file}: slam" if self._source_file else "scenario slam"
        return LegoSMConfig().with_overrides(self.slam.overrides(), source=where) \
            .with_overrides(overrides, source=source)

    def to_yaml(self, path: str | Path | None = None) -> str:
        """The resolved scenario (every default filled in) as YAML; written to ``path`` if given."""
        header = f"# resolved scenario {self.name!r}"
        if self._source_file is not None:
            header += f" (from {self._source_file})"
        data = self.model_dump(mode="json")
        data["slam"] = self.slam.model_dump(mode="json", exclude_unset=True)  # what it sets, not the defaults
        text = header + "\n" + yaml.dump(data, Dumper=_Dumper, sort_keys=False,
                                         default_flow_style=False, allow_unicode=True)
        if path is not None:
            Path(path).write_text(text, encoding="utf-8")
        return text


class _Dumper(yaml.SafeDumper):
    """Block style, except lists of scalars (waypoints, speed ranges) which stay on one line."""

    def represent_list(self, data):  # noqa: D102
        flow = all(not isinstance(x, (list, tuple, dict)) for x in data) and len(data) > 0
        return self.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


_Dumper.add_representer(list, _Dumper.represent_list)


# ----------------------------------------------------------------------------------------
# Loading


def load_scenario(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Read, validate and resolve a scenario file.

    ``overrides`` replace top-level values (``{"seed": 3, "duration_s": 10.0}``) before
    validation, so they are checked like the file. A dotted key (``"lidar.noise_sigma_m"``)
    or a mapping value (``{"lidar": {"noise_sigma_m": 0.05}}``) changes one nested value.
    Raises ScenarioError with ``<file>:<line>: <key.path>: <problem>``.
    """
    p = Path(path)
    label = str(path)
    root, data = read_yaml_file(p, ScenarioError, what="scenario file",
                                empty="empty scenario file; expected a mapping with at least 'world' and 'duration_s'")
    if "name" not in data:
        data["name"] = p.stem
    return _build(data, label=label, root=root, base_dir=p.resolve().parent,
                  overrides=overrides, source_file=p)


def scenario_from_dict(data: Mapping[str, Any], source: str = "<dict>",
                       base_dir: str | Path | None = None,
                       overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Validate a scenario given as a mapping (no line numbers in errors).

    ``source`` names the origin in error messages; a relative ``world`` path resolves
    against ``base_dir`` (default: the current directory).
    """
    if not isinstance(data, Mapping):
        raise ScenarioError(f"{source}: a scenario must be a mapping of keys (got {_kind(data)})")
    return _build(dict(data), label=source, root=None,
                  base_dir=Path(base_dir).resolve() if base_dir is not None else None,
                  overrides=overrides, source_file=None)


def _build(data: dict, *, label: str, root: yaml.Node | None, base_dir: Path | None,
           overrides: Mapping[str, Any] | None, source_file: Path | None) -> Scenario:
    override_locs: list[tuple] = []
    if overrides:
        data = apply_overrides(data, overrides, override_locs, label, ScenarioError)
    try:
        sc = Scenario.model_validate(data, context={"base_dir": base_dir})
    except ValidationError as exc:
        raise ScenarioError(format_errors(exc, label, root, override_locs, Scenario, key_noun="metric")) from None
    sc._source_file = source_file
    return sc


# ----------------------------------------------------------------------------------------
# Error formatting


