"""Compiled loops behind :mod:`kiel_drake.vision.contours` (numba).

The same computations as numpy functions of :mod:`kiel_drake.vision.contours`, written as
loops and compiled by numba. Per object the numpy versions work on arrays of some ten to a
few hundred elements, where the time goes into the overhead of each of many small array
operations, not into arithmetic; the loops do not have it, and they take all objects of an
image at once (concatenated arrays with offsets), so the Python loop over objects does
little. Compiled here:

- the polygon stage after ``cv2.approxPolyDP`` (``contours._approx``, ``_indices_of``,
  ``_deviations``, ``_polish_prepare``, ``_segment_lines``, ``_polish_finish``):
  :func:`turn_parts`, :func:`rolled_boundaries`, :func:`pruned_vertices`,
  :func:`line_sums`, :func:`polished_polygons`;
- the sub-pixel refinement (``contours._refine``) around ``cv2.remap``, which still does
  the sampling: :func:`refine_maps` (:func:`refine_maps_at` with ``cv2.Sobel``'s
  gradient computed at the contour pixels only, :func:`sobel_at`), :func:`refine_crossings`;
- the order statistics of the segmentation: :func:`deviation_tails`
  (``contours._auto_bright``), :func:`ring_medians` (``contours._object_level``; with
  its erosion and dilations: :func:`object_medians`, :func:`ring_masks`; for all objects
  in one call: :func:`objects_medians`, ``contours._object_levels``),
  :func:`table_spread` (the table's median and MAD in ``contours.extract_objects``);
- the measures of the refined boundaries and polygons (``contours._centroid``, the
  perimeter and the border test of ``contours.extract_objects``, and the size test of
  its contours, ``cv2.contourArea`` and ``cv2.arcLength`` replicated): :func:`centroids`,
  :func:`whole_and_lengths`, :func:`contour_sizes`, with numpy's pairwise summation written out
  (:func:`_pairwise_sum`), so that the sums are numpy's to the bit;
- the full-frame elementwise steps of ``contours.extract_objects``, one pass each:
  :func:`grey_range` (range and float32 copy of the image), :func:`flattened` (the
  flattened image, its positive part, its sum and that as uint8 with its histogram;
  :func:`flattened_tails` does it for bright objects and collects :func:`deviation_tails`
  in the same pass, which saves a second read of the two full-size images), with the
  table upsampled row by row inside the pass (:func:`lerp_rows`, :func:`upsampled`: the
  full-size table is not stored), :func:`above_count` (the threshold masks;
  :func:`above_count_spread` gathers the table's pixels for :func:`table_spread`'s
  median and MAD and sums the pixels above in the same pass); Otsu's threshold from the
  histogram (:func:`otsu_threshold`).

The bilinear upsampling replicates IPP's ``cv2.resize(…, INTER_LINEAR)`` of float32
images, which OpenCV calls when it has IPP (rows, then columns, each
``fma(b - a, f, a)``): bit-identical to ``cv2.resize`` there, for every size tested
but those with a side of one pixel; ``contours._lerp_is_resize`` checks it once per pair
of sizes and the caller takes ``cv2.resize``'s table otherwise (OpenCV without IPP
rounds differently). :func:`otsu_threshold` is OpenCV's own ``getThreshVal_Otsu_8u``
(bit for bit its threshold); IPP's, which OpenCV takes when it can, can break a near tie
between two splits otherwise, and the kernel reports such a tie (the caller then asks
``cv2.threshold``). The sums of :func:`flattened` and :func:`above_count_spread` (of the
positive part and of the pixels above: ``cv2.sumElems`` and ``cv2.mean`` before) are
float64 in another order (vectorised, :func:`_jit_sum`); they only feed the contrast
test of ``contours.extract_objects`` and the default contrast of its refinement.

Otherwise the kernels give the numpy versions' results bit for bit, with one exception:
``numpy.arctan2`` (which numpy computes with its own SIMD code) is not called here; the
callers compute it with numpy between :func:`turn_parts` and :func:`rolled_boundaries`
and between :func:`line_sums` and :func:`polished_polygons`. (The distance of a corner from
the polygon in :func:`polished_polygons` is the C library's ``hypot``, as numpy's, where
``contours._polish_finish`` uses Python's ``math.hypot``, which can differ in the last bit:
that can only matter when the distance ties with its limit.) The tests check every kernel
against its numpy twin.

Compiled on first use and kept on disk by :func:`kiel_drake.vision.kernel_cache.jit`
(one folder per user, found again from any clone; numba's own cache folders when that one
is not writable); when no cache directory is writable at all the kernels are compiled in
memory in every process.
Importing this module imports numba; :mod:`kiel_drake.vision.contours` imports it only
when a kernel is first needed, and uses its numpy versions when numba cannot be imported.

Not in the report: an implementation detail of §1.4.2.
"""

from __future__ import annotations

import math

import numpy as np
from numba import types
from numba.extending import intrinsic

from kiel_drake.vision.kernel_cache import jit

__all__ = [
    "turn_parts", "rolled_boundaries", "indices_of", "deviations", "pruned_vertices",
    "line_sums", "polished_polygons", "refine_maps", "refine_crossings",
    "deviation_tails", "ring_medians", "table_spread", "select", "order_stats",
    "grey_range", "flattened", "flattened_tails", "above_count", "ring_masks",
    "object_medians", "objects_medians", "sobel_at", "refine_maps_at", "centroids",
    "whole_and_lengths", "contour_sizes", "above_count_spread",
]


#: ``numba.njit(cache=True, nogil=True)``, kept where any clone finds it again
#: (:mod:`kiel_drake.vision.kernel_cache`).
_jit = jit


#: :func:`_jit` with LLVM allowed to reassociate the floating-point operations of a
#: function (and only those: ``fastmath={"reassoc"}``), so that a sum is vectorised: for
#: loops whose only chained operation is a float64 sum (its order then differs).
_jit_sum = jit(fastmath={"reassoc"})


# --------------------------------------------------------------------------- segmentation


@_jit
def grey_range(img, out):
    """The minimum and maximum of the uint8 image ``img``, and ``out[:] = img`` as float32
    (``img.min()``, ``img.max()`` and ``img.astype(np.float32)`` in one pass)."""
    h, w = img.shape
    lo = 255
    hi = 0
    for i in range(h):
        for j in range(w):
            v = img[i, j]
            out[i, j] = np.float32(v)
            if v < lo:
                lo = v
            if v > hi:
                hi = v
    return int(lo), int(hi)


@intrinsic
def _fma32(typingctx, a, b, c):
    """``a * b + c`` of float32 values, rounded once (LLVM's ``fma``: the FMA instruction,
    or the C library's ``fmaf`` on a machine without it)."""
    if not (a == types.float32 and b == types.float32 and c == types.float32):
        return None

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return types.float32(types.float32, types.float32, types.float32), codegen


@_jit
def lerp_rows(src, i0, i1, f):
    """The horizontal pass of ``cv2.resize(…, INTER_LINEAR)`` of the float32 image ``src``
    as IPP computes it: ``out[:, j] = fma(src[:, i1[j]] - src[:, i0[j]], f[j], src[:, i0[j]])``
    (the source columns and weights of ``contours._linear_weights``)."""
    h = src.shape[0]
    w = i0.shape[0]
    out = np.empty((h, w), np.float32)
    for i in range(h):
        s = src[i]
        o = out[i]
        for j in range(w):
            a = s[i0[j]]
            o[j] = _fma32(s[i1[j]] - a, f[j], a)
    return out


@_jit
def _lerp_row(rows, r0, r1, f, out):
    """One row of the vertical pass: ``out = fma(rows[r1] - rows[r0], f, rows[r0])``;
    ``rows[r0]`` itself when ``r1 == r0`` (the same but for -0.0, which stays -0.0: a
    full-size table passed with the identity is taken as it is)."""
    a = rows[r0]
    if r1 == r0:
        out[:] = a
        return
    b = rows[r1]
    for j in range(out.shape[0]):
        out[j] = _fma32(b[j] - a[j], f, a[j])


@_jit
def upsampled(rows, r0, r1, f, out):
    """The vertical pass of ``cv2.resize(…, INTER_LINEAR)`` after :func:`lerp_rows`: row
    ``i`` of ``out`` interpolates ``rows[r0[i]]`` and ``rows[r1[i]]`` with weight ``f[i]``
    (the full-size table, which :func:`flattened` and :func:`flattened_tails` compute row
    by row instead)."""
    for i in range(out.shape[0]):
        _lerp_row(rows, r0[i], r1[i], f[i], out[i])


@_jit_sum
def _flat_row(a, b, bright, flat, pos, f8):
    """One row of :func:`flattened` (a loop the compiler vectorises); returns the sum of
    ``pos`` (float64). (Each value is one float32 operation, which reassociation cannot
    change.)"""
    zero = np.float32(0.0)
    top = np.float32(255.0)
    total = 0.0
    for j in range(a.shape[0]):
        d = a[j] - b[j] if bright else b[j] - a[j]
        flat[j] = d
        p = d if d > zero else zero  # np.maximum(-0.0, 0.0) is +0.0
        pos[j] = p
        f8[j] = np.uint8(p if p < top else top)
        total += np.float64(p)
    return total


@_jit
def _count_row(f8, hist):
    """Count the row ``f8`` into ``hist`` (four histograms, ``hist[j % 4]``, so that runs
    of one value do not wait on each other's increments)."""
    w = f8.shape[0]
    j = 0
    while j + 4 <= w:
        hist[0, f8[j]] += 1
        hist[1, f8[j + 1]] += 1
        hist[2, f8[j + 2]] += 1
        hist[3, f8[j + 3]] += 1
        j += 4
    while j < w:
        hist[0, f8[j]] += 1
        j += 1


@_jit
def _merged(hist4):
    out = np.zeros(256, np.int64)
    for k in range(4):
        for v in range(256):
            out[v] += hist4[k, v]
    return out


@_jit
def flattened(blur, rows, r0, r1, f, bright, flat, pos, f8):
    """The flattened image ``flat = blur - bg`` (``bg - blur`` when not ``bright``), its
    positive part ``pos = np.maximum(flat, 0)`` and ``f8 = np.minimum(pos, 255)`` as uint8
    (truncated, as ``astype``), in one pass, float32 as numpy computes them (for finite
    inputs). The table ``bg`` is computed row by row (:func:`upsampled`'s rows) and not
    stored. ``flat`` and ``pos`` may be ``blur`` itself (every pixel is read before it is
    written). Returns the sum of ``pos`` (float64, in another order than
    ``cv2.sumElems``) and the histogram of ``f8`` (256 counts)."""
    h, w = blur.shape
    bg = np.empty(w, np.float32)
    hist = np.zeros((4, 256), np.int64)
    total = 0.0
    for i in range(h):
        _lerp_row(rows, r0[i], r1[i], f[i], bg)
        total += _flat_row(blur[i], bg, bright, flat[i], pos[i], f8[i])
        _count_row(f8[i], hist)
    return total, _merged(hist)


@_jit
def above_count(flat, thr, out):
    """``out[:] = flat > thr`` with ``thr`` rounded to float32 (as numpy compares a float32
    array with a Python float), and the number of pixels above."""
    h, w = flat.shape
    t = np.float32(thr)
    n = 0
    for i in range(h):
        for j in range(w):
            a = flat[i, j] > t
            out[i, j] = a
            n += a
    return n


@_jit
def _ring_rows(mask, width):
    """For :func:`ring_masks`: the row passes, 3 rows of 0 above and below: the 5-wide
    dilation of the complement of the mask (its erosion, complemented, with the outside
    set) and the 7- and 3-wide dilations of the mask (the outside unset); rows of
    ``width`` ≥ the mask's (the columns beyond it 0)."""
    h, w = mask.shape
    p = np.zeros((h + 6, w + 6), np.uint8)  # the mask, 0 outside
    q = np.zeros((h + 6, w + 6), np.uint8)  # its complement, 0 outside
    for i in range(h):
        for j in range(w):
            m = np.uint8(mask[i, j] != 0)
            p[i + 3, j + 3] = m
            q[i + 3, j + 3] = 1 - m
    r5 = np.zeros((h + 6, width), np.uint8)
    r7 = np.zeros((h + 6, width), np.uint8)
    r3 = np.zeros((h + 6, width), np.uint8)
    for i in range(h):
        sp = p[i + 3]
        sq = q[i + 3]
        d5 = r5[i + 3]
        d7 = r7[i + 3]
        d3 = r3[i + 3]
        for j in range(w):  # the window of j is j + 3 - r .. j + 3 + r in the padded row
            d5[j] = sq[j + 1] | sq[j + 2] | sq[j + 3] | sq[j + 4] | sq[j + 5]
            d3[j] = sp[j + 2] | sp[j + 3] | sp[j + 4]
            d7[j] = sp[j] | sp[j + 1] | sp[j + 2] | sp[j + 3] | sp[j + 4] | sp[j + 5] | sp[j + 6]
    return r5, r7, r3


@_jit
def _ring_row(r5, r7, r3, i, fin, fout):
    """Row ``i`` of the column passes: ``fin`` the 5 × 5 erosion of the mask, ``fout``
    its 7 × 7 dilation less its 3 × 3 dilation (0/1)."""
    for j in range(fin.shape[0]):
        e = r5[i + 1, j] | r5[i + 2, j] | r5[i + 3, j] | r5[i + 4, j] | r5[i + 5, j]
        d7 = (r7[i, j] | r7[i + 1, j] | r7[i + 2, j] | r7[i + 3, j] | r7[i + 4, j]
              | r7[i + 5, j] | r7[i + 6, j])
        d3 = r3[i + 2, j] | r3[i + 3, j] | r3[i + 4, j]
        fin[j] = 1 - e
        fout[j] = d7 & (1 - d3)


@_jit
def ring_masks(mask):
    """``cv2.erode(mask, 5 × 5)`` and ``cv2.dilate(mask, 7 × 7) - cv2.dilate(mask, 3 × 3)``
    of a binary (0/1) uint8 mask, with cv2's default borders (pixels outside the mask
    count as set for the erosion, as unset for the dilations): separable, rows then
    columns, on zero-padded copies."""
    h, w = mask.shape
    r5, r7, r3 = _ring_rows(mask, w)
    inner = np.empty((h, w), np.uint8)
    ring = np.empty((h, w), np.uint8)
    for i in range(h):
        _ring_row(r5, r7, r3, i, inner[i], ring[i])
    return inner, ring


@_jit
def object_medians(roi, mask):
    """:func:`ring_medians` of ``roi`` with the rings of the filled contour ``mask``
    (:func:`ring_masks`, row by row, not stored): ``contours._object_level``'s medians
    after ``cv2.drawContours``."""
    h, w = mask.shape
    nw = (w + 7) // 8  # the column passes on 8 pixels at a time (one uint64 word)
    r5, r7, r3 = _ring_rows(mask, 8 * nw)
    r5w = r5.view(np.uint64)
    r7w = r7.view(np.uint64)
    r3w = r3.view(np.uint64)
    vin = np.empty(h * w, np.float32)
    vout = np.empty(h * w, np.float32)
    fin = np.empty(8 * nw, np.uint8)
    fout = np.empty(8 * nw, np.uint8)
    finw = fin.view(np.uint64)
    foutw = fout.view(np.uint64)
    ones = np.uint64(0x0101010101010101)  # the bytes are 0 or 1: x ^ ones is 1 - x
    ni = 0
    no = 0
    for i in range(h):
        for t in range(nw):  # _ring_row, bytewise
            e = r5w[i + 1, t] | r5w[i + 2, t] | r5w[i + 3, t] | r5w[i + 4, t] | r5w[i + 5, t]
            d7 = (r7w[i, t] | r7w[i + 1, t] | r7w[i + 2, t] | r7w[i + 3, t] | r7w[i + 4, t]
                  | r7w[i + 5, t] | r7w[i + 6, t])
            d3 = r3w[i + 2, t] | r3w[i + 3, t] | r3w[i + 4, t]
            finw[t] = e ^ ones
            foutw[t] = d7 & (d3 ^ ones)
        for j in range(w):  # without branches: write, count when in the set
            v = roi[i, j]
            vin[ni] = v
            ni += fin[j]
            vout[no] = v
            no += fout[j]
    if ni == 0 or no == 0:
        return np.nan, np.nan
    return _median(vin[:ni]), _median(vout[:no])


@_jit
def objects_medians(flat, rects, masks):
    """:func:`object_medians` of several objects in one call: object ``k``'s region is
    ``flat[y0:y0 + h, x0:x0 + w]`` with ``rects[k] = (x0, y0, w, h, offset)`` and its
    filled contour the ``h`` × ``w`` mask stored row by row at ``masks[offset:]``.
    Returns the medians inside and outside (NaN, NaN for an empty ring)."""
    nobj = rects.shape[0]
    hi = np.empty(nobj)
    lo = np.empty(nobj)
    for k in range(nobj):
        x0 = rects[k, 0]
        y0 = rects[k, 1]
        w = rects[k, 2]
        h = rects[k, 3]
        o = rects[k, 4]
        hi[k], lo[k] = object_medians(flat[y0:y0 + h, x0:x0 + w],
                                      masks[o:o + h * w].reshape((h, w)))
    return hi, lo


# --------------------------------------------------------------------------- selection


@_jit
def select(x, k):
    """Partially sort ``x`` in place so that ``x[k]`` is its k-th smallest value, every
    value before it ≤ and every value after it ≥; returns ``x[k]`` (quickselect with a
    three-way partition, so that repeated values cost nothing; median-of-three pivot)."""
    lo = 0
    hi = x.shape[0] - 1
    while lo < hi:
        a = x[lo]
        b = x[(lo + hi) // 2]
        c = x[hi]
        if a > b:
            a, b = b, a
        if b > c:
            b = c
        pivot = a if a > b else b  # the median of the three
        lt = lo
        i = lo
        gt = hi
        while i <= gt:
            if x[i] < pivot:
                x[lt], x[i] = x[i], x[lt]
                lt += 1
                i += 1
            elif x[i] > pivot:
                x[gt], x[i] = x[i], x[gt]
                gt -= 1
            else:
                i += 1
        if k < lt:
            hi = lt - 1
        elif k > gt:
            lo = gt + 1
        else:
            return x[k]
    return x[k]


@_jit
def order_stats(x, r0, r1):
    """The order statistics ``r0 ≤ r1`` of the non-empty array ``x`` (``x`` is reordered).

    The values are counted into 1024 bins of equal width between their minimum and
    maximum (the bin is a non-decreasing function of the value, so the order is kept),
    and only the bins holding the two ranks are searched (:func:`select`): a few passes
    instead of quickselect's many. (The bins are computed once, in a loop the compiler
    vectorises, and kept for the counting and the gathering.)"""
    n = x.shape[0]
    lo = x[0]
    hi = lo
    for i in range(1, n):  # (selects, not branches)
        v = x[i]
        lo = v if v < lo else lo
        hi = v if v > hi else hi
    lo64 = np.float64(lo)
    hi64 = np.float64(hi)
    if not hi64 > lo64 or n < 64:
        a = select(x, r0)
        if r1 == r0:
            return a, a
        return a, select(x, r1)
    nb = 1024
    scale = nb / (hi64 - lo64)
    bins = np.empty(n, np.int32)
    for i in range(n):
        bins[i] = min(int((np.float64(x[i]) - lo64) * scale), nb - 1)
    hist = np.zeros(nb, np.int64)
    for i in range(n):
        hist[bins[i]] += 1
    before = 0
    b0 = 0
    while before + hist[b0] <= r0:
        before += hist[b0]
        b0 += 1
    b1 = b0
    upto = before + hist[b0]
    while upto <= r1:
        b1 += 1
        upto += hist[b1]
    buf = np.empty(upto - before, x.dtype)
    c = 0
    for i in range(n):
        b = bins[i]
        if b0 <= b and b <= b1:
            buf[c] = x[i]
            c += 1
    a = select(buf, r0 - before)
    if r1 == r0:
        return a, a
    return a, select(buf, r1 - before)


@_jit
def _median(x):
    """``contours._median`` of a non-empty 1-D array (reorders ``x``)."""
    n = x.shape[0]
    k = n // 2
    if n % 2:
        a, _ = order_stats(x, k, k)
        return np.float64(a)
    b, a = order_stats(x, k - 1, k)
    return 0.5 * (np.float64(b) + np.float64(a))


@_jit
def _push_smallest(heap, size, value):
    """Keep in the max-heap ``heap[:cap]`` the ``cap`` smallest values seen; returns the
    new size."""
    cap = heap.shape[0]
    if size < cap:
        i = size
        heap[i] = value
        while i > 0:
            p = (i - 1) // 2
            if heap[p] < heap[i]:
                heap[p], heap[i] = heap[i], heap[p]
                i = p
            else:
                break
        return size + 1
    if not value < heap[0]:
        return size
    heap[0] = value
    i = 0
    while True:
        c = 2 * i + 1
        if c >= cap:
            break
        if c + 1 < cap and heap[c + 1] > heap[c]:
            c += 1
        if heap[c] > heap[i]:
            heap[c], heap[i] = heap[i], heap[c]
            i = c
        else:
            break
    return size


@_jit
def deviation_tails(blur, bg, n_low, n_high):
    """The ``n_low`` smallest and the ``n_high`` largest values of the deviation
    ``blur - bg`` (float32) over every other pixel in both directions, as
    ``contours._auto_bright`` takes it: both ascending."""
    h, w = blur.shape
    low = np.empty(n_low, np.float32)
    high = np.empty(n_high, np.float32)  # a max-heap of the negated largest values
    nl = 0
    nh = 0
    for i in range(0, h, 2):
        for j in range(0, w, 2):
            d = blur[i, j] - bg[i, j]
            if nl < n_low or d < low[0]:
                nl = _push_smallest(low, nl, d)
            if nh < n_high or -d < high[0]:
                nh = _push_smallest(high, nh, -d)
    low = np.sort(low[:nl])
    high = np.sort(-high[:nh])
    return low, high


@_jit
def flattened_tails(blur, rows, r0, r1, f, flat, pos, f8, n_low, n_high):
    """:func:`flattened` for bright objects (``flat = blur - bg``, ``pos``, ``f8``, the sum
    and the histogram) and :func:`deviation_tails` of the same deviation, in one pass over
    the image (the tails decide the polarity; for dark objects :func:`flattened` is run
    again). ``flat`` must not be ``blur`` (the second pass needs it). Row by row: the row
    is flattened, then its deviations (read back from ``flat``) go to the tails. Returns
    the two tails, the sum and the histogram."""
    h, w = blur.shape
    bg = np.empty(w, np.float32)
    hist = np.zeros((4, 256), np.int64)
    total = 0.0
    low = np.empty(n_low, np.float32)
    high = np.empty(n_high, np.float32)  # a max-heap of the negated largest values
    nl = 0
    nh = 0
    cut_low = np.float32(np.inf)
    cut_high = np.float32(np.inf)
    for i in range(h):
        fr = flat[i]
        _lerp_row(rows, r0[i], r1[i], f[i], bg)
        total += _flat_row(blur[i], bg, True, fr, pos[i], f8[i])
        _count_row(f8[i], hist)
        if i % 2:
            continue
        for j in range(0, w, 2):  # the pixels and the order of deviation_tails
            d = fr[j]
            # (cut_*: the heap's top once it is full, so that the test is one comparison)
            if d < cut_low:
                nl = _push_smallest(low, nl, d)
                if nl == n_low:
                    cut_low = low[0]
            if -d < cut_high:
                nh = _push_smallest(high, nh, -d)
                if nh == n_high:
                    cut_high = high[0]
    low = np.sort(low[:nl])
    high = np.sort(-high[:nh])
    return low, high, total, _merged(hist)


@_jit
def ring_medians(roi, inner, outer_big, outer_small):
    """``contours._object_level``'s medians: of ``roi`` where ``inner`` is set and where
    ``outer_big - outer_small`` (uint8) is not 0; NaN, NaN for an empty set."""
    h, w = roi.shape
    vin = np.empty(h * w, np.float32)
    vout = np.empty(h * w, np.float32)
    ni = 0
    no = 0
    for i in range(h):
        for j in range(w):
            if inner[i, j] > 0:
                vin[ni] = roi[i, j]
                ni += 1
            if outer_big[i, j] != outer_small[i, j]:  # their uint8 difference > 0
                vout[no] = roi[i, j]
                no += 1
    if ni == 0 or no == 0:
        return np.nan, np.nan
    return _median(vin[:ni]), _median(vout[:no])


@_jit
def table_spread(flat, above):
    """The median of ``flat[::3, ::3]`` where ``above[::3, ::3]`` is False, and the median
    of the absolute deviations (float32, as numpy subtracts a Python float from float32
    values) from it: the table's level and spread in
    ``contours.extract_objects`` (NaN, NaN when there is no such pixel)."""
    h, w = flat.shape
    vals = np.empty(((h + 2) // 3) * ((w + 2) // 3), np.float32)
    n = 0
    for i in range(0, h, 3):
        for j in range(0, w, 3):
            if not above[i, j]:
                vals[n] = flat[i, j]
                n += 1
    if n == 0:
        return np.nan, np.nan
    vals = vals[:n]
    dev = vals.copy()
    med = _median(vals)
    m32 = np.float32(med)
    for i in range(n):
        dev[i] = abs(dev[i] - m32)
    return med, _median(dev)


@_jit_sum
def _above_row(fr, t, orow):
    """One row of :func:`above_count_spread`: ``orow = fr > t``; the count and the sum of
    the values above (float64)."""
    zero = np.float32(0.0)
    n = 0
    total = 0.0
    for j in range(fr.shape[0]):
        v = fr[j]
        a = v > t
        orow[j] = a
        n += a
        total += np.float64(v if a else zero)
    return n, total


@_jit
def above_count_spread(flat, thr, out):
    """:func:`above_count` and :func:`table_spread` of its mask in one pass over the
    image (the table's pixels, every third in both directions, gathered row by row as
    the row is compared), and the sum of ``flat`` where it is above (float64, in another
    order than ``cv2.mean``'s): ``n``, the median and the MAD (NaN, NaN without table),
    the sum."""
    h, w = flat.shape
    t = np.float32(thr)
    vals = np.empty(((h + 2) // 3) * ((w + 2) // 3), np.float32)
    n = 0
    nv = 0
    total = 0.0
    for i in range(h):
        fr = flat[i]
        orow = out[i]
        c, s = _above_row(fr, t, orow)
        n += c
        total += s
        if i % 3:
            continue
        for j in range(0, w, 3):
            if not orow[j]:
                vals[nv] = fr[j]
                nv += 1
    if nv == 0:
        return n, np.nan, np.nan, total
    vals = vals[:nv]
    dev = vals.copy()
    med = _median(vals)
    m32 = np.float32(med)
    for i in range(nv):
        dev[i] = abs(dev[i] - m32)
    return n, med, _median(dev), total


@_jit
def otsu_threshold(hist):
    """Otsu's threshold of a 256-bin histogram as OpenCV's ``getThreshVal_Otsu_8u`` finds
    it (``cv2.threshold(…, THRESH_OTSU)`` of a uint8 image without IPP): double
    arithmetic, the levels where a class holds less than ``FLT_EPSILON`` skipped, the
    first of equal maxima. With IPP, OpenCV takes IPP's threshold, which rounds
    differently: on a near tie between levels that split the pixels differently the two
    can differ, so the second value says whether there is one (another such level within
    a relative 1e-9 of the best; the caller then asks ``cv2.threshold``)."""
    n = 0
    for i in range(256):
        n += hist[i]
    scale = 1.0 / n
    mu = 0.0
    for i in range(256):
        mu += i * np.float64(hist[i])
    mu *= scale
    eps = np.float64(np.finfo(np.float32).eps)
    sigmas = np.full(256, -1.0)
    mu1 = 0.0
    q1 = 0.0
    max_sigma = 0.0
    max_val = 0
    for i in range(256):
        p_i = hist[i] * scale
        mu1 *= q1
        q1 += p_i
        q2 = 1.0 - q1
        if min(q1, q2) < eps or max(q1, q2) > 1.0 - eps:
            continue
        mu1 = (mu1 + i * p_i) / q1
        mu2 = (mu - q1 * mu1) / q2
        sigma = q1 * q2 * (mu1 - mu2) * (mu1 - mu2)
        sigmas[i] = sigma
        if sigma > max_sigma:
            max_sigma = sigma
            max_val = i
    near = max_sigma * (1.0 - 1e-9)
    below = 0  # the pixels at or below the level i
    at_best = 0
    for i in range(max_val + 1):
        at_best += hist[i]
    for i in range(256):
        below += hist[i]
        if below != at_best and sigmas[i] >= near and max_sigma > 0.0:
            return max_val, True
    return max_val, False


# --------------------------------------------------------------------------- refinement


@_jit
def _maps(points, g, steps32):
    """:func:`refine_maps` from the gradient ``g`` (float32, one row per point)."""
    npt = points.shape[0]
    ns = steps32.shape[0]
    nrm = np.zeros((npt, 2))
    ok = np.zeros(npt, np.bool_)
    mx = np.empty((npt, ns), np.float32)
    my = np.empty((npt, ns), np.float32)
    for p in range(npt):
        u = points[p, 0]
        v = points[p, 1]
        g0 = np.float64(g[p, 0])
        g1 = np.float64(g[p, 1])
        norm = math.hypot(g0, g1)
        if norm > 1e-6:
            ok[p] = True
            nrm[p, 0] = g0 / norm
            nrm[p, 1] = g1 / norm
        n0 = np.float32(nrm[p, 0])
        n1 = np.float32(nrm[p, 1])
        u32 = np.float32(u)
        v32 = np.float32(v)
        for s in range(ns):
            mx[p, s] = steps32[s] * n0 + u32
            my[p, s] = steps32[s] * n1 + v32
    return nrm, ok, mx, my


@_jit
def refine_maps(points, gx, gy, steps32):
    """The first half of ``contours._refine``: the unit gradient ``n`` (0 where the
    gradient is below 1e-6) at the contour pixels ``points`` and the float32 sample maps
    ``steps32 · n + (u, v)`` for ``cv2.remap``. Returns ``n``, ``ok``, ``mx``, ``my``."""
    npt = points.shape[0]
    g = np.empty((npt, 2), np.float32)
    for p in range(npt):
        g[p, 0] = gx[points[p, 1], points[p, 0]]
        g[p, 1] = gy[points[p, 1], points[p, 0]]
    return _maps(points, g, steps32)


@_jit
def _reflect101(i, n):
    """``cv2.BORDER_REFLECT_101`` of the index ``i`` (at most one step outside ``0..n-1``)."""
    if i < 0:
        return min(-i, n - 1)
    if i >= n:
        return max(2 * n - 2 - i, 0)
    return i


@_jit
def sobel_at(img, points):
    """``cv2.Sobel(img, cv2.CV_32F, 1, 0, ksize=3)`` and ``(…, 0, 1, …)`` of the float32
    image at the pixels ``points`` (``(u, v)`` rows) only, as an ``(n, 2)`` float32 array,
    bit for bit: cv2's separable filter, the row pass first (``[-1, 0, 1]`` resp.
    ``[1, 2, 1]`` as ``(left + right) + 2·centre``), then the column pass the same way;
    the border ``BORDER_REFLECT_101``. (That is the order of cv2's vectorised code, which
    it runs for images at least 17 px wide; its scalar code, for narrower images, adds
    ``(left + 2·centre) + right``.)"""
    h, w = img.shape
    npt = points.shape[0]
    g = np.empty((npt, 2), np.float32)
    two = np.float32(2.0)
    for p in range(npt):
        u = points[p, 0]
        v = points[p, 1]
        um = _reflect101(u - 1, w)
        up = _reflect101(u + 1, w)
        vm = _reflect101(v - 1, h)
        vp = _reflect101(v + 1, h)
        a = img[vm, up] - img[vm, um]
        b = img[v, up] - img[v, um]
        c = img[vp, up] - img[vp, um]
        g[p, 0] = (a + c) + two * b
        t = (img[vm, um] + img[vm, up]) + two * img[vm, u]
        d = (img[vp, um] + img[vp, up]) + two * img[vp, u]
        g[p, 1] = d - t
    return g


@_jit
def refine_maps_at(points, img, steps32):
    """:func:`refine_maps` with the gradient of :func:`sobel_at`, computed at the points
    only, not over the whole image."""
    return _maps(points, sobel_at(img, points), steps32)


@_jit
def refine_crossings(points, prof, nrm, ok, level, contrast, steps, nearest_first):
    """The second half of ``contours._refine``: from the profiles ``prof`` sampled along
    the gradient, the local level (or the object's, where the contrast is weak), its
    upward crossing nearest to the contour pixel, and the refined points."""
    npt = prof.shape[0]
    ns = prof.shape[1]
    out = np.empty((npt, 2))
    dstep = steps[1] - steps[0]
    for p in range(npt):
        # the means of numpy: (a + b) + c, then / 3
        inside = np.float64(prof[p, ns - 3]) + np.float64(prof[p, ns - 2])
        inside = (inside + np.float64(prof[p, ns - 1])) / 3.0
        outside = np.float64(prof[p, 0]) + np.float64(prof[p, 1])
        outside = (outside + np.float64(prof[p, 2])) / 3.0
        local = 0.5 * (inside + outside)
        lev = level[p] if (inside - outside) < 0.5 * contrast[p] else local
        i = nearest_first[0]
        found = False
        for t in range(nearest_first.shape[0]):
            s = nearest_first[t]
            if prof[p, s + 1] > lev and not prof[p, s] > lev:
                i = s
                found = True
                break
        found = found and ok[p]
        p0 = prof[p, i] - lev
        p1 = prof[p, i + 1] - lev
        if p1 != p0:
            frac = -p0 / (p1 - p0)
        else:
            frac = 0.5
        k = steps[i] + frac * dstep
        if not found:
            k = 0.0
        out[p, 0] = np.float64(points[p, 0]) + k * nrm[p, 0]
        out[p, 1] = np.float64(points[p, 1]) + k * nrm[p, 1]
    return out


# --------------------------------------------------------------------------- measures


@_jit
def _pairwise_sum(a, lo, n):
    """numpy's pairwise summation of ``a[lo:lo + n]`` (float64, contiguous), as
    ``ndarray.sum`` does it: blocks of at most 128 values summed in 8 interleaved partial
    sums, longer runs halved (at a multiple of 8) and the halves added; fewer than 8
    values one by one from 0. (``sum`` adds the result to 0.0, which turns -0.0 into
    0.0: :func:`centroids` does that.)"""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    if n <= 128:
        r0 = a[lo]
        r1 = a[lo + 1]
        r2 = a[lo + 2]
        r3 = a[lo + 3]
        r4 = a[lo + 4]
        r5 = a[lo + 5]
        r6 = a[lo + 6]
        r7 = a[lo + 7]
        i = lo + 8
        stop = lo + n - n % 8
        while i < stop:
            r0 += a[i]
            r1 += a[i + 1]
            r2 += a[i + 2]
            r3 += a[i + 3]
            r4 += a[i + 4]
            r5 += a[i + 5]
            r6 += a[i + 6]
            r7 += a[i + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < lo + n:
            res += a[i]
            i += 1
        return res
    n2 = n // 2
    n2 -= n2 % 8
    return _pairwise_sum(a, lo, n2) + _pairwise_sum(a, lo + n2, n - n2)


@_jit
def centroids(points, offsets):
    """``contours._centroid`` of the closed curves ``points[offsets[k]:offsets[k + 1]]``
    (float64): their signed areas and centres of area (NaN where the area is 0, where
    ``_centroid`` takes the mean of the points instead), numpy's sums replicated
    (:func:`_pairwise_sum`)."""
    nobj = offsets.shape[0] - 1
    area = np.empty(nobj)
    cen = np.full((nobj, 2), np.nan)
    npt = points.shape[0]
    c = np.empty(npt)
    sx = np.empty(npt)
    sy = np.empty(npt)
    for k in range(nobj):
        a = offsets[k]
        m = offsets[k + 1] - a
        for i in range(m):
            j = a + (i + 1) % m
            x = points[a + i, 0]
            y = points[a + i, 1]
            xn = points[j, 0]
            yn = points[j, 1]
            ci = x * yn - xn * y
            c[a + i] = ci
            sx[a + i] = (x + xn) * ci
            sy[a + i] = (y + yn) * ci
        s = 0.5 * (0.0 + _pairwise_sum(c, a, m))
        area[k] = s
        if s != 0.0:
            d = 6.0 * s
            cen[k, 0] = (0.0 + _pairwise_sum(sx, a, m)) / d
            cen[k, 1] = (0.0 + _pairwise_sum(sy, a, m)) / d
    return area, cen


@_jit
def contour_sizes(points, offsets):
    """``cv2.contourArea(c) + 0.5 * cv2.arcLength(c, True)`` of the integer contours
    ``points[offsets[k]:offsets[k + 1]]``, as OpenCV computes them (imgproc/src/shapedescr.cpp):
    the shoelace sum in float64 of the float32 coordinates, the edge lengths as float32
    square roots added in float64."""
    nobj = offsets.shape[0] - 1
    out = np.empty(nobj)
    for k in range(nobj):
        a = offsets[k]
        n = offsets[k + 1] - a
        if n == 0:
            out[k] = 0.0
            continue
        a00 = 0.0
        per = 0.0
        px = np.float32(points[a + n - 1, 0])
        py = np.float32(points[a + n - 1, 1])
        for i in range(a, a + n):
            x = np.float32(points[i, 0])
            y = np.float32(points[i, 1])
            a00 += np.float64(px) * np.float64(y) - np.float64(py) * np.float64(x)
            dx = x - px
            dy = y - py
            per += np.float64(np.sqrt(dx * dx + dy * dy))
            px = x
            py = y
        out[k] = abs(a00 * 0.5) + 0.5 * per
    return out


@_jit
def whole_and_lengths(raw, raw_offsets, poly, poly_offsets, w, h):
    """Per object: whether its contour pixels ``raw[raw_offsets[k]:…]`` keep off the
    border of a ``w`` × ``h`` image (``FlatObject.whole``), and the perimeter of its
    polygon ``poly[poly_offsets[k]:…]``, as ``extract_objects`` computes it with numpy:
    the C library's ``hypot`` of the edges, summed as ``ndarray.sum`` does
    (:func:`_pairwise_sum`)."""
    nobj = raw_offsets.shape[0] - 1
    whole = np.ones(nobj, np.bool_)
    length = np.empty(nobj)
    edges = np.empty(poly.shape[0])
    for k in range(nobj):
        for i in range(raw_offsets[k], raw_offsets[k + 1]):
            u = raw[i, 0]
            v = raw[i, 1]
            if u <= 0 or u >= w - 1 or v <= 0 or v >= h - 1:
                whole[k] = False
                break
        a = poly_offsets[k]
        n = poly_offsets[k + 1] - a
        for i in range(n):
            j = a + (i + 1) % n
            edges[a + i] = math.hypot(poly[j, 0] - poly[a + i, 0], poly[j, 1] - poly[a + i, 1])
        length[k] = 0.0 + _pairwise_sum(edges, a, n)
    return whole, length


# --------------------------------------------------------------------------- polygons


@_jit
def turn_parts(poly, offsets):
    """For the concatenated polygons ``poly[offsets[k]:offsets[k + 1]]`` (float32): the
    cross and dot products of the incoming and outgoing edge at every vertex (float64),
    whose ``arctan2`` is the turn ``contours._approx`` restarts at."""
    n = poly.shape[0]
    cross = np.zeros(n)
    dot = np.zeros(n)
    for k in range(offsets.shape[0] - 1):
        a = offsets[k]
        b = offsets[k + 1]
        c = b - a
        for j in range(c):
            i0 = a + (j - 1) % c
            i1 = a + j
            i2 = a + (j + 1) % c
            ix = np.float64(poly[i1, 0]) - np.float64(poly[i0, 0])
            iy = np.float64(poly[i1, 1]) - np.float64(poly[i0, 1])
            ox = np.float64(poly[i2, 0]) - np.float64(poly[i1, 0])
            oy = np.float64(poly[i2, 1]) - np.float64(poly[i1, 1])
            cross[i1] = ix * oy - iy * ox
            dot[i1] = ix * ox + iy * oy
    return cross, dot


@_jit
def _index_of(key, x, y, bits, curve, a, b):
    """``contours._indices_of`` for one point (bits ``key``, float64 ``x``, ``y``) on the
    curve ``a:b``: the first row with the same bits, else the nearest; relative to ``a``."""
    for i in range(a, b):
        if bits[i] == key:
            return i - a
    best = -1
    dmin = 0.0
    for i in range(a, b):
        dx = x - curve[i, 0]
        dy = y - curve[i, 1]
        d = dx * dx + dy * dy
        if best < 0 or d < dmin:
            best = i
            dmin = d
    return best - a


@_jit
def indices_of(points32, bits_points, bits_curve, curve):
    """``contours._indices_of`` (one curve): ``bits_*`` are the float32 rows as uint64."""
    out = np.empty(points32.shape[0], np.int64)
    for j in range(points32.shape[0]):
        out[j] = _index_of(bits_points[j], np.float64(points32[j, 0]), np.float64(points32[j, 1]),
                           bits_curve, curve, 0, curve.shape[0])
    return out


@_jit
def rolled_boundaries(turn, poly32, bits_poly, poly_offsets, bits_b, b64, b32, offsets):
    """Step two of ``contours._approx`` for concatenated objects: the start index (the
    boundary point of the sharpest vertex of the first polygon; -1 for a first polygon of
    fewer than 3 vertices) and the boundaries rolled to start there (float64 and float32).
    """
    nobj = offsets.shape[0] - 1
    starts = np.full(nobj, -1, np.int64)
    r64 = np.empty_like(b64)
    r32 = np.empty_like(b32)
    for k in range(nobj):
        a = offsets[k]
        b = offsets[k + 1]
        m = b - a
        pa = poly_offsets[k]
        pb = poly_offsets[k + 1]
        if pb - pa >= 3:
            best = pa
            for j in range(pa + 1, pb):
                if turn[j] > turn[best]:
                    best = j
            starts[k] = _index_of(bits_poly[best], np.float64(poly32[best, 0]),
                                  np.float64(poly32[best, 1]), bits_b, b64, a, b)
        s = max(starts[k], 0)
        for i in range(m):
            src = a + (i + s) % m
            r64[a + i, 0] = b64[src, 0]
            r64[a + i, 1] = b64[src, 1]
            r32[a + i, 0] = b32[src, 0]
            r32[a + i, 1] = b32[src, 1]
    return starts, r64, r32


@_jit
def _deviation(curve, a, b, base, m):
    """Largest distance of the points ``a..b`` (cyclic, of the curve of ``m`` points at
    ``base``) from the chord ``a``–``b`` (its largest distance from ``a`` for a null chord)."""
    p0x = curve[base + a, 0]
    p0y = curve[base + a, 1]
    d0 = curve[base + b, 0] - p0x
    d1 = curve[base + b, 1] - p0y
    length = math.hypot(d0, d1)
    end = b if b > a else b + m
    dev = 0.0
    for t in range(a, end + 1):
        i = base + (t % m if t >= m else t)
        qx = curve[i, 0] - p0x
        qy = curve[i, 1] - p0y
        if length == 0.0:
            c = math.hypot(qx, qy)
        else:
            c = abs(qx * d1 - qy * d0)
        if t == a or c > dev:
            dev = c
    if length == 0.0:
        return dev
    return dev / length


@_jit
def deviations(curve, idx):
    """``contours._deviations`` (one closed curve, vertex indices ``idx``)."""
    n = idx.shape[0]
    m = curve.shape[0]
    out = np.empty(n)
    for j in range(n):
        out[j] = _deviation(curve, idx[(j - 1) % n], idx[(j + 1) % n], 0, m)
    return out


@_jit
def pruned_vertices(poly32, bits_poly, poly_offsets, bits_r, r64, offsets, starts, epsilon):
    """The rest of ``contours._approx`` for concatenated objects, given the polygons
    ``approxPolyDP`` found on the boundaries rolled to ``starts``: their vertices' indices
    in the rolled boundaries (sorted, repeats dropped), then the greedy pruning.

    Returns ``count`` (per object; below 3: ``_approx`` gives the approxPolyDP polygon
    without indices) and, for the objects with ``count ≥ 3``, concatenated at
    ``vert_offsets``: the vertices and their indices in the boundaries as they were
    before rolling."""
    nobj = offsets.shape[0] - 1
    buf = np.empty(poly32.shape[0], np.int64)
    count = np.zeros(nobj, np.int64)
    for k in range(nobj):
        a = offsets[k]
        m = offsets[k + 1] - a
        pa = poly_offsets[k]
        n = poly_offsets[k + 1] - pa
        if n < 3:
            count[k] = n
            continue
        idx = buf[pa:pa + n]
        for j in range(n):
            idx[j] = _index_of(bits_poly[pa + j], np.float64(poly32[pa + j, 0]),
                               np.float64(poly32[pa + j, 1]), bits_r, r64, a, a + m)
        idx.sort()
        c = 1
        for j in range(1, n):
            if idx[j] > idx[c - 1]:
                idx[c] = idx[j]
                c += 1
        if c < 3:
            count[k] = c
            continue
        devs = np.empty(c)
        for j in range(c):
            devs[j] = _deviation(r64, idx[(j - 1) % c], idx[(j + 1) % c], a, m)
        while c > 3:
            j = 0
            for t in range(1, c):
                if devs[t] < devs[j]:
                    j = t
            if devs[j] > epsilon:
                break
            for t in range(j, c - 1):
                idx[t] = idx[t + 1]
                devs[t] = devs[t + 1]
            c -= 1
            jp = (j - 1) % c
            jn = j % c
            devs[jp] = _deviation(r64, idx[(jp - 1) % c], idx[(jp + 1) % c], a, m)
            devs[jn] = _deviation(r64, idx[(jn - 1) % c], idx[(jn + 1) % c], a, m)
        count[k] = c
    vert_offsets = np.zeros(nobj + 1, np.int64)
    for k in range(nobj):
        vert_offsets[k + 1] = vert_offsets[k] + (count[k] if count[k] >= 3 else 0)
    nv = vert_offsets[nobj]
    verts = np.empty((nv, 2))
    vidx = np.empty(nv, np.int64)
    for k in range(nobj):
        a = offsets[k]
        m = offsets[k + 1] - a
        v = vert_offsets[k]
        pa = poly_offsets[k]
        for j in range(vert_offsets[k + 1] - v):
            ix = buf[pa + j]
            verts[v + j, 0] = r64[a + ix, 0]
            verts[v + j, 1] = r64[a + ix, 1]
            vidx[v + j] = (ix + starts[k]) % m
    return count, vert_offsets, verts, vidx


@_jit
def _chamfers(poly, pa, n, chord, chamfer):
    """``contours._polish_prepare``'s edge lengths and chamfer edges of one polygon."""
    for i in range(n):
        j = pa + (i + 1) % n
        chord[i] = math.hypot(poly[j, 0] - poly[pa + i, 0], poly[j, 1] - poly[pa + i, 1])
    for i in range(n):
        neighbour = min(chord[(i - 1) % n], chord[(i + 1) % n])
        chamfer[i] = chord[i] < 10.0 and chord[i] < 0.4 * neighbour
    if n >= 4:
        two = np.empty(n, np.bool_)
        for i in range(n):
            pair = chord[i] + chord[(i + 1) % n]
            two[i] = pair < 10.0 and pair < 0.4 * min(chord[(i - 1) % n], chord[(i + 2) % n])
        for i in range(n):
            chamfer[i] = chamfer[i] or two[i] or two[(i - 1) % n]


@_jit
def _stretch(boundary, base, m, cum, i0, i1, chord):
    """``contours._segment_lines``' stretch from ``i0`` to ``i1`` (cyclic) on the boundary
    of ``m`` points at ``base``: its end (in the doubled boundary) and the arc range kept
    (2 px, at most a fifth of its length, trimmed at both ends)."""
    total = cum[m]
    end = i1 if i1 >= i0 else i1 + m
    last = end % m if end >= m else end
    length = (cum[last] - cum[i0]) % total
    if not length > 0:
        length = chord
    trim = min(2.0, 0.2 * length)
    return end, trim, length - trim


@_jit
def _cum(boundary, base, m):
    """Arc lengths along the closed boundary of ``m`` points at ``base`` (``m + 1``)."""
    cum = np.empty(m + 1)
    cum[0] = 0.0
    s = 0.0
    for i in range(m):
        j = base + (i + 1) % m
        s += math.hypot(boundary[j, 0] - boundary[base + i, 0],
                        boundary[j, 1] - boundary[base + i, 1])
        cum[i + 1] = s
    return cum


@_jit
def line_sums(boundary, offsets, poly, idx, poly_offsets, epsilon):
    """``contours._polish_prepare`` and the sums of ``contours._segment_lines`` for
    concatenated objects: object ``k``'s polygon is ``poly[poly_offsets[k]:...]`` with
    vertex indices ``idx`` (same offsets) in ``boundary[offsets[k]:offsets[k + 1]]``.

    Returns, per vertex (edge from it to the next): the edge length ``chord``, ``chamfer``
    and ``fit`` (a line is fitted along it); per object ``state`` (0: nothing to sharpen,
    1: sharpen); and per fitted edge (in vertex order): the number of points used, their
    mean and second moments ``sxx``, ``syy``, ``sxy`` about it.
    """
    nobj = offsets.shape[0] - 1
    nv = poly.shape[0]
    chord = np.zeros(nv)
    chamfer = np.zeros(nv, np.bool_)
    fit = np.zeros(nv, np.bool_)
    state = np.zeros(nobj, np.int64)
    min_fit = max(4.0, 3.0 * epsilon)
    for k in range(nobj):
        pa = poly_offsets[k]
        n = poly_offsets[k + 1] - pa
        m = offsets[k + 1] - offsets[k]
        if n < 3 or m < 8:
            continue
        _chamfers(poly, pa, n, chord[pa:pa + n], chamfer[pa:pa + n])
        all_chamfer = True
        for i in range(n):
            if not chamfer[pa + i]:
                all_chamfer = False
        if all_chamfer:
            continue
        state[k] = 1
        for i in range(n):
            fit[pa + i] = not chamfer[pa + i] and chord[pa + i] >= min_fit
    nfit = 0
    for i in range(nv):
        if fit[i]:
            nfit += 1
    n_in = np.zeros(nfit, np.int64)
    mean = np.zeros((nfit, 2))
    sxx = np.zeros(nfit)
    syy = np.zeros(nfit)
    sxy = np.zeros(nfit)
    f = 0
    for k in range(nobj):
        if state[k] == 0:
            continue
        pa = poly_offsets[k]
        n = poly_offsets[k + 1] - pa
        base = offsets[k]
        m = offsets[k + 1] - base
        cum = _cum(boundary, base, m)
        total = cum[m]
        for i in range(n):
            if not fit[pa + i]:
                continue
            i0 = idx[pa + i]
            i1 = idx[pa + (i + 1) % n]
            end, lo, hi = _stretch(boundary, base, m, cum, i0, i1, chord[pa + i])
            cnt = 0
            sx = 0.0
            sy = 0.0
            for t in range(i0, end + 1):
                pos = t - m if t >= m else t
                arc = (cum[pos] - cum[i0]) % total
                if arc >= lo and arc <= hi:
                    cnt += 1
                    sx += boundary[base + pos, 0]
                    sy += boundary[base + pos, 1]
            safe = max(np.float64(cnt), 1.0)
            cx = sx / safe
            cy = sy / safe
            a_xx = 0.0
            a_yy = 0.0
            a_xy = 0.0
            for t in range(i0, end + 1):
                pos = t - m if t >= m else t
                arc = (cum[pos] - cum[i0]) % total
                if arc >= lo and arc <= hi:
                    dx = boundary[base + pos, 0] - cx
                    dy = boundary[base + pos, 1] - cy
                    a_xx += dx * dx
                    a_yy += dy * dy
                    a_xy += dx * dy
            n_in[f] = cnt
            mean[f, 0] = cx
            mean[f, 1] = cy
            sxx[f] = a_xx
            syy[f] = a_yy
            sxy[f] = a_xy
            f += 1
    return chord, chamfer, fit, state, n_in, mean, sxx, syy, sxy


@_jit
def _rms(boundary, base, m, cum, i0, i1, chord, cx, cy, ux, uy):
    """RMS distance of a stretch's points from the line through ``(cx, cy)`` along
    ``(ux, uy)`` (``contours._segment_lines``)."""
    total = cum[m]
    end, lo, hi = _stretch(boundary, base, m, cum, i0, i1, chord)
    cnt = 0
    s = 0.0
    for t in range(i0, end + 1):
        pos = t - m if t >= m else t
        arc = (cum[pos] - cum[i0]) % total
        if arc >= lo and arc <= hi:
            cnt += 1
            dx = boundary[base + pos, 0] - cx
            dy = boundary[base + pos, 1] - cy
            r = dy * ux - dx * uy
            s += r * r
    return math.sqrt(s / max(np.float64(cnt), 1.0))


@_jit
def _signed_area(p, a, b):
    s = 0.0
    n = b - a
    for i in range(n):
        j = a + (i + 1) % n
        s += p[a + i, 0] * p[j, 1] - p[j, 0] * p[a + i, 1]
    return 0.5 * s


@_jit
def _oriented_into(src, a, b, dst, d):
    """``contours._oriented`` of ``src[a:b]`` written to ``dst[d:]``."""
    n = b - a
    rev = _signed_area(src, a, b) > 0
    for i in range(n):
        j = a + ((n - i) % n if rev else i)
        dst[d + i, 0] = src[j, 0]
        dst[d + i, 1] = src[j, 1]


@_jit
def polished_polygons(boundary, offsets, poly, idx, poly_offsets, epsilon, chord, chamfer,
                      fit, state, n_in, mean, u, sin_min):
    """``contours._polish_finish`` for concatenated objects, given :func:`line_sums` and
    the lines' unit directions ``u`` (from numpy's ``arctan2``, cos and sin), and the
    orientation of ``contours._oriented``. Returns the polished polygons (object ``k``'s
    at ``poly_offsets[k]``, ``count[k]`` vertices), ``count`` and the oriented polygons
    ``poly``."""
    nobj = offsets.shape[0] - 1
    nv = poly.shape[0]
    res = np.empty((nv, 2))
    count = np.zeros(nobj, np.int64)
    oriented = np.empty((nv, 2))
    straight_rms = 0.25 * epsilon
    f = 0
    for k in range(nobj):
        pa = poly_offsets[k]
        n = poly_offsets[k + 1] - pa
        _oriented_into(poly, pa, pa + n, oriented, pa)
        if state[k] == 0:
            _oriented_into(poly, pa, pa + n, res, pa)
            count[k] = n
            continue
        base = offsets[k]
        m = offsets[k + 1] - base
        cum = _cum(boundary, base, m)
        has_line = np.zeros(n, np.bool_)
        straight = np.zeros(n, np.bool_)
        line = np.zeros((n, 4))
        for i in range(n):
            if not fit[pa + i]:
                continue
            if n_in[f] >= 3:
                rms = _rms(boundary, base, m, cum, idx[pa + i], idx[pa + (i + 1) % n],
                           chord[pa + i], mean[f, 0], mean[f, 1], u[f, 0], u[f, 1])
                has_line[i] = True
                straight[i] = rms <= straight_rms
                line[i, 0] = mean[f, 0]
                line[i, 1] = mean[f, 1]
                line[i, 2] = u[f, 0]
                line[i, 3] = u[f, 1]
            f += 1
        edges = np.empty(n, np.int64)
        ne = 0
        for i in range(n):
            if not chamfer[pa + i]:
                edges[ne] = i
                ne += 1
        out = np.empty((n, 2))
        no = 0
        for e in range(ne):
            kk = edges[e]
            kn = edges[(e + 1) % ne]
            stop = kn + (n if kn <= kk else 0)
            nreg = stop - kk
            replaced = False
            if has_line[kk] and has_line[kn] and (nreg > 1 or (straight[kk] and straight[kn])):
                c1x, c1y, u1x, u1y = line[kk, 0], line[kk, 1], line[kk, 2], line[kk, 3]
                c2x, c2y, u2x, u2y = line[kn, 0], line[kn, 1], line[kn, 2], line[kn, 3]
                sin = u1x * u2y - u1y * u2x
                if abs(sin) >= sin_min:
                    lam = ((c2x - c1x) * u2y - (c2y - c1y) * u2x) / sin
                    x0 = c1x + lam * u1x
                    x1 = c1y + lam * u1y
                    short = 0.0
                    for t in range(kk + 1, stop):
                        short += chord[pa + t % n]
                    near = np.inf
                    for t in range(kk + 1, stop + 1):
                        j = pa + t % n
                        dd = math.hypot(x0 - poly[j, 0], x1 - poly[j, 1])
                        if dd < near:
                            near = dd
                    if near <= 3.0 + short:
                        out[no, 0] = x0
                        out[no, 1] = x1
                        no += 1
                        replaced = True
            if not replaced:
                for t in range(kk + 1, stop + 1):
                    j = pa + t % n
                    out[no, 0] = poly[j, 0]
                    out[no, 1] = poly[j, 1]
                    no += 1
        if no >= 3:
            _oriented_into(out, 0, no, res, pa)
            count[k] = no
        else:
            _oriented_into(poly, pa, pa + n, res, pa)
            count[k] = n
    return res, count, oriented
