"""Scenario files (``scenarios/*.yaml``): the strict schema and its loader.

A scenario names a world, a seed, a duration, the robot's route, the LiDAR model
and its imperfections, the pedestrians, the SLAM loop-closure method and the pass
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
import types
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import yaml
from pydantic import (
    AllowInfNan,
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    Strict,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from legosm.errors import ConfigError, ScenarioError
from legosm.sensors import SENSOR_PRESETS, SensorSpec, sensor_preset
from sim.physics import world as _world

__all__ = [
    "METRIC_KEYS",
    "LIDAR_MODELS",
    "Pose2D",
    "RobotConfig",
    "LidarConfig",
    "PedestrianGroup",
    "SlamConfig",
    "Threshold",
    "Scenario",
    "load_scenario",
    "scenario_from_dict",
]

#: Keys of ``metrics.json`` that ``expect`` may put thresholds on (ARCHITECTURE.md §6).
METRIC_KEYS: tuple[str, ...] = (
    "ate_rmse_m", "ate_mean_m", "ate_median_m", "ate_max_m", "ate_min_m", "ate_std_m", "ate_rmse_unaligned_m",
    "odometry_ate_rmse_m", "odometry_length_error_pct", "rpe_trans_rmse_m", "rpe_rot_rmse_deg",
    "length_est_m", "length_gt_m", "length_deviation_m", "ate_rmse_pct", "length_error_pct",
    "end_drift_m", "end_drift_deg", "return_x_m", "return_y_m", "return_z_m",
    "return_roll_deg", "return_pitch_deg", "return_yaw_deg", "kitti_trans_pct", "kitti_rot_deg_per_100m",
    "loops_accepted", "loops_true", "loops_false", "loop_precision", "loop_recall", "loop_error_max_m",
    "scans_per_s", "sim_realtime_factor",
    "grid_iou", "grid_precision", "grid_recall", "grid_f1",
    "dynamic_ghost_cells", "static_obstacle_recall",
    "grid_iou_as_built", "grid_precision_as_built", "grid_recall_as_built", "grid_f1_as_built",
    "dynamic_ghost_cells_as_built", "static_obstacle_recall_as_built",
    "bytes_pcd", "bytes_octomap", "bytes_grid", "map_build_s", "dimension_error_max_m",
    "peer_kiss-icp_ate_rmse_m", "peer_genz-icp_ate_rmse_m",
    "nav_success_rate", "nav_collision_rate", "nav_timeout_rate", "nav_path_ratio_median",
)

#: LiDAR models a scenario may name: the presets of legosm.sensors.
LIDAR_MODELS: tuple[str, ...] = tuple(SENSOR_PRESETS)

MetricKey = Literal[METRIC_KEYS]  # type: ignore[valid-type]
LidarModel = Literal["vlp16", "vlp32c", "hdl32e", "hdl64e", "os1-64", "os1-32", "os1-128", "pandar-xt32"]
assert get_args(LidarModel) == LIDAR_MODELS, "LidarModel must list the presets of legosm.sensors"

# Strict scalars: YAML gives real types, so "0.8" (a string) or `true` is never a number.
Float = Annotated[float, Strict(), AllowInfNan(False)]
Int = Annotated[int, Strict()]
Bool = Annotated[bool, Strict()]
Str = Annotated[str, Strict()]
XY = tuple[Float, Float]
"""A waypoint [x, y] in metres, world frame."""

_SPEED_MIN, _SPEED_MAX = 0.1, 3.0


def _cross(key: str, problem: str) -> PydanticCustomError:
    """A cross-field error reported at ``key`` of the model that raises it."""
    return PydanticCustomError("cross_field", "{problem}", {"key": key, "problem": problem})


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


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


class LidarConfig(_Strict):
    """LiDAR preset plus overrides and imperfections (``None`` = the preset's value)."""

    model: LidarModel = "vlp16"
    rate_hz: Float | None = Field(None, gt=0)
    min_range_m: Float | None = Field(None, ge=0)
    max_range_m: Float | None = Field(None, gt=0)
    noise_sigma_m: Float = Field(0.01, ge=0)
    noise_clip_m: Float = Field(0.02, ge=0)
    """Truncation of the Gaussian range noise."""
    grazing_dropout_deg: Float = Field(88.0, gt=0, le=90)
    """Returns with an incidence angle above this are dropped."""
    dropout_prob: Float = Field(0.0, ge=0, le=1)
    """Extra random drop-out probability per return."""
    distortion: Bool = True
    """Rolling-sweep motion distortion on (real per-point times) or off."""
    backend: Literal["embree", "mujoco"] = "embree"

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
    """``count`` people walking ``path``; a [lo, hi] speed is drawn per person from the seed."""

    path: tuple[XY, ...] = Field(min_length=2)
    speed_mps: SpeedRange = (0.8, 1.6)
    count: Int = Field(1, ge=1)
    mode: Literal["loop", "back_and_forth"] = "back_and_forth"
    height_m: Float = Field(1.75, ge=1.0, le=2.2)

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


class SlamConfig(_Strict):
    """SLAM settings a scenario may choose."""

    loop_method: Literal["none", "euclidean", "segmatch", "both"] = "both"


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

    def judged(self, values: float | list[float]) -> float:
        """The one value the bounds judge: the median of ``values`` (runs/seeds), or with ``over: worst`` the
        value nearest failing (the largest under a max, the smallest over a min, with both the one furthest from
        the band's middle). NaN when any value is NaN or there is none."""
        vals = [float(values)] if isinstance(values, (int, float)) else [float(v) for v in values]
        if not vals or any(math.isnan(v) for v in vals):
            return math.nan
        if self.over == "median":
            s = sorted(vals)
            n = len(s)
            return s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])
        if self.min is None:
            return max(vals)
        if self.max is None:
            return min(vals)
        mid = 0.5 * (self.min + self.max)
        return max(vals, key=lambda v: abs(v - mid))

    def passes(self, values: float | list[float]) -> bool:
        """Whether a value (or the values of several runs, combined by ``over``) is within bounds."""
        v = self.judged(values)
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
    lidar: LidarConfig = LidarConfig()
    pedestrians: tuple[PedestrianGroup, ...] = ()
    slam: SlamConfig = SlamConfig()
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
        except (ConfigError, ValidationError, ValueError) as exc:  # guarded by LidarConfig already
            where = str(self._source_file) if self._source_file else "<scenario>"
            raise ScenarioError(f"{where}: lidar: {_first_line(str(exc))}") from exc

    def to_yaml(self, path: str | Path | None = None) -> str:
        """The resolved scenario (every default filled in) as YAML; written to ``path`` if given."""
        header = f"# resolved scenario {self.name!r}"
        if self._source_file is not None:
            header += f" (from {self._source_file})"
        text = header + "\n" + yaml.dump(self.model_dump(mode="json"), Dumper=_Dumper, sort_keys=False,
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
    if not p.exists():
        raise ScenarioError(f"scenario file not found: {p}")
    if not p.is_file():
        raise ScenarioError(f"scenario file is not a file: {p}")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{label}: not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise ScenarioError(f"{label}: cannot read: {exc.strerror or exc}") from None

    root, data = _parse_yaml(text, label)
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
        data = _apply_overrides(data, overrides, override_locs, label)
    try:
        sc = Scenario.model_validate(data, context={"base_dir": base_dir})
    except ValidationError as exc:
        raise ScenarioError(_format_errors(exc, label, root, override_locs)) from None
    sc._source_file = source_file
    return sc


def _apply_overrides(data: dict, overrides: Mapping[str, Any], locs: list[tuple], label: str) -> dict:
    out = _deep_copy_maps(data)
    for key, value in overrides.items():
        if not isinstance(key, str) or not key:
            raise ScenarioError(f"{label} (override): override keys must be non-empty strings (got {key!r})")
        parts = tuple(key.split("."))
        target = out
        for i, part in enumerate(parts[:-1]):
            nxt = target.get(part)
            if nxt is None:
                nxt = target[part] = {}
            elif not isinstance(nxt, dict):
                raise ScenarioError(f"{label} (override): {'.'.join(parts[:i + 1])}: "
                                    f"is not a mapping, cannot set {key}")
            target = nxt
        last = parts[-1]
        if isinstance(value, Mapping) and isinstance(target.get(last), dict):
            _merge(target[last], value, parts, locs)
        else:
            target[last] = value
            locs.append(parts)
    return out


def _merge(dst: dict, src: Mapping, prefix: tuple, locs: list[tuple]) -> None:
    for k, v in src.items():
        if isinstance(v, Mapping) and isinstance(dst.get(k), dict):
            _merge(dst[k], v, prefix + (k,), locs)
        else:
            dst[k] = v
            locs.append(prefix + (k,))


def _deep_copy_maps(d: dict) -> dict:
    return {k: _deep_copy_maps(v) if isinstance(v, dict) else v for k, v in d.items()}


def _parse_yaml(text: str, label: str) -> tuple[yaml.Node, dict]:
    """Compose the node tree (for line numbers) and construct the data from it."""
    loader = yaml.SafeLoader(text)
    try:
        root = loader.get_single_node()
        if root is None:
            raise ScenarioError(f"{label}:1: empty scenario file; expected a mapping with at least "
                                f"'world' and 'duration_s'")
        if not isinstance(root, yaml.MappingNode):
            got = "a list" if isinstance(root, yaml.SequenceNode) else f"the scalar {root.value!r}"
            raise ScenarioError(f"{label}:{root.start_mark.line + 1}: the top level must be a mapping "
                                f"of keys (got {got})")
        _check_duplicates(root, (), label)
        data = loader.construct_document(root)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        n_lines = max(1, len(text.splitlines()))
        line = min(mark.line + 1, n_lines) if mark is not None else 1
        problem = exc.problem or exc.context or "syntax error"
        if exc.context and exc.problem:
            problem = f"{problem} ({exc.context})"
        raise ScenarioError(f"{label}:{line}: invalid YAML: {_first_line(problem)}") from None
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{label}:1: invalid YAML: {_first_line(str(exc))}") from None
    finally:
        loader.dispose()
    return root, data


def _check_duplicates(node: yaml.Node, loc: tuple, label: str) -> None:
    if isinstance(node, yaml.MappingNode):
        seen: dict[str, int] = {}
        for k, v in node.value:
            if isinstance(k, yaml.ScalarNode) and k.value != "<<":
                if k.value in seen:
                    raise ScenarioError(f"{label}:{k.start_mark.line + 1}: {_dotted(loc + (k.value,))}: "
                                        f"duplicate key (first given on line {seen[k.value]})")
                seen[k.value] = k.start_mark.line + 1
            _check_duplicates(v, loc + ((k.value if isinstance(k, yaml.ScalarNode) else "?"),), label)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _check_duplicates(item, loc + (i,), label)


# ----------------------------------------------------------------------------------------
# Error formatting


def _format_errors(exc: ValidationError, label: str, root: yaml.Node | None,
                   override_locs: list[tuple]) -> str:
    """The first error (by line) as ``<file>:<line>: <key.path>: <problem>``."""
    messages: list[tuple[int, int, str]] = []
    errors = exc.errors()
    # In a union (e.g. route: waypoints | name) report the branch the input was meant for:
    # drop "is not a string" from the str branch when another branch has a finer error.
    finer = [e for e in errors if not (e["type"] == "string_type" and "str" in e["loc"])]
    if finer:
        errors = finer
    for order, err in enumerate(errors):
        loc, problem, anchor = _describe(err)
        path = _dotted(loc)
        if any(loc[:len(o)] == o for o in override_locs):
            messages.append((-1, order, f"{label} (override): {path}: {problem}"))
            continue
        line = _line_of(root, loc, anchor) if root is not None else None
        where = f"{label}:{line}" if line is not None else label
        messages.append((line if line is not None else 0, order, f"{where}: {path}: {problem}"))
    messages.sort()
    return messages[0][2] if messages else f"{label}: invalid scenario"


def _describe(err: dict) -> tuple[tuple, str, str]:
    """(key loc, short problem, anchor) with anchor 'key', 'value' or 'parent' for the line."""
    typ = err["type"]
    ctx = err.get("ctx") or {}
    got = err.get("input")
    loc = tuple(p for p in err["loc"] if not _is_union_tag(p))

    if loc and loc[-1] == "[key]":  # a bad dict key (expect: <metric>)
        loc = loc[:-1]
        if typ == "literal_error":
            return loc, f"unknown metric {loc[-1]!r}; valid metrics: {', '.join(METRIC_KEYS)}", "key"
        return loc, f"keys must be metric names (got {_show(got)})", "key"
    if typ == "extra_forbidden":
        model = _type_at(Scenario, loc[:-1])
        valid = ", ".join(model.model_fields) if _is_model(model) else "?"
        return loc, f"unknown key; valid keys: {valid}", "key"
    if typ == "invalid_key":
        return loc, f"keys must be strings (got {_show(got)})", "key"
    if typ == "missing":
        parent = _type_at(Scenario, loc[:-1])
        if loc and isinstance(loc[-1], int) and _fixed_tuple_len(parent):
            return loc[:-1], f"must be exactly {_fixed_tuple_len(parent)} values [x, y] (got {len(got)})", \
                "value"
        return loc, "missing required key", "parent"
    if typ == "cross_field":
        key = ctx.get("key", "")
        return (loc + (key,) if key else loc), ctx.get("problem", err["msg"]), "value"
    if typ == "literal_error":
        choices = get_args(_strip(_type_at(Scenario, loc)))
        valid = ", ".join(str(c) for c in choices) if choices else str(ctx.get("expected", "?"))
        return loc, f"{_show(got)} is not a valid choice; valid: {valid}", "value"
    bounds = {"greater_than": ("gt", ">"), "greater_than_equal": ("ge", ">="),
              "less_than": ("lt", "<"), "less_than_equal": ("le", "<=")}
    if typ in bounds:
        k, op = bounds[typ]
        return loc, f"must be {op} {_num(ctx.get(k))} (got {_show(got)})", "value"
    if typ in ("too_short", "too_long"):
        fixed = _fixed_tuple_len(_type_at(Scenario, loc))
        n = ctx.get("actual_length", len(got) if hasattr(got, "__len__") else "?")
        if fixed:
            return loc, f"must be exactly {fixed} values [x, y] (got {n})", "value"
        if typ == "too_short":
            return loc, f"must have at least {ctx.get('min_length')} items (got {n})", "value"
        return loc, f"must have at most {ctx.get('max_length')} items (got {n})", "value"
    simple = {
        "float_type": "must be a number", "float_parsing": "must be a number",
        "finite_number": "must be a finite number",
        "int_type": "must be an integer", "int_parsing": "must be an integer",
        "int_from_float": "must be an integer",
        "bool_type": "must be true or false", "bool_parsing": "must be true or false",
        "string_type": "must be a string",
        "tuple_type": "must be a list", "list_type": "must be a list",
        "model_type": "must be a mapping of keys", "model_attributes_type": "must be a mapping of keys",
        "dict_type": "must be a mapping of keys",
        "string_too_short": "must not be empty",
    }
    if typ in simple:
        return loc, f"{simple[typ]} (got {_show(got)})", "value"
    msg = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    return loc, _first_line(msg), "value"


def _line_of(root: yaml.Node, loc: tuple, anchor: str) -> int:
    """1-based line of the key / value / parent mapping that ``loc`` points at."""
    # chain[i] = (key node or None, value node) after consuming loc[:i]
    chain: list[tuple[yaml.Node | None, yaml.Node]] = [(None, root)]
    node = root
    for part in loc:
        nxt = None
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                if isinstance(k, yaml.ScalarNode) and k.value == str(part):
                    nxt = (k, v)
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int) and 0 <= part < len(node.value):
            nxt = (None, node.value[part])
        if nxt is None:
            break
        chain.append(nxt)
        node = nxt[1]
    complete = len(chain) == len(loc) + 1
    if anchor == "parent":
        # the mapping that lacks the key: the line of its own key, or where it starts
        key, value = chain[min(len(loc) - 1, len(chain) - 1)] if loc else chain[0]
        return (key or value).start_mark.line + 1
    key, value = chain[-1]
    if anchor == "key" and complete and key is not None:
        return key.start_mark.line + 1
    if anchor == "value" and complete:
        return value.start_mark.line + 1
    # the deepest node that exists (e.g. a key set by a merge or missing from the file)
    return (key or value).start_mark.line + 1


def _dotted(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "<top level>"


def _is_union_tag(part: Any) -> bool:
    # pydantic puts the tried member's name in the loc of union errors: 'float', 'tuple[float, float]'
    return isinstance(part, str) and (part in ("float", "int", "str", "bool", "none")
                                      or "[" in part and part != "[key]" or part.startswith("function-"))


def _is_model(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def _strip(tp: Any) -> Any:
    """Remove Annotated and Optional wrappers."""
    while True:
        origin = get_origin(tp)
        if origin is Annotated:
            tp = get_args(tp)[0]
        elif origin is Union or origin is types.UnionType:
            args = [a for a in get_args(tp) if a is not type(None)]
            if len(args) > 1:  # waypoints | route name: follow the structured member
                args = [a for a in args if a is not str]
            if len(args) != 1:
                return tp
            tp = args[0]
        else:
            return tp


def _type_at(tp: Any, loc: tuple) -> Any:
    """The annotation reached by following ``loc`` from ``tp`` (None if it cannot be followed)."""
    for part in loc:
        tp = _strip(tp)
        if _is_model(tp):
            if not isinstance(part, str) or part not in tp.model_fields:
                return None
            tp = tp.model_fields[part].annotation
            continue
        origin, args = get_origin(tp), get_args(tp)
        if origin in (tuple, list) and isinstance(part, int):
            if origin is list or (len(args) == 2 and args[1] is Ellipsis):
                tp = args[0]
            elif part < len(args):
                tp = args[part]
            else:
                return None
        elif origin is dict:
            tp = args[0] if part == "[key]" else args[1]
        else:
            return None
    return _strip(tp)


def _fixed_tuple_len(tp: Any) -> int:
    tp = _strip(tp)
    if get_origin(tp) is tuple:
        args = get_args(tp)
        if args and Ellipsis not in args:
            return len(args)
    return 0


def _show(v: Any) -> str:
    """A short YAML-flavoured rendering of a received value."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float, str)):
        text = repr(v)
    else:
        try:
            text = yaml.safe_dump(v, default_flow_style=True, width=10**6).strip()
            if text.endswith("\n..."):
                text = text[:-4].strip()
        except yaml.YAMLError:
            text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _num(x: Any) -> str:
    """A bound as written in a schema: 0 rather than 0.0."""
    if isinstance(x, float) and x.is_integer():
        return str(int(x))
    return str(x)


def _kind(v: Any) -> str:
    if isinstance(v, (list, tuple)):
        return "a list"
    return f"{type(v).__name__} {_show(v)}"


def _first_line(text: str) -> str:
    return " ".join(text.strip().splitlines()[:1]) if text.strip() else text
