"""Planar geometry of flat objects on the table: rotations, poses, symmetry (no pydrake).

A planar pose is ``(x, y, yaw)`` in table coordinates (m, m, rad). The relation triples of
report §1.6 (eq. 7) are built from these operations: the pose of one object in the frame of
another (:func:`relative_pose`) and its inverse (:func:`compose`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = [
    "wrap_angle",
    "rotate",
    "compose",
    "relative_pose",
    "placed_outline",
    "outline_radius",
    "symmetry_order",
    "angle_error_modulo",
]

Pose2 = tuple[float, float, float]


def _pose(pose: Sequence[float], name: str) -> np.ndarray:
    p = np.asarray(pose, dtype=float).reshape(-1)
    if p.shape[0] != 3 or not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must be a finite pose (x, y, yaw), got {pose!r}")
    return p


def wrap_angle(angle: float) -> float:
    """``angle`` wrapped into [-π, π)."""
    return float((float(angle) + np.pi) % (2 * np.pi) - np.pi)


def rotate(theta: float, v: np.ndarray) -> np.ndarray:
    """Rotate 2-vectors by ``theta``: ``v`` is (2,) or (2, N) (columns are vectors)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]]) @ np.asarray(v, dtype=float)


def compose(pose: Sequence[float], relative: Sequence[float]) -> Pose2:
    """The pose ``relative`` (x, y, yaw) given in the frame of ``pose``, in table
    coordinates (X_WB = X_WA · X_AB)."""
    a, r = _pose(pose, "pose"), _pose(relative, "relative")
    p = a[:2] + rotate(a[2], r[:2])
    return float(p[0]), float(p[1]), wrap_angle(a[2] + r[2])


def relative_pose(frame: Sequence[float], pose: Sequence[float]) -> Pose2:
    """The pose ``pose`` expressed in the frame of ``frame`` (X_AB = X_WA⁻¹ · X_WB)."""
    a, b = _pose(frame, "frame"), _pose(pose, "pose")
    p = rotate(-a[2], b[:2] - a[:2])
    return float(p[0]), float(p[1]), wrap_angle(b[2] - a[2])


def placed_outline(outline: np.ndarray, pose: Sequence[float]) -> np.ndarray:
    """Vertices (N, 2) of ``outline`` (in the object's frame) placed at ``pose``."""
    p = _pose(pose, "pose")
    o = np.asarray(outline, dtype=float)
    if o.ndim != 2 or o.shape[1] != 2:
        raise ValueError(f"outline must have shape (N, 2), got {o.shape}")
    return rotate(p[2], o.T).T + p[:2]


def outline_radius(outline: np.ndarray) -> float:
    """Largest distance of a vertex from the outline's frame origin (m)."""
    o = np.asarray(outline, dtype=float)
    return float(np.linalg.norm(o, axis=1).max())


def symmetry_order(outline: np.ndarray, tolerance: float = 1e-4) -> int:
    """Largest n ≤ 12 such that turning ``outline`` about its frame origin by 2π/n maps its
    vertices onto themselves (6 for the hexagonal nut, 1 for most shapes)."""
    p = np.asarray(outline, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
        raise ValueError(f"outline must have shape (N >= 3, 2), got {p.shape}")
    for n in range(12, 1, -1):
        q = rotate(2 * np.pi / n, p.T).T
        if np.all(np.min(np.linalg.norm(q[:, None] - p[None], axis=2), axis=1) < tolerance):
            return n
    return 1


def angle_error_modulo(measured: float, wanted: float, order: int = 1) -> float:
    """|measured − wanted| in radians, modulo the symmetry period 2π/``order``."""
    if int(order) < 1:
        raise ValueError(f"order must be >= 1, got {order!r}")
    period = 2 * np.pi / int(order)
    d = (float(measured) - float(wanted) + period / 2) % period - period / 2
    return abs(float(d))
