"""Small vectorised 2-D geometry helpers used by the simulator (numpy only).

All coordinates are in metres in whatever frame the caller uses (the map
frame in the simulator).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = [
    "point_segment_distance",
    "points_segments_distance",
    "polyline_distance",
    "resample_polyline",
    "box_corners",
    "box_edges",
    "segments_cross",
]


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance [m] from point ``p`` (2,) to the segment ``a``-``b``."""
    return float(points_segments_distance(np.asarray(p, float).reshape(1, 2), np.asarray(a, float).reshape(1, 2),
                                          np.asarray(b, float).reshape(1, 2))[0, 0])


def points_segments_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances [m] from every point (N, 2) to every segment ``a[j]``-``b[j]`` (M, 2); shape (N, M)."""
    pts = np.asarray(points, float).reshape(-1, 2)
    a = np.asarray(a, float).reshape(-1, 2)
    b = np.asarray(b, float).reshape(-1, 2)
    if len(a) == 0 or len(pts) == 0:
        return np.full((len(pts), len(a)), np.inf)
    e = b - a  # (M, 2)
    ee = np.einsum("ij,ij->i", e, e)
    ee = np.where(ee > 0.0, ee, 1.0)
    d = pts[:, None, :] - a[None, :, :]  # (N, M, 2)
    t = np.clip(np.einsum("nmk,mk->nm", d, e) / ee, 0.0, 1.0)
    closest = a[None, :, :] + t[:, :, None] * e[None, :, :]
    return np.hypot(pts[:, None, 0] - closest[:, :, 0], pts[:, None, 1] - closest[:, :, 1])


def polyline_distance(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance [m] from every point (N, 2) to a polyline (K, 2), K >= 1; shape (N,)."""
    poly = np.asarray(polyline, float).reshape(-1, 2)
    pts = np.asarray(points, float).reshape(-1, 2)
    if len(poly) == 1:
        return np.hypot(pts[:, 0] - poly[0, 0], pts[:, 1] - poly[0, 1])
    return points_segments_distance(pts, poly[:-1], poly[1:]).min(axis=1)


def resample_polyline(polyline: np.ndarray, step_m: float) -> np.ndarray:
    """Points along a polyline (K, 2) no further than ``step_m`` [m] apart, ends included."""
    poly = np.asarray(polyline, float).reshape(-1, 2)
    out = [poly[:1]]
    for p, q in zip(poly[:-1], poly[1:], strict=True):
        n = max(1, int(np.ceil(np.hypot(*(q - p)) / step_m)))
        s = np.arange(1, n + 1, dtype=float)[:, None] / n
        out.append(p + s * (q - p))
    return np.vstack(out)


def box_corners(center: tuple[float, float], size: tuple[float, float], angle: float) -> np.ndarray:
    """Corners (4, 2) of a rectangle of ``size`` = (width along its x, height) [m] rotated by ``angle`` [rad]."""
    w, h = 0.5 * size[0], 0.5 * size[1]
    local = np.array([[-w, -h], [w, -h], [w, h], [-w, h]])
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    return local @ rot.T + np.asarray(center, float)


def box_edges(center: tuple[float, float], size: tuple[float, float], angle: float) -> tuple[np.ndarray, np.ndarray]:
    """The 4 edges of a rectangle as segment start/end arrays, each (4, 2)."""
    c = box_corners(center, size, angle)
    return c, np.roll(c, -1, axis=0)


def segments_cross(p0: Sequence[float], p1: Sequence[float], a: Sequence[float], b: Sequence[float]) -> bool:
    """True when segment ``p0``-``p1`` intersects segment ``a``-``b`` (touching counts).

    Points are (x, y) pairs (arrays or tuples); the orientations are computed in Python floats (the same
    IEEE operations as on numpy scalars, without their overhead).
    """
    (x0, y0), (x1, y1), (ax, ay), (bx, by) = ((float(q[0]), float(q[1])) for q in (p0, p1, a, b))

    def orient(ux: float, uy: float, vx: float, vy: float, wx: float, wy: float) -> float:
        return (vx - ux) * (wy - uy) - (vy - uy) * (wx - ux)

    d1, d2 = orient(ax, ay, bx, by, x0, y0), orient(ax, ay, bx, by, x1, y1)
    d3, d4 = orient(x0, y0, x1, y1, ax, ay), orient(x0, y0, x1, y1, bx, by)
    return (d1 * d2 <= 0.0) and (d3 * d4 <= 0.0) and not (d1 == d2 == 0.0)
