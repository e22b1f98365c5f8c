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
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "TurningFunction",
    "TurningMatch",
    "clean_polygon",
    "turning_function",
    "turning_distance",
]

TWO_PI = 2.0 * np.pi
_DUPLICATE_TOL = 1e-12  # relative to the polygon's extent
_COLLINEAR_TOL = 1e-10  # |sin| of the angle between successive edges
_SNAP_TOL = 1e-12  # strip width (fraction of the perimeter) treated as zero
_MAX_CANDIDATES = 16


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

    @property
    def jumps(self) -> np.ndarray:
        """Jumps ``Δ_i = Θ(σ_i) − Θ(σ_i⁻)`` (exterior angles at the vertices), summing to 2π."""
        prev = np.concatenate(([self.angles[-1] - TWO_PI], self.angles[:-1]))
        return self.angles - prev

    def integral(self) -> float:
        """``∫_0^1 Θ(s) ds`` (used for α of eq. 4)."""
        widths = np.diff(np.concatenate((self.breakpoints, [1.0])))
        return float(np.dot(widths, self.angles))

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


def _as_points(polygon: Any, name: str) -> np.ndarray:
    if isinstance(polygon, TurningFunction):
        raise TypeError(f"{name}: expected a polygon array, got a TurningFunction")
    try:
        pts = np.asarray(polygon)
    except (TypeError, ValueError) as err:  # ragged nested sequences
        raise TypeError(
            f"{name}: expected an (N, 2) float array, got {type(polygon).__name__}"
        ) from err
    if not (np.issubdtype(pts.dtype, np.integer) or np.issubdtype(pts.dtype, np.floating)):
        raise TypeError(f"{name}: expected an (N, 2) numeric array, got dtype {pts.dtype}")
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"{name}: expected an (N, 2) array of vertices, got shape {pts.shape}")
    pts = pts.astype(float)
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"{name}: vertices contain NaN or infinite values")
    return pts


def _segments_intersect(p: np.ndarray, tol: float) -> tuple[int, int] | None:
    """First pair of non-adjacent edges that intersect or touch, else None."""
    n = p.shape[0]
    if n < 4:
        return None
    a = p
    b = _nxt(p)
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    eps = 1e-12 * (1.0 + float(np.max(np.abs(p))))
    overlap = (
        (lo[:, None, 0] <= hi[None, :, 0] + eps)
        & (lo[None, :, 0] <= hi[:, None, 0] + eps)
        & (lo[:, None, 1] <= hi[None, :, 1] + eps)
        & (lo[None, :, 1] <= hi[:, None, 1] + eps)
    )
    overlap = np.triu(overlap, 2)
    overlap[0, n - 1] = False
    i, j = np.nonzero(overlap)
    if i.size == 0:
        return None
    ai, bi, aj, bj = a[i], b[i], a[j], b[j]

    def orient(o, q, r):
        return (q[:, 0] - o[:, 0]) * (r[:, 1] - o[:, 1]) - (q[:, 1] - o[:, 1]) * (r[:, 0] - o[:, 0])

    s1 = _sign(orient(aj, bj, ai), tol)
    s2 = _sign(orient(aj, bj, bi), tol)
    s3 = _sign(orient(ai, bi, aj), tol)
    s4 = _sign(orient(ai, bi, bj), tol)
    proper = (s1 * s2 < 0) & (s3 * s4 < 0)

    def on_seg(o, q, r):  # r collinear with o-q: inside the bounding box?
        return np.all((r >= np.minimum(o, q) - eps) & (r <= np.maximum(o, q) + eps), axis=1)

    touch = (
        ((s1 == 0) & on_seg(aj, bj, ai))
        | ((s2 == 0) & on_seg(aj, bj, bi))
        | ((s3 == 0) & on_seg(ai, bi, aj))
        | ((s4 == 0) & on_seg(ai, bi, bj))
    )
    hit = np.flatnonzero(proper | touch)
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
    return np.where(np.abs(x) <= tol, 0.0, np.sign(x))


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
        doubles back (180° turn), or a self-intersecting or self-touching boundary.
    """
    pts = _as_points(polygon, name)
    if pts.shape[0] < 3:
        raise ValueError(f"{name}: expected at least 3 vertices, got {pts.shape[0]}")
    extent = float(np.max(np.ptp(pts, axis=0)))
    if extent == 0.0:
        raise ValueError(f"{name}: all {pts.shape[0]} vertices coincide")
    dup_tol = _DUPLICATE_TOL * extent
    while True:
        if pts.shape[0] < 3:
            break
        e_out = _nxt(pts) - pts
        step = np.hypot(e_out[:, 0], e_out[:, 1])
        dup = step <= dup_tol
        if np.any(dup):
            # drop the second of each repeated pair (vertex i+1 when edge i has zero length)
            pts = pts[~_prv(dup)]
            continue
        e_in = _prv(e_out)
        cross = e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0]
        dot = e_in[:, 0] * e_out[:, 0] + e_in[:, 1] * e_out[:, 1]
        flat = np.abs(cross) <= _COLLINEAR_TOL * step * _prv(step)
        if np.all(flat):
            break
        spike = flat & (dot < 0)
        if np.any(spike):
            k = int(np.flatnonzero(spike)[0])
            raise ValueError(
                f"{name}: the boundary doubles back on itself at vertex {k} (a 180° turn); "
                "expected a simple polygon"
            )
        if not np.any(flat):
            break
        pts = pts[~flat]
    if pts.shape[0] < 3 or np.all(flat):
        raise ValueError(
            f"{name}: fewer than 3 distinct, non-collinear vertices (a degenerate polygon)"
        )
    hit = _segments_intersect(pts, tol=1e-12 * extent * extent)
    if hit is not None:
        raise ValueError(
            f"{name}: edges {hit[0]} and {hit[1]} intersect or touch; expected a simple "
            "(non-self-intersecting) polygon"
        )
    x, y = pts[:, 0], pts[:, 1]
    area2 = float(np.dot(x, _nxt(y)) - np.dot(_nxt(x), y))
    if area2 < 0:
        pts = np.roll(pts[::-1], 1, axis=0)
    return np.ascontiguousarray(pts)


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
    pts = clean_polygon(polygon)
    edges = _nxt(pts) - pts
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    perimeter = float(lengths.sum())
    sigma = np.concatenate(([0.0], np.cumsum(lengths[:-1]) / perimeter))
    prev = _prv(edges)
    turns = np.arctan2(
        prev[:, 0] * edges[:, 1] - prev[:, 1] * edges[:, 0],
        np.einsum("ij,ij->i", prev, edges),
    )
    theta0 = float(np.arctan2(edges[0, 1], edges[0, 0]))
    angles = theta0 + np.concatenate(([0.0], np.cumsum(turns[1:])))
    total = float(turns.sum())
    if abs(total - TWO_PI) > 1e-6:  # pragma: no cover - excluded by clean_polygon
        raise ValueError(f"polygon: total turning {total:.6f} rad, expected 2π; not simple")
    x, y = pts[:, 0], pts[:, 1]
    area = 0.5 * float(np.dot(x, _nxt(y)) - np.dot(_nxt(x), y))
    sigma.setflags(write=False)
    angles.setflags(write=False)
    pts.setflags(write=False)
    return TurningFunction(
        breakpoints=sigma, angles=angles, perimeter=perimeter, vertices=pts, area=area
    )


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
    ts = np.asarray(ts, dtype=float).reshape(-1)
    k = ts.shape[0]
    pa = a.breakpoints[None, :] - ts[:, None]
    pa = np.where(pa < 0.0, pa + 1.0, pa)
    pa = np.where(pa >= 1.0, pa - 1.0, pa)
    pb = np.broadcast_to(b.breakpoints[None, :], (k, b.n))
    ends = np.broadcast_to(np.array([[1.0]]), (k, 1))
    br = np.sort(np.concatenate((pa, pb, ends), axis=1), axis=1)
    br = np.concatenate((np.zeros((k, 1)), br), axis=1)
    widths = np.diff(br, axis=1)
    mids = 0.5 * (br[:, :-1] + br[:, 1:])
    ua = mids + ts[:, None]
    wrap = ua >= 1.0
    ua = np.where(wrap, ua - 1.0, ua)
    ia = np.searchsorted(a.breakpoints, ua.ravel(), side="right") - 1
    ib = np.searchsorted(b.breakpoints, mids.ravel(), side="right") - 1
    fa = a.angles[ia].reshape(mids.shape) + TWO_PI * wrap
    fb = b.angles[ib].reshape(mids.shape)
    if snap:
        widths = np.where(widths < _SNAP_TOL, 0.0, widths)
    return widths, fa - fb


def _exact_at(
    a: TurningFunction, b: TurningFunction, ts: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``min_φ D2(t, φ)`` (eq. 2) and the minimising φ, evaluated exactly at each t."""
    widths, f = _strip_values(a, b, ts, snap=True)
    total = widths.sum(axis=1)
    mean = (widths * f).sum(axis=1) / total
    var = (widths * (f - mean[:, None]) ** 2).sum(axis=1)
    return np.maximum(var, 0.0), -mean


def _event_values(a: TurningFunction, b: TurningFunction) -> tuple[np.ndarray, np.ndarray]:
    """``g(t) = h(t) − (α − 2πt)²`` (eq. 3–4) at all m·n critical events, in O(mn log mn).

    Returns the event shifts (in (0, 1], sorted) and g there.
    """
    sa, ta, da = a.breakpoints, a.angles, a.jumps
    sb, tb, db = b.breakpoints, b.angles, b.jumps
    d = sa[:, None] - sb[None, :]
    t = np.where(d > 0.0, d, d + 1.0).ravel()
    delta = (2.0 * da[:, None] * db[None, :]).ravel()
    order = np.argsort(t)
    ts = t[order]
    ds = delta[order]
    # slope of h just after t = 0: each breakpoint of Θ_A(·+t) moves left and converts a
    # strip of width dt from its left value to its right value.
    j = np.searchsorted(sb, sa, side="left") - 1
    b_left = np.where(j >= 0, tb[j], tb[-1] - TWO_PI)
    a_left = np.concatenate(([ta[-1] - TWO_PI], ta[:-1]))
    s0 = float(np.sum(da * (ta + a_left - 2.0 * b_left)))
    widths, f = _strip_values(a, b, np.zeros(1), snap=False)
    h0 = float(np.sum(widths * f * f))
    slope = s0 + np.concatenate(([0.0], np.cumsum(ds)[:-1]))
    dt = np.diff(np.concatenate(([0.0], ts)))
    h = h0 + np.cumsum(slope * dt)
    alpha = b.integral() - a.integral()
    g = h - (alpha - TWO_PI * ts) ** 2
    return ts, g


def _wrap_angle(phi: float) -> float:
    """Wrap to (−π, π]."""
    w = float(np.mod(phi + np.pi, TWO_PI) - np.pi)
    if w <= -np.pi:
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
    ts, g = _event_values(a, b)
    g_all = np.concatenate(([g[-1]], g))  # t = 0 is the same event as t = 1
    t_all = np.concatenate(([0.0], ts))
    scale = 1.0 + float(np.max(np.abs(g_all)))
    gmin = float(np.min(g_all))
    close = np.flatnonzero(g_all <= gmin + 1e-9 * scale)
    if close.size > _MAX_CANDIDATES:
        close = close[np.argsort(g_all[close], kind="stable")[:_MAX_CANDIDATES]]
    cand_t = t_all[close]
    cand_t = np.where(cand_t >= 1.0, 0.0, cand_t)
    var, phi = _exact_at(a, b, cand_t)
    best = int(np.argmin(var))
    return TurningMatch(
        distance=float(np.sqrt(var[best])),
        rotation=_wrap_angle(float(phi[best])),
        shift=float(cand_t[best]),
    )
