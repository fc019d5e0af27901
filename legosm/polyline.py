"""Polylines: (N, D) vertices (metres, D = 2 or 3, any frame) and the arc length along them. The one helper
for routes, trajectories and planned paths."""
from __future__ import annotations

import numpy as np

__all__ = ["Polyline", "arc_length", "distance_to_polyline"]


def arc_length(points: np.ndarray) -> np.ndarray:
    """(N,) cumulative arc length (m) at each vertex of the (N, D) polyline ``points``, starting at 0."""
    p = np.asarray(points, dtype=np.float64)
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])


def distance_to_polyline(xy: np.ndarray, waypoints: np.ndarray) -> np.ndarray:
    """Distance of each of the (N, 2) points ``xy`` to the polyline ``waypoints`` (M, 2)."""
    xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))[:, :2]
    w = np.asarray(waypoints, dtype=np.float64)
    a, b = w[:-1], w[1:]
    ab = b - a
    len2 = np.maximum((ab**2).sum(axis=1), 1e-18)
    t = np.clip(np.einsum("nmk,mk->nm", xy[:, None, :] - a[None], ab) / len2, 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    return np.sqrt(((xy[:, None, :] - closest) ** 2).sum(axis=2)).min(axis=1)


class Polyline:
    """A polyline with its cumulative arc length ``s`` (N,) and total ``length`` (m)."""

    def __init__(self, points):
        self.points = np.asarray(points, dtype=np.float64)
        self.s = arc_length(self.points)

    def __len__(self) -> int:
        return len(self.points)

    @property
    def length(self) -> float:
        return float(self.s[-1]) if len(self.s) else 0.0

    def distance_to(self, xy: np.ndarray) -> np.ndarray:
        """(N,) distance of the points ``xy`` (N, 2) to this (2-D) polyline."""
        return distance_to_polyline(xy, self.points[:, :2])
