"""Active contour ("snake") of report chapter 2: length and area minimisation.

Implements §2.3–2.4 of Kiel report 9901: two calculation rules that move every snake point
to one of its 8 neighbours (Fig. 7a), iteration after iteration, until the snake energy has
converged:

* §2.3.1 *minimisation of the snake length*: ``P_i`` moves to the neighbour nearest its
  predecessor ``P_{i-1}``. The points rotate round the enclosed objects and the polygon
  tends to their convex hull; gaps of an object assembly are bridged.
* §2.3.2 *minimisation of the polygon area*, eq. 10–13: ``P_i`` moves to the neighbour
  that minimises ``σ·π3(V_triangle_{i-1})``, the signed area of the triangle
  ``(P_{i-1}, P_i, P_{i+1})`` normalised by the polygon orientation ``σ`` of eq. 12. This
  moulds non-convex parts of an object.
* §2.4 the combined use: the length rule first, then the area rule started from its
  result after filling the gaps with equidistant points.

In both rules a move is made only while the grey-level jump stays below ``threshold``;
"edge hits" are counted and a point with ``max_hits`` hits is frozen; an optional maximum
spacing makes the snake insert points.

Hand-written, because no library has them: both calculation rules, hit counting, the
iteration and the sub-pixel refinement. numpy does the vectorised work, OpenCV the filters,
distance transforms and bilinear sampling. (scikit-image's ``active_contour`` is the
gradient-based snake of Kass et al., ref. [16] of the report; a different algorithm, used
only for comparison in ``kiel_drake.benchmarks.snake``.)

What the report leaves open is defined here as follows.

* **Grey-level jump** of a candidate pixel ``c`` (``jump="background"``, default):
  ``|I(c) - b|``, with ``b`` the background level (median grey level under the initial
  points, which lie on the background). Measured against a fixed level the jump cannot
  creep over a blurred border in small steps, and background fluctuations below the
  threshold (the report's "small grey level fluctuations") are ignored.
  ``jump="local"`` is the literal ``|I(c) - I(P_i)|``; ``jump="both"`` demands both.
* **Edge hit**: the point's best (energy-minimising) neighbour is refused by the
  grey-level test and the point cannot move at all in that iteration. A point whose best
  neighbour is refused takes a *detour* if it can: the best other neighbour that still
  lowers its energy (length rule: one that shortens its two segments, or lengthens them
  by at most ``DETOUR_SLACK`` px; area rule: a neighbour 45° off the best move). That is
  how the rotating points slide along an object and pass isolated salt-and-pepper pixels
  ("a snake point can pass by isolated points"); a point held at an edge ``max_hits``
  times is frozen there. (Counting every refused best neighbour instead freezes points
  while they still slide towards a corner.)
* **Iteration order**: the report visits the points one after another (Gauss–Seidel).
  Here one iteration is a red–black sweep: all even-indexed points move at once (their
  neighbours are odd and fixed), then all odd ones (with an odd count the last point gets
  its own pass), vectorised with numpy. Every point sees updated neighbours on one side, as
  in the sequential sweep.
* **Convergence**: no point could move, or the energy (polygon length; ``σ``-signed area)
  improved by less than ``tol`` (relative) during the last ``patience`` iterations. The
  iteration always ends after ``max_iterations``.
* Image coordinates ``(u, v)`` have ``v`` pointing down, so a polygon that is
  counter-clockwise in eq. 12's algebra appears clockwise on screen; the rule only needs
  the sign to be consistent.

Additions beyond the report (each needed for a snake that does not cut through objects on
pixel grids; each can be seen in the code below):

* *segment test*: a move is refused when it would pull one of the point's two polygon
  segments deeper through the object interior (pixels farther than ``SEGMENT_DEPTH`` px
  inside) than before; the length rule otherwise drags segments across objects while the
  points rotate round a corner;
* *no growth*: a point may not leave the initial polygon; small self-intersection loops
  ("ears") are cut out after every iteration;
* *pruning* (length rule): a point left floating on the background, or a reflex point
  resting against an object's corner inside the hull, whose removal does not let the
  polygon cross an object is removed from the result; a floating one that objects reach
  past (its neighbours' chord cuts a corner or an arc) is replaced by the hull of those
  object pixels (OpenCV's convex hull), moved out to the background;
* *sub-pixel refinement* (:func:`refine_subpixel`): after convergence the points sit on
  background pixels just outside the object; each is moved along the local normal to
  where the bilinearly interpolated grey profile crosses the level half way between
  background and object. For the area rule, edge midpoints that refine off the polygon are
  inserted too (the contour then reaches into the inner corners of a notch); for the
  length rule, the deepest point of an edge that cuts an object corner is moved out onto
  the corner and inserted (edges bridging gaps are left alone).
* *corner restoration* (:func:`restore_corners`, area rule): the pixel moves cannot reach
  into a sharp corner, and the refined contour cuts it off: the triangle block's 37° apex
  by 3.5-7 px (seeds 3107-3135 of ``evaluate boundary``; the report's bound is 3 px). Where
  two straight edges of the contour meet across such a chamfer, the chamfer is replaced by
  the two edges' intersection, if the image shows object between the chamfer and that
  point (a rounded corner shows background there and is kept).

The segment test and the pruning use the background-relative jump also when
``jump="local"`` is chosen.

A point can stay held off the convex hull by a corner (its every move would pull a
segment through the object) when neighbouring resting points sit a few pixels off the
object's corners, or when the hull's edge is tangent to an arc between them. The result
step prunes such a point, or wraps it onto the objects that reach past its neighbours'
chord (the length rule on the benchmark's arch rotated by 17°: 11.3 px off the hull
without the wrapping, 2.5 px with it; on rendered assemblies up to 15 px before).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np

from kiel_drake.vision.images import check_image_size

__all__ = [
    "SnakeResult",
    "SnakeStepper",
    "CombinedSnakeStepper",
    "snake",
    "combined_snake",
    "initial_points_around",
    "initial_points_border",
    "check_points",
    "dedupe_closed",
    "resample_closed",
    "refine_subpixel",
    "restore_corners",
    "polygon_length",
    "polygon_signed_area",
    "orientation_sigma",
    "triangle_areas",
]

Rule = Literal["length", "area"]
Jump = Literal["background", "local", "both"]

# 8-neighbourhood of Fig. 7a as (du, dv), in ring order.
_OFFSETS = np.array(
    [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)], dtype=np.int64
)
_RULES = ("length", "area")
_JUMPS = ("background", "local", "both")

#: How much a detour may lengthen a point's two segments (length rule), px.
DETOUR_SLACK = 0.5
#: Depth (px, pixel-centre distance from the nearest admissible pixel) from which an object
#: pixel stops a polygon segment. Resting points sit up to ~1.5 px off an object corner, so
#: segments between them may graze the border; the area rule, which starts close to the
#: object, is held tighter.
SEGMENT_DEPTH = {"length": 2.0, "area": 1.5}
#: Object depth (px) that a pruned point's triangle may not contain.
PRUNE_DEPTH = 4.0
#: Rounds of pruning and wrapping floating points onto the objects (length rule).
WRAP_ROUNDS = 8
#: Connected refused regions smaller than this (px) do not count as an object.
MIN_OBJECT_PIXELS = 9


# --------------------------------------------------------------------------- validation


def _check_image(image: object) -> np.ndarray:
    if not isinstance(image, np.ndarray):
        raise TypeError(f"image must be a numpy array, got {type(image).__name__}")
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim != 2:
        raise ValueError(
            f"image must be a 2-D grey image (v, u), got an array of shape {image.shape}"
        )
    if image.shape[0] < 3 or image.shape[1] < 3:
        raise ValueError(f"image must be at least 3x3 pixels, got shape {image.shape}")
    if image.dtype != np.uint8:
        raise ValueError(f"image must have dtype uint8 (grey levels 0..255), got {image.dtype}")
    check_image_size(image, "image")
    return np.ascontiguousarray(image)


def check_points(points: object, shape: tuple[int, int] | None, name: str) -> np.ndarray:
    """``points`` as a finite (N >= 3, 2) float array of (u, v) rows, inside ``shape`` (rows,
    columns) when given; ``ValueError`` naming ``name`` otherwise."""
    try:
        pts = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be an (N, 2) array of (u, v) floats") from None
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"{name} must have shape (N, 2) of (u, v) rows, got {pts.shape}")
    if pts.shape[0] < 3:
        raise ValueError(f"{name} needs at least 3 points for a closed polygon, got {len(pts)}")
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"{name} contains NaN or infinite coordinates")
    if shape is not None:
        h, w = shape
        bad = (pts[:, 0] < 0) | (pts[:, 0] > w - 1) | (pts[:, 1] < 0) | (pts[:, 1] > h - 1)
        if np.any(bad):
            first = pts[np.argmax(bad)]
            raise ValueError(
                f"{name}: {int(bad.sum())} point(s) outside the image (u in [0, {w - 1}], "
                f"v in [0, {h - 1}]), e.g. ({first[0]:g}, {first[1]:g})"
            )
    return pts


def _check_number(
    value: object,
    name: str,
    *,
    integer: bool = False,
    allow_none: bool = False,
    minimum: float = 0.0,
    inclusive: bool = False,
):
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number, got {type(value).__name__}")
    if integer and float(value) != int(value):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    too_small = value < minimum if inclusive else value <= minimum
    if not np.isfinite(value) or too_small:
        relation = ">=" if inclusive else ">"
        raise ValueError(f"{name} must be finite and {relation} {minimum:g}, got {value!r}")
    return int(value) if integer else float(value)


def _check_callback(callback: object) -> None:
    if callback is not None and not callable(callback):
        raise TypeError(f"callback must be callable, got {type(callback).__name__}")


# ------------------------------------------------------------------- polygon geometry


def _as_polygon(points: object) -> np.ndarray:
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"points must have shape (N, 2) of (u, v) rows, got {pts.shape}")
    return pts


def polygon_length(points: np.ndarray) -> float:
    """Perimeter of the closed polygon, the energy of the length rule (§2.3.1).

    Parameters
    ----------
    points : (N, 2) array_like
        Polygon vertices as (u, v) rows; the polygon is closed implicitly.

    Returns
    -------
    float
        ``Σ_i ||P_{i+1} - P_i||`` with ``P_N = P_0``, in px.
    """
    pts = _as_polygon(points)
    if len(pts) < 2:
        return 0.0
    return float(np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1).sum())


def polygon_signed_area(points: np.ndarray) -> float:
    """Signed polygon area, half of the sum in eq. 12.

    ``½ π3(Σ_{i=0}^{n-2} (P_{i+1} - P_0) × (P_{i+2} - P_0))``, a fan of triangles from
    ``P_0`` (equal to the shoelace formula). Positive for counter-clockwise order in the
    (u, v) algebra, which is clockwise on screen since v points down.

    Parameters
    ----------
    points : (N, 2) array_like
        Polygon vertices (u, v).

    Returns
    -------
    float
        Signed area, px².
    """
    pts = _as_polygon(points)
    if len(pts) < 3:
        return 0.0
    d = pts[1:] - pts[0]
    return 0.5 * float(np.sum(d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]))


def orientation_sigma(points: np.ndarray) -> int:
    """The orientation ``σ`` of eq. 12: the sign of the polygon's (double) signed area.

    Parameters
    ----------
    points : (N, 2) array_like
        Polygon vertices (u, v).

    Returns
    -------
    int
        +1, -1, or 0 for a degenerate polygon.
    """
    return int(np.sign(polygon_signed_area(points)))


def triangle_areas(points: np.ndarray) -> np.ndarray:
    """Signed triangle areas ``π3(V_triangle_i)`` of eq. 10–11 of a closed polygon.

    ``V1_i = P_{i+1} - P_i``, ``V2_i = P_{i+2} - P_i`` and ``π3(V1_i × V2_i) / 2`` for
    every ``i`` (indices cyclic). Times ``σ`` (eq. 12) this is eq. 13, the quantity the
    area rule minimises when it moves ``P_{i+1}``.

    Parameters
    ----------
    points : (N, 2) array_like
        Polygon vertices (u, v), N ≥ 3.

    Returns
    -------
    (N,) ndarray
        Signed areas, px².
    """
    pts = _as_polygon(points)
    if len(pts) < 3:
        raise ValueError(f"points must have at least 3 rows, got {len(pts)}")
    v1 = np.roll(pts, -1, axis=0) - pts
    v2 = np.roll(pts, -2, axis=0) - pts
    return 0.5 * (v1[:, 0] * v2[:, 1] - v1[:, 1] * v2[:, 0])


def dedupe_closed(pts: np.ndarray, eps: float = 1e-9) -> np.ndarray:
    """Remove consecutive (cyclic) duplicate points."""
    if len(pts) == 0:
        return pts
    d = np.linalg.norm(pts - np.roll(pts, 1, axis=0), axis=1)
    keep = d > eps
    if not np.any(keep):
        return pts[:1]
    return pts[keep]


def resample_closed(points: np.ndarray, spacing: float) -> np.ndarray:
    """Equidistant points along a closed polygon (the gap filling of §2.4).

    Parameters
    ----------
    points : (N, 2) array_like
        Polygon vertices (u, v).
    spacing : float
        Wanted distance between successive points along the polygon, px.

    Returns
    -------
    (M, 2) ndarray
        ``M = max(3, round(L / spacing))`` points ``L / M`` apart along the perimeter
        ``L``, starting at the first vertex (the distinct input points if the polygon is
        degenerate).
    """
    spacing = _check_number(spacing, "spacing")
    pts = dedupe_closed(_as_polygon(points))
    if len(pts) < 2:
        return pts.copy()
    closed = np.vstack([pts, pts[:1]])
    seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = cum[-1]
    m = max(3, int(round(total / spacing)))
    t = np.arange(m) * (total / m)
    return np.column_stack([np.interp(t, cum, closed[:, 0]), np.interp(t, cum, closed[:, 1])])


# ------------------------------------------------------------------ initial points


def _rectangle_points(u0: float, v0: float, u1: float, v1: float, spacing: float) -> np.ndarray:
    spacing = _check_number(spacing, "spacing")
    corners = np.array([(u0, v0), (u1, v0), (u1, v1), (u0, v1)], dtype=float)
    return resample_closed(corners, spacing)


def initial_points_border(
    shape: Sequence[int], margin: float = 10.0, spacing: float = 5.0
) -> np.ndarray:
    """Initial snake points on a rectangle ``margin`` px inside the image border.

    For an object whose position is unknown: the snake starts round the whole image. (In
    the report the initial points are set by mouse clicks, §2.6.)

    Parameters
    ----------
    shape : sequence of int
        Image shape ``(height, width)``; further entries are ignored.
    margin : float
        Distance of the rectangle from the image border, px, ≥ 0.
    spacing : float
        Distance between successive points, px (report: 5, §2.4).

    Returns
    -------
    (N, 2) ndarray
        Points (u, v), equidistant along the rectangle.
    """
    if not isinstance(shape, (tuple, list, np.ndarray)) or len(shape) < 2:
        raise TypeError(f"shape must be (height, width), got {shape!r}")
    h, w = int(shape[0]), int(shape[1])
    margin = _check_number(margin, "margin", inclusive=True)
    if w - 1 - 2 * margin <= 0 or h - 1 - 2 * margin <= 0:
        raise ValueError(f"margin {margin} leaves no rectangle inside an image of shape {(h, w)}")
    return _rectangle_points(margin, margin, w - 1 - margin, h - 1 - margin, spacing)


def initial_points_around(
    mask_or_bbox: np.ndarray | Sequence[float],
    margin: float = 40.0,
    spacing: float = 5.0,
    shape: Sequence[int] | None = None,
) -> np.ndarray:
    """Initial snake points on a rectangle ``margin`` px outside an object's bounding box.

    For an object whose rough position is known (a detection, a mask, a user's box).

    Parameters
    ----------
    mask_or_bbox : ndarray or sequence of 4 floats
        A 2-D mask (non-zero on the object; its shape is taken as the image shape), or a
        bounding box ``(u_min, v_min, u_max, v_max)`` in px.
    margin : float
        Distance of the rectangle from the bounding box, px, ≥ 0.
    spacing : float
        Distance between successive points, px.
    shape : sequence of int, optional
        Image shape ``(height, width)``; the rectangle is clipped to it.

    Returns
    -------
    (N, 2) ndarray
        Points (u, v), equidistant along the rectangle.
    """
    arr = np.asarray(mask_or_bbox)
    if arr.ndim == 2:
        vs, us = np.nonzero(arr)
        if len(us) == 0:
            raise ValueError("mask_or_bbox: the mask is empty (no object pixel)")
        u0, v0, u1, v1 = float(us.min()), float(vs.min()), float(us.max()), float(vs.max())
        shape = arr.shape
    elif arr.ndim == 1 and arr.shape[0] == 4 and np.issubdtype(arr.dtype, np.number):
        u0, v0, u1, v1 = (float(x) for x in arr)
        if not (np.all(np.isfinite(arr)) and u1 >= u0 and v1 >= v0):
            raise ValueError(f"bbox must be (u_min, v_min, u_max, v_max), got {tuple(arr)}")
    else:
        raise ValueError(
            f"mask_or_bbox must be a 2-D mask or a bbox of 4 numbers, got shape {arr.shape}"
        )
    margin = _check_number(margin, "margin", inclusive=True)
    u0, v0, u1, v1 = u0 - margin, v0 - margin, u1 + margin, v1 + margin
    if shape is not None:
        h, w = int(shape[0]), int(shape[1])
        u0, v0 = max(u0, 0.0), max(v0, 0.0)
        u1, v1 = min(u1, w - 1.0), min(v1, h - 1.0)
        if u1 <= u0 or v1 <= v0:
            raise ValueError(f"the box lies outside an image of shape {(h, w)}")
    return _rectangle_points(u0, v0, u1, v1, spacing)


# ----------------------------------------------------------------------- result


@dataclass(frozen=True)
class SnakeResult:
    """Outcome of a snake run.

    Attributes
    ----------
    points : (N, 2) ndarray
        Final contour (u, v), consecutive duplicates removed, sub-pixel refined unless
        refinement was switched off. When ``found`` is False these are the last points.
    iterations : int
        Iterations performed (both phases for :func:`combined_snake`).
    energy : ndarray
        Energy after every iteration: length (px) for the length rule, |area| (px²) for
        the area rule; for :func:`combined_snake` the length phase, then the area phase.
    converged : bool
        True when the energy converged before ``max_iterations``.
    found : bool
        False for "no boundary found": no object inside the initial polygon, or the
        snake collapsed (area below ``min_area``) or never met an edge.
    message : str
        Human-readable summary.
    rule : str
        ``"length"``, ``"area"`` or ``"combined"``.
    hits : ndarray
        Edge hits of the final pixel points.
    pixel_points : ndarray
        Final pixel positions before pruning and refinement (may contain duplicates).
    """

    points: np.ndarray
    iterations: int
    energy: np.ndarray
    converged: bool
    found: bool
    message: str = ""
    rule: str = "length"
    hits: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    pixel_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


# ----------------------------------------------------------------------- stepper


def _auto_iterations(shape: tuple[int, ...]) -> int:
    return int(4 * (shape[0] + shape[1]))


def _estimate_background(image: np.ndarray, pts: np.ndarray) -> float:
    ij = np.rint(pts).astype(np.int64)
    return float(np.median(image[ij[:, 1], ij[:, 0]]))


def _orient(o: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """z-component of (p - o) × (q - o), broadcast over leading axes."""
    return (p[..., 0] - o[..., 0]) * (q[..., 1] - o[..., 1]) - (p[..., 1] - o[..., 1]) * (
        q[..., 0] - o[..., 0]
    )


class SnakeStepper:
    """The iteration of §2.3, advanced a chosen number of iterations at a time.

    Parameters
    ----------
    image : (H, W) uint8 ndarray
        Grey image.
    initial_points : (N, 2) array_like
        Initial points (u, v), N ≥ 3, inside the image, on the background round the
        object. They are rounded to pixels: both rules move on the pixel grid.
    rule : {"length", "area"}
        §2.3.1 length minimisation or §2.3.2 area minimisation (eq. 10–13).
    threshold : float
        Grey-level jump that counts as an edge (report: 20).
    max_hits : int
        Edge hits after which a point is frozen (report: 25).
    max_distance : float or None
        Maximum distance between successive points; points are inserted where it is
        exceeded. None: unlimited (report).
    jump : {"background", "local", "both"}
        Definition of the grey-level jump (module docstring).
    background : float, optional
        Background grey level; default: the median under the initial points.
    tol : float or None
        Relative energy improvement below which the energy counts as converged over
        ``patience`` iterations; None: stop only when no point can move.
    patience : int
        See ``tol``. The length rule has plateaus while chains of points drain into a
        corner, hence the long default.
    max_iterations : int, optional
        Bound on the iterations; default ``4 * (H + W)``. :attr:`done` becomes True when
        it is reached, even without convergence.

    Attributes
    ----------
    points : (N, 2) ndarray of int64
        Current pixel positions (u, v).
    hits : (N,) ndarray of int64
        Edge hits per point.
    iteration : int
        Iterations done.
    energy_history : list of float
        Energy after each iteration.
    converged : bool
        True once converged; further :meth:`step` calls do nothing.
    has_object : bool
        Whether any object (a refused region of at least ``MIN_OBJECT_PIXELS`` px) lies
        inside the initial polygon. If not, the stepper is converged from the start.
    """

    def __init__(
        self,
        image: np.ndarray,
        initial_points: np.ndarray,
        rule: Rule = "length",
        threshold: float = 20,
        max_hits: int = 25,
        max_distance: float | None = None,
        *,
        jump: Jump = "background",
        background: float | None = None,
        tol: float | None = 1e-4,
        patience: int = 100,
        max_iterations: int | None = None,
    ) -> None:
        self.image = _check_image(image)
        pts = check_points(initial_points, self.image.shape, "initial_points")
        if rule not in _RULES:
            raise ValueError(f"rule must be one of {_RULES}, got {rule!r}")
        if jump not in _JUMPS:
            raise ValueError(f"jump must be one of {_JUMPS}, got {jump!r}")
        self.rule = rule
        self.jump = jump
        self.threshold = _check_number(threshold, "threshold")
        self.max_hits = _check_number(max_hits, "max_hits", integer=True)
        self.max_distance = _check_number(
            max_distance, "max_distance", allow_none=True, minimum=1.5, inclusive=True
        )
        self.tol = _check_number(tol, "tol", allow_none=True, inclusive=True)
        self.patience = _check_number(patience, "patience", integer=True)
        if max_iterations is None:
            max_iterations = _auto_iterations(self.image.shape)
        self.max_iterations = _check_number(max_iterations, "max_iterations", integer=True)
        if background is None:
            background = _estimate_background(self.image, pts)
        else:
            background = _check_number(background, "background", minimum=-1e9)
        self.background = float(background)

        h, w = self.image.shape
        self._shape = (h, w)
        self._grey = self.image.astype(np.int16)
        self._passable = np.abs(self._grey - self.background) < self.threshold
        refused = (~self._passable).astype(np.uint8)
        depth = cv2.distanceTransform(refused, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        self._solid = depth > SEGMENT_DEPTH[rule]
        self._deep = depth > PRUNE_DEPTH
        self._clearance = cv2.distanceTransform(
            (~self._solid).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE
        )

        self.points = np.rint(pts).astype(np.int64)
        self.hits = np.zeros(len(self.points), dtype=np.int64)
        # The snake only shrinks: no point may leave the initial polygon (dilated by one
        # pixel). This also bounds any twisted part the area rule would inflate.
        poly = [self.points.reshape(-1, 1, 2).astype(np.int32)]
        region = np.zeros((h, w), np.uint8)
        cv2.fillPoly(region, poly, 1)
        cv2.polylines(region, poly, True, 1)
        self._region = cv2.dilate(region, np.ones((3, 3), np.uint8)) > 0
        inner = (refused & region).astype(np.uint8)
        n_lab, _, stats, _ = cv2.connectedComponentsWithStats(inner, connectivity=8)
        self.has_object = bool(np.any(stats[1:, cv2.CC_STAT_AREA] >= MIN_OBJECT_PIXELS))

        self.iteration = 0
        self.energy_history: list[float] = []
        self.converged = not self.has_object
        self._best_energy = np.inf
        self._best_at = 0
        self._sigma = orientation_sigma(self.points)

    # ------------------------------------------------------------------ energies
    def energy(self) -> float:
        """Current energy: polygon length (§2.3.1) or |signed area| (eq. 12–13)."""
        if self.rule == "length":
            return polygon_length(self.points)
        return float(abs(polygon_signed_area(self.points)))

    @property
    def done(self) -> bool:
        """True when converged or when ``max_iterations`` is reached."""
        return self.converged or self.iteration >= self.max_iterations

    @property
    def frozen(self) -> np.ndarray:
        """Boolean mask of the points that reached ``max_hits``."""
        return self.hits >= self.max_hits

    # ------------------------------------------------------------------ tests
    def _grey_ok(self, cand: np.ndarray, cur: np.ndarray) -> np.ndarray:
        """Grey-level jump below threshold, candidate inside image and initial polygon."""
        h, w = self._shape
        u, v = cand[..., 0], cand[..., 1]
        inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
        uc, vc = np.clip(u, 0, w - 1), np.clip(v, 0, h - 1)
        if self.jump == "background":
            ok = self._passable[vc, uc]
        else:
            g_p = self._grey[cur[:, 1], cur[:, 0]][:, None]
            ok = np.abs(self._grey[vc, uc] - g_p) < self.threshold
            if self.jump == "both":
                ok &= self._passable[vc, uc]
        return ok & inside & self._region[vc, uc]

    def _two_segment_cost(self, a: np.ndarray, c: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Object-interior length of the two segments a→c and c→b, per row."""
        k = len(c)
        both = self._segment_cost(np.vstack([a, c]), np.vstack([c, b]))
        return both[:k] + both[k:]

    def _segment_cost(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Length (px) of each segment a→b (pixel endpoints) inside the object interior,
        sampled about every pixel (the interior is at least 3 px thick); 0 for a free
        segment."""
        k = len(a)
        out = np.zeros(k)
        if k == 0:
            return out
        d = (b - a).astype(float)
        length = np.hypot(d[:, 0], d[:, 1])
        # a segment inside the union of the two object-free discs round its ends is free
        clear = self._clearance[a[:, 1], a[:, 0]] + self._clearance[b[:, 1], b[:, 0]]
        todo = np.nonzero(clear <= length + 1.0)[0]
        if len(todo) == 0:
            return out
        dd = d[todo]
        ns = np.maximum(np.ceil(np.abs(dd).max(axis=1)).astype(np.int64) + 1, 3)
        inner = ns - 2
        seg = np.repeat(np.arange(len(todo)), inner)
        start = np.concatenate([[0], np.cumsum(inner)[:-1]])
        t = (np.arange(len(seg)) - start[seg] + 1) / (ns[seg] - 1)
        s = np.rint(a[todo][seg] + t[:, None] * dd[seg]).astype(np.int64)
        inside = self._solid[s[:, 1], s[:, 0]]
        out[todo] = np.bincount(seg, weights=inside, minlength=len(todo)) * (
            length[todo] / (ns - 1)
        )
        return out

    # ------------------------------------------------------------------ one pass
    def _pass(self, idx: np.ndarray) -> int:
        """Move the points ``idx`` (no two adjacent) once; returns how many moved."""
        pts = self.points
        n = len(pts)
        h, w = self._shape
        cur = pts[idx]
        cand = cur[:, None, :] + _OFFSETS[None, :, :]  # (k, 8, 2)
        prev = pts[(idx - 1) % n].astype(float)
        nxt = pts[(idx + 1) % n].astype(float)
        if self.rule == "length":
            # §2.3.1: distance to the predecessor (squared; same order)
            d = cand - prev[:, None, :]
            e = np.einsum("kij,kij->ki", d, d)
            d0 = cur - prev
            e0 = np.einsum("ij,ij->i", d0, d0)
        else:
            # eq. 13: σ·π3(V_triangle_{i-1}), V1 = P_i - P_{i-1}, V2 = P_{i+1} - P_{i-1}
            chord = nxt - prev
            rel = cand - prev[:, None, :]
            cross = rel[..., 0] * chord[:, None, 1] - rel[..., 1] * chord[:, None, 0]
            e = self._sigma * 0.5 * cross
            rel0 = cur - prev
            e0 = self._sigma * 0.5 * (rel0[:, 0] * chord[:, 1] - rel0[:, 1] * chord[:, 0])
            # Moves parallel to the chord change no area; such ties are broken towards the
            # midpoint of the neighbours, which keeps the points evenly spread.
            mid = 0.5 * (prev + nxt)
            dm = cand - mid[:, None, :]
            e = e + 1e-6 * np.einsum("kij,kij->ki", dm, dm)
            dm0 = cur - mid
            e0 = e0 + 1e-6 * np.einsum("ij,ij->i", dm0, dm0)
        inside = (
            (cand[..., 0] >= 0) & (cand[..., 0] < w) & (cand[..., 1] >= 0) & (cand[..., 1] < h)
        )
        improving = (e < e0[:, None] - 1e-9) & inside
        ok = self._grey_ok(cand, cur)
        rows = np.arange(len(idx))
        best = np.argmin(np.where(inside, e, np.inf), axis=1)
        hit = improving[rows, best] & ~ok[rows, best]  # an edge detected
        active = self.hits[idx] < self.max_hits

        ring = np.arange(8)[None, :]
        is_best = ring == best[:, None]
        allowed = improving & ok
        if self.rule == "length":
            loc = np.linalg.norm(cand - prev[:, None, :], axis=2) + np.linalg.norm(
                cand - nxt[:, None, :], axis=2
            )
            loc0 = np.linalg.norm(cur - prev, axis=1) + np.linalg.norm(cur - nxt, axis=1)
            shorter = loc < loc0[:, None] - 1e-9
            detour = hit[:, None] & (loc <= loc0[:, None] + DETOUR_SLACK)
            allowed &= is_best | shorter | detour
        else:
            off = (ring - best[:, None]) % 8
            allowed &= is_best | (hit[:, None] & ((off == 1) | (off == 7)))
        e_ok = np.where(allowed, e, np.inf)
        order = np.argsort(e_ok, axis=1)
        rank = np.zeros(len(idx), dtype=np.int64)
        choice = order[:, 0].copy()
        move = np.isfinite(e_ok[rows, choice]) & active

        # Segment test: the two new segments may not run deeper through an object than
        # the old ones; a refused candidate gives way to the next allowed one.
        a_all, b_all = pts[(idx - 1) % n], pts[(idx + 1) % n]
        old_cost = np.full(len(idx), np.nan)
        todo = np.nonzero(move)[0]
        while len(todo):
            c = cand[todo, choice[todo]]
            cost = self._two_segment_cost(a_all[todo], c, b_all[todo])
            bad = cost > 0
            if not np.any(bad):
                break
            sel, cost = todo[bad], cost[bad]
            need = sel[np.isnan(old_cost[sel])]
            if len(need):
                old_cost[need] = self._two_segment_cost(a_all[need], cur[need], b_all[need])
            worse = cost > old_cost[sel] + 1e-9
            sel = sel[worse]
            rank[sel] += 1
            exhausted = rank[sel] >= 8
            move[sel[exhausted]] = False
            sel = sel[~exhausted]
            choice[sel] = order[sel, rank[sel]]
            still = np.isfinite(e_ok[sel, choice[sel]])
            move[sel[~still]] = False
            todo = sel[still]

        self.hits[idx] += (hit & active & ~move).astype(np.int64)
        if np.any(move):
            pts[idx[move]] = cand[rows[move], choice[move]]
        return int(move.sum())

    def _insert_points(self) -> int:
        """Insert points where successive points are farther apart than max_distance."""
        if self.max_distance is None:
            return 0
        pts = self.points
        nxt = np.roll(pts, -1, axis=0)
        dist = np.linalg.norm(nxt - pts, axis=1)
        extra = np.where(dist > self.max_distance, np.ceil(dist / self.max_distance) - 1, 0)
        extra = extra.astype(np.int64)
        if not np.any(extra > 0):
            return 0
        new_pts: list[np.ndarray] = []
        new_hits: list[np.ndarray] = []
        for i in range(len(pts)):
            new_pts.append(pts[i : i + 1])
            new_hits.append(self.hits[i : i + 1])
            k = extra[i]
            if k > 0:
                t = np.arange(1, k + 1)[:, None] / (k + 1)
                ideal = pts[i] + t * (nxt[i] - pts[i])
                ins = self._nearest_passable(ideal)
                new_pts.append(ins)
                new_hits.append(np.zeros(len(ins), dtype=np.int64))
        before = len(pts)
        self.points = np.vstack(new_pts)
        self.hits = np.concatenate(new_hits)
        return len(self.points) - before

    def _nearest_passable(self, ideal: np.ndarray) -> np.ndarray:
        """Pixels for inserted points: the admissible pixel nearest each ideal position
        within one pixel (points with none are dropped)."""
        h, w = self._shape
        base = np.rint(ideal).astype(np.int64)
        ring = np.vstack([[0, 0], _OFFSETS])
        cand = base[:, None, :] + ring[None, :, :]
        cand[..., 0] = np.clip(cand[..., 0], 0, w - 1)
        cand[..., 1] = np.clip(cand[..., 1], 0, h - 1)
        ok = self._passable[cand[..., 1], cand[..., 0]] & self._region[cand[..., 1], cand[..., 0]]
        dist = np.where(ok, np.linalg.norm(cand - ideal[:, None, :], axis=2), np.inf)
        pick = np.argmin(dist, axis=1)
        rows = np.arange(len(ideal))
        keep = np.isfinite(dist[rows, pick])
        return cand[rows, pick][keep]

    def _remove_loops(self, window: int = 16) -> int:
        """Cut out small self-intersection loops: where segment i properly crosses
        segment i+k (2 ≤ k ≤ window), points i+1..i+k are replaced by the crossing."""
        pts = self.points
        n = len(pts)
        wnd = min(window, (n - 1) // 2 - 1)
        if wnd < 2:
            return 0
        a = pts.astype(float)
        b = np.roll(a, -1, axis=0)
        ks = np.arange(2, wnd + 1)
        j = (np.arange(n)[:, None] + ks[None, :]) % n
        p1, p2, q1, q2 = a[:, None, :], b[:, None, :], a[j], b[j]
        d1, d2 = _orient(p1, p2, q1), _orient(p1, p2, q2)
        d3, d4 = _orient(q1, q2, p1), _orient(q1, q2, p2)
        cross = (d1 * d2 < 0) & (d3 * d4 < 0)
        if not np.any(cross):
            return 0
        h, w = self._shape
        keep = np.ones(n, dtype=bool)
        new_pos = pts.copy()
        new_hits = self.hits.copy()
        touched = np.zeros(n, dtype=bool)
        for i in np.nonzero(cross.any(axis=1))[0]:
            col = int(np.nonzero(cross[i])[0].max())
            kk = int(ks[col])
            loop = (i + 1 + np.arange(kk)) % n
            if touched[i] or touched[loop].any() or touched[(i + kk + 1) % n]:
                continue
            t = d3[i, col] / (d3[i, col] - d4[i, col])
            x = np.rint(a[i] + t * (b[i] - a[i])).astype(np.int64)
            x[0], x[1] = min(max(x[0], 0), w - 1), min(max(x[1], 0), h - 1)
            keep[loop[1:]] = False
            if self._passable[x[1], x[0]]:
                new_pos[loop[0]] = x
            new_hits[loop[0]] = 0
            touched[i] = True
            touched[loop] = True
        self.points = new_pos[keep]
        self.hits = new_hits[keep]
        return 1

    # ------------------------------------------------------------------ stepping
    def step(self, n_iterations: int = 1) -> np.ndarray:
        """Advance up to ``n_iterations`` iterations (fewer once :attr:`done`).

        Parameters
        ----------
        n_iterations : int
            Iterations (sweeps over all points) to perform, ≥ 1.

        Returns
        -------
        (N, 2) ndarray
            A float copy of the current pixel positions (u, v).
        """
        n_iterations = _check_number(n_iterations, "n_iterations", integer=True)
        for _ in range(n_iterations):
            if self.done:
                break
            self._iterate()
        return self.points.astype(float)

    def _iterate(self) -> None:
        n = len(self.points)
        if self.rule == "area":
            self._sigma = orientation_sigma(self.points)  # eq. 12, once per iteration
        moved = 0
        if n >= 3 and not (self.rule == "area" and self._sigma == 0):
            even_end = n - 1 if n % 2 else n
            passes = [np.arange(0, even_end, 2), np.arange(1, n, 2)]
            if n % 2:
                passes.append(np.array([n - 1]))
            for idx in passes:
                moved += self._pass(idx)
        changed = self._remove_loops()
        changed += self._insert_points()
        self.iteration += 1
        energy = self.energy()
        self.energy_history.append(energy)
        if moved == 0 and changed == 0:
            self.converged = True
        elif self.tol is not None:
            best = self._best_energy
            if not np.isfinite(best) or energy < best - self.tol * max(best, 1.0):
                self._best_energy = energy
                self._best_at = self.iteration
            elif self.iteration - self._best_at >= self.patience:
                self.converged = True

    # ------------------------------------------------------------------ result
    def _prune_floating(self, pts: np.ndarray) -> np.ndarray:
        """Remove, or wrap onto the objects, points left floating on the background, and
        remove reflex points resting on an object's corner (length rule).

        A point can be held off the convex hull when every move would pull one of its
        segments across an object corner. Such a point (no object within a few pixels) is
        removed when the triangle it forms with its neighbours holds no deep object
        interior: removing it only shortens the snake. Otherwise objects reach into that
        triangle (a corner or an arc bulging past the chord of the neighbours): the point
        is replaced by the hull of the object pixels in the triangle (the convex hull's
        chain between the two neighbours, on the point's side), each vertex moved out to
        the first background pixel. That is where the length rule's points would come to
        rest if no corner held them off. A reflex point (the polygon turns inwards there)
        can rest against an object's corner inside the hull, its neighbours on the
        objects beyond (an L's end between two objects of an assembly: 16 px off the hull);
        it too is removed when its triangle holds no deep object interior.
        """
        far = SEGMENT_DEPTH[self.rule] + 2.5
        objects = None
        for _ in range(WRAP_ROUNDS):
            changed = False
            i = 0
            while i < len(pts) and len(pts) > 3:
                p = pts[i]
                if self._clearance[p[1], p[0]] <= far and not self._reflex(pts, i):
                    i += 1
                    continue
                tri = np.array([pts[i - 1], p, pts[(i + 1) % len(pts)]])
                (u0, v0), (u1, v1) = tri.min(axis=0), tri.max(axis=0)
                mask = np.zeros((v1 - v0 + 1, u1 - u0 + 1), np.uint8)
                cv2.fillConvexPoly(mask, (tri - [u0, v0]).astype(np.int32), 1)
                inside = mask > 0
                if not np.any(self._deep[v0 : v1 + 1, u0 : u1 + 1] & inside):
                    pts = np.delete(pts, i, axis=0)
                    changed = True
                    continue
                if objects is None:
                    objects = self._object_pixels()
                chain = self._wrap_chain(pts, i, objects[v0 : v1 + 1, u0 : u1 + 1] & inside,
                                         (u0, v0))
                if len(chain) == 0:
                    i += 1
                    continue
                pts = dedupe_closed(np.vstack([pts[:i], chain, pts[i + 1 :]]).astype(float))
                pts = pts.astype(np.int64)
                changed = True
                i += len(chain)
            if not changed or len(pts) <= 3:
                break
        return pts

    @staticmethod
    def _reflex(pts: np.ndarray, i: int) -> bool:
        """Whether point ``i`` is a reflex corner of the polygon (it turns against the
        polygon's orientation): never a vertex of the shortest curve round the objects."""
        a, p, b = pts[i - 1], pts[i], pts[(i + 1) % len(pts)]
        turn = float((p[0] - a[0]) * (b[1] - p[1]) - (p[1] - a[1]) * (b[0] - p[0]))
        return turn * polygon_signed_area(pts.astype(float)) < 0

    def _object_pixels(self) -> np.ndarray:
        """Refused pixels inside the initial polygon in regions of at least
        ``MIN_OBJECT_PIXELS`` (isolated salt-and-pepper pixels are no object)."""
        refused = (~self._passable & self._region).astype(np.uint8)
        _, labels, stats, _ = cv2.connectedComponentsWithStats(refused, connectivity=8)
        big = np.nonzero(stats[:, cv2.CC_STAT_AREA] >= MIN_OBJECT_PIXELS)[0]
        return np.isin(labels, big[big > 0])

    def _wrap_chain(self, pts: np.ndarray, i: int, objects: np.ndarray,
                    origin: tuple[int, int]) -> np.ndarray:
        """Background pixels (K, 2) along the hull of ``objects`` (a window at ``origin``
        over the triangle of point ``i`` and its neighbours), from the predecessor's side
        to the successor's; empty when point ``i`` is no convex corner of the polygon."""
        a, p, b = pts[i - 1], pts[i], pts[(i + 1) % len(pts)]
        turn = float((p[0] - a[0]) * (b[1] - p[1]) - (p[1] - a[1]) * (b[0] - p[0]))
        vs, us = np.nonzero(objects)
        if len(us) == 0 or turn * polygon_signed_area(pts.astype(float)) <= 0:
            return np.zeros((0, 2), np.int64)
        cloud = np.vstack([a, b, np.c_[us + origin[0], vs + origin[1]]]).astype(np.int32)
        hull = cv2.convexHull(cloud.reshape(-1, 1, 2)).reshape(-1, 2).astype(np.int64)
        n = len(hull)
        ia = int(np.nonzero((hull == a).all(axis=1))[0][0])
        ib = int(np.nonzero((hull == b).all(axis=1))[0][0])
        forward = hull[[(ia + k) % n for k in range(1, (ib - ia) % n)]]
        backward = hull[[(ia - k) % n for k in range(1, (ia - ib) % n)]]
        normal = np.array([a[1] - b[1], b[0] - a[0]], dtype=float)
        normal /= max(float(np.linalg.norm(normal)), 1e-12)
        if np.dot(p - a, normal) < 0:
            normal = -normal

        def reach(chain: np.ndarray) -> float:
            return float(((chain - a) @ normal).max()) if len(chain) else -np.inf

        chain = forward if reach(forward) >= reach(backward) else backward
        h, w = self._shape
        out = []
        for c in chain:  # each hull pixel: the first background pixel outwards
            for t in np.arange(1.0, 8.0, 0.5):
                q = np.rint(c + t * normal).astype(np.int64)
                if 0 <= q[0] < w and 0 <= q[1] < h and self._passable[q[1], q[0]]:
                    out.append(q)
                    break
        return np.array(out, dtype=np.int64).reshape(-1, 2)

    def _resting_points(self, pts: np.ndarray) -> int:
        """How many of the pixel points ``pts`` have a refused (object) 8-neighbour."""
        ij = np.rint(pts).astype(np.int64)
        h, w = self._shape
        touching = np.zeros(len(ij), bool)
        for du, dv in _OFFSETS:
            u = np.clip(ij[:, 0] + du, 0, w - 1)
            v = np.clip(ij[:, 1] + dv, 0, h - 1)
            touching |= ~self._passable[v, u]
        return int(np.count_nonzero(touching))

    def result(self, refine: bool = True, min_area: float = 4.0) -> SnakeResult:
        """Package the current state as a :class:`SnakeResult`.

        Parameters
        ----------
        refine : bool
            Apply :func:`refine_subpixel` (an addition to the report); for the area rule
            also insert refined edge midpoints where the polygon cuts a corner.
        min_area : float
            A polygon with a smaller area (px²) counts as collapsed: ``found=False``.
        """
        min_area = _check_number(min_area, "min_area", inclusive=True)
        pix = self.points.astype(float)
        distinct = dedupe_closed(pix)
        if self.rule == "length" and len(distinct) > 3:
            distinct = self._prune_floating(distinct.astype(np.int64)).astype(float)
        area = abs(polygon_signed_area(distinct)) if len(distinct) >= 3 else 0.0
        # (points that slid round a smooth convex object to rest on it may never have had
        # their best neighbour refused: resting against the object is meeting it too)
        any_hit = bool(np.any(self.hits > 0)) or self._resting_points(distinct) >= 3
        found = self.has_object and len(distinct) >= 3 and area >= min_area and any_hit
        if found:
            msg = f"boundary found: {len(distinct)} points, area {area:.1f} px²"
        elif not self.has_object:
            msg = "no boundary found: no object inside the initial polygon"
        elif not any_hit:
            msg = "no boundary found: the snake met no edge"
        else:
            msg = f"no boundary found: the polygon collapsed (area {area:.1f} px²)"
        if self.has_object and not self.converged:
            msg += f"; stopped after {self.iteration} iterations without converging"
        pts = distinct
        if refine and found:
            pts = refine_subpixel(
                self.image,
                distinct,
                background=self.background,
                threshold=self.threshold,
                densify=True if self.rule == "area" else "outward",
            )
            if self.rule == "area":
                pts = restore_corners(self.image, pts, background=self.background,
                                      threshold=self.threshold)
        return SnakeResult(
            points=pts,
            iterations=self.iteration,
            energy=np.asarray(self.energy_history, dtype=float),
            converged=self.converged,
            found=bool(found),
            message=msg,
            rule=self.rule,
            hits=self.hits.copy(),
            pixel_points=pix,
        )


# ------------------------------------------------------------------- sub-pixel step


def _despeckle(image: np.ndarray, threshold: float) -> np.ndarray:
    """Replace isolated extreme pixels (salt and pepper) by their 3×3 median."""
    med = cv2.medianBlur(image, 3)
    ring = np.ones((3, 3), np.uint8)
    ring[1, 1] = 0
    nmax = cv2.dilate(image, ring, borderType=cv2.BORDER_REPLICATE)
    nmin = cv2.erode(image, ring, borderType=cv2.BORDER_REPLICATE)
    img = image.astype(np.int16)
    isolated = ((img > nmax) | (img < nmin)) & (np.abs(img - med.astype(np.int16)) >= threshold)
    out = image.copy()
    out[isolated] = med[isolated]
    return out


class _Refiner:
    """Pre-filtered images for :func:`refine_subpixel`."""

    def __init__(self, image: np.ndarray, background: float, threshold: float) -> None:
        clean = _despeckle(image, threshold)
        self.dist = np.abs(clean.astype(np.float32) - np.float32(background))
        smooth = cv2.GaussianBlur(self.dist, (0, 0), 1.0)
        self.gu = cv2.Sobel(smooth, cv2.CV_32F, 1, 0, ksize=3)
        self.gv = cv2.Sobel(smooth, cv2.CV_32F, 0, 1, ksize=3)
        self.threshold = threshold
        self.shape = image.shape

    def sample(self, pts: np.ndarray) -> np.ndarray:
        """Bilinear samples of the distance-from-background image at points (u, v)."""
        pf = pts.astype(np.float32)
        return cv2.remap(
            self.dist, pf[:, 0:1].copy(), pf[:, 1:2].copy(), cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        ).ravel()

    def __call__(self, pts: np.ndarray, search: float, back: float) -> tuple:
        pf = pts.astype(np.float32)
        mu, mv = pf[:, 0:1].copy(), pf[:, 1:2].copy()
        border = cv2.BORDER_REPLICATE
        g = np.column_stack(
            [
                cv2.remap(self.gu, mu, mv, cv2.INTER_LINEAR, borderMode=border).ravel(),
                cv2.remap(self.gv, mu, mv, cv2.INTER_LINEAR, borderMode=border).ravel(),
            ]
        ).astype(float)
        norm = np.linalg.norm(g, axis=1)
        valid = norm > 1e-3
        nrm = np.zeros_like(g)
        nrm[valid] = g[valid] / norm[valid, None]
        step = 0.05
        t = np.arange(-back, search + 2.0 + 1e-9, step)
        su = (pts[:, None, 0] + t[None, :] * nrm[:, None, 0]).astype(np.float32)
        sv = (pts[:, None, 1] + t[None, :] * nrm[:, None, 1]).astype(np.float32)
        prof = cv2.remap(self.dist, su, sv, cv2.INTER_LINEAR, borderMode=border)
        prof = prof.astype(float)
        peak = prof[:, t >= 0].max(axis=1)
        level = 0.5 * peak
        above = prof >= level[:, None]
        rise = above[:, 1:] & ~above[:, :-1] & (t[None, 1:] <= search)
        has = rise.any(axis=1) & valid & (peak >= self.threshold)
        k = np.argmax(rise, axis=1) + 1
        rows = np.arange(len(pts))
        p1, p0 = prof[rows, k], prof[rows, k - 1]
        frac = np.where(p1 > p0, (level - p0) / np.maximum(p1 - p0, 1e-12), 0.0)
        t_cross = t[k - 1] + frac * step
        out = pts.astype(float).copy()
        out[has] = pts[has] + t_cross[has, None] * nrm[has]
        h, w = self.shape
        out[:, 0] = np.clip(out[:, 0], 0, w - 1)
        out[:, 1] = np.clip(out[:, 1], 0, h - 1)
        return out, has


def _deepest_on_edges(refiner: _Refiner, a: np.ndarray, b: np.ndarray, idx, level):
    """For edges a[idx]→b[idx], the interior sample (1 px steps) deepest in the object,
    for the edges whose deepest sample reaches ``level``."""
    d = b[idx] - a[idx]
    ns = np.maximum(np.ceil(np.abs(d).max(axis=1)).astype(np.int64) + 1, 3)
    inner = ns - 2
    seg = np.repeat(np.arange(len(idx)), inner)
    start = np.concatenate([[0], np.cumsum(inner)[:-1]])
    t = (np.arange(len(seg)) - start[seg] + 1) / (ns[seg] - 1)
    samples = a[idx][seg] + t[:, None] * d[seg]
    depth = refiner.sample(samples)
    order = np.lexsort((-depth, seg))  # per edge, deepest first
    first = order[np.searchsorted(seg[order], np.arange(len(idx)))]
    keep = depth[first] >= level
    return idx[keep], samples[first[keep]]


def refine_subpixel(
    image: np.ndarray,
    points: np.ndarray,
    background: float | None = None,
    threshold: float = 20,
    search: float = 3.0,
    back: float = 1.5,
    densify: bool | str = False,
) -> np.ndarray:
    """Move converged snake points onto the sub-pixel object boundary (not in the report).

    The search direction ``n`` of a point is the gradient of the smoothed
    distance-from-background image ``D = |I - b|``; it points into the object. ``D`` is
    sampled bilinearly along ``p + t n``, ``t ∈ [-back, search]``, and the point moves to
    the first ``t`` where the profile rises through half its maximum over
    ``[0, search + 2]`` (the level half way between background and object; on an
    anti-aliased straight edge that is the edge itself). Points whose profile shows no
    object (maximum below ``threshold``) or no crossing stay. Isolated salt-and-pepper
    pixels are removed first (3×3 median where a pixel is the strict extremum of its
    neighbourhood).

    Parameters
    ----------
    image : (H, W) uint8 ndarray
        Grey image.
    points : (N, 2) array_like
        Snake points (u, v) next to the object.
    background : float, optional
        Background grey level; default the median under the points.
    threshold : float
        Minimum object contrast, grey levels.
    search, back : float
        Search range into the object and backwards, px.
    densify : bool or "outward"
        True: also refine every edge midpoint and insert it where it lands more than
        0.5 px off the polygon (two rounds); this lets a contour reach into concave
        corners. ``"outward"``: only midpoints that lie on the object (an edge cutting a
        corner) are moved out onto the boundary and inserted; edges bridging gaps are
        left alone (for the length rule).

    Returns
    -------
    (M, 2) ndarray
        Refined points (u, v); ``M = N`` unless ``densify``.
    """
    image = _check_image(image)
    pts = _as_polygon(points)
    if len(pts) == 0:
        return pts.copy()
    if not np.all(np.isfinite(pts)):
        raise ValueError("points contains NaN or infinite coordinates")
    threshold = _check_number(threshold, "threshold")
    search = _check_number(search, "search")
    back = _check_number(back, "back", inclusive=True)
    if background is None:
        ij = np.clip(np.rint(pts).astype(np.int64), 0, np.array(image.shape[::-1]) - 1)
        background = float(np.median(image[ij[:, 1], ij[:, 0]]))
    if densify not in (True, False, "outward"):
        raise ValueError(f"densify must be True, False or 'outward', got {densify!r}")
    refiner = _Refiner(image, float(background), threshold)
    out, _ = refiner(pts, search, back)
    if densify is False or len(out) < 3:
        return out
    outward = densify == "outward"
    for _ in range(2):
        nxt = np.roll(out, -1, axis=0)
        seg = nxt - out
        length = np.linalg.norm(seg, axis=1)
        cand = np.nonzero(length > 1.5)[0]
        if len(cand) == 0:
            break
        if outward:
            # the deepest point of each edge on the object, moved out onto the boundary
            cand, mid = _deepest_on_edges(refiner, out, nxt, cand, 0.5 * threshold)
            if len(cand) == 0:
                break
            moved, has = refiner(mid, 0.5, search + back)
        else:
            mid = 0.5 * (out[cand] + nxt[cand])
            moved, has = refiner(mid, search, back)
        normal = np.column_stack([-seg[cand, 1], seg[cand, 0]]) / length[cand, None]
        off = np.abs(np.einsum("ij,ij->i", moved - mid, normal))
        use = has & (off > 0.5)
        if not np.any(use):
            break
        order = np.argsort(np.concatenate([np.arange(len(out)), cand[use] + 0.5]))
        out = np.vstack([out, moved[use]])[order]
    return out


def _line_fit(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Total-least-squares line through ``pts``: centre, unit direction, rms residual."""
    centre = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - centre)
    direction = vt[0]
    normal = np.array([-direction[1], direction[0]])
    return centre, direction, float(np.sqrt(np.mean(((pts - centre) @ normal) ** 2)))


def restore_corners(
    image: np.ndarray,
    points: np.ndarray,
    background: float | None = None,
    threshold: float = 20,
    *,
    epsilon: float = 1.0,
    min_edge: float = 12.0,
    trim: float = 2.0,
    max_rms: float = 0.5,
    max_gap: float = 16.0,
    max_shift: float = 10.0,
    min_turn_deg: float = 25.0,
) -> np.ndarray:
    """Corners the refined contour cut off, restored from the straight edges beside them
    (not in the report; module docstring).

    The contour is simplified (``cv2.approxPolyDP``, ``epsilon`` px). Two edges at least
    ``min_edge`` px long, joined by shorter ones of at most ``max_gap`` px in all (the
    chamfer) and turning by at least ``min_turn_deg``, get a total-least-squares line each
    through their contour points (``trim`` px from their ends left out; rms residual at
    most ``max_rms`` px, else the edge is not straight). Their intersection replaces the
    contour points between the two fitted stretches when it lies within ``max_shift`` px of
    them and, if it lies more than 2 px out, the image shows object between the chamfer
    and it: some bilinear sample of ``|I - background|`` (despeckled, as
    :func:`refine_subpixel` reads it) from 1.5 px beyond the chamfer to 0.5 px short of the
    intersection reaches ``threshold``. On a rounded corner (a fillet) those samples are
    background and the corner is kept. Returns the points with the corners restored (the
    same array's copy when there is none). Hand-written around OpenCV and numpy.
    """
    img = _check_image(image)
    pts = _as_polygon(points)
    n = len(pts)
    if n < 6:
        return pts.copy()
    if background is None:
        ij = np.clip(np.rint(pts).astype(np.int64), 0, np.array(img.shape[::-1]) - 1)
        background = float(np.median(img[ij[:, 1], ij[:, 0]]))
    step = np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)
    simple = cv2.approxPolyDP(pts.astype(np.float32).reshape(-1, 1, 2), float(epsilon), True)
    vertex = sorted({int(np.argmin(np.linalg.norm(pts - v, axis=1)))
                     for v in simple.reshape(-1, 2)})
    m = len(vertex)
    if m < 3:
        return pts.copy()

    def run(i0: int, i1: int) -> np.ndarray:  # contour indices from i0 to i1, forward
        return (i0 + np.arange((i1 - i0) % n + 1)) % n

    edges = [run(vertex[k], vertex[(k + 1) % m]) for k in range(m)]
    lengths = [float(step[e[:-1]].sum()) for e in edges]
    fits = {}
    for k, e in enumerate(edges):
        if lengths[k] < min_edge:
            continue
        along = np.concatenate([[0.0], np.cumsum(step[e[:-1]])])
        inner = e[(along >= trim) & (along <= along[-1] - trim)]
        if len(inner) >= 3:
            centre, direction, rms = _line_fit(pts[inner])
            if rms <= max_rms:
                fits[k] = (inner, centre, direction)
    straight = sorted(fits)
    if len(straight) < 2:
        return pts.copy()
    sample = None
    corners: list[tuple[np.ndarray, np.ndarray]] = []
    for a, b in zip(straight, straight[1:] + straight[:1], strict=True):
        gap = sum(lengths[(a + j) % m] for j in range(1, (b - a) % m))
        if a == b or gap > max_gap:
            continue
        (inner_a, ca, da), (inner_b, cb, db) = fits[a], fits[b]
        ea = pts[edges[a][-1]] - pts[edges[a][0]]
        eb = pts[edges[b][-1]] - pts[edges[b][0]]
        cos_turn = float(np.dot(ea, eb) / (np.linalg.norm(ea) * np.linalg.norm(eb)))
        if np.degrees(np.arccos(np.clip(cos_turn, -1.0, 1.0))) < min_turn_deg:
            continue
        system = np.column_stack([da, -db])
        if abs(np.linalg.det(system)) < 1e-6:
            continue
        corner = ca + np.linalg.solve(system, cb - ca)[0] * da
        chamfer = run(int(inner_a[-1]), int(inner_b[0]))
        nearest = pts[chamfer][np.argmin(np.linalg.norm(pts[chamfer] - corner, axis=1))]
        shift = float(np.linalg.norm(corner - nearest))
        if shift > max_shift:
            continue
        if shift > 2.0:  # a corner this far out must show in the image
            if sample is None:
                sample = _Refiner(img, float(background), float(threshold)).sample
            ahead = (corner - nearest) / shift
            t = np.arange(1.5, shift - 0.5 + 1e-9, 0.25)
            if sample(nearest[None] + t[:, None] * ahead[None]).max() < threshold:
                continue
        corners.append((corner, chamfer))
    if not corners:
        return pts.copy()
    drop = np.zeros(n, bool)
    insert = {}
    for corner, chamfer in corners:
        drop[chamfer[1:-1]] = True
        insert[int(chamfer[0])] = corner
    out = []
    for i in range(n):
        if not drop[i]:
            out.append(pts[i])
        if i in insert:
            out.append(insert[i])
    return np.array(out)


# ------------------------------------------------------------------- entry points


def _snap_to_background(stepper: SnakeStepper, pts: np.ndarray) -> np.ndarray:
    """Round points to pixels; a point on a refused pixel (resampled points land on the
    object where the length-phase polygon grazes a corner) moves to the nearest admissible
    pixel within 6 px."""
    h, w = stepper._shape
    passable = stepper._passable
    ij = np.rint(pts).astype(np.int64)
    ij[:, 0] = np.clip(ij[:, 0], 0, w - 1)
    ij[:, 1] = np.clip(ij[:, 1], 0, h - 1)
    win = np.array([(du, dv) for dv in range(-6, 7) for du in range(-6, 7)], dtype=np.int64)
    for i in np.nonzero(~passable[ij[:, 1], ij[:, 0]])[0]:
        c = ij[i] + win
        c = c[(c[:, 0] >= 0) & (c[:, 0] < w) & (c[:, 1] >= 0) & (c[:, 1] < h)]
        c = c[passable[c[:, 1], c[:, 0]]]
        if len(c):
            ij[i] = c[np.argmin(np.linalg.norm(c - pts[i], axis=1))]
    return ij.astype(float)


class CombinedSnakeStepper:
    """The combined use of §2.4 as a stepper: length phase, gap filling, area phase.

    Same interface as :class:`SnakeStepper` (``step``, ``points``, ``iteration``,
    ``converged``, ``done``, ``result``), so a Drake system can advance either.

    Parameters
    ----------
    image, initial_points, threshold, max_hits, jump, background, tol, patience
        As for :class:`SnakeStepper`.
    max_distance : float or None
        Maximum spacing in the length phase (report: unlimited).
    spacing : float
        Spacing of the equidistant gap filling between the phases (report: 5 px).
    area_max_distance : float or None
        Maximum spacing in the area phase (default 10 px, an addition; see
        :func:`combined_snake`).
    max_iterations : int, optional
        Bound per phase; default ``4 * (H + W)``.

    Attributes
    ----------
    phase : str
        ``"length"`` or ``"area"``.
    length_stepper, area_stepper : SnakeStepper or None
        The two phases (``area_stepper`` is None until the length phase is done).
    """

    def __init__(
        self,
        image: np.ndarray,
        initial_points: np.ndarray,
        threshold: float = 20,
        max_hits: int = 25,
        max_distance: float | None = None,
        spacing: float = 5.0,
        *,
        area_max_distance: float | None = 10.0,
        jump: Jump = "background",
        background: float | None = None,
        tol: float | None = 1e-4,
        patience: int = 100,
        max_iterations: int | None = None,
    ) -> None:
        img = _check_image(image)
        pts = check_points(initial_points, img.shape, "initial_points")
        self.spacing = _check_number(spacing, "spacing")
        self.area_max_distance = _check_number(
            area_max_distance, "area_max_distance", allow_none=True, minimum=1.5, inclusive=True
        )
        if background is None:
            background = _estimate_background(img, pts)
        self._common = dict(
            threshold=threshold,
            max_hits=max_hits,
            jump=jump,
            background=background,
            tol=tol,
            patience=patience,
            max_iterations=max_iterations,
        )
        self.length_stepper = SnakeStepper(
            img, pts, rule="length", max_distance=max_distance, **self._common
        )
        self.area_stepper: SnakeStepper | None = None
        self.phase = "length"
        self._failed: SnakeResult | None = None
        self._length_result: SnakeResult | None = None
        self._advance_phase()

    @property
    def current(self) -> SnakeStepper:
        """The stepper of the running phase."""
        return self.area_stepper if self.area_stepper is not None else self.length_stepper

    @property
    def points(self) -> np.ndarray:
        """Current pixel positions (u, v) of the running phase."""
        return self.current.points

    @property
    def hits(self) -> np.ndarray:
        """Edge hits of the running phase."""
        return self.current.hits

    @property
    def iteration(self) -> int:
        """Iterations of both phases together."""
        n = self.length_stepper.iteration
        return n + (self.area_stepper.iteration if self.area_stepper is not None else 0)

    @property
    def energy_history(self) -> list[float]:
        """Length history, then area history."""
        hist = list(self.length_stepper.energy_history)
        if self.area_stepper is not None:
            hist += self.area_stepper.energy_history
        return hist

    @property
    def converged(self) -> bool:
        """Both phases converged (or the length phase found nothing)."""
        if self._failed is not None:
            return self.length_stepper.converged
        return self.area_stepper is not None and self.area_stepper.converged

    @property
    def done(self) -> bool:
        """True when the area phase is done, or the length phase found nothing."""
        if self._failed is not None:
            return True
        return self.area_stepper is not None and self.area_stepper.done

    def _advance_phase(self) -> None:
        if self.area_stepper is not None or not self.length_stepper.done:
            return
        r1 = self.length_stepper.result(refine=False)
        self._length_result = r1
        if not r1.found:
            self._failed = r1
            return
        filled = _snap_to_background(self.length_stepper, resample_closed(r1.points, self.spacing))
        filled = dedupe_closed(filled)
        if len(filled) < 3:
            filled = r1.points
        self.area_stepper = SnakeStepper(
            self.length_stepper.image,
            filled,
            rule="area",
            max_distance=self.area_max_distance,
            **self._common,
        )
        self.phase = "area"

    def step(self, n_iterations: int = 1) -> np.ndarray:
        """Advance up to ``n_iterations`` iterations across the phases.

        Parameters
        ----------
        n_iterations : int
            Iterations to perform, ≥ 1.

        Returns
        -------
        (N, 2) ndarray
            A float copy of the current pixel positions (u, v).
        """
        n_iterations = _check_number(n_iterations, "n_iterations", integer=True)
        for _ in range(n_iterations):
            if self.done:
                break
            self.current.step(1)
            self._advance_phase()
        return self.points.astype(float)

    def result(self, refine: bool = True, min_area: float = 4.0) -> SnakeResult:
        """Package the current state as a :class:`SnakeResult` with ``rule="combined"``."""
        if self._failed is not None or self.area_stepper is None:
            r1 = self._failed or self.length_stepper.result(refine=False, min_area=min_area)
            found = False if self._failed is not None else r1.found
            return SnakeResult(
                points=r1.points,
                iterations=r1.iterations,
                energy=r1.energy,
                converged=r1.converged and self._failed is not None,
                found=found,
                message="length phase: " + r1.message,
                rule="combined",
                hits=r1.hits,
                pixel_points=r1.pixel_points,
            )
        r2 = self.area_stepper.result(refine=refine, min_area=min_area)
        n1, n2 = self.length_stepper.iteration, self.area_stepper.iteration
        return SnakeResult(
            points=r2.points,
            iterations=n1 + n2,
            energy=np.asarray(self.energy_history, dtype=float),
            converged=self.length_stepper.converged and r2.converged,
            found=r2.found,
            message=f"length phase {n1} it., area phase {n2} it.: " + r2.message,
            rule="combined",
            hits=r2.hits,
            pixel_points=r2.pixel_points,
        )


def _run(stepper, callback) -> None:
    while not stepper.done:
        stepper.step(1)
        if callback is not None:
            callback(stepper.iteration, stepper.points.astype(float))


def snake(
    image: np.ndarray,
    initial_points: np.ndarray,
    rule: Rule = "length",
    threshold: float = 20,
    max_hits: int = 25,
    max_distance: float | None = None,
    max_iterations: int | None = None,
    spacing: float = 5.0,
    callback: Callable[[int, np.ndarray], object] | None = None,
    *,
    jump: Jump = "background",
    background: float | None = None,
    refine: bool = True,
    resample: bool = False,
    tol: float | None = 1e-4,
    patience: int = 100,
) -> SnakeResult:
    """Run one calculation rule of §2.3 until the energy has converged.

    Parameters
    ----------
    image : (H, W) uint8 ndarray
        Grey image (v, u).
    initial_points : (N, 2) array_like
        Initial points (u, v) on the background round the object, N ≥ 3.
    rule : {"length", "area"}
        §2.3.1 (length; tends to the convex hull and bridges gaps) or §2.3.2 (area,
        eq. 10–13; moulds non-convex parts; in the report it starts from the length
        rule's result, see :func:`combined_snake`).
    threshold : float
        Grey-level jump counted as an edge (report: 20).
    max_hits : int
        Edge hits after which a point is frozen (report: 25).
    max_distance : float or None
        Maximum distance between successive points, ≥ 1.5 px (report: unlimited).
    max_iterations : int, optional
        Upper bound on iterations; default ``4 * (H + W)``.
    spacing : float
        Point spacing used when ``resample`` is True (report: 5 px).
    callback : callable, optional
        ``callback(iteration, points)`` after every iteration (points: float copy).
    jump : {"background", "local", "both"}
        Definition of the grey-level jump (module docstring).
    background : float, optional
        Background grey level; default the median under the initial points.
    refine : bool
        Final sub-pixel refinement (:func:`refine_subpixel`; an addition to the report).
    resample : bool
        Resample the initial points equidistantly at ``spacing`` first.
    tol, patience : float or None, int
        Energy convergence test (see :class:`SnakeStepper`).

    Returns
    -------
    SnakeResult
        Final points, iterations, energy history, converged and found flags.
    """
    img = _check_image(image)
    pts = check_points(initial_points, img.shape, "initial_points")
    spacing = _check_number(spacing, "spacing")
    _check_callback(callback)
    if resample:
        pts = resample_closed(pts, spacing)
    stepper = SnakeStepper(
        img,
        pts,
        rule=rule,
        threshold=threshold,
        max_hits=max_hits,
        max_distance=max_distance,
        jump=jump,
        background=background,
        tol=tol,
        patience=patience,
        max_iterations=max_iterations,
    )
    _run(stepper, callback)
    return stepper.result(refine=refine)


def combined_snake(
    image: np.ndarray,
    initial_points: np.ndarray,
    threshold: float = 20,
    max_hits: int = 25,
    max_distance: float | None = None,
    max_iterations: int | None = None,
    spacing: float = 5.0,
    callback: Callable[[int, np.ndarray], object] | None = None,
    *,
    area_max_distance: float | None = 10.0,
    jump: Jump = "background",
    background: float | None = None,
    refine: bool = True,
    tol: float | None = 1e-4,
    patience: int = 100,
) -> SnakeResult:
    """The combined use of §2.4: length rule, equidistant gap filling, then area rule.

    The length rule (§2.3.1) pulls the snake onto the convex part of the border; its
    points are resampled equidistantly at ``spacing`` along the polygon (the report's
    "gap is automatically filled with equidistantly distributed points"), and the area
    rule (§2.3.2, eq. 10–13) then moulds the non-convex parts.

    Parameters
    ----------
    image, initial_points, threshold, max_hits, jump, background, tol, patience
        As for :func:`snake`.
    max_distance : float or None
        Maximum spacing in the length phase (report: unlimited).
    max_iterations : int, optional
        Bound per phase; default ``4 * (H + W)``.
    spacing : float
        Spacing of the equidistant gap filling between the phases (report: 5 px).
    callback : callable, optional
        ``callback(iteration, points)``; iterations counted across both phases.
    area_max_distance : float or None
        Maximum spacing in the area phase, default 10 px (twice the report's spacing; an
        addition): points spread apart as they enter a notch, and inserted points keep the
        polygon from cutting its corners. None: unlimited.
    refine : bool
        Final sub-pixel refinement (an addition to the report).

    Returns
    -------
    SnakeResult
        ``rule="combined"``; ``energy`` holds the length history, then the area history.
    """
    _check_callback(callback)
    stepper = CombinedSnakeStepper(
        image,
        initial_points,
        threshold=threshold,
        max_hits=max_hits,
        max_distance=max_distance,
        spacing=spacing,
        area_max_distance=area_max_distance,
        jump=jump,
        background=background,
        tol=tol,
        patience=patience,
        max_iterations=max_iterations,
    )
    _run(stepper, callback)
    return stepper.result(refine=refine)
