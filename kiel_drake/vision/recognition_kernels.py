"""Compiled loops behind the rotation refinement of :mod:`kiel_drake.vision.recognition`
(numba).

:func:`refine_rotations` is ``recognition._refine_rotations_numpy`` written as loops and
compiled by numba: the iterated closest points of every (model boundary, object boundary)
pair, rotation only, all pairs in one call. With ten pairs of some hundred points the numpy
version spends most of its time in the overhead of some thirty array operations and a
SciPy k-d tree query per iteration; compiled loops do not have it.

The nearest boundary point is found exactly, as the k-d tree finds it (Euclidean, over
the object's boundary points): each object boundary is sorted once into a uniform grid
(:func:`_build_grid`, cells of about three point spacings), and a query looks at the rings
of cells around its own cell, nearest ring first, until the ring's lower distance bound
exceeds the best squared distance found (:func:`_nearest`). Ties (two boundary points at
exactly the same distance) go to the lowest point index; the k-d tree's choice among ties
is unspecified, but with sub-pixel float coordinates equal distances practically never
occur. The rest is the numpy version step by step: the closest point on the two boundary
segments at the nearest point (the earlier segment on ties), the Gauss–Newton step of the
point-to-line residuals with its sums taken in point order (as ``numpy.bincount``), the
clip to ±0.05 rad, and each pair's own stop (step below the tolerance, no gradient, or the
iteration cap). The tests check the kernel against the numpy version.

Compiled on first use with ``cache=True`` (as :mod:`kiel_drake.vision.turning_kernels`);
when no cache directory is writable the kernels are compiled in memory in every process.
Importing this module imports numba; :mod:`kiel_drake.vision.recognition` imports it only
when the refinement first runs, and uses the numpy version when numba cannot be imported.

Not in the report: an implementation detail of the pose refinement.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from kiel_drake.vision.kernel_cache import jit

__all__ = ["refine_rotations"]

_CELL_SPACINGS = 3.0
"""Grid cell side in mean point spacings of the object boundary."""
_MAX_STEP = 0.05
"""Largest rotation step (rad) of one Gauss–Newton iteration, as the numpy version."""


#: ``numba.njit(cache=True, nogil=True)``, kept where any clone finds it again
#: (:mod:`kiel_drake.vision.kernel_cache`).
_jit = jit


def _inline(fn):
    """``numba.njit(inline="always")``: a helper inlined into the kernel that calls it
    (numba's IR inlining; calls that are not inlined cost more than the search itself)."""
    return numba.njit(inline="always")(fn)


@_jit
def _build_grid(bx, by, lo, hi, perimeter):
    """Uniform grid over the points ``(bx[k], by[k])``, ``lo <= k < hi``.

    Returns ``(x0, y0, inv_h, nx, ny, start, items)``: with ``h = 1 / inv_h``, cell
    ``(ix, iy)`` (flat index ``iy · nx + ix``) covers ``[x0 + ix h, x0 + (ix + 1) h) ×
    [y0 + iy h, y0 + (iy + 1) h)`` and holds the points ``items[start[c]:start[c + 1]]``
    (global indices, increasing).
    """
    n = hi - lo
    x0 = bx[lo]
    y0 = by[lo]
    x1 = x0
    y1 = y0
    for k in range(lo, hi):
        x0 = min(x0, bx[k])
        x1 = max(x1, bx[k])
        y0 = min(y0, by[k])
        y1 = max(y1, by[k])
    h = _CELL_SPACINGS * perimeter / n
    if not h > 0.0:
        h = 1.0
    inv_h = 1.0 / h
    nx = int((x1 - x0) * inv_h) + 1
    ny = int((y1 - y0) * inv_h) + 1
    cap = 4 * n + 64  # keep the grid about as small as the point set
    while nx * ny > cap:
        inv_h /= 1.5
        nx = int((x1 - x0) * inv_h) + 1
        ny = int((y1 - y0) * inv_h) + 1
    cell = np.empty(n, np.int64)
    start = np.zeros(nx * ny + 1, np.int64)
    for k in range(n):  # as the queries find their cells
        ix = min(int(math.floor((bx[lo + k] - x0) * inv_h)), nx - 1)
        iy = min(int(math.floor((by[lo + k] - y0) * inv_h)), ny - 1)
        c = iy * nx + ix
        cell[k] = c
        start[c + 1] += 1
    for c in range(nx * ny):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    items = np.empty(n, np.int64)
    for k in range(n):  # in index order: each cell's points stay increasing
        c = cell[k]
        items[fill[c]] = lo + k
        fill[c] += 1
    return x0, y0, inv_h, nx, ny, start, items


@_inline
def _scan_cell(c, qx, qy, bx, by, start, items, best, best_d2):
    """The nearest of ``(best, best_d2)`` and the points of cell ``c`` (lowest index on
    ties)."""
    for s in range(start[c], start[c + 1]):
        k = items[s]
        dx = qx - bx[k]
        dy = qy - by[k]
        d2 = dx * dx + dy * dy
        if d2 < best_d2 or (d2 == best_d2 and k < best):
            best = k
            best_d2 = d2
    return best, best_d2


@_inline
def _gap(i, f):
    """Distance, in cells, from the coordinate ``f`` (in cells) to cell ``i``."""
    if f < i:
        return i - f
    if f > i + 1:
        return f - (i + 1)
    return 0.0


@_inline
def _nearest(qx, qy, bx, by, x0, y0, inv_h, nx, ny, start, items):
    """Index of the grid point nearest to ``(qx, qy)`` (exact; the lowest index on ties).

    Rings of cells at Chebyshev distance r = r0, r0 + 1, … from the query's cell (r0 the
    first that meets the grid). A point in ring r is at least ``r − 1 + m`` cells away, m
    the distance from the query to the nearest side of its own cell: the search stops when
    that bound exceeds the best distance found, or when the rings have covered the grid.
    Within a ring, a cell farther than the best distance is skipped. The best distance is
    raised by a margin far above rounding (1e-9 cells), so no point at the best distance is
    ever skipped.
    """
    fx = (qx - x0) * inv_h  # the query in cell units
    fy = (qy - y0) * inv_h
    cx = int(math.floor(fx))
    cy = int(math.floor(fy))
    margin = 1e-9
    best = -1
    best_d2 = np.inf
    if 0 <= cx < nx and 0 <= cy < ny:  # its own cell first
        best, best_d2 = _scan_cell(cy * nx + cx, qx, qy, bx, by, start, items, best,
                                   best_d2)
        r = 1
    else:
        r = max(-cx, cx - (nx - 1), -cy, cy - (ny - 1))
    m = min(fx - cx, cx + 1.0 - fx, fy - cy, cy + 1.0 - fy)
    rad = math.sqrt(best_d2) * inv_h + margin  # the best distance in cells, raised
    while True:
        if r - 1 + m > rad:
            break
        iy_lo = max(cy - r, 0)
        iy_hi = min(cy + r, ny - 1)
        ix_lo = max(cx - r, 0)
        ix_hi = min(cx + r, nx - 1)
        for iy in range(iy_lo, iy_hi + 1):
            gy = _gap(iy, fy)
            if gy > rad:
                continue
            full = iy == cy - r or iy == cy + r  # a full row of the ring, or its two ends
            step = 1 if full else 2 * r
            for ix in range(cx - r, cx + r + 1, step):
                if ix < ix_lo or ix > ix_hi:
                    continue
                gx = _gap(ix, fx)
                if gx > rad or gx * gx + gy * gy > rad * rad:
                    continue
                k = best
                best, best_d2 = _scan_cell(iy * nx + ix, qx, qy, bx, by, start, items,
                                           best, best_d2)
                if best != k:
                    rad = math.sqrt(best_d2) * inv_h + margin
        if cx - r <= 0 and cx + r >= nx - 1 and cy - r <= 0 and cy + r >= ny - 1:
            break  # every cell seen
        r += 1
    return best


@_jit
def refine_rotations(a, a_off, a_cen, scale, b, b_off, b_cen, phi0, iterations, tol):
    """Rotations of all pairs refined by iterated closest points, each pair on its own.

    Parameters: ``a`` ``(NA, 2)`` model boundary points ``(u, v)`` (already subsampled),
    pair i's rows ``a_off[i]:a_off[i + 1]``, taken relative to ``a_cen[i]`` (the model's
    centre of area); ``scale`` ``(n,)``; ``b`` ``(NB, 2)`` object boundary points ``(u, v)``
    ordered along the boundary, pair i's rows ``b_off[i]:b_off[i + 1]`` (at least one),
    relative to ``b_cen[i]``; ``phi0`` ``(n,)`` initial rotations (rad, counter-clockwise
    in the y-up frame); ``iterations`` the cap (at least one iteration runs); ``tol`` the
    step tolerance.

    Returns ``(phi, steps)``: the rotations (not wrapped) and the number of iterations each
    pair ran.
    """
    n_pairs = phi0.shape[0]
    nb_all = b.shape[0]
    # object boundaries in the plane frame (y up) and, per segment k (from point k to the
    # next, closed per pair), its direction, unit normal and 1 / length²
    bx = np.empty(nb_all)
    by = np.empty(nb_all)
    for i in range(n_pairs):
        for k in range(b_off[i], b_off[i + 1]):
            bx[k] = b[k, 0] - b_cen[i, 0]
            by[k] = (b[k, 1] - b_cen[i, 1]) * -1.0
    ux = np.empty(nb_all)
    uy = np.empty(nb_all)
    nrx = np.empty(nb_all)
    nry = np.empty(nb_all)
    il2 = np.empty(nb_all)
    phi = phi0.copy()
    steps = np.zeros(n_pairs, np.int64)
    n_iter = max(1, iterations)
    for i in range(n_pairs):
        lo = b_off[i]
        hi = b_off[i + 1]
        perimeter = 0.0
        for k in range(lo, hi):
            k1 = k + 1 if k + 1 < hi else lo
            sx = bx[k1] - bx[k]
            sy = by[k1] - by[k]
            len2 = max(sx * sx + sy * sy, 1e-12)
            inv_len = 1.0 / math.sqrt(len2)
            ux[k] = sx
            uy[k] = sy
            nrx[k] = -sy * inv_len
            nry[k] = sx * inv_len
            il2[k] = 1.0 / len2
            perimeter += len2 * inv_len
        x0, y0, inv_h, nx, ny, start, items = _build_grid(bx, by, lo, hi, perimeter)
        sc = scale[i]
        mcx = a_cen[i, 0]
        mcy = a_cen[i, 1]
        for _ in range(n_iter):
            c = math.cos(phi[i])
            s = math.sin(phi[i])
            num = 0.0
            den = 0.0
            for p in range(a_off[i], a_off[i + 1]):
                px = (a[p, 0] - mcx) * sc
                py = (a[p, 1] - mcy) * -sc
                ax = px * c - py * s  # rotated counter-clockwise by phi
                ay = px * s + py * c
                j = _nearest(ax, ay, bx, by, x0, y0, inv_h, nx, ny, start, items)
                jp = j - 1 if j > lo else hi - 1
                # closest point on the two boundary segments at the nearest point
                rx = ax - bx[jp]
                ry = ay - by[jp]
                t = min(max((rx * ux[jp] + ry * uy[jp]) * il2[jp], 0.0), 1.0)
                dx = rx - t * ux[jp]
                dy = ry - t * uy[jp]
                rx1 = ax - bx[j]
                ry1 = ay - by[j]
                t1 = min(max((rx1 * ux[j] + ry1 * uy[j]) * il2[j], 0.0), 1.0)
                dx1 = rx1 - t1 * ux[j]
                dy1 = ry1 - t1 * uy[j]
                g = jp
                if dx1 * dx1 + dy1 * dy1 < dx * dx + dy * dy:  # the first on ties
                    g = j
                    dx = dx1
                    dy = dy1
                # Gauss-Newton sums of the point-to-line residuals n·(R(φ) a − q)
                r = nrx[g] * dx + nry[g] * dy
                jac = nry[g] * ax - nrx[g] * ay  # n · (J a), J = rot(90°)
                den += jac * jac
                num += jac * r
            steps[i] += 1
            if den <= 0.0:
                break
            dphi = min(max(-num / den, -_MAX_STEP), _MAX_STEP)
            phi[i] += dphi
            if abs(dphi) < tol:
                break
    return phi, steps
