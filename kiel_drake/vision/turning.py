"""Turning functions of polygons and the shape metric of Arkin et al. (report §1.4.2).

Implements §1.4.2 of Kiel report 9901, eq. 1–5: the piecewise constant turning function
``Θ_A`` of a polygon (eq. 5) and the metric

    d2(A, B) = ( min_{t ∈ [0,1], φ ∈ R} ∫_0^1 (Θ_A(s + t) + φ − Θ_B(s))² ds )^(1/2)   (eq. 2)

of Arkin, Chew, Huttenlocher, Kedem and Mitchell, "An efficiently computable metric for
comparing polygonal shapes", IEEE PAMI 13(3), 1991 (the report's reference [15]).

Hand-written, because none of OpenCV, SciPy, scikit-image or Drake has turning functions or
this metric (OpenCV's ``matchShapes`` compares Hu moments, a different and mirror-blind
measure; it is only used as the baseline in the benchmark).

Conventions made precise here
-----------------------------
* A polygon is an ``(N, 2)`` array of ``(x, y)`` vertices in a **right-handed frame, y up**.
  Either orientation is accepted; it is normalised to **counter-clockwise** (interior on the
  left, as §1.4.2 asks) by reversing the vertex order while keeping vertex 0 first.
  Image points ``(u, v)`` (v down) must be passed as ``(u, -v)``;
  :attr:`kiel_drake.vision.contours.FlatObject.plane_polygon` does that.
* ``Θ(s)`` for ``s ∈ [σ_i, σ_{i+1})`` is the direction ``θ_i`` (radians, from the x axis) of
  edge ``i`` (vertex ``i`` → vertex ``i+1``); ``σ_0 = 0`` (the first edge starts at s = 0) and
  ``σ_i`` is the arc length to vertex ``i`` divided by the perimeter. The angles accumulate
  the signed exterior angles, so ``Θ(s + 1) = Θ(s) + 2π`` (the "circulations" of §1.4.2).
* Eq. 3 of the report prints the outer exponent as 2; with eq. 2 it must be 1/2:
  ``d2 = (min_t [h(t) − (α − 2πt)²])^(1/2)``, h and α of eq. 4. This module returns that
  square root.
* :func:`turning_distance` returns the minimising ``shift`` t and ``rotation`` φ:
  ``Θ_A(s + t) + φ ≈ Θ_B(s)``. Rotating polygon A counter-clockwise by ``rotation`` (about
  any point) gives it B's orientation; A's contour point at arc-length fraction ``t`` (from
  A's vertex 0, counter-clockwise) corresponds to B's vertex 0.

The exact minimisation
----------------------
For fixed t the best φ is ``α − 2πt`` (eq. 4), leaving ``g(t) = h(t) − (α − 2πt)²``.
Between two *critical events* — shifts t at which a breakpoint of ``Θ_A(· + t)`` meets a
breakpoint of ``Θ_B``, i.e. ``t ≡ σ^A_i − σ^B_j (mod 1)`` — the integrand of h is a fixed
set of constant strips whose widths change linearly with t, so h is linear there and g is
concave (linear minus a convex parabola). The minimum of g over t is therefore attained at
one of the ``m·n`` events (Arkin et al., §4; checked against a brute-force minimisation in
the tests). When the shifted breakpoint ``i`` of A passes breakpoint ``j`` of B the slope of
h changes by ``2 Δ^A_i Δ^B_j`` (Δ = the jumps of Θ, the exterior angles), so after sorting
the events (O(mn log mn)) h at every event follows from one exact evaluation at t = 0 and
a cumulative sum. The best few events are then re-evaluated exactly, as the variance of
``Θ_A(s + t) − Θ_B(s)`` over the merged strips (numerically stable; strips narrower than
1e-12 of the perimeter, i.e. breakpoints that coincide up to rounding, are given zero
width), and the best is returned. The result is exact up to floating-point rounding.

Speed: compiled with numba
--------------------------
Two 64-vertex polygons take about 0.1 ms (polygons in; 0.05 ms for precomputed
:class:`TurningFunction` objects), against 0.5 ms (0.16 ms) for the same algorithm in
numpy, measured side by side on a shared 2-core machine: the
numpy version is a few hundred small array operations, whose per-call overhead (about 1 µs
each) was most of the time, and no rearrangement of them came near the 0.2 ms target. The
loops therefore live in :mod:`kiel_drake.vision.turning_kernels`, compiled by numba
(kept on disk by :mod:`kiel_drake.vision.kernel_cache`, one folder per user, and
compiled in memory when nothing is writable). Compiling
them took 18–22 s once on that machine under load (loading them from the cache then
takes about 1.5 s per process, a quarter of it importing numba); numba is imported only
when a turning function is first computed. The m·n events
are still sorted by numpy (its vectorised sort beats numba's). The numpy versions stay
(``_clean``, ``_segments_intersect_numpy``, ``_distance_numpy``): they run when numba
cannot be imported, and the tests check the kernels against them.

For matching one polygon against many, the quantities of a :class:`TurningFunction` that
do not depend on the other polygon (jumps, integral, :attr:`TurningFunction.spread`) are
computed once and cached, and :func:`turning_lower_bound` gives a bound
``d2 ≥ |σ_A − σ_B|`` that costs nothing per pair (used by the recogniser to skip models that
cannot be the best; not in the report or in Arkin et al.).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache, cached_property
from types import ModuleType
from typing import Any

import numpy as np

__all__ = [
    "TurningFunction",
    "TurningMatch",
    "clean_polygon",
    "turning_function",
    "turning_functions_batch",
    "turning_distance",
    "turning_lower_bound",
]

TWO_PI = 2.0 * np.pi
_DUPLICATE_TOL = 1e-12  # relative to the polygon's extent
_COLLINEAR_TOL = 1e-10  # |sin| of the angle between successive edges
_SNAP_TOL = 1e-12  # strip width (fraction of the perimeter) treated as zero
_MAX_CANDIDATES = 16
_MAX_COORDINATE = 1e150  # products of two coordinates stay finite
_MIN_EXTENT = 1e-150  # products of two extents stay above the smallest double
_ONE = np.ones(1)
_ZERO = np.zeros(1)


@dataclass(frozen=True, eq=False)
class TurningFunction:
    """Piecewise constant turning function of a polygon (report eq. 5).

    Attributes
    ----------
    breakpoints : numpy.ndarray
        ``(n,)`` supporting points ``σ_i`` in ``[0, 1)``, increasing, ``σ_0 = 0``.
    angles : numpy.ndarray
        ``(n,)`` values ``θ_i`` (radians): ``Θ(s) = θ_i`` on ``[σ_i, σ_{i+1})``; ``θ_0`` is
        the direction of the first edge in ``(-π, π]``, then cumulative turning.
    perimeter : float
        Contour length ``l_O`` of the polygon, in the polygon's units.
    vertices : numpy.ndarray
        ``(n, 2)`` the cleaned, counter-clockwise polygon; edge ``i`` runs from vertex ``i``
        to vertex ``i+1``.
    area : float
        Enclosed area (positive).
    """

    breakpoints: np.ndarray
    angles: np.ndarray
    perimeter: float
    vertices: np.ndarray
    area: float

    @property
    def n(self) -> int:
        """Number of edges (= vertices)."""
        return int(self.breakpoints.shape[0])

    @cached_property
    def jumps(self) -> np.ndarray:
        """Jumps ``Δ_i = Θ(σ_i) − Θ(σ_i⁻)`` (exterior angles at the vertices), summing to 2π.

        Computed once and cached (read-only), like the other derived quantities used by
        :func:`turning_distance`.
        """
        prev = np.concatenate(([self.angles[-1] - TWO_PI], self.angles[:-1]))
        out = self.angles - prev
        out.setflags(write=False)
        return out

    def integral(self) -> float:
        """``∫_0^1 Θ(s) ds`` (used for α of eq. 4)."""
        return self._integral

    @cached_property
    def _integral(self) -> float:
        widths = np.diff(np.concatenate((self.breakpoints, [1.0])))
        return float(np.dot(widths, self.angles))

    @cached_property
    def spread(self) -> float:
        """Standard deviation over s ∈ [0, 1) of the periodic part ``Θ(s) − 2πs``.

        It does not depend on the starting point, and bounds the metric from below:
        ``d2(A, B) ≥ |spread_A − spread_B|`` (see :func:`turning_lower_bound`).
        """
        s0 = self.breakpoints
        s1 = np.concatenate((s0[1:], _ONE))
        w = s1 - s0
        p0 = self.angles - TWO_PI * s0  # Θ(s) − 2πs is linear on each strip
        p1 = self.angles - TWO_PI * s1
        mean = float(np.dot(w, p0 + p1)) / 2.0
        q0, q1 = p0 - mean, p1 - mean
        var = float(np.dot(w, q0 * q0 + q0 * q1 + q1 * q1)) / 3.0
        return float(np.sqrt(max(var, 0.0)))

    @cached_property
    def _left_angles(self) -> np.ndarray:
        """``Θ(σ_i⁻)``: the value just left of each breakpoint."""
        return np.concatenate(([self.angles[-1] - TWO_PI], self.angles[:-1]))

    def __call__(self, s: Any) -> np.ndarray:
        """Evaluate the turning function, extended to all of R by ``Θ(s + 1) = Θ(s) + 2π``.

        Parameters
        ----------
        s : array_like of float
            Arc-length fractions (any real values).

        Returns
        -------
        numpy.ndarray
            ``Θ(s)``, same shape as ``s``.
        """
        s = np.asarray(s, dtype=float)
        if not np.all(np.isfinite(s)):
            raise ValueError("s must be finite")
        k = np.floor(s)
        frac = s - k
        idx = np.searchsorted(self.breakpoints, frac, side="right") - 1
        return self.angles[idx] + TWO_PI * k


@dataclass(frozen=True)
class TurningMatch:
    """Result of :func:`turning_distance`.

    Attributes
    ----------
    distance : float
        ``d2(A, B)`` of eq. 2 (the square root; dimensionless).
    rotation : float
        φ in ``(-π, π]``: rotating A counter-clockwise (y up) by φ gives B's orientation.
    shift : float
        t in ``[0, 1)``: ``Θ_A(s + t) + φ ≈ Θ_B(s)``.
    """

    distance: float
    rotation: float
    shift: float


def _as_points(polygon: Any, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(N, 2)`` finite float vertices, and their per-axis minima and maxima."""
    if isinstance(polygon, TurningFunction):
        raise TypeError(f"{name}: expected a polygon array, got a TurningFunction")
    try:
        pts = np.asarray(polygon)
    except (TypeError, ValueError) as err:  # ragged nested sequences
        raise TypeError(
            f"{name}: expected an (N, 2) float array, got {type(polygon).__name__}"
        ) from err
    if pts.dtype.kind not in "iuf":  # integer or floating
        raise TypeError(f"{name}: expected an (N, 2) numeric array, got dtype {pts.dtype}")
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"{name}: expected an (N, 2) array of vertices, got shape {pts.shape}")
    pts = pts.astype(float)
    lo = hi = np.zeros(2)
    if pts.size:
        # NaN and ±inf propagate into the extremes: one pass each for every check here
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
            raise ValueError(f"{name}: vertices contain NaN or infinite values (coordinates "
                             "not finite)")
        big = max(-float(lo.min()), float(hi.max()))
        if big > _MAX_COORDINATE:
            raise ValueError(
                f"{name}: coordinates too large (up to {big:.3g}; expected "
                f"|x|, |y| <= {_MAX_COORDINATE:.0e}, so that their products stay finite)"
            )
    return pts, lo, hi


def _checked_points(polygon: Any, name: str) -> tuple[np.ndarray, float]:
    """Validated ``(N, 2)`` float vertices, N ≥ 3, not all equal, and their extent."""
    pts, lo, hi = _as_points(polygon, name)
    if pts.shape[0] < 3:
        raise ValueError(f"{name}: expected at least 3 vertices, got {pts.shape[0]}")
    extent = float((hi - lo).max())
    if extent == 0.0:
        raise ValueError(f"{name}: all {pts.shape[0]} vertices coincide")
    if extent < _MIN_EXTENT:
        raise ValueError(f"{name}: the polygon's extent {extent:.3g} is too small to compute "
                         f"with (expected at least {_MIN_EXTENT:.0e})")
    return pts, extent


@cache
def _compiled() -> ModuleType | None:
    """The numba kernels (:mod:`kiel_drake.vision.turning_kernels`), or None without numba."""
    try:
        from kiel_drake.vision import turning_kernels
        from kiel_drake.vision.compiled import ensure_compiled
    except ImportError:  # numba missing or unusable: the numpy versions run
        return None
    ensure_compiled(turning_kernels, _warm_up)  # compiled once per machine, announced
    return turning_kernels


def _warm_up() -> None:
    """Every kernel of :mod:`turning_kernels` compiled: a triangle, a square and a
    regular 12-gon as polygons and as turning functions, one by one and in a batch."""
    tri = np.array([[0.0, 0.0], [2.0, 0.0], [0.5, 1.5]])
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    a = np.linspace(0.0, 2.0 * np.pi, 12, endpoint=False)
    ring = np.c_[np.cos(a), np.sin(a)]
    polygons = np.vstack([tri, square, ring])
    turning_functions_batch(polygons, np.array([0, 3, 7]), np.array([3, 7, 19]), True)
    turning_distance(tri, ring)
    turning_distance(turning_function(square), turning_function(ring))


def _clean_error(status: int, i: int, j: int, name: str) -> ValueError:
    """The error of a failed :func:`_clean`, by the kernels' status code."""
    if status == 1:
        return ValueError(f"{name}: the boundary doubles back on itself at vertex {i} (a 180° "
                          "turn); expected a simple polygon")
    if status == 2:
        return ValueError(
            f"{name}: fewer than 3 distinct, non-collinear vertices (a degenerate polygon)"
        )
    if status == 3:
        return ValueError(f"{name}: edges {i} and {j} intersect or touch; expected a simple "
                          "(non-self-intersecting) polygon")
    return ValueError(f"{name}: the total turning is not 2π; not a simple polygon")


def _segments_intersect(p: np.ndarray, tol: float) -> tuple[int, int] | None:
    """First pair of non-adjacent edges that intersect or touch, else None."""
    kernels = _compiled()
    if kernels is None:
        return _segments_intersect_numpy(p, tol)
    i, j = kernels.first_intersection(np.ascontiguousarray(p, dtype=float), float(tol))
    return None if i < 0 else (int(i), int(j))


def _segments_intersect_numpy(p: np.ndarray, tol: float) -> tuple[int, int] | None:
    """:func:`_segments_intersect` in numpy (vectorised x sweep)."""
    n = p.shape[0]
    if n < 4:
        return None
    a = p
    b = _nxt(p)
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    eps = 1e-12 * (1.0 + float(np.abs(p).max()))
    # broad phase, sweep in x: edges sorted by their left end; edge at sorted position q
    # overlaps the later ones up to the first whose left end is right of its right end
    order = lo[:, 0].argsort(kind="stable")
    lo_x = lo[order, 0]
    end = lo_x.searchsorted(hi[order, 0] + eps, side="right")
    start = np.arange(1, n + 1)
    cnt = np.maximum(end - start, 0)
    total = int(cnt.sum())
    if total == 0:
        return None
    first = np.arange(n).repeat(cnt)
    second = np.arange(total) - (cnt.cumsum() - cnt).repeat(cnt) + start[first]
    i, j = order[first], order[second]
    i, j = np.minimum(i, j), np.maximum(i, j)
    keep = (
        (j - i >= 2)
        & ~((i == 0) & (j == n - 1))
        & (lo[i, 1] <= hi[j, 1] + eps)
        & (lo[j, 1] <= hi[i, 1] + eps)
    )
    i, j = i[keep], j[keep]
    if i.size == 0:
        return None
    rank = (i * n + j).argsort()  # report the first pair in (i, j) order
    i, j = i[rank], j[rank]
    ai, bi, aj, bj = a[i], b[i], a[j], b[j]

    def orient(o, q, r):
        return (q[:, 0] - o[:, 0]) * (r[:, 1] - o[:, 1]) - (q[:, 1] - o[:, 1]) * (r[:, 0] - o[:, 0])

    s1 = _sign(orient(aj, bj, ai), tol)
    s2 = _sign(orient(aj, bj, bi), tol)
    s3 = _sign(orient(ai, bi, aj), tol)
    s4 = _sign(orient(ai, bi, bj), tol)
    hit = (s1 * s2 < 0) & (s3 * s4 < 0)  # proper crossings
    zero = (s1 == 0) | (s2 == 0) | (s3 == 0) | (s4 == 0)
    if zero.any():  # a vertex collinear with the other edge: does it touch it?

        def on_seg(o, q, r):  # r collinear with o-q: inside the bounding box?
            return ((r >= np.minimum(o, q) - eps) & (r <= np.maximum(o, q) + eps)).all(axis=1)

        hit = hit | (
            ((s1 == 0) & on_seg(aj, bj, ai))
            | ((s2 == 0) & on_seg(aj, bj, bi))
            | ((s3 == 0) & on_seg(ai, bi, aj))
            | ((s4 == 0) & on_seg(ai, bi, bj))
        )
    hit = hit.nonzero()[0]
    if hit.size == 0:
        return None
    return int(i[hit[0]]), int(j[hit[0]])


def _nxt(x: np.ndarray) -> np.ndarray:
    """``x[i + 1]`` cyclically (faster than ``np.roll`` for short arrays)."""
    return np.concatenate((x[1:], x[:1]))


def _prv(x: np.ndarray) -> np.ndarray:
    """``x[i - 1]`` cyclically."""
    return np.concatenate((x[-1:], x[:-1]))


def _sign(x: np.ndarray, tol: float) -> np.ndarray:
    return np.sign(x) * (np.abs(x) > tol)


def clean_polygon(polygon: Any, *, name: str = "polygon") -> np.ndarray:
    """Validate a simple polygon and normalise it to counter-clockwise order (§1.4.2).

    Consecutive repeated vertices (also last == first) and collinear middle vertices are
    removed; the result is counter-clockwise in a y-up frame (interior on the left), with the
    original vertex 0 first.

    Parameters
    ----------
    polygon : array_like
        ``(N, 2)`` vertices ``(x, y)``, ``N ≥ 3``, either orientation, simple.
    name : str
        Name used in error messages.

    Returns
    -------
    numpy.ndarray
        ``(n, 2)`` float array, ``3 ≤ n ≤ N``.

    Raises
    ------
    TypeError
        Not a numeric array.
    ValueError
        Wrong shape, NaN/inf, fewer than 3 distinct non-collinear vertices, an edge that
        doubles back (180° turn), or a self-intersecting or self-touching boundary, or
        coordinates too large (above 1e150) or a polygon too small (extent below 1e-150)
        to compute with.
    """
    kernels = _compiled()
    if kernels is None:
        return _clean(polygon, name)[0]
    return _turning_parts(kernels, polygon, name)[0]


def _turning_parts(
    kernels: ModuleType, polygon: Any, name: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
    """Cleaned vertices, breakpoints, angles, perimeter and area, by the numba kernel."""
    pts, extent = _checked_points(polygon, name)
    status, i, j, verts, sigma, angles, perimeter, area = kernels.turning_parts(
        pts, _DUPLICATE_TOL * extent, _COLLINEAR_TOL, extent
    )
    if status:
        raise _clean_error(int(status), int(i), int(j), name)
    return verts, sigma, angles, float(perimeter), float(area)


def _clean(
    polygon: Any, name: str
) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray, float] | None]:
    """:func:`clean_polygon`, and the edge vectors, their lengths, the exterior angles at
    the vertices and twice the area of the result (None when the order had to be
    reversed). The numpy version of the kernel ``turning_kernels.turning_parts``."""
    pts, extent = _checked_points(polygon, name)
    dup_tol = _DUPLICATE_TOL * extent
    while True:
        if pts.shape[0] < 3:
            break
        e_out = _nxt(pts) - pts
        step = np.hypot(e_out[:, 0], e_out[:, 1])
        dup = step <= dup_tol
        if dup.any():
            # drop the second of each repeated pair (vertex i+1 when edge i has zero length)
            pts = pts[~_prv(dup)]
            continue
        e_in = _prv(e_out)
        cross = e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0]
        dot = e_in[:, 0] * e_out[:, 0] + e_in[:, 1] * e_out[:, 1]
        flat = np.abs(cross) <= _COLLINEAR_TOL * step * _prv(step)
        if flat.all():
            break
        spike = flat & (dot < 0)
        if spike.any():
            raise _clean_error(1, int(spike.nonzero()[0][0]), -1, name)
        if not flat.any():
            break
        pts = pts[~flat]
    if pts.shape[0] < 3 or flat.all():
        raise _clean_error(2, -1, -1, name)
    turns = np.arctan2(cross, dot)  # exterior angles
    # turning one way only and by 2π in all: convex, hence simple (no pair test needed)
    convex = ((cross > 0).all() or (cross < 0).all()) and abs(
        abs(float(turns.sum())) - TWO_PI
    ) < 1e-6
    hit = None if convex else _segments_intersect_numpy(pts, tol=1e-12 * extent * extent)
    if hit is not None:
        raise _clean_error(3, hit[0], hit[1], name)
    x, y = pts[:, 0], pts[:, 1]
    area2 = float(np.dot(x, _nxt(y)) - np.dot(_nxt(x), y))
    if area2 < 0:
        return np.ascontiguousarray(np.concatenate((pts[:1], pts[:0:-1]))), None
    return np.ascontiguousarray(pts), (e_out, step, turns, area2)


def turning_function(polygon: Any) -> TurningFunction:
    """Turning function ``Θ_{A,Q}`` of a polygon, piecewise constant (report eq. 5).

    Parameters
    ----------
    polygon : array_like
        ``(N, 2)`` vertices ``(x, y)`` in a y-up frame, either orientation, simple; see
        :func:`clean_polygon` for the checks. Vertex 0 is the starting point Q.

    Returns
    -------
    TurningFunction
        Breakpoints ``σ_i`` (first edge at s = 0), angles ``θ_i``, perimeter ``l_O``.

    Raises
    ------
    TypeError, ValueError
        As :func:`clean_polygon`.
    """
    kernels = _compiled()
    if kernels is not None:
        pts, sigma, angles, perimeter, area = _turning_parts(kernels, polygon, "polygon")
    else:
        pts, sigma, angles, perimeter, area = _turning_parts_numpy(polygon)
    sigma.setflags(write=False)
    angles.setflags(write=False)
    pts.setflags(write=False)
    return TurningFunction(
        breakpoints=sigma, angles=angles, perimeter=perimeter, vertices=pts, area=area
    )


def turning_functions_batch(
    polygons: np.ndarray, starts: np.ndarray, ends: np.ndarray, flip_y: bool
) -> list[TurningFunction | None]:
    """:func:`turning_function` of the polygons ``polygons[starts[k]:ends[k]]`` (one
    ``(M, 2)`` float64 array), their y negated when ``flip_y``, in one kernel call
    (``turning_kernels.turning_parts_batch``): the same results, without the overhead of
    one call each. None where :func:`turning_function` itself is to be called (the checks
    fail: it raises; or numba is missing)."""
    kernels = _compiled()
    if kernels is None:
        return [None] * len(starts)
    status, offsets, verts, sigma, angles, perimeter, area = kernels.turning_parts_batch(
        polygons, starts, ends, flip_y, _DUPLICATE_TOL, _COLLINEAR_TOL, _MIN_EXTENT,
        _MAX_COORDINATE)
    for a in (verts, sigma, angles):
        a.setflags(write=False)
    out: list[TurningFunction | None] = []
    o = offsets.tolist()
    for k, (st, per, ar) in enumerate(zip(status.tolist(), perimeter.tolist(), area.tolist(),
                                          strict=True)):
        if st:
            out.append(None)
            continue
        a, b = o[k], o[k + 1]
        out.append(TurningFunction(breakpoints=sigma[a:b], angles=angles[a:b], perimeter=per,
                                   vertices=verts[a:b], area=ar))
    return out


def _turning_parts_numpy(polygon: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, float,
                                                 float]:
    """:func:`_turning_parts` in numpy."""
    pts, parts = _clean(polygon, "polygon")
    if parts is None:
        edges = _nxt(pts) - pts
        lengths = np.hypot(edges[:, 0], edges[:, 1])
        prev = _prv(edges)
        turns = np.arctan2(
            prev[:, 0] * edges[:, 1] - prev[:, 1] * edges[:, 0],
            prev[:, 0] * edges[:, 0] + prev[:, 1] * edges[:, 1],
        )
        x, y = pts[:, 0], pts[:, 1]
        area = 0.5 * float(np.dot(x, _nxt(y)) - np.dot(_nxt(x), y))
    else:
        edges, lengths, turns, area2 = parts
        area = 0.5 * area2
    perimeter = float(lengths.sum())
    sigma = np.concatenate((_ZERO, lengths[:-1].cumsum() / perimeter))
    theta0 = float(np.arctan2(edges[0, 1], edges[0, 0]))
    angles = theta0 + np.concatenate((_ZERO, turns[1:].cumsum()))
    total = float(turns.sum())
    if abs(total - TWO_PI) > 1e-6:  # pragma: no cover - excluded by clean_polygon
        raise ValueError(f"polygon: total turning {total:.6f} rad, expected 2π; not simple")
    return pts, sigma, angles, perimeter, area


def _as_turning(obj: Any, name: str) -> TurningFunction:
    if isinstance(obj, TurningFunction):
        return obj
    try:
        return turning_function(obj)
    except (TypeError, ValueError) as err:
        msg = str(err)
        if msg.startswith("polygon:"):
            msg = f"{name}:" + msg[len("polygon:"):]
        raise type(err)(msg) from None


def _strip_values(
    a: TurningFunction, b: TurningFunction, ts: np.ndarray, snap: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Widths and values of ``f = Θ_A(s + t) − Θ_B(s)`` on the merged strips, per t.

    Returns arrays of shape ``(K, m + n + 1)``.
    """
    ts = np.asarray(ts, dtype=float).reshape(-1, 1)
    k = ts.shape[0]
    m, n = a.n, b.n
    pa = a.breakpoints - ts  # breakpoints of Θ_A(· + t), wrapped into [0, 1)
    pa += pa < 0.0
    pa -= pa >= 1.0
    br = np.empty((k, m + n + 2))
    br[:, 0] = 0.0
    br[:, 1:m + 1] = pa
    br[:, m + 1:m + n + 1] = b.breakpoints
    br[:, -1] = 1.0
    br[:, 1:].sort(axis=1)
    widths = br[:, 1:] - br[:, :-1]
    mids = 0.5 * (br[:, :-1] + br[:, 1:])
    ua = mids + ts
    wrap = ua >= 1.0
    ua -= wrap
    ia = a.breakpoints.searchsorted(ua.ravel(), side="right") - 1
    ib = b.breakpoints.searchsorted(mids.ravel(), side="right") - 1
    f = a.angles[ia].reshape(mids.shape) + TWO_PI * wrap
    f -= b.angles[ib].reshape(mids.shape)
    if snap:
        widths[widths < _SNAP_TOL] = 0.0
    return widths, f


def _exact_at(
    a: TurningFunction, b: TurningFunction, ts: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``min_φ D2(t, φ)`` (eq. 2) and the minimising φ, evaluated exactly at each t."""
    widths, f = _strip_values(a, b, ts, snap=True)
    total = widths.sum(axis=1)
    mean = (widths * f).sum(axis=1) / total
    var = (widths * (f - mean[:, None]) ** 2).sum(axis=1)
    return np.maximum(var, 0.0), -mean


def _h_at_zero(a: TurningFunction, b: TurningFunction) -> float:
    """``h(0) = ∫_0^1 (Θ_A(s) − Θ_B(s))² ds``, exactly, over the merged strips."""
    sa, sb = a.breakpoints, b.breakpoints
    br = np.concatenate((sa, sb, _ONE))
    br.sort()
    widths = br.copy()
    widths[1:] -= br[:-1]
    mids = br - 0.5 * widths
    f = (
        a.angles[sa.searchsorted(mids, side="right") - 1]
        - b.angles[sb.searchsorted(mids, side="right") - 1]
    )
    return float(np.dot(widths, f * f))


def _event_values(a: TurningFunction, b: TurningFunction) -> tuple[np.ndarray, np.ndarray]:
    """``g(t) = h(t) − (α − 2πt)²`` (eq. 3–4) at all m·n critical events, in O(mn log mn).

    Returns the event shifts (in (0, 1], sorted) and g there.
    """
    sa, ta, da = a.breakpoints, a.angles, a.jumps
    sb, tb, db = b.breakpoints, b.angles, b.jumps
    d = (sa[:, None] - sb[None, :]).ravel()
    t = np.where(d > 0.0, d, d + 1.0)
    delta = (2.0 * da[:, None] * db[None, :]).ravel()
    order = t.argsort()
    ts = t[order]
    ds = delta[order]
    # slope of h just after t = 0: each breakpoint of Θ_A(·+t) moves left and converts a
    # strip of width dt from its left value to its right value.
    j = sb.searchsorted(sa, side="left") - 1
    b_left = np.where(j >= 0, tb[j], tb[-1] - TWO_PI)
    s0 = float(np.dot(da, ta + a._left_angles - 2.0 * b_left))
    h0 = _h_at_zero(a, b)
    slope = ds.cumsum()
    slope[1:] = slope[:-1]
    slope[0] = 0.0
    slope += s0
    dt = ts.copy()
    dt[1:] -= ts[:-1]
    h = h0 + (slope * dt).cumsum()
    alpha = b.integral() - a.integral()
    g = h - (alpha - TWO_PI * ts) ** 2
    return ts, g


def _wrap_angle(phi: float) -> float:
    """Wrap to (−π, π] (Python's float ``%`` is ``numpy.mod``: the remainder of ``fmod``
    moved to the divisor's sign)."""
    w = (phi + math.pi) % TWO_PI - math.pi
    if w <= -math.pi:
        w += TWO_PI
    return w


def turning_distance(poly_a: Any, poly_b: Any) -> TurningMatch:
    """Arkin et al. distance ``d2(A, B)`` of two polygons, with the best shift and rotation.

    Computes eq. 2 exactly (report eq. 2–4, with eq. 3's outer exponent read as 1/2): the
    minimum over all start shifts ``t ∈ [0, 1)`` and rotations ``φ`` of
    ``∫_0^1 (Θ_A(s + t) + φ − Θ_B(s))² ds``, via the critical-event algorithm described in
    the module docstring (O(mn log mn) for m and n vertices).

    Parameters
    ----------
    poly_a, poly_b : array_like or TurningFunction
        ``(N, 2)`` polygons (y-up frame, either orientation, simple) or precomputed
        :class:`TurningFunction` objects.

    Returns
    -------
    TurningMatch
        ``distance`` d2 ≥ 0; ``rotation`` φ in (−π, π] such that rotating A
        counter-clockwise by φ gives B's orientation; ``shift`` t in [0, 1) with
        ``Θ_A(s + t) + φ ≈ Θ_B(s)``.

    Raises
    ------
    TypeError, ValueError
        An argument is not a valid polygon (see :func:`clean_polygon`); the message names
        ``poly_a`` or ``poly_b``.
    """
    a = _as_turning(poly_a, "poly_a")
    b = _as_turning(poly_b, "poly_b")
    kernels = _compiled()
    if kernels is None:
        return _distance_numpy(a, b)
    var, phi, shift = kernels.distance(a.breakpoints, a.angles, b.breakpoints, b.angles,
                                       _MAX_CANDIDATES, _SNAP_TOL)
    return TurningMatch(distance=math.sqrt(var), rotation=_wrap_angle(phi), shift=shift)


def _distance_numpy(a: TurningFunction, b: TurningFunction) -> TurningMatch:
    """:func:`turning_distance` of two turning functions, in numpy."""
    ts, g = _event_values(a, b)
    g_all = np.concatenate((g[-1:], g))  # t = 0 is the same event as t = 1
    t_all = np.concatenate((_ZERO, ts))
    scale = 1.0 + float(np.abs(g_all).max())
    gmin = float(g_all.min())
    close = (g_all <= gmin + 1e-9 * scale).nonzero()[0]
    if close.size > _MAX_CANDIDATES:
        close = close[g_all[close].argsort(kind="stable")[:_MAX_CANDIDATES]]
    cand_t = t_all[close]
    cand_t = np.where(cand_t >= 1.0, 0.0, cand_t)
    var, phi = _exact_at(a, b, cand_t)
    best = int(var.argmin())
    return TurningMatch(
        distance=float(np.sqrt(var[best])),
        rotation=_wrap_angle(float(phi[best])),
        shift=float(cand_t[best]),
    )


def turning_lower_bound(poly_a: Any, poly_b: Any) -> float:
    """A lower bound of ``d2(A, B)`` (eq. 2) that costs O(1) per pair once computed.

    Write ``Θ(s) = 2πs + P(s)`` with ``P`` periodic. For any shift t and rotation φ,
    ``∫ (Θ_A(s + t) + φ − Θ_B(s))² ds`` is at least the variance over s of
    ``P_A(s + t) − P_B(s)``, which is at least ``(σ_A − σ_B)²`` (Cauchy–Schwarz), σ the
    standard deviation of P over a period (:attr:`TurningFunction.spread`, the same for
    every shift). Hence ``d2(A, B) ≥ |σ_A − σ_B|``. Not in the report: used to skip
    models that cannot be the best match without changing the result.

    Parameters
    ----------
    poly_a, poly_b : array_like or TurningFunction
        As for :func:`turning_distance`.

    Returns
    -------
    float
        ``|σ_A − σ_B| ≤ d2(A, B)``.
    """
    a = _as_turning(poly_a, "poly_a")
    b = _as_turning(poly_b, "poly_b")
    return abs(a.spread - b.spread)
