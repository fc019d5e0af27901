"""Exceptions of legosm: one base class and one subclass per area.

Every message is meant to be printed as a single line by the CLIs: it names the
file (when there is one), the field, what was expected and what was received.
"""
from __future__ import annotations

__all__ = [
    "LegosmError",
    "ScanError",
    "TrajectoryError",
    "SequenceError",
    "FormatError",
    "GraphError",
    "ConfigError",
    "ScenarioError",
    "WorldError",
    "SimulationError",
    "MapError",
]


class LegosmError(Exception):
    """Base class of every error legosm and its bench raise on purpose. The message is kept on one line: a
    wrapped library message (a YAML parser's mark, a multi-line pydantic report) has its line breaks and runs of
    white space collapsed."""

    def __init__(self, message="", *args):
        if isinstance(message, str):
            message = " ".join(message.split())
        super().__init__(message, *args)


class ScanError(LegosmError):
    """A scan array is malformed: wrong dtype, NaN/inf coordinates, empty."""


class TrajectoryError(LegosmError):
    """A trajectory is malformed: unsorted stamps, non-SE(3) poses, length mismatch."""


class SequenceError(LegosmError):
    """A sequence folder is missing files or its files disagree with each other."""


class FormatError(LegosmError):
    """A file (TUM, KITTI, PCD, bag, YAML) cannot be parsed; the message names file and line."""


class ConfigError(LegosmError):
    """A configuration value is unknown, of the wrong type or out of range."""


class ScenarioError(ConfigError):
    """A scenario file is invalid; the message names the file, line and key."""


class GraphError(LegosmError, ValueError):
    """A pose-graph misuse: a non-SE(3) pose, a key out of order, a bad loop factor (also a ValueError)."""


class WorldError(LegosmError):
    """A world cannot be found, loaded or compiled."""


class SimulationError(LegosmError):
    """The simulation failed while running (unstable physics, robot stuck, ...)."""


# Alias in the spelling of the style guide.


class MapError(LegosmError):
    """Map products cannot be built (no ground, no keyframes, a grid too large)."""
