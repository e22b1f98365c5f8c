"""Outlines of the report's flat objects and of distractors (report §1.4, Fig. 9).

Pure-numpy 2D outlines used by the synthetic tests, the recognition benchmark and (extruded
into 3D) the simulated scenes. Every outline is an ``(N, 2)`` float array in **metres**, in a
right-handed y-up frame, **counter-clockwise**, simple (not self-intersecting), and centred
on its **centre of area** (its area centroid is at the origin to rounding).

The report names a triangular block, a half-circle block, an arch (bridge, Fig. 9), a screw
spanner and a screw nut as the objects to arrange; their sizes are not given, the ones below
are chosen to be typical table-top parts. The distractors are shapes that must *not* be
recognised as any model; ``mirrored_triangle`` is the mirror image of the scalene
``triangle_block`` (same circularity F_A, different shape), the case §1.4.3 warns about.

Nothing here is an algorithm; it is data written out by hand.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "SHAPES",
    "MODEL_NAMES",
    "DISTRACTOR_NAMES",
    "SYMMETRY_ORDER",
    "polygon_area",
    "polygon_centroid",
    "triangle_block",
    "half_circle_block",
    "arch",
    "screw_spanner",
    "screw_nut",
    "l_bracket",
    "disc_distractor",
    "mirrored_triangle",
    "rectangle_distractor",
]

_MM = 1e-3


def polygon_area(polygon: np.ndarray) -> float:
    """Signed area of a polygon (shoelace formula; positive when counter-clockwise, y up).

    Parameters
    ----------
    polygon : numpy.ndarray
        ``(N, 2)`` vertices, ``N ≥ 3``.

    Returns
    -------
    float
        Signed area in the squared units of ``polygon``.
    """
    p = _check(polygon)
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def polygon_centroid(polygon: np.ndarray) -> np.ndarray:
    """Centre of area of a simple polygon (Green's theorem).

    Parameters
    ----------
    polygon : numpy.ndarray
        ``(N, 2)`` vertices of a simple polygon with non-zero area.

    Returns
    -------
    numpy.ndarray
        ``(2,)`` centroid.
    """
    p = _check(polygon)
    x, y = p[:, 0], p[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    a = 0.5 * c.sum()
    if a == 0.0:
        raise ValueError("polygon has zero area; its centroid is undefined")
    return np.array([((x + xn) * c).sum(), ((y + yn) * c).sum()]) / (6.0 * a)


def _check(polygon: np.ndarray) -> np.ndarray:
    p = np.asarray(polygon, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 3:
        raise ValueError(f"expected an (N, 2) polygon with N >= 3, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("polygon contains NaN or infinite values")
    return p


def _finish(points_mm: list | np.ndarray) -> np.ndarray:
    """Metres, counter-clockwise, centred on the centre of area, read-only."""
    p = np.asarray(points_mm, dtype=float) * _MM
    if polygon_area(p) < 0:
        p = p[::-1]
    p = p - polygon_centroid(p)
    p = np.ascontiguousarray(p)
    p.setflags(write=False)
    return p


def _arc(cx: float, cy: float, r: float, a0: float, a1: float, step_deg: float) -> np.ndarray:
    """Points on a circle arc from a0 to a1 (radians, counter-clockwise), both ends included."""
    n = max(1, int(np.ceil(abs(np.degrees(a1 - a0)) / step_deg)))
    a = np.linspace(a0, a1, n + 1)
    return np.column_stack((cx + r * np.cos(a), cy + r * np.sin(a)))


def triangle_block() -> np.ndarray:
    """Right triangle, legs 80 mm (x) and 60 mm (y): scalene, so its mirror image differs."""
    return _finish([[0.0, 0.0], [80.0, 0.0], [0.0, 60.0]])


def half_circle_block() -> np.ndarray:
    """Half disc of radius 45 mm, the arc sampled every 5° (37 arc points)."""
    return _finish(_arc(0.0, 0.0, 45.0, 0.0, np.pi, 5.0))


def arch() -> np.ndarray:
    """Arch (bridge, Fig. 9): 120 × 70 mm with a 50 mm wide, 35 mm high notch at the bottom."""
    return _finish(
        [
            [-60.0, 0.0],
            [-25.0, 0.0],
            [-25.0, 35.0],
            [25.0, 35.0],
            [25.0, 0.0],
            [60.0, 0.0],
            [60.0, 70.0],
            [-60.0, 70.0],
        ]
    )


def screw_spanner() -> np.ndarray:
    """Open-ended spanner: round head (r 24 mm) with a 12 mm jaw opened at 15°, and a
    22 mm wide handle with a rounded end; 186 mm long overall, 46 vertices."""
    cx, r_head, half_w = -12.0, 24.0, 11.0
    jaw_dir = np.radians(195.0)  # jaw axis, 15° below the -x axis (asymmetric)
    jaw_half, jaw_bottom = 6.0, 2.0  # half opening; depth: bottom 2 mm past the head centre
    a_join = np.arcsin(half_w / r_head)  # where the handle edges meet the head circle
    reach = np.sqrt(r_head**2 - jaw_half**2)
    a_jaw = np.arctan2(jaw_half, reach)
    d = np.array([np.cos(jaw_dir), np.sin(jaw_dir)])
    n = np.array([-d[1], d[0]])
    c = np.array([cx, 0.0])
    # head arc from the top handle edge, counter-clockwise, to the jaw
    arc1 = _arc(cx, 0.0, r_head, a_join, jaw_dir - a_jaw, 10.0)
    jaw = np.array(
        [
            c + reach * d - jaw_half * n,  # rim, first jaw side (== end of arc1)
            c - jaw_bottom * d - jaw_half * n,
            c - jaw_bottom * d + jaw_half * n,
            c + reach * d + jaw_half * n,  # rim, second jaw side (== start of arc2)
        ]
    )
    arc2 = _arc(cx, 0.0, r_head, jaw_dir + a_jaw, 2.0 * np.pi - a_join, 10.0)
    cap = _arc(139.0, 0.0, half_w, -np.pi / 2, np.pi / 2, 15.0)
    pts = np.vstack((arc1[:-1], jaw[:3], arc2, cap))
    return _finish(pts)


def screw_nut() -> np.ndarray:
    """Hexagon, 30 mm across flats."""
    r = 15.0 / np.cos(np.pi / 6)
    a = np.pi / 6 + np.arange(6) * np.pi / 3
    return _finish(np.column_stack((r * np.cos(a), r * np.sin(a))))


def l_bracket() -> np.ndarray:
    """L shape, 90 × 60 mm outside, 20 mm thick legs (distractor)."""
    return _finish([[0, 0], [90, 0], [90, 20], [20, 20], [20, 60], [0, 60]])


def disc_distractor() -> np.ndarray:
    """Disc of radius 30 mm, sampled every 5° (distractor)."""
    return _finish(_arc(0.0, 0.0, 30.0, 0.0, 2 * np.pi, 5.0)[:-1])


def mirrored_triangle() -> np.ndarray:
    """Mirror image of :func:`triangle_block` (distractor; same F_A, different shape)."""
    p = np.asarray(triangle_block()) / _MM * np.array([-1.0, 1.0])
    return _finish(p)


def rectangle_distractor() -> np.ndarray:
    """Rectangle 100 × 40 mm (distractor)."""
    return _finish([[0, 0], [100, 0], [100, 40], [0, 40]])


SHAPES: dict[str, np.ndarray] = {
    "triangle_block": triangle_block(),
    "half_circle_block": half_circle_block(),
    "arch": arch(),
    "screw_spanner": screw_spanner(),
    "screw_nut": screw_nut(),
    "l_bracket": l_bracket(),
    "disc_distractor": disc_distractor(),
    "mirrored_triangle": mirrored_triangle(),
    "rectangle_distractor": rectangle_distractor(),
}
"""All outlines by name (metres, counter-clockwise, centred on the centre of area)."""

MODEL_NAMES: tuple[str, ...] = (
    "triangle_block",
    "half_circle_block",
    "arch",
    "screw_spanner",
    "screw_nut",
)
"""The objects to be recognised and arranged (report §1.4, Fig. 9)."""

DISTRACTOR_NAMES: tuple[str, ...] = (
    "l_bracket",
    "disc_distractor",
    "mirrored_triangle",
    "rectangle_distractor",
)
"""Objects that must be rejected."""

SYMMETRY_ORDER: dict[str, int] = {
    "triangle_block": 1,
    "half_circle_block": 1,
    "arch": 1,
    "screw_spanner": 1,
    "screw_nut": 6,
    "l_bracket": 1,
    "disc_distractor": 72,
    "mirrored_triangle": 1,
    "rectangle_distractor": 2,
}
"""Order k of each outline's rotational symmetry: a rotation is defined modulo 2π/k."""
