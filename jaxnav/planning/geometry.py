"""Polyline geometry (NumPy only): lengths, turning vertices, turn angles, curvature.

Points are ``[n, 2]`` in any one unit (cells or metres); lengths come out in it.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "drop_repeats",
    "segment_lengths",
    "polyline_length",
    "arc_lengths",
    "turning_points",
    "turn_angles",
    "polyline_curvature",
]


def drop_repeats(points: np.ndarray) -> np.ndarray:
    """``points`` without consecutive repeated points."""
    if len(points) < 2:
        return points
    keep = np.ones(len(points), bool)
    keep[1:] = np.any(points[1:] != points[:-1], axis=1)
    return points[keep]


def segment_lengths(points) -> np.ndarray:
    """Length of each segment, ``[n - 1]``."""
    return np.hypot(*np.diff(np.asarray(points, dtype=float), axis=0).T)


def polyline_length(points) -> float:
    """Euclidean length of a polyline ``[n, 2]`` (0 for fewer than 2 points)."""
    if len(points) < 2:
        return 0.0
    return float(np.sum(segment_lengths(points)))


def arc_lengths(points) -> np.ndarray:
    """Arc length at each vertex, ``[n]``, starting at 0."""
    return np.concatenate([[0.0], np.cumsum(segment_lengths(points))])


def turning_points(points, rtol: float = 1e-9) -> np.ndarray:
    """Indices of the interior vertices where the direction changes.

    Args:
        points: ``[n, 2]`` polyline vertices; consecutive duplicates are ignored.
        rtol: two segments are collinear when ``|cross| <= rtol * |a| |b|`` and they
            point the same way (exact for integer input).

    Returns:
        int ``[t]`` indices into the de-duplicated ``points``.
    """
    pts = drop_repeats(np.asarray(points, dtype=float))
    if len(pts) < 3:
        return np.zeros(0, np.int64)
    d = np.diff(pts, axis=0)
    a, b = d[:-1], d[1:]
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    dot = np.einsum("ij,ij->i", a, b)
    scale = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
    straight = (np.abs(cross) <= rtol * scale) & (dot > 0)
    return np.flatnonzero(~straight) + 1


def _abs_wrapped(dtheta) -> np.ndarray:
    """``|dtheta|`` wrapped to ``[0, pi]``."""
    return np.abs(np.angle(np.exp(1j * dtheta)))


def turn_angles(points) -> np.ndarray:
    """Absolute heading change [rad] at each interior vertex, ``[n - 2]``."""
    diff = np.diff(np.asarray(points, dtype=float), axis=0)
    return _abs_wrapped(np.diff(np.arctan2(*diff.T[::-1])))


def polyline_curvature(xy, headings=None):
    """Arc length and absolute curvature [1/unit] along a polyline.

    Args:
        xy: ``[n, 2]`` points.
        headings: optional ``[n]`` headings [rad] (a trajectory); without them the
            heading is the segment direction (a polyline's curvature is then zero on
            segments and concentrated at the vertices, given as
            ``|turn angle| / (mean adjacent segment length)``).

    Returns:
        ``(s [n - 1], kappa [n - 1])``: arc length at segment ends and curvature.
    """
    ds = segment_lengths(xy)
    s = np.cumsum(ds)
    if headings is None:
        kappa = np.zeros_like(ds)
        mean_len = 0.5 * (ds[1:] + ds[:-1])
        kappa[:-1] = turn_angles(xy) / np.maximum(mean_len, 1e-9)
        return s, kappa
    dth = _abs_wrapped(np.diff(np.asarray(headings, float)))
    return s, np.where(ds > 1e-6, dth / np.maximum(ds, 1e-6), 0.0)
