"""Predicates on the outlines of flat objects: simple polygons, overlap and gaps (no pydrake).

A scenario that puts objects on the table must be refused before any simulation when an
outline crosses itself or two objects overlap; a scene generator needs the gap between two
objects (report §2.3.1: the length rule bridges the gaps of an assembly). Outlines are
(N, 2) vertex arrays in any common unit, closed implicitly (the last vertex joins the
first).

Written with numpy (segment crossings, ray casting, point–segment distances): Drake has no
2-D polygon predicates and OpenCV's ``intersectConvexConvex`` handles convex polygons only.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "simple_polygon_problem",
    "is_simple_polygon",
    "segments_cross",
    "points_in_polygon",
    "polygon_gap",
    "polygons_overlap",
]

_EPS = 1e-12


def _vertices(outline: object, name: str) -> np.ndarray:
    p = np.asarray(outline, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"{name} must have shape (N, 2), got {p.shape}")
    if len(p) < 3:
        raise ValueError(f"{name} needs at least 3 vertices, got {len(p)}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must be finite")
    return p


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z of (a − o) × (b − o), broadcast."""
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (
        b[..., 0] - o[..., 0])


def segments_cross(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray,
                   tol: float = 1e-12) -> np.ndarray:
    """Whether segments a0–a1 and b0–b1 share a point (touching counts), broadcast over
    leading axes of the (…, 2) endpoint arrays."""
    d1, d2 = _cross(b0, b1, a0), _cross(b0, b1, a1)
    d3, d4 = _cross(a0, a1, b0), _cross(a0, a1, b1)
    proper = (((d1 > tol) & (d2 < -tol)) | ((d1 < -tol) & (d2 > tol))) & (
        ((d3 > tol) & (d4 < -tol)) | ((d3 < -tol) & (d4 > tol)))

    def on(p, q, r, d):  # r collinear with p–q and inside its bounding box
        lo, hi = np.minimum(p, q) - tol, np.maximum(p, q) + tol
        return (np.abs(d) <= tol) & np.all((r >= lo) & (r <= hi), axis=-1)

    return proper | on(b0, b1, a0, d1) | on(b0, b1, a1, d2) | on(a0, a1, b0, d3) | on(
        a0, a1, b1, d4)


def simple_polygon_problem(outline: object) -> str | None:
    """Why ``outline`` is not a simple polygon (``None`` if it is one): fewer than three
    vertices, non-finite numbers, repeated vertices, no area, or two edges that cross or
    touch (other than neighbours at their shared vertex)."""
    p = np.asarray(outline, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
        return f"needs at least 3 (x, y) vertices, got shape {p.shape}"
    if not np.all(np.isfinite(p)):
        return "has non-finite coordinates"
    scale = max(float(np.abs(p).max()), 1e-9)
    q = np.roll(p, -1, axis=0)
    if np.any(np.linalg.norm(q - p, axis=1) <= 1e-9 * scale):
        return "has a repeated vertex (an edge of zero length)"
    n = len(p)
    i, j = np.triu_indices(n, k=1)
    tol = 1e-12 * scale * scale
    neighbours = (j == i + 1) | ((i == 0) & (j == n - 1))
    hit = segments_cross(p[i], q[i], p[j], q[j], tol)
    # Neighbours always share their common vertex; they must not fold back onto each other.
    shared_only = neighbours & ~_folds(p, q, i, j, n, tol)
    bad = hit & ~shared_only
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        return f"is not a simple polygon: edges {int(i[k])} and {int(j[k])} cross or touch"
    area = 0.5 * float(np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]))
    if abs(area) <= 1e-12 * scale * scale:
        return "has no area"
    return None


def _folds(p, q, i, j, n, tol) -> np.ndarray:
    """Neighbouring edges (i, j) that overlap along a line (the polygon turns back)."""
    first = np.where((i == 0) & (j == n - 1), j, i)  # the edge that ends at the shared vertex
    second = np.where((i == 0) & (j == n - 1), i, j)
    a = q[first] - p[first]
    b = q[second] - p[second]
    collinear = np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]) <= tol
    return collinear & (np.einsum("ij,ij->i", a, b) < 0)


def is_simple_polygon(outline: object) -> bool:
    """Whether ``outline`` is a simple polygon (see :func:`simple_polygon_problem`)."""
    return simple_polygon_problem(outline) is None


def points_in_polygon(points: np.ndarray, outline: np.ndarray) -> np.ndarray:
    """Whether each of ``points`` (M, 2) lies strictly inside ``outline`` (ray casting)."""
    poly = _vertices(outline, "outline")
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    a, b = poly, np.roll(poly, -1, axis=0)
    x, y = pts[:, None, 0], pts[:, None, 1]
    straddles = (a[None, :, 1] > y) != (b[None, :, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[None, :, 0] + (y - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / (
            b[None, :, 1] - a[None, :, 1])
    return (np.sum(straddles & (x < x_cross), axis=1) % 2) == 1


def _point_segments_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.einsum("kij,ij->ki", points[:, None, :] - a[None], ab) / np.maximum(
        np.einsum("ij,ij->i", ab, ab), _EPS)
    closest = a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - closest, axis=2).min(axis=1)


def polygons_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two simple polygons share any point (crossing or touching edges, or one
    inside the other)."""
    pa, pb = _vertices(a, "a"), _vertices(b, "b")
    qa, qb = np.roll(pa, -1, axis=0), np.roll(pb, -1, axis=0)
    if np.any(segments_cross(pa[:, None], qa[:, None], pb[None], qb[None])):
        return True
    return bool(points_in_polygon(pa[:1], pb)[0] or points_in_polygon(pb[:1], pa)[0])


def polygon_gap(a: np.ndarray, b: np.ndarray) -> float:
    """Shortest distance between two simple polygons; 0 when they overlap or touch."""
    pa, pb = _vertices(a, "a"), _vertices(b, "b")
    if polygons_overlap(pa, pb):
        return 0.0
    qa, qb = np.roll(pa, -1, axis=0), np.roll(pb, -1, axis=0)
    return float(min(_point_segments_distance(pa, pb, qb).min(),
                     _point_segments_distance(pb, pa, qa).min()))
