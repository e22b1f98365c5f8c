"""Compiled loops behind :mod:`kiel_drake.vision.turning` (numba).

The same computations as the numpy functions of :mod:`kiel_drake.vision.turning`
(``_clean``, ``_segments_intersect``, ``_event_values``, ``_exact_at``), written as loops and
compiled by numba. With 64 vertices the numpy versions spend most of their time in the
overhead of some hundred small array operations, which compiled loops do not have. The
m·n events are sorted by a bucket sort (:func:`sort_keys`, linear time; ``numpy.sort``
took 60–90 µs of a 64 × 64 distance, numba's own sort is slower still):
:func:`event_keys` gives the shifts and sort keys, :func:`sort_keys` sorts them,
:func:`distance_from_events` does the rest; :func:`distance` runs the three in one call
(each call from Python costs a few µs, as much as a small distance). For the same reason
:func:`turning_parts_batch` computes the turning functions of all polygons of an image in
one call (with the input checks of ``turning_function``; what fails them is left to it).
The tests check every kernel against its numpy twin (the batch against
``turning_function``).

Compiled on first use and kept on disk by :func:`kiel_drake.vision.kernel_cache.jit`
(one folder per user, found again from any clone; numba's own cache folders when that one
is not writable); when no cache directory is writable at all the kernels are compiled in
memory in every process.
Importing this module imports numba; :mod:`kiel_drake.vision.turning` imports it only when
a kernel is first needed, and uses its numpy versions when numba cannot be imported.

Not in the report: an implementation detail of eq. 2–5.
"""

from __future__ import annotations

import math

import numpy as np

from kiel_drake.vision.kernel_cache import jit

__all__ = ["turning_parts", "turning_parts_batch", "first_intersection", "event_keys", "sort_keys",
           "distance_from_events", "distance"]

TWO_PI = 2.0 * np.pi


#: ``numba.njit(cache=True, nogil=True)``, kept where any clone finds it again
#: (:mod:`kiel_drake.vision.kernel_cache`).
_jit = jit


@_jit
def _orient_k(ox, oy, qx, qy, rx, ry):
    return (qx - ox) * (ry - oy) - (qy - oy) * (rx - ox)


@_jit
def _sign_k(x, tol):
    if abs(x) <= tol:
        return 0
    return 1 if x > 0 else -1


@_jit
def _on_seg_k(ox, oy, qx, qy, rx, ry, eps):
    return (min(ox, qx) - eps <= rx <= max(ox, qx) + eps
            and min(oy, qy) - eps <= ry <= max(oy, qy) + eps)


@_jit
def _bisect(a, x, right):
    """``numpy.searchsorted(a, x, side="right" if right else "left")`` for sorted ``a``."""
    lo = 0
    hi = a.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if a[mid] < x or (right and a[mid] == x):
            lo = mid + 1
        else:
            hi = mid
    return lo


@_jit
def _argsort(x):
    """Stable argsort (bottom-up merge sort): numba's own sorts compile slowly."""
    n = x.shape[0]
    idx = np.arange(n)
    buf = np.empty(n, np.int64)
    width = 1
    while width < n:
        for lo in range(0, n, 2 * width):
            mid = min(lo + width, n)
            hi = min(lo + 2 * width, n)
            i, j, k = lo, mid, lo
            while i < mid and j < hi:
                if x[idx[j]] < x[idx[i]]:
                    buf[k] = idx[j]
                    j += 1
                else:
                    buf[k] = idx[i]
                    i += 1
                k += 1
            while i < mid:
                buf[k] = idx[i]
                i += 1
                k += 1
            while j < hi:
                buf[k] = idx[j]
                j += 1
                k += 1
        idx, buf = buf, idx
        width *= 2
    return idx


@_jit
def _merged(a, b, last):
    """The sorted union (with repeats) of sorted ``a`` and ``b``, then ``last``."""
    m = a.shape[0]
    n = b.shape[0]
    out = np.empty(m + n + 1)
    i = 0
    j = 0
    for k in range(m + n):
        if j >= n or (i < m and a[i] <= b[j]):
            out[k] = a[i]
            i += 1
        else:
            out[k] = b[j]
            j += 1
    out[m + n] = last
    return out


@_jit
def first_intersection(p, tol):
    """First pair (i, j), in (i, j) order, of non-adjacent edges that intersect or touch, else
    (-1, -1): ``turning._segments_intersect`` as a loop (x sweep, then the exact tests)."""
    n = p.shape[0]
    if n < 4:
        return -1, -1
    lo = np.empty((n, 2))
    hi = np.empty((n, 2))
    amax = 0.0
    for k in range(n):
        k1 = k + 1 if k + 1 < n else 0
        for c in range(2):
            lo[k, c] = min(p[k, c], p[k1, c])
            hi[k, c] = max(p[k, c], p[k1, c])
            amax = max(amax, abs(p[k, c]))
    eps = 1e-12 * (1.0 + amax)
    lo_x = lo[:, 0].copy()
    order = _argsort(lo_x)
    best = n * n
    for q in range(n):
        e = order[q]
        reach = hi[e, 0] + eps
        for r in range(q + 1, n):
            f = order[r]
            if lo_x[f] > reach:
                break
            i = min(e, f)
            j = max(e, f)
            if j - i < 2 or (i == 0 and j == n - 1) or i * n + j >= best:
                continue
            if not (lo[i, 1] <= hi[j, 1] + eps and lo[j, 1] <= hi[i, 1] + eps):
                continue
            i1 = i + 1
            j1 = j + 1 if j + 1 < n else 0
            ax, ay, bx, by = p[i, 0], p[i, 1], p[i1, 0], p[i1, 1]
            cx, cy, dx, dy = p[j, 0], p[j, 1], p[j1, 0], p[j1, 1]
            s1 = _sign_k(_orient_k(cx, cy, dx, dy, ax, ay), tol)
            s2 = _sign_k(_orient_k(cx, cy, dx, dy, bx, by), tol)
            s3 = _sign_k(_orient_k(ax, ay, bx, by, cx, cy), tol)
            s4 = _sign_k(_orient_k(ax, ay, bx, by, dx, dy), tol)
            hit = s1 * s2 < 0 and s3 * s4 < 0
            if not hit:
                hit = ((s1 == 0 and _on_seg_k(cx, cy, dx, dy, ax, ay, eps))
                       or (s2 == 0 and _on_seg_k(cx, cy, dx, dy, bx, by, eps))
                       or (s3 == 0 and _on_seg_k(ax, ay, bx, by, cx, cy, eps))
                       or (s4 == 0 and _on_seg_k(ax, ay, bx, by, dx, dy, eps)))
            if hit:
                best = i * n + j
    if best == n * n:
        return -1, -1
    return best // n, best % n


@_jit
def _edges_k(p, n):
    """Edge vectors, lengths, cross and dot products with the previous edge."""
    ex = np.empty(n)
    ey = np.empty(n)
    step = np.empty(n)
    for k in range(n):
        k1 = k + 1 if k + 1 < n else 0
        ex[k] = p[k1, 0] - p[k, 0]
        ey[k] = p[k1, 1] - p[k, 1]
        step[k] = math.hypot(ex[k], ey[k])
    cross = np.empty(n)
    dot = np.empty(n)
    for k in range(n):
        kp = k - 1 if k > 0 else n - 1
        cross[k] = ex[kp] * ey[k] - ey[kp] * ex[k]
        dot[k] = ex[kp] * ex[k] + ey[kp] * ey[k]
    return ex, ey, step, cross, dot


@_jit
def turning_parts(pts, dup_tol, collinear_tol, extent):
    """``turning._clean`` and ``turning.turning_function`` in one pass.

    ``pts`` ``(N, 2)`` finite, N ≥ 3, not all equal; ``dup_tol`` and ``collinear_tol`` as
    in ``turning``; ``extent`` the largest side of the bounding box.

    Returns ``(status, i, j, vertices, breakpoints, angles, perimeter, area)``; status 0
    ok, 1 a 180° turn at vertex i, 2 degenerate, 3 edges i and j intersect, 4 the total
    turning is not 2π.
    """
    n = pts.shape[0]
    p = pts.copy()
    empty = np.empty(0)
    none = np.empty((0, 2))
    all_flat = False
    ex, ey, step, cross, dot = _edges_k(p, n)  # defined before the loop for numba's typing
    while True:
        if n < 3:
            break
        ex, ey, step, cross, dot = _edges_k(p, n)
        any_dup = False
        for k in range(n):
            if step[k] <= dup_tol:
                any_dup = True
        if any_dup:  # drop vertex k + 1 of every zero-length edge k
            drop = np.zeros(n, np.bool_)
            for k in range(n):
                if step[k] <= dup_tol:
                    drop[k + 1 if k + 1 < n else 0] = True
            m = 0
            for k in range(n):
                if not drop[k]:
                    p[m, 0] = p[k, 0]
                    p[m, 1] = p[k, 1]
                    m += 1
            n = m
            continue
        flat = np.empty(n, np.bool_)
        all_flat = True
        any_flat = False
        for k in range(n):
            kp = k - 1 if k > 0 else n - 1
            flat[k] = abs(cross[k]) <= collinear_tol * step[k] * step[kp]
            all_flat = all_flat and flat[k]
            any_flat = any_flat or flat[k]
        if all_flat:
            break
        for k in range(n):
            if flat[k] and dot[k] < 0:
                return 1, k, -1, none, empty, empty, 0.0, 0.0
        if not any_flat:
            break
        m = 0
        for k in range(n):
            if not flat[k]:
                p[m, 0] = p[k, 0]
                p[m, 1] = p[k, 1]
                m += 1
        n = m
    if n < 3 or all_flat:
        return 2, -1, -1, none, empty, empty, 0.0, 0.0
    p = p[:n].copy()
    turns = np.empty(n)
    pos = True
    neg = True
    total = 0.0
    for k in range(n):
        turns[k] = math.atan2(cross[k], dot[k])
        total += turns[k]
        pos = pos and cross[k] > 0
        neg = neg and cross[k] < 0
    if not ((pos or neg) and abs(abs(total) - TWO_PI) < 1e-6):
        i, j = first_intersection(p, 1e-12 * extent * extent)
        if i >= 0:
            return 3, i, j, none, empty, empty, 0.0, 0.0
    sx = 0.0
    sy = 0.0
    for k in range(n):
        k1 = k + 1 if k + 1 < n else 0
        sx += p[k, 0] * p[k1, 1]
        sy += p[k1, 0] * p[k, 1]
    area2 = sx - sy
    if area2 < 0:  # clockwise: reverse, keeping vertex 0 first
        q = np.empty_like(p)
        q[0] = p[0]
        for k in range(1, n):
            q[k] = p[n - k]
        p = q
        ex, ey, step, cross, dot = _edges_k(p, n)
        total = 0.0
        for k in range(n):
            turns[k] = math.atan2(cross[k], dot[k])
            total += turns[k]
        sx = 0.0
        sy = 0.0
        for k in range(n):
            k1 = k + 1 if k + 1 < n else 0
            sx += p[k, 0] * p[k1, 1]
            sy += p[k1, 0] * p[k, 1]
        area2 = sx - sy
    perimeter = 0.0
    for k in range(n):
        perimeter += step[k]
    sigma = np.empty(n)
    angles = np.empty(n)
    sigma[0] = 0.0
    angles[0] = math.atan2(ey[0], ex[0])
    acc_len = 0.0
    acc_turn = 0.0
    for k in range(1, n):
        acc_len += step[k - 1]
        acc_turn += turns[k]
        sigma[k] = acc_len / perimeter
        angles[k] = angles[0] + acc_turn
    if abs(total - TWO_PI) > 1e-6:
        return 4, -1, -1, none, empty, empty, 0.0, 0.0
    return 0, -1, -1, p, sigma, angles, perimeter, 0.5 * area2


@_jit
def turning_parts_batch(polys, starts, ends, flip_y, dup_rel, collinear_tol, min_extent,
                        max_coordinate):
    """:func:`turning_parts` of the polygons ``polys[starts[k]:ends[k]]`` (float64), their
    y negated when ``flip_y``, with the checks of ``turning._checked_points`` and its
    extent, in one call (``turning.turning_functions_batch``).

    Returns ``status`` (0: done; otherwise ``turning.turning_function`` is to be called,
    which raises or says why), the vertices, breakpoints and angles concatenated at
    ``offsets``, and the perimeters and areas.
    """
    nobj = starts.shape[0]
    status = np.zeros(nobj, np.int64)
    offsets = np.zeros(nobj + 1, np.int64)
    cap = 0
    for k in range(nobj):
        cap += max(ends[k] - starts[k], 0)
    verts = np.empty((cap, 2))
    sigma = np.empty(cap)
    angles = np.empty(cap)
    perimeter = np.zeros(nobj)
    area = np.zeros(nobj)
    fy = -1.0 if flip_y else 1.0
    for k in range(nobj):
        a = starts[k]
        n = ends[k] - a
        offsets[k + 1] = offsets[k]
        if n < 3:
            status[k] = -1
            continue
        pts = np.empty((n, 2))
        finite = True
        for i in range(n):
            x = polys[a + i, 0] * 1.0  # (as the product with (1, -1) in numpy)
            y = polys[a + i, 1] * fy
            pts[i, 0] = x
            pts[i, 1] = y
            finite = finite and math.isfinite(x) and math.isfinite(y)
        if not finite:
            status[k] = -1
            continue
        lx = hx = pts[0, 0]
        ly = hy = pts[0, 1]
        for i in range(1, n):
            lx = min(lx, pts[i, 0])
            hx = max(hx, pts[i, 0])
            ly = min(ly, pts[i, 1])
            hy = max(hy, pts[i, 1])
        extent = max(hx - lx, hy - ly)
        if (max(-min(lx, ly), max(hx, hy)) > max_coordinate or extent == 0.0
                or extent < min_extent):
            status[k] = -1
            continue
        st, _, _, v, sg, ang, per, ar = turning_parts(pts, dup_rel * extent, collinear_tol,
                                                      extent)
        if st != 0:
            status[k] = st
            continue
        o = offsets[k]
        m = v.shape[0]
        for i in range(m):
            verts[o + i, 0] = v[i, 0]
            verts[o + i, 1] = v[i, 1]
            sigma[o + i] = sg[i]
            angles[o + i] = ang[i]
        offsets[k + 1] = o + m
        perimeter[k] = per
        area[k] = ar
    return status, offsets, verts, sigma, angles, perimeter, area


@_jit
def event_keys(sa, sb):
    """Shifts ``t ≡ σ^A_i − σ^B_j`` in (0, 1] of the m·n critical events (row-major index
    e = i·n + j), and sort keys: the bits of t (a positive double, so its bits order like
    it) with the lowest bits replaced by e.

    ``numpy.sort`` of the keys (faster than an argsort) gives the events in the order of t
    except within groups closer than the dropped bits; :func:`distance_from_events` puts
    those right.
    """
    m = sa.shape[0]
    n = sb.shape[0]
    mn = m * n
    bits = 1
    while (1 << bits) < mn:
        bits += 1
    high = ~np.int64((1 << bits) - 1)
    t = np.empty(mn)
    for i in range(m):
        for j in range(n):
            d = sa[i] - sb[j]
            t[i * n + j] = d if d > 0.0 else d + 1.0
    keys = t.view(np.int64) & high
    for e in range(mn):
        keys[e] |= e
    return t, keys


@_jit
def sort_keys(keys):
    """``keys`` of :func:`event_keys` in increasing order, in place (as ``numpy.sort``).

    A bucket sort: the keys are the bits of shifts in (0, 1] (with the event index in the
    lowest bits), so the value of a key's bits as a double, times the number of keys, picks
    one of as many buckets, in the keys' order; each bucket is then insertion-sorted. The
    shifts of two generic polygons spread evenly, leaving about one key per bucket: linear
    time, against ``numpy.sort``'s O(mn log mn) (the sort was most of a 64 × 64 distance).
    Regular polygons put up to min(m, n) keys in one bucket; that stays a few µs.
    """
    mn = keys.shape[0]
    if mn < 2:
        return keys
    values = keys.view(np.float64)
    count = np.zeros(mn + 1, np.int64)
    bucket = np.empty(mn, np.int64)
    for e in range(mn):
        b = int(values[e] * mn)
        if b >= mn:
            b = mn - 1
        elif b < 0:
            b = 0
        bucket[e] = b
        count[b + 1] += 1
    for b in range(mn):
        count[b + 1] += count[b]
    out = np.empty(mn, np.int64)
    for e in range(mn):
        b = bucket[e]
        out[count[b]] = keys[e]
        count[b] += 1
    start = 0
    for b in range(mn):  # count[b] is now the end of bucket b
        end = count[b]
        for k in range(start + 1, end):
            x = out[k]
            q = k
            while q > start and out[q - 1] > x:
                out[q] = out[q - 1]
                q -= 1
            out[q] = x
        start = end
    keys[:] = out
    return keys


@_jit
def _exact_kernel(sa, ta, sb, tb, t, snap_tol):
    """``turning._exact_at`` at one shift: ``(min_φ D2, φ)`` over the merged strips."""
    m = sa.shape[0]
    n = sb.shape[0]
    pa = np.empty(m)  # breakpoints of Θ_A(· + t) in [0, 1): a rotation of sorted values
    first = m
    for i in range(m):
        v = sa[i] - t
        if v < 0.0:
            v += 1.0
        if v >= 1.0:
            v -= 1.0
        pa[i] = v
        if first == m and sa[i] >= t:
            first = i
    rot = np.empty(m)
    for i in range(m):
        rot[i] = pa[(first + i) % m]
    for k in range(1, m):  # rounding at the wrap can leave a value out of place
        v = rot[k]
        q = k
        while q > 0 and rot[q - 1] > v:
            rot[q] = rot[q - 1]
            q -= 1
        rot[q] = v
    br = np.empty(m + n + 2)
    br[0] = 0.0
    br[1:] = _merged(rot, sb, 1.0)
    k = m + n + 1
    w = np.empty(k)
    f = np.empty(k)
    total = 0.0
    wsum = 0.0
    for s in range(k):
        width = br[s + 1] - br[s]
        mid = 0.5 * (br[s] + br[s + 1])
        ua = mid + t
        wrap = ua >= 1.0
        if wrap:
            ua -= 1.0
        ia = _bisect(sa, ua, True) - 1
        ib = _bisect(sb, mid, True) - 1
        val = ta[ia] + (TWO_PI if wrap else 0.0) - tb[ib]
        if width < snap_tol:
            width = 0.0
        w[s] = width
        f[s] = val
        total += width
        wsum += width * val
    mean = wsum / total
    var = 0.0
    for s in range(k):
        d = f[s] - mean
        var += w[s] * d * d
    return max(var, 0.0), -mean


@_jit
def distance_from_events(sa, ta, sb, tb, t, keys, max_candidates, snap_tol):
    """The rest of ``turning.turning_distance`` once the events are sorted: g at every event
    (``turning._event_values``), the candidates near its minimum, their exact values.

    ``sa, ta, sb, tb`` breakpoints and angles of A and B; ``t`` and ``keys`` from
    :func:`event_keys`, the keys sorted. Returns ``(d2², φ, shift)``.
    """
    m = sa.shape[0]
    n = sb.shape[0]
    mn = m * n
    bits = 1  # as in event_keys
    while (1 << bits) < mn:
        bits += 1
    order = keys & np.int64((1 << bits) - 1)
    for k in range(1, mn):  # insertion sort of what the dropped bits left unsorted
        e = order[k]
        te = t[e]
        q = k
        while q > 0 and t[order[q - 1]] > te:
            order[q] = order[q - 1]
            q -= 1
        order[q] = e
    da = np.empty(m)
    la = np.empty(m)
    for i in range(m):
        la[i] = ta[i - 1] if i > 0 else ta[m - 1] - TWO_PI
        da[i] = ta[i] - la[i]
    db = np.empty(n)
    for j in range(n):
        db[j] = tb[j] - (tb[j - 1] if j > 0 else tb[n - 1] - TWO_PI)
    # slope of h just after t = 0 and h(0) (see _event_values and _h_at_zero)
    s0 = 0.0
    for i in range(m):
        j = _bisect(sb, sa[i], False) - 1
        b_left = tb[j] if j >= 0 else tb[n - 1] - TWO_PI
        s0 += da[i] * (ta[i] + la[i] - 2.0 * b_left)
    br = _merged(sa, sb, 1.0)
    h0 = 0.0
    prev = 0.0
    for s in range(m + n + 1):
        width = br[s] - prev
        mid = br[s] - 0.5 * width
        ia = _bisect(sa, mid, True) - 1
        ib = _bisect(sb, mid, True) - 1
        val = ta[ia] - tb[ib]
        h0 += width * val * val
        prev = br[s]
    int_a = 0.0
    for i in range(m):
        int_a += ((sa[i + 1] if i + 1 < m else 1.0) - sa[i]) * ta[i]
    int_b = 0.0
    for j in range(n):
        int_b += ((sb[j + 1] if j + 1 < n else 1.0) - sb[j]) * tb[j]
    alpha = int_b - int_a
    # h and g = h − (α − 2πt)² at the sorted events
    g_all = np.empty(mn + 1)
    t_all = np.empty(mn + 1)
    t_all[0] = 0.0
    slope = s0
    acc = 0.0
    t_prev = 0.0
    for k in range(mn):
        e = order[k]
        tk = t[e]
        acc += slope * (tk - t_prev)
        slope += 2.0 * da[e // n] * db[e % n]
        r = alpha - TWO_PI * tk
        g_all[k + 1] = (h0 + acc) - r * r
        t_all[k + 1] = tk
        t_prev = tk
    g_all[0] = g_all[mn]  # t = 0 is the same event as t = 1
    gmax = 0.0
    gmin = g_all[0]
    for k in range(mn + 1):
        gmax = max(gmax, abs(g_all[k]))
        gmin = min(gmin, g_all[k])
    limit = gmin + 1e-9 * (1.0 + gmax)
    close = np.empty(mn + 1, np.int64)
    n_close = 0
    for k in range(mn + 1):
        if g_all[k] <= limit:
            close[n_close] = k
            n_close += 1
    close = close[:n_close]
    if n_close > max_candidates:
        close = close[_argsort(g_all[close])[:max_candidates]]
    best_var = np.inf
    best_phi = 0.0
    best_t = 0.0
    for k in close:
        tc = t_all[k]
        if tc >= 1.0:
            tc = 0.0
        var, phi = _exact_kernel(sa, ta, sb, tb, tc, snap_tol)
        if var < best_var:
            best_var, best_phi, best_t = var, phi, tc
    return best_var, best_phi, best_t


@_jit
def distance(sa, ta, sb, tb, max_candidates, snap_tol):
    """:func:`event_keys`, :func:`sort_keys` and :func:`distance_from_events` in one call:
    ``(d2², φ, shift)`` of breakpoints and angles ``sa, ta`` (A) and ``sb, tb`` (B)."""
    t, keys = event_keys(sa, sb)
    sort_keys(keys)
    return distance_from_events(sa, ta, sb, tb, t, keys, max_candidates, snap_tol)
