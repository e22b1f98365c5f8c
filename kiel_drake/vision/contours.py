"""Flat objects on the working plane: segmentation, outer contours, polygons (report §1.4).

Implements the image-processing side of §1.4–1.4.3 of Kiel report 9901: separate the
objects from a non-homogeneous, noisy background (§1.4.1), take the closed outer contour of
each, approximate it by a polygon (the "approximation of the contour by straight lines" of
§1.4.2, eq. 5), and measure the features of §1.4.3: area ``F_O``, contour length ``l_O``,
normalised area (circularity) ``F_A = F_O / l_O²``, and the centre of area.

OpenCV does the standard steps (Gaussian blur, median filter for the background,
Otsu's threshold, ``findContours`` with ``RETR_EXTERNAL``, ``approxPolyDP``, bilinear
sampling). Hand-written, because no library has it in this form: the choice of polarity,
the contrast test for "no object", the threshold adjustment, the sub-pixel refinement of
the boundary and the corner sharpening of the polygon.

Hand-written for speed only (numba, :mod:`kiel_drake.vision.contour_kernels`; the numpy
versions here stay as the fallback without numba and as the kernels' twins in the tests,
with the same results bit for bit): the full-frame elementwise passes (the polarity's
tails collected while flattening, the table's median and MAD while thresholding), the
per-object order statistics, the centroids, perimeters and border tests of all objects at
once (numpy's pairwise sums written out), the size test of the contours
(``cv2.contourArea`` and ``cv2.arcLength`` replicated, as they are simple and
well-defined), and the turning functions of all polygons in one call
(``turning.turning_functions_batch``). Calling a library function per object costs more than
the work on arrays of tens to hundreds of elements. Also compiled, full-frame: the
table's bilinear upsampling (computed row by row inside the flattening pass; IPP's
``cv2.resize`` replicated bit for bit, checked once per size, else ``cv2.resize``),
the histogram for Otsu's threshold and the threshold (OpenCV's; ``cv2.threshold`` on a
near tie, which IPP may break otherwise), and the sums for the contrast test (float64,
in another order than ``cv2.sumElems`` and ``cv2.mean``). The blurs, the median filter,
the reduction, the opening, ``findContours``, ``approxPolyDP`` and the bilinear sampling
stay OpenCV's (their results depend on its SIMD or IPP code; ``cv2.remap`` is called on
a few long rows of samples, which it processes faster than many short ones, with the
same values).

Limitations: the table must fill most of the view (objects covering more than half of the
median window are taken for table); objects closer than about 2 px merge; with
``polarity="dark"`` a dark shadow touching an object merges with it.

Segmentation, step by step
--------------------------
1. Light Gaussian blur (``blur_sigma`` px) against sensor noise.
2. Background flattening: the table is estimated by a median filter over a square of
   ``background_size`` px, computed on an image reduced up to 8× (a window of at least 8
   reduced pixels) and smoothed. The median ignores whatever covers less than half of its
   window — objects, and soft shadows — but follows slow illumination changes and shading.
   The flattened image ``F`` (blurred image minus table, or table minus blurred image for
   dark objects) is about 0 on the table and large on objects; for bright objects the
   shadows are negative and drop out.
3. Otsu's threshold on ``F``. If the two classes differ by less than ``min_contrast`` grey
   levels there is no object: an empty list is returned (a uniform or merely textured
   table gives no objects). Otherwise the threshold is lowered to the table class's median
   plus six robust standard deviations (MAD), but at least ``min_contrast / 2`` above the
   median, when that is lower, so that objects dimmer than the average are not cut. (The
   boundary position does not depend on this threshold: see step 5.)
4. A 3 × 3 opening of the binary mask removes specks and one-pixel bridges; outer contours
   of the remaining regions (``cv2.findContours``, ``RETR_EXTERNAL``).
5. Sub-pixel boundary (``refine=True``): every contour pixel is moved along the local
   gradient of ``F`` to where ``F``, bilinearly interpolated, crosses the level half way
   between the plateaus 2.5–3 px inside and outside along that line (the 50 % coverage
   line of an anti-aliased edge, locally, so shadows and uneven light along the contour do
   not shift it; where the local contrast is weak, e.g. at corners, the object's level —
   half way between the medians just inside and just outside it — is used). This removes
   the half-pixel bias of pixel contours. The contours of all objects are refined in one
   vectorised pass.
6. ``cv2.approxPolyDP`` on that boundary with tolerance ``epsilon`` px, restarted from the
   sharpest corner, then pruned, greedily, of the vertex whose neighbours' chord stays
   closest to the boundary, while that is within ``epsilon`` (OpenCV forces vertices at
   its start and farthest points).
   The rounding of anti-aliased corners makes Douglas–Peucker cut corners with short
   *chamfer* edges; corners between straight edges (and chamfered corners) are restored as
   the intersection of lines fitted to the boundary along the adjacent edges (see
   ``_polish``). Should the polygon not be simple (rare: thin, noisy parts), it is redone
   with 1.5 × ``epsilon``, on the raw pixel contour, and with 2.5 × ``epsilon``; failing
   all, the first polygon is kept and the recogniser reports the object as unknown. The
   check is the computation of the polygon's turning function (§1.4.2), which is kept as
   :attr:`FlatObject.turning` for the recogniser.

``polarity="auto"`` picks "bright" or "dark" by the stronger deviation from the table: the
99.9th percentile of the deviation (over every other pixel in both directions) is compared
with (minus) the 0.1st. Soft shadows are weaker than the objects, so they do not flip the
choice; pass the polarity explicitly when that cannot be relied on.

Orientation convention
----------------------
Polygons and boundaries are in image coordinates ``(u, v)`` (u right, v down, pixels). They
are ordered so that the interior is on the **left** when walking along them in the
right-handed frame ``x = u, y = −v`` (the image as displayed, y up): counter-clockwise as
seen on the screen. In ``(u, v)`` arithmetic their shoelace area is therefore negative.
:attr:`FlatObject.plane_polygon` gives the ``(u, −v)`` vertices, counter-clockwise, ready for
:mod:`kiel_drake.vision.turning`. The area ``F_O`` and the centroid come from the dense
sub-pixel boundary; ``l_O`` is the perimeter of the polygon (the curve the turning function
is taken of).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache, cached_property
from itertools import accumulate
from types import ModuleType
from typing import Any

import cv2
import numpy as np

from kiel_drake.vision.images import check_image_size
from kiel_drake.vision.turning import TurningFunction, turning_function, turning_functions_batch

__all__ = ["FlatObject", "extract_objects", "check_grey_image"]

_POLARITIES = ("bright", "dark", "auto")
_FLIP_V = np.array([1.0, -1.0])
_REMAP_ROWS = 30000  # cv2.remap needs maps of fewer than 32767 rows
_REMAP_COLS = 30000  # and of fewer than 32767 columns
_STEPS = np.arange(-3.0, 3.0001, 0.25)  # samples along the gradient (px) in _refine
_STEPS32 = _STEPS.astype(np.float32)
_SIN_10 = float(np.sin(np.radians(10.0)))
# images at least this wide: the kernels compute cv2.Sobel's gradient at the contour pixels
# only (cv2's vectorised code; below 17 px it takes its scalar code, which sums in another
# order: a margin)
_SOBEL_AT_MIN_WIDTH = 64
_BOX3, _BOX5, _BOX7 = (np.ones((k, k), np.uint8) for k in (3, 5, 7))
# the intervals between the samples, nearest to the contour pixel first (stable: on a tie
# the one further out comes first)
_NEAREST_FIRST = np.argsort(np.abs(0.5 * (_STEPS[:-1] + _STEPS[1:])), kind="stable")


@cache
def _compiled() -> ModuleType | None:
    """The numba kernels (:mod:`kiel_drake.vision.contour_kernels`), or None without numba.

    With them the per-object work runs compiled, all objects at once (``_*_compiled``
    below); without them the numpy versions run, which are also the kernels' twins in
    the tests. The results are the same.
    """
    try:
        from kiel_drake.vision import contour_kernels
        from kiel_drake.vision.compiled import ensure_compiled
    except ImportError:  # numba missing or unusable: the numpy versions run
        return None
    ensure_compiled(contour_kernels, _warm_up)  # compiled once per machine, announced
    return contour_kernels


def warm_up_image(bright: bool = True, size: int = 160) -> np.ndarray:
    """A small drawn scene (a triangle, an L, a disc and a bar on a shaded table) for the
    kernels' warm-up (:mod:`kiel_drake.vision.compiled`): light objects, or dark ones."""
    img = np.repeat(np.linspace(70.0, 110.0, size, dtype=np.float32)[None, :], size, axis=0)
    level = 210.0 if bright else 10.0
    polygons = [[(20, 20), (70, 28), (30, 68)], [(95, 20), (140, 20), (140, 34), (109, 34),
                                                 (109, 70), (95, 70)], [(20, 100), (70, 110),
                                                                         (66, 130), (16, 120)]]
    for poly in polygons:
        cv2.fillPoly(img, [np.array(poly, np.int32)], level)
    cv2.circle(img, (115, 115), 22, level, -1)
    return cv2.GaussianBlur(img, (0, 0), 0.8).astype(np.uint8)


def _warm_up() -> None:
    """Every kernel of :mod:`contour_kernels` compiled: both polarities, both options."""
    for bright in (True, False):
        extract_objects(warm_up_image(bright))
        extract_objects(warm_up_image(bright), polarity="bright" if bright else "dark",
                        refine=False, background_size=0, blur_sigma=0.0)


@dataclass(frozen=True, eq=False)
class FlatObject:
    """A flat object seen on the working plane (report §1.4.2–1.4.3).

    Attributes
    ----------
    polygon : numpy.ndarray
        ``(N, 2)`` float polygon vertices ``(u, v)`` px; interior on the left in the y-up
        frame ``(u, −v)`` (counter-clockwise on screen), see the module docstring.
    area : float
        ``F_O``, enclosed area in px², from the sub-pixel boundary.
    length : float
        ``l_O``, perimeter of :attr:`polygon` in px.
    normalised_area : float
        ``F_A = F_O / l_O²`` (circularity, §1.4.3; ``1/(4π)`` for a disc).
    centroid : numpy.ndarray
        ``(2,)`` centre of area ``(u, v)`` px.
    whole : bool
        False when the object's contour touches the image border (the object may be cut).
    contour : numpy.ndarray
        ``(M, 2)`` int raw outer contour pixels ``(u, v)`` from ``cv2.findContours``.
    boundary : numpy.ndarray
        ``(M, 2)`` float sub-pixel boundary points ``(u, v)``, ordered like :attr:`polygon`.
    """

    polygon: np.ndarray
    area: float
    length: float
    normalised_area: float
    centroid: np.ndarray
    whole: bool
    contour: np.ndarray
    boundary: np.ndarray

    @property
    def plane_polygon(self) -> np.ndarray:
        """Polygon as ``(u, −v)``: counter-clockwise in a right-handed y-up frame."""
        return self.polygon * np.array([1.0, -1.0])

    @cached_property
    def turning(self) -> TurningFunction:
        """Turning function of :attr:`plane_polygon` (§1.4.2, eq. 5), computed once.

        Raises ValueError when the polygon is not simple (see
        :func:`kiel_drake.vision.turning.clean_polygon`).
        """
        return turning_function(self.plane_polygon)


def check_grey_image(image: Any, name: str = "image") -> np.ndarray:
    """Validate a grey image and return it as a contiguous ``(H, W)`` uint8 array.

    Parameters
    ----------
    image : numpy.ndarray
        ``(H, W)`` or ``(H, W, 1)`` uint8 array, H, W ≥ 3.
    name : str
        Name used in error messages.

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` uint8, C-contiguous.

    Raises
    ------
    TypeError
        Not a numpy array.
    ValueError
        Wrong dtype or shape, or more pixels than
        :data:`kiel_drake.vision.images.MAX_IMAGE_PIXELS`.
    """
    if not isinstance(image, np.ndarray):
        raise TypeError(
            f"{name}: expected a numpy uint8 array of shape (H, W), got {type(image).__name__}"
        )
    if image.dtype != np.uint8:
        raise ValueError(f"{name}: expected dtype uint8 (grey image), got dtype {image.dtype}")
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim != 2:
        raise ValueError(
            f"{name}: expected a grey image of shape (H, W) or (H, W, 1), got shape "
            f"{image.shape}"
        )
    if image.shape[0] < 3 or image.shape[1] < 3:
        raise ValueError(f"{name}: expected at least 3 × 3 pixels, got shape {image.shape}")
    check_image_size(image, name)
    return np.ascontiguousarray(image)


def _background(blur: np.ndarray, size: int) -> np.ndarray | np.float32:
    """Table estimate: median filter over ``size`` px at reduced scale, then smoothed.

    The median ignores whatever covers less than half of its window: objects, and shadows,
    bright or dark alike, while following slow changes of illumination.
    """
    if size <= 0:
        return np.float32(np.median(blur))
    h, w = blur.shape
    return cv2.resize(_background_small(blur, size), (w, h), interpolation=cv2.INTER_LINEAR)


def _background_small(blur: np.ndarray, size: int) -> np.ndarray:
    """:func:`_background` (``size > 0``) before it is resized to the image's size."""
    h, w = blur.shape
    f = int(max(1, min(8, size // 8, h // 8, w // 8)))
    small = cv2.resize(blur, (max(1, w // f), max(1, h // f)), interpolation=cv2.INTER_AREA)
    k = max(3, int(round(size / f)) | 1)
    k = max(3, min(k, (min(small.shape) // 2) * 2 - 1))
    small8 = np.clip(np.round(small), 0, 255).astype(np.uint8)
    bg = cv2.medianBlur(small8, k).astype(np.float32)
    return cv2.GaussianBlur(bg, (0, 0), max(1.0, k / 6.0), borderType=cv2.BORDER_REPLICATE)


@cache
def _linear_weights(n_dst: int, n_src: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The source indices ``i0``, ``i1`` and the float32 weights ``f`` of the bilinear
    ``cv2.resize`` along one axis: ``(d + 0.5) · n_src / n_dst - 0.5``, clamped at the
    borders (weight 0 on the first or last source pixel)."""
    x = (np.arange(n_dst) + 0.5) * (n_src / n_dst) - 0.5
    i0 = np.floor(x).astype(np.int64)
    f = (x - i0).astype(np.float32)
    f[(i0 < 0) | (i0 >= n_src - 1)] = 0.0
    i0 = np.clip(i0, 0, n_src - 1)
    i1 = np.minimum(i0 + 1, n_src - 1)
    for a in (i0, i1, f):
        a.flags.writeable = False
    return i0, i1, f


@cache
def _lerp_is_resize(
    kern: ModuleType, small: tuple[int, int], shape: tuple[int, int], ipp: bool
) -> bool:
    """Whether the kernels' bilinear upsampling (:func:`contour_kernels.lerp_rows`, then
    :func:`contour_kernels.upsampled`) gives ``cv2.resize``'s values bit for bit for these
    sizes, checked once on random values (it replicates IPP's resize, which OpenCV
    calls when ``ipp``; OpenCV's own code rounds differently)."""
    src = np.random.default_rng(0).uniform(0.0, 255.0, small).astype(np.float32)
    ref = cv2.resize(src, shape[::-1], interpolation=cv2.INTER_LINEAR)
    out = np.empty(shape, np.float32)
    kern.upsampled(*_background_rows_of(kern, src, shape), out)
    return out.tobytes() == ref.tobytes()


def _background_rows_of(
    kern: ModuleType, small: np.ndarray, shape: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``small`` resized along the rows to the width of ``shape`` and the rows and
    weights of the vertical pass (``contour_kernels.flattened``'s ``rows, r0, r1, f``)."""
    h, w = shape
    i0, i1, f = _linear_weights(w, small.shape[1])
    return (kern.lerp_rows(small, i0, i1, f), *_linear_weights(h, small.shape[0]))


@cache
def _identity_rows(h: int) -> tuple[np.ndarray, np.ndarray]:
    r = np.arange(h, dtype=np.int64)
    z = np.zeros(h, np.float32)
    r.flags.writeable = z.flags.writeable = False
    return r, z


def _background_rows(
    kern: ModuleType, blur: np.ndarray, size: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_background` (``size > 0``) as the kernels take it: the reduced table
    resized along the rows, and the rows and weights of the vertical pass (the
    full-size table is never stored). Where the kernels' upsampling is not
    ``cv2.resize``'s (:func:`_lerp_is_resize`), the full-size table of ``cv2.resize``
    with the identity for the vertical pass."""
    small = _background_small(blur, size)
    if _lerp_is_resize(kern, small.shape, blur.shape, cv2.ipp.useIPP()):
        return _background_rows_of(kern, small, blur.shape)
    h, w = blur.shape
    r, z = _identity_rows(h)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR), r, r, z


def _auto_bright(blur: np.ndarray, bg: np.ndarray | np.float32) -> bool:
    """True when the strongest deviations from the table are brighter than it.

    The 99.9th and 0.1st percentiles (linear interpolation, as ``np.percentile``) of the
    deviation from the table, over every other pixel in both directions, are compared.
    """
    dev = (blur[::2, ::2] - (bg[::2, ::2] if isinstance(bg, np.ndarray) else bg)).ravel()
    return _percentile(dev, 99.9) >= -_percentile(dev, 0.1)


def _tail_sizes(shape: tuple[int, int]) -> tuple[int, int, int]:
    """For ``contour_kernels.flattened_tails``: the number of deviations and how many of
    the smallest and of the largest the two percentiles need."""
    h, w = shape
    n = ((h + 1) // 2) * ((w + 1) // 2)
    k_low = int(np.floor((n - 1) * 0.1 / 100.0))
    k_high = int(np.floor((n - 1) * 99.9 / 100.0))
    return n, min(n, k_low + 2), min(n, n - k_high)


def _bright_of_tails(n: int, low: np.ndarray, high: np.ndarray) -> bool:
    """:func:`_auto_bright`'s decision from the ascending tails of the ``n`` deviations."""
    hi = _percentile_of_sorted(high, n - high.shape[0], n, 99.9)
    return hi >= -_percentile_of_sorted(low, 0, n, 0.1)


def _percentile_of_sorted(tail: np.ndarray, first: int, n: int, q: float) -> float:
    """:func:`_percentile` of ``n`` values of which ``tail`` are the ascending order
    statistics ``first, first + 1, …`` (it must hold the ones needed)."""
    pos = (n - 1) * q / 100.0
    k = int(np.floor(pos))
    t = pos - k
    a = float(tail[k - first])
    if t == 0.0 or k + 1 >= n:
        return a
    b = float(tail[k + 1 - first])
    return a + (b - a) * t


def _percentile(x: np.ndarray, q: float) -> float:
    """``np.percentile(x, q)`` of a non-empty 1-D array by single selections (numpy's
    selection of several order statistics at once is much slower)."""
    n = x.shape[0]
    pos = (n - 1) * q / 100.0
    k = int(np.floor(pos))
    t = pos - k
    part = np.partition(x, k)
    a = float(part[k])
    if t == 0.0 or k + 1 >= n:
        return a
    b = float(part[k + 1:].min())
    return a + (b - a) * t


def _check_number(value: Any, name: str, minimum: float, strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name}: expected a number, got {type(value).__name__}")
    value = float(value)
    if not np.isfinite(value) or value < minimum or (strict and value == minimum):
        rel = ">" if strict else ">="
        raise ValueError(f"{name}: expected a finite number {rel} {minimum}, got {value}")
    return value


def _offsets(sizes: list[int]) -> np.ndarray:
    """``[0, s0, s0 + s1, …]`` as int64 (``np.cumsum`` of a list costs more than this)."""
    return np.array([0, *accumulate(sizes)], np.int64)


def _nxt(x: np.ndarray) -> np.ndarray:
    """``x[i + 1]`` cyclically (cheaper than ``np.roll``)."""
    return np.concatenate((x[1:], x[:1]))


def _prv(x: np.ndarray) -> np.ndarray:
    """``x[i - 1]`` cyclically."""
    return np.concatenate((x[-1:], x[:-1]))


def _median(x: np.ndarray) -> float:
    """Median of a non-empty 1-D array (as ``np.median``, with less overhead)."""
    n = x.shape[0]
    k = n // 2
    part = np.partition(x, k)
    if n % 2:
        return float(part[k])
    return 0.5 * (float(part[:k].max()) + float(part[k]))


def _signed_area(p: np.ndarray) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, _nxt(y)) - np.dot(_nxt(x), y))


def _centroid(p: np.ndarray) -> tuple[float, np.ndarray]:
    """Signed area and centre of area of a closed polygon (Green's theorem)."""
    x, y = p[:, 0], p[:, 1]
    xn, yn = _nxt(x), _nxt(y)
    c = x * yn - xn * y
    a = 0.5 * float(c.sum())
    if a == 0.0:
        return 0.0, p.mean(axis=0)
    cen = np.array([((x + xn) * c).sum(), ((y + yn) * c).sum()]) / (6.0 * a)
    return a, cen


def _refine(
    points: np.ndarray,
    flat: np.ndarray,
    gx: np.ndarray,
    gy: np.ndarray,
    level: float | np.ndarray,
    contrast: float | np.ndarray,
) -> np.ndarray:
    """Move contour pixels along the gradient to the sub-pixel ``level`` crossing of ``flat``.

    ``level`` and ``contrast`` are the object's (scalars, or one per point when several
    contours are refined at once).
    """
    u = points[:, 0]
    v = points[:, 1]
    g = np.column_stack((gx[v, u], gy[v, u])).astype(np.float64)
    norm = np.hypot(g[:, 0], g[:, 1])
    ok = norm > 1e-6
    n = np.zeros_like(g)
    n[ok] = g[ok] / norm[ok, None]
    steps = _STEPS
    n32 = n.astype(np.float32)  # sample positions in float32, as cv2.remap takes them
    mx = _STEPS32 * n32[:, :1]
    mx += u.astype(np.float32)[:, None]
    my = _STEPS32 * n32[:, 1:]
    my += v.astype(np.float32)[:, None]
    # cv2.remap takes maps of fewer than 32767 rows: sample in chunks
    chunks = [
        cv2.remap(flat, mx[r:r + _REMAP_ROWS], my[r:r + _REMAP_ROWS], cv2.INTER_LINEAR,
                  borderMode=cv2.BORDER_REPLICATE)
        for r in range(0, mx.shape[0], _REMAP_ROWS)
    ]
    prof = chunks[0] if len(chunks) == 1 else np.concatenate(chunks)
    # local level: half way between the plateaus 2.5-3 px inside and outside (handles
    # shadows and uneven lighting along the contour); the object's level where the local
    # contrast is weak (corners, neighbours)
    inside = prof[:, -3:].astype(np.float64).mean(axis=1)
    outside = prof[:, :3].astype(np.float64).mean(axis=1)
    local = 0.5 * (inside + outside)
    weak = (inside - outside) < 0.5 * contrast
    lev = np.where(weak, level, local)
    # the upward crossing of the level nearest to the contour pixel (ties: the outer one)
    above = prof > lev[:, None]
    cross = above[:, 1:] & ~above[:, :-1]
    first = cross[:, _NEAREST_FIRST].argmax(axis=1)
    i = _NEAREST_FIRST[first]
    rows = np.arange(prof.shape[0])
    found = cross[rows, i] & ok
    p0 = prof[rows, i] - lev
    p1 = prof[rows, i + 1] - lev
    frac = np.where(p1 != p0, -p0 / np.where(p1 != p0, p1 - p0, 1.0), 0.5)
    k = steps[i] + frac * (steps[1] - steps[0])
    k = np.where(found, k, 0.0)
    return points.astype(np.float64) + k[:, None] * n


def _refine_compiled(
    kern: ModuleType,
    points: np.ndarray,
    flat: np.ndarray,
    level: np.ndarray,
    contrast: np.ndarray,
) -> np.ndarray:
    """:func:`_refine` with the kernels (``level`` and ``contrast`` one per point), with
    the gradient ``cv2.Sobel`` gives computed at the points only; the sampling is still
    ``cv2.remap``'s."""
    if flat.shape[1] >= _SOBEL_AT_MIN_WIDTH:
        n, ok, mx, my = kern.refine_maps_at(points, flat, _STEPS32)
    else:  # cv2 filters narrow images in its scalar code, which sums in another order
        gx = cv2.Sobel(flat, cv2.CV_32F, 1, 0, ksize=3)
        gy = cv2.Sobel(flat, cv2.CV_32F, 0, 1, ksize=3)
        n, ok, mx, my = kern.refine_maps(points, gx, gy, _STEPS32)
    prof = _remap_points(flat, mx, my)
    return kern.refine_crossings(points, prof, n, ok, level, contrast, _STEPS, _NEAREST_FIRST)


def _remap_points(flat: np.ndarray, mx: np.ndarray, my: np.ndarray) -> np.ndarray:
    """``cv2.remap`` (bilinear, replicated border) of the ``(N, S)`` float32 sample maps
    of N points, laid out as a few long rows of many points' samples (and one row for
    the rest): ``remap`` takes about half the time on 10 000-sample rows as on rows of
    S = 25, and each sample's value depends on its coordinates only, not on the layout
    (the tests compare with the ``(N, S)`` layout)."""
    npt, ns = mx.shape
    rows = -(-npt // (_REMAP_COLS // ns))
    per_row = -(-npt // rows)  # points per row, the rows balanced
    full = npt // per_row
    prof = np.empty((npt, ns), np.float32)
    for a, b, r in ((0, full * per_row, full), (full * per_row, npt, 1)):
        if b > a:
            dst = prof[a:b].reshape(r, -1)
            out = cv2.remap(flat, mx[a:b].reshape(r, -1), my[a:b].reshape(r, -1),
                            cv2.INTER_LINEAR, dst=dst, borderMode=cv2.BORDER_REPLICATE)
            if out is not dst:  # pragma: no cover - cv2 writes into dst
                dst[...] = out
    return prof


def _oriented(poly: np.ndarray) -> np.ndarray:
    """The polygon with interior on the left in the y-up frame ``(u, −v)`` (negative
    shoelace area in ``(u, v)``), vertex 0 kept first."""
    if _signed_area(poly) > 0:
        return np.concatenate((poly[:1], poly[:0:-1]))
    return poly


_ATTEMPTS = ((False, 1.0), (False, 1.5), (True, 1.0), (False, 2.5))  # (raw pixels?, ε ×)


def _simple_polygon(
    boundary: np.ndarray,
    raw: np.ndarray,
    epsilon: float,
    start: int = 0,
    first: np.ndarray | None = None,
) -> tuple[np.ndarray | None, TurningFunction | None]:
    """A simple polygon of the boundary; retried coarser and on the raw pixels if needed.

    Returns the polygon, oriented by :func:`_oriented`, and its turning function (which
    validates it), or the first polygon found and None when none is simple, or
    ``(None, None)``. ``start`` and ``first`` continue after attempts already made.
    """
    for use_raw, factor in _ATTEMPTS[start:]:
        pts = np.asarray(raw if use_raw else boundary, dtype=np.float64)
        eps = factor * epsilon
        poly, idx = _approx(pts, eps)
        if poly.shape[0] < 3:
            continue
        polished = _oriented(_polish(poly, idx, pts, eps))
        poly = _oriented(poly)
        for cand in (polished, poly):
            try:
                return cand, turning_function(cand * _FLIP_V)
            except ValueError:
                pass
        if first is None:
            first = poly
    return first, None


def _simple_polygons(
    boundaries: list[np.ndarray], raws: list[np.ndarray], epsilon: float
) -> list[tuple[np.ndarray | None, TurningFunction | None]]:
    """:func:`_simple_polygon` of several boundaries, the line fits of the first attempt
    (:func:`_polish`) done for all of them at once."""
    first = [_approx(b, epsilon) for b in boundaries]
    prep = [
        _polish_prepare(poly, idx, b, epsilon) if poly.shape[0] >= 3 else None
        for (poly, idx), b in zip(first, boundaries, strict=True)
    ]
    todo = [k for k, p in enumerate(prep) if p is not None and p[3].size]
    fits: dict[int, tuple[np.ndarray, ...]] = {}
    if todo:
        n_fit = [prep[k][3].size for k in todo]
        sizes = [boundaries[k].shape[0] for k in todo]
        offsets = np.cumsum([0, *sizes[:-1]])
        lines = _segment_lines(
            np.concatenate([boundaries[k] for k in todo]),
            np.concatenate([prep[k][0] for k in todo]),
            np.concatenate([first[k][1][prep[k][3]] for k in todo]).astype(np.int64),
            np.concatenate(
                [first[k][1][(prep[k][3] + 1) % first[k][0].shape[0]] for k in todo]
            ).astype(np.int64),
            np.concatenate([prep[k][1][prep[k][3]] for k in todo]),
            np.repeat(sizes, n_fit),
            np.repeat(offsets, n_fit),
            np.repeat(offsets + np.arange(len(todo)), n_fit),  # each cum is one longer
        )
        ends = np.cumsum(n_fit)
        for j, k in enumerate(todo):
            sl = slice(int(ends[j] - n_fit[j]), int(ends[j]))
            fits[k] = tuple(x[sl] for x in lines)
    out: list[tuple[np.ndarray | None, TurningFunction | None]] = []
    for k, ((poly, _), b) in enumerate(zip(first, boundaries, strict=True)):
        if poly.shape[0] < 3:
            out.append(_simple_polygon(b, raws[k], epsilon, start=1))
            continue
        polished = poly
        if prep[k] is not None:
            _, chord, chamfer, fit = prep[k]
            polished = _polish_finish(poly, chord, chamfer, fit, fits.get(k), epsilon)
        polished, poly = _oriented(polished), _oriented(poly)
        for cand in (polished, poly):
            try:
                out.append((cand, turning_function(cand * _FLIP_V)))
                break
            except ValueError:
                pass
        else:
            out.append(_simple_polygon(b, raws[k], epsilon, start=1, first=poly))
    return out


def _validated(
    cands: tuple[np.ndarray, np.ndarray],
) -> tuple[np.ndarray, TurningFunction] | None:
    """The first candidate whose turning function can be computed, with it, or None."""
    for cand in cands:
        try:
            return cand, turning_function(cand * _FLIP_V)
        except ValueError:
            pass
    return None


def _simple_polygons_compiled(
    kern: ModuleType, boundaries: list[np.ndarray], raws: list[np.ndarray], epsilon: float
) -> list[tuple[np.ndarray | None, TurningFunction | None]]:
    """:func:`_simple_polygons` with the kernels: the steps of :func:`_approx` and
    :func:`_polish` between and after the ``approxPolyDP`` calls are done for all
    boundaries at once; numpy computes the ``arctan2`` between them (see
    :mod:`kiel_drake.vision.contour_kernels`)."""
    nobj = len(boundaries)
    if nobj == 0:
        return []
    offsets = _offsets([b.shape[0] for b in boundaries])
    b64 = np.ascontiguousarray(np.concatenate(boundaries), dtype=np.float64)
    b32 = b64.astype(np.float32)
    ends = offsets.tolist()

    def dp(pts32: np.ndarray, use: list[bool]) -> tuple[np.ndarray, np.ndarray]:
        polys = [
            cv2.approxPolyDP(pts32[ends[k]:ends[k + 1]].reshape(-1, 1, 2), epsilon, True)
            .reshape(-1, 2) if use[k] else np.zeros((0, 2), np.float32)
            for k in range(nobj)
        ]
        poly_offsets = _offsets([p.shape[0] for p in polys])
        return np.ascontiguousarray(np.concatenate(polys)), poly_offsets

    # _approx: approxPolyDP, restart at the sharpest corner, approxPolyDP, prune
    p32, p_off = dp(b32, [True] * nobj)
    cross, dot = kern.turn_parts(p32, p_off)
    turn = np.abs(np.arctan2(cross, dot))
    starts, r64, r32 = kern.rolled_boundaries(
        turn, p32, p32.view(np.uint64).ravel(), p_off, b32.view(np.uint64).ravel(), b64, b32,
        offsets)
    q32, q_off = dp(r32, (starts >= 0).tolist())
    count, v_off, verts, vidx = kern.pruned_vertices(
        q32, q32.view(np.uint64).ravel(), q_off, r32.view(np.uint64).ravel(), r64, offsets,
        starts, epsilon)
    # _polish: chamfers, line fits, corners (and _oriented)
    chord, chamfer, fit, state, n_in, mean, sxx, syy, sxy = kern.line_sums(
        b64, offsets, verts, vidx, v_off, epsilon)
    a = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
    u = np.empty((a.shape[0], 2))  # (np.column_stack costs more)
    u[:, 0] = np.cos(a)
    u[:, 1] = np.sin(a)
    res, res_count, oriented = kern.polished_polygons(
        b64, offsets, verts, vidx, v_off, epsilon, chord, chamfer, fit, state, n_in, mean, u,
        _SIN_10)

    out: list[tuple[np.ndarray | None, TurningFunction | None]] = []
    v_ends = v_off.tolist()
    q_ends = q_off.tolist()
    # the turning functions of the polished polygons, all at once (None: as _validated)
    usual = (starts >= 0) & (q_off[1:] - q_off[:-1] >= 3) & (count >= 3)
    tfs = turning_functions_batch(res, v_off[:-1], np.where(usual, v_off[:-1] + res_count, 0),
                             True)
    for k, (b, c) in enumerate(zip(boundaries, count.tolist(), strict=True)):
        if starts[k] < 0 or q_ends[k + 1] - q_ends[k] < 3:  # _approx: fewer than 3 vertices
            out.append(_simple_polygon(b, raws[k], epsilon, start=1))
            continue
        if c < 3:  # _approx gave the approxPolyDP polygon, without indices: not polished
            poly = _oriented(q32[q_ends[k]:q_ends[k + 1]].astype(np.float64))
            polished = poly
        else:
            va, vb = v_ends[k], v_ends[k + 1]
            poly = oriented[va:vb].copy()
            polished = res[va:va + int(res_count[k])].copy()
            if tfs[k] is not None:
                out.append((polished, tfs[k]))
                continue
        found = _validated((polished, poly))
        out.append(found if found is not None
                   else _simple_polygon(b, raws[k], epsilon, start=1, first=poly))
    return out


def _segment_lines(
    boundary: np.ndarray,
    cum: np.ndarray,
    i0: np.ndarray,
    i1: np.ndarray,
    chord: np.ndarray,
    m: np.ndarray | int | None = None,
    base: np.ndarray | int = 0,
    cum_base: np.ndarray | int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Total-least-squares lines through boundary stretches, all at once.

    Stretch ``k`` runs along a closed boundary from index ``i0[k]`` to ``i1[k]`` (wrapping
    past the end); 2 px (at most a fifth of its arc length) are trimmed at both ends.
    Several boundaries may be concatenated in ``boundary`` (and their arc lengths, each
    starting at 0 and one longer than its boundary, in ``cum``): stretch ``k`` then lies on
    the one of ``m[k]`` points starting at ``base[k]`` (arc lengths at ``cum_base[k]``);
    by default there is one boundary. Returns, per stretch, the number of points used, a
    point on the line (their mean), the line's unit direction and the RMS residual of the
    points from the line.
    """
    k = i0.shape[0]
    if m is None:
        m = boundary.shape[0]
    m = np.broadcast_to(m, (k,))
    base = np.broadcast_to(base, (k,))
    cum_base = np.broadcast_to(cum_base, (k,))
    total = cum[cum_base + m]
    i1 = np.where(i1 >= i0, i1, i1 + m)  # index into the doubled boundary
    count = i1 - i0 + 1
    ends = count.cumsum()
    seg = np.arange(k).repeat(count)
    pos = np.arange(seg.shape[0]) - (ends - count).repeat(count) + i0[seg]
    m_seg = m[seg]
    wrap = pos >= m_seg
    pos[wrap] -= m_seg[wrap]
    c0 = cum_base[seg]
    arc = (cum[c0 + pos] - cum[c0 + i0[seg]]) % total[seg]
    # the last point of a stretch wraps to arc 0 only when it is the first point again
    last = ends - 1
    length = arc[last]
    length = np.where(length > 0, length, chord)
    trim = np.minimum(2.0, 0.2 * length)
    inner = (arc >= trim[seg]) & (arc <= (length - trim)[seg])
    seg, pos = seg[inner], pos[inner]
    n_in = np.bincount(seg, minlength=k).astype(np.float64)
    safe = np.maximum(n_in, 1.0)
    pts = boundary[base[seg] + pos]
    c = np.column_stack(
        (np.bincount(seg, pts[:, 0], k) / safe, np.bincount(seg, pts[:, 1], k) / safe)
    )
    d = pts - c[seg]
    sxx = np.bincount(seg, d[:, 0] * d[:, 0], k)
    syy = np.bincount(seg, d[:, 1] * d[:, 1], k)
    sxy = np.bincount(seg, d[:, 0] * d[:, 1], k)
    a = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
    u = np.column_stack((np.cos(a), np.sin(a)))
    resid = d[:, 1] * u[seg, 0] - d[:, 0] * u[seg, 1]
    rms = np.sqrt(np.bincount(seg, resid * resid, k) / safe)
    return n_in.astype(np.int64), c, u, rms


def _polish(
    poly: np.ndarray, idx: np.ndarray, boundary: np.ndarray, epsilon: float
) -> np.ndarray:
    """Sharpen the corners of a Douglas–Peucker polygon.

    The rounding of an anti-aliased, blurred corner makes Douglas–Peucker cut it with a
    short *chamfer* edge (or put the vertex a little inside). Here an edge is a chamfer when
    it is shorter than 10 px and than 0.4 × either neighbour; two short edges in a row are
    chamfers when together they are one by that rule (the notch an anti-aliased acute tip
    can leave). Every other edge at least
    ``max(4, 3 ε)`` px long gets a total-least-squares line through the boundary points
    along it (2 px trimmed at both ends); it counts as *straight* when the RMS residual is
    at most ε/4 (chords of arcs are not). Where two consecutive non-chamfer edges with lines
    meet at more than 10° — both straight, or with a chamfer between them — the corner (one
    DP vertex, or the chamfer) is replaced by the intersection of their lines, provided
    that lies within 3 px plus the chamfer length of the DP corner. Everything else is
    kept.
    """
    prep = _polish_prepare(poly, idx, boundary, epsilon)
    if prep is None:
        return poly
    cum, chord, chamfer, fit = prep
    fits = None
    if fit.size:
        fits = _segment_lines(boundary, cum, idx[fit].astype(np.int64),
                              idx[(fit + 1) % poly.shape[0]].astype(np.int64), chord[fit])
    return _polish_finish(poly, chord, chamfer, fit, fits, epsilon)


def _polish_prepare(
    poly: np.ndarray, idx: np.ndarray, boundary: np.ndarray, epsilon: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """Arc lengths along the boundary, edge lengths, chamfer edges and the edges to fit a
    line to (:func:`_polish`); None when there is nothing to sharpen."""
    n = poly.shape[0]
    m = boundary.shape[0]
    if n < 3 or m < 8 or idx.shape[0] != n:
        return None
    chord = np.hypot(*(_nxt(poly) - poly).T)
    neighbour = np.minimum(_prv(chord), _nxt(chord))
    chamfer = (chord < 10.0) & (chord < 0.4 * neighbour)
    if n >= 4:
        # two short edges in a row (the notch an anti-aliased acute tip can leave) are a
        # chamfer together when, taken as one edge, they are one by the rule above
        pair = chord + _nxt(chord)
        two = (pair < 10.0) & (pair < 0.4 * np.minimum(_prv(chord), _nxt(_nxt(chord))))
        chamfer |= two | _prv(two)
    if chamfer.all():
        return None
    step = np.hypot(*(_nxt(boundary) - boundary).T)
    cum = np.concatenate(((0.0,), step.cumsum()))
    fit = (~chamfer & (chord >= max(4.0, 3.0 * epsilon))).nonzero()[0]
    return cum, chord, chamfer, fit


def _polish_finish(
    poly: np.ndarray,
    chord: np.ndarray,
    chamfer: np.ndarray,
    fit: np.ndarray,
    fits: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None,
    epsilon: float,
) -> np.ndarray:
    """The corners of :func:`_polish`, given the line fits of the edges ``fit``."""
    n = poly.shape[0]
    straight_rms = 0.25 * epsilon
    lines: dict[int, tuple[float, float, float, float]] = {}
    straight: dict[int, bool] = {}
    if fits is not None:
        n_in, c, u, rms = fits
        for j, k in enumerate(fit.tolist()):
            if n_in[j] < 3:
                continue
            lines[k] = (float(c[j, 0]), float(c[j, 1]), float(u[j, 0]), float(u[j, 1]))
            straight[k] = bool(rms[j] <= straight_rms)
    edges = (~chamfer).nonzero()[0].tolist()
    pl = poly.tolist()
    ch = chord.tolist()
    out: list[list[float]] = []
    sin_min = _SIN_10
    for a, k in enumerate(edges):
        k_next = edges[(a + 1) % len(edges)]
        stop = k_next + (n if k_next <= k else 0)
        region = [j % n for j in range(k + 1, stop + 1)]  # vertices between the two edges
        keep = [pl[j] for j in region]
        has_chamfer = len(region) > 1
        if k in lines and k_next in lines and (has_chamfer or (straight[k] and straight[k_next])):
            c1x, c1y, u1x, u1y = lines[k]
            c2x, c2y, u2x, u2y = lines[k_next]
            sin = u1x * u2y - u1y * u2x
            if abs(sin) >= sin_min:
                lam = ((c2x - c1x) * u2y - (c2y - c1y) * u2x) / sin
                x = [c1x + lam * u1x, c1y + lam * u1y]
                short = sum(ch[j] for j in region[:-1])
                near = min(math.hypot(x[0] - pl[j][0], x[1] - pl[j][1]) for j in region)
                if near <= 3.0 + short:
                    keep = [x]
        out.extend(keep)
    res = np.array(out, dtype=np.float64)
    return res if res.shape[0] >= 3 else poly


def _indices_of(points32: np.ndarray, curve32: np.ndarray, curve: np.ndarray) -> np.ndarray:
    """Indices in ``curve`` of the points that ``approxPolyDP`` picked from ``curve32``.

    ``curve32`` is ``curve`` as a contiguous ``(M, 2)`` float32 array and ``points32`` are
    exact copies of some of its rows: they are found by their bit patterns (the first such
    row); a point without an exact copy gets the nearest point of ``curve``.
    """
    keys = curve32.view(np.uint64).ravel()
    wanted = np.ascontiguousarray(points32).view(np.uint64).ravel()
    order = keys.argsort(kind="stable")
    sorted_keys = keys[order]
    pos = np.minimum(sorted_keys.searchsorted(wanted), keys.shape[0] - 1)
    idx = order[pos]
    miss = sorted_keys[pos] != wanted
    if miss.any():
        p = points32[miss].astype(np.float64)
        idx[miss] = np.argmin(((p[:, None, :] - curve[None, :, :]) ** 2).sum(axis=2), axis=1)
    return idx


def _deviations(curve: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """For every vertex ``idx[j]`` of a polygon on a closed curve: the largest distance
    of the curve points between its two neighbours from their chord (as ``deviation`` in
    :func:`_approx`, for all vertices at once)."""
    m = curve.shape[0]
    a, b = _prv(idx), _nxt(idx)
    b_ext = np.where(b > a, b, b + m)
    count = b_ext - a + 1
    seg = np.arange(idx.shape[0]).repeat(count)
    starts = count.cumsum() - count
    pos = (np.arange(seg.shape[0]) - starts[seg] + a[seg]) % m
    p0 = curve[a]
    d = curve[b] - p0
    length = np.hypot(d[:, 0], d[:, 1])
    q = curve[pos] - p0[seg]
    cross = np.abs(q[:, 0] * d[seg, 1] - q[:, 1] * d[seg, 0])
    dev = np.maximum.reduceat(cross, starts)
    zero = length == 0.0
    if zero.any():
        dev[zero] = np.maximum.reduceat(np.hypot(q[:, 0], q[:, 1]), starts)[zero]
        length = np.where(zero, 1.0, length)
    return dev / length


def _approx(boundary: np.ndarray, epsilon: float) -> tuple[np.ndarray, np.ndarray]:
    """approxPolyDP, restarted at the sharpest corner, then pruned.

    OpenCV's closed-curve Douglas–Peucker forces a vertex at the start point and at the
    point farthest from it, which may lie in the middle of an edge; restarting at the
    sharpest corner and then removing, one at a time, the vertex whose neighbours' chord
    stays closest to the boundary between them, as long as that is within ``epsilon``,
    removes such spurious vertices. Returns the vertices and their indices in
    ``boundary``.
    """
    pts32 = np.ascontiguousarray(boundary, dtype=np.float32)
    poly32 = cv2.approxPolyDP(pts32.reshape(-1, 1, 2), epsilon, True).reshape(-1, 2)
    poly = poly32.astype(np.float64)
    if poly.shape[0] < 3:
        return poly, np.zeros(0, dtype=np.int64)
    e_out = _nxt(poly) - poly
    e_in = _prv(e_out)
    turn = np.abs(
        np.arctan2(
            e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0],
            e_in[:, 0] * e_out[:, 0] + e_in[:, 1] * e_out[:, 1],
        )
    )
    k = int(turn.argmax())
    start = int(_indices_of(poly32[k:k + 1], pts32, boundary)[0])
    rolled = np.concatenate((boundary[start:], boundary[:start]))
    rolled32 = np.concatenate((pts32[start:], pts32[:start]))
    poly32 = cv2.approxPolyDP(rolled32.reshape(-1, 1, 2), epsilon, True).reshape(-1, 2)
    poly = poly32.astype(np.float64)
    m = rolled.shape[0]
    idx = _indices_of(poly32, rolled32, rolled)
    idx.sort()
    idx = idx[np.concatenate(((True,), idx[1:] > idx[:-1]))].tolist()
    if len(idx) < 3:
        return poly, np.zeros(0, dtype=np.int64)

    def deviation(j: int) -> float:
        a, b = idx[j - 1], idx[(j + 1) % len(idx)]
        q = rolled[a:b + 1] if b > a else np.concatenate((rolled[a:], rolled[:b + 1]))
        p0, p1 = rolled[a], rolled[b]
        d0, d1 = float(p1[0] - p0[0]), float(p1[1] - p0[1])
        L = float(np.hypot(d0, d1))
        q = q - p0
        if L == 0.0:
            return float(np.hypot(q[:, 0], q[:, 1]).max())
        return float(np.abs(q[:, 0] * d1 - q[:, 1] * d0).max()) / L

    # greedy removal; removing vertex j changes only the deviations of its two neighbours
    devs = _deviations(rolled, np.asarray(idx)).tolist()
    while len(idx) > 3:
        j = min(range(len(devs)), key=devs.__getitem__)
        if devs[j] > epsilon:
            break
        del idx[j]
        del devs[j]
        jp = (j - 1) % len(idx)
        jn = j % len(idx)
        devs[jp] = deviation(jp)
        devs[jn] = deviation(jn)
    ix = np.asarray(idx)
    return rolled[ix], (ix + start) % m


def extract_objects(
    image: np.ndarray,
    *,
    min_area: float = 80.0,
    epsilon: float = 1.2,
    polarity: str = "auto",
    blur_sigma: float = 1.0,
    background_size: int | None = None,
    min_contrast: float = 20.0,
    refine: bool = True,
) -> list[FlatObject]:
    """Extract the flat objects of a grey image as polygons with their features (§1.4).

    Parameters
    ----------
    image : numpy.ndarray
        ``(H, W)`` (or ``(H, W, 1)``) uint8 grey image, row-major ``(v, u)``.
    min_area : float
        Objects with area ``F_O`` below this many px² (specks) are dropped.
    epsilon : float
        ``approxPolyDP`` tolerance in px: the polygon stays within ``epsilon`` of the
        boundary (§1.4.2, eq. 5).
    polarity : {"auto", "bright", "dark"}
        Objects brighter than the table ("bright"), darker ("dark") or decided from the
        image ("auto", see the module docstring).
    blur_sigma : float
        Standard deviation (px) of the Gaussian pre-blur; 0 disables it.
    background_size : int or None
        Side (px) of the median window that estimates the table; objects must cover less
        than half of any such window. None: ``max(H, W) // 2``. 0: no flattening (the
        image's median grey level is the table).
    min_contrast : float
        Minimum grey-level difference between the Otsu classes for objects to exist.
    refine : bool
        Sub-pixel boundary refinement (recommended; see the module docstring).

    Returns
    -------
    list of FlatObject
        Sorted by decreasing area; empty when the image shows no object.

    Raises
    ------
    TypeError, ValueError
        Bad image (expected uint8 of shape (H, W)) or bad parameter.
    """
    img = check_grey_image(image)
    min_area = _check_number(min_area, "min_area", 0.0)
    epsilon = _check_number(epsilon, "epsilon", 0.0, strict=True)
    blur_sigma = _check_number(blur_sigma, "blur_sigma", 0.0)
    min_contrast = _check_number(min_contrast, "min_contrast", 0.0)
    if not isinstance(polarity, str) or polarity not in _POLARITIES:
        raise ValueError(f"polarity: expected one of {_POLARITIES}, got {polarity!r}")
    h, w = img.shape
    if background_size is None:
        size = max(h, w) // 2
    else:
        size = int(_check_number(background_size, "background_size", 0.0))
    kern = _compiled()
    if kern is not None:  # the range and the float32 image in one pass
        gray = np.empty(img.shape, np.float32)
        lo, hi = kern.grey_range(img, gray)
        if hi - lo < min_contrast:
            return []
    else:
        if int(img.max()) - int(img.min()) < min_contrast:
            return []
        gray = img.astype(np.float32)

    # (full-size temporaries are reused: fresh ones cost page faults, more than the
    # arithmetic on them)
    blur = cv2.GaussianBlur(gray, (0, 0), blur_sigma) if blur_sigma > 0 else gray
    med = mad = math.nan
    if kern is not None and size > 0:
        # the table row by row inside the passes, which also sum the positive part (the
        # opposite polarity is no evidence of objects) and count the histogram of its
        # clipped uint8 copy, for Otsu's threshold; with "auto" the first pass also
        # collects the deviations' tails that decide the polarity
        rows, r0, r1, fy = _background_rows(kern, blur, size)
        f8 = np.empty(img.shape, np.uint8)
        pos = np.empty(img.shape, np.float32)
        if polarity == "auto":
            flat = gray if blur is not gray else np.empty(img.shape, np.float32)
            n_dev, n_low, n_high = _tail_sizes(img.shape)
            low, high, pos_sum, hist = kern.flattened_tails(blur, rows, r0, r1, fy, flat, pos,
                                                            f8, n_low, n_high)
            bright = _bright_of_tails(n_dev, low, high)
            if not bright:
                pos_sum, hist = kern.flattened(blur, rows, r0, r1, fy, bright, flat, pos, f8)
        else:
            bright = polarity == "bright"
            flat = gray
            pos_sum, hist = kern.flattened(blur, rows, r0, r1, fy, bright, flat, pos, f8)
        thr, near_tie = kern.otsu_threshold(hist)
        if near_tie:  # (IPP's Otsu may break a near tie otherwise)
            thr, _ = cv2.threshold(f8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        # the mask, its count and sum, and the table's median and MAD (used below)
        above = np.empty(img.shape, np.bool_)
        n_above, med, mad, sum_above = kern.above_count_spread(flat, float(thr), above)
        above8 = above.view(np.uint8)
        mean_above = sum_above / n_above if n_above else 0.0
    else:
        bg = _background(blur, size)
        bright = _auto_bright(blur, bg) if polarity == "auto" else polarity == "bright"
        # the flattened image, its positive part and its sum, and that clipped to 0..255
        # for Otsu's threshold
        flat = np.subtract(blur, bg, out=gray) if bright else np.subtract(bg, blur, out=gray)
        pos = np.maximum(flat, 0.0, out=None if blur is gray else blur)
        pos_sum = cv2.sumElems(pos)[0]
        f8 = np.minimum(pos, 255.0, out=pos).astype(np.uint8)
        thr, _ = cv2.threshold(f8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        above = flat > thr
        above8 = above.view(np.uint8)
        n_above = cv2.countNonZero(above8)
        mean_above = cv2.mean(flat, above8)[0]  # there flat > thr >= 0: the positive part
    if n_above == 0 or n_above == above.size:
        return []
    mean_below = (pos_sum - mean_above * n_above) / (above.size - n_above)
    contrast = mean_above - mean_below
    if contrast < min_contrast:
        return []
    # Otsu splits table from the *average* object; a dim object would be cut. Lower the
    # threshold to just above the table's own spread (median + 6 MAD of the table class).
    if kern is not None:
        mad = 1.4826 * mad
    if math.isnan(med):
        table = flat[::3, ::3][~above[::3, ::3]]
        med = _median(table)
        mad = 1.4826 * _median(np.abs(table - med))
    thr = min(float(thr), med + max(6.0 * mad, 0.5 * min_contrast))
    if kern is not None:
        kern.above_count(flat, thr, above)
        mask = above8
    else:
        mask = np.greater(flat, thr, out=above).view(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, _BOX3)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if refine and kern is None:  # (the kernels take the gradient at the contour only)
        gx = cv2.Sobel(flat, cv2.CV_32F, 1, 0, dst=pos, ksize=3)
        gy = cv2.Sobel(flat, cv2.CV_32F, 0, 1, ksize=3)

    kept = []
    if kern is not None and contours:  # the sizes of all contours in one kernel call
        sizes_ok = (kern.contour_sizes(np.concatenate(contours).reshape(-1, 2),
                                       _offsets([c.shape[0] for c in contours]))
                    >= min_area).tolist()
    else:
        sizes_ok = [cv2.contourArea(c) + 0.5 * cv2.arcLength(c, True) >= min_area
                    for c in contours]
    for c, size_ok in zip(contours, sizes_ok, strict=True):
        raw = c.reshape(-1, 2)
        if raw.shape[0] < 3:
            continue
        if not size_ok:
            continue
        if refine and kern is None:
            level, obj_contrast = _object_level(flat, c, float(thr), contrast)
        else:
            level = obj_contrast = 0.0
        kept.append((c, raw, level, obj_contrast))
    if refine and kept:
        # all contours in one pass (each with its own level and contrast)
        raws = [k[1] for k in kept]
        sizes = [r.shape[0] for r in raws]
        points = np.concatenate(raws)
        if kern is None:
            levels = np.repeat([k[2] for k in kept], sizes)
            contrasts = np.repeat([k[3] for k in kept], sizes)
        else:  # the levels of all objects in one kernel call
            obj_levels, obj_contrasts = _object_levels(
                kern, flat, [k[0] for k in kept], float(thr), contrast)
            counts = np.array(sizes, np.int64)
            levels = np.repeat(obj_levels, counts)
            contrasts = np.repeat(obj_contrasts, counts)
        if kern is None:
            refined = _refine(points, flat, gx, gy, levels, contrasts)
        else:
            refined = _refine_compiled(kern, points, flat, levels, contrasts)
        ends = [0, *accumulate(sizes)]
        boundaries = [refined[a:b] for a, b in zip(ends[:-1], ends[1:], strict=True)]
    else:
        boundaries = [k[1].astype(np.float64) for k in kept]

    measured = []
    if refine and kept and kern is not None:  # the centroids of all objects at once
        areas, cens = kern.centroids(refined, np.array(ends, np.int64))
        for (_, raw, _, _), boundary, signed, cen in zip(kept, boundaries, areas.tolist(),
                                                         cens, strict=True):
            if signed == 0.0:  # (the mean of the points)
                signed, cen = _centroid(boundary)
            if abs(signed) >= min_area:
                measured.append((raw, boundary, signed, cen))
    else:
        for (_, raw, _, _), boundary in zip(kept, boundaries, strict=True):
            signed, cen = _centroid(boundary)
            if abs(signed) >= min_area:
                measured.append((raw, boundary, signed, cen))
    bounds, raws = [m[1] for m in measured], [m[0] for m in measured]
    polygons = (_simple_polygons(bounds, raws, epsilon) if kern is None
                else _simple_polygons_compiled(kern, bounds, raws, epsilon))

    wholes = lengths = None
    if kern is not None and measured:  # the border tests and perimeters at once
        found = [(m[0], p[0]) for m, p in zip(measured, polygons, strict=True)
                 if p[0] is not None]
        if found:
            raw_off = _offsets([f[0].shape[0] for f in found])
            poly_off = _offsets([f[1].shape[0] for f in found])
            wholes, lengths = kern.whole_and_lengths(
                np.concatenate([f[0] for f in found]), raw_off,
                np.ascontiguousarray(np.concatenate([f[1] for f in found]), dtype=np.float64),
                poly_off, w, h)
            wholes, lengths = wholes.tolist(), lengths.tolist()
    objects: list[FlatObject] = []
    for (raw, boundary, signed, cen), (polygon, tf) in zip(measured, polygons, strict=True):
        area = abs(signed)
        if polygon is None:
            continue
        # interior on the left in the y-up frame (u, -v): negative shoelace area in (u, v);
        # the boundary and contour are ordered the same way
        if signed > 0:
            boundary = boundary[::-1].copy()
            raw = raw[::-1].copy()
        if wholes is not None:
            k = len(objects)
            whole, length = wholes[k], lengths[k]
        else:
            u_raw, v_raw = raw[:, 0], raw[:, 1]
            whole = not bool(
                ((u_raw <= 0) | (u_raw >= w - 1) | (v_raw <= 0) | (v_raw >= h - 1)).any()
            )
            length = float(np.hypot(*(_nxt(polygon) - polygon).T).sum())
        objects.append(
            FlatObject(
                polygon=polygon,
                area=area,
                length=length,
                normalised_area=area / (length * length) if length > 0 else 0.0,
                centroid=cen,
                whole=whole,
                contour=raw.astype(np.int64),
                boundary=boundary,
            )
        )
        if tf is not None:  # the polygon was validated by computing it
            objects[-1].__dict__["turning"] = tf
    objects.sort(key=lambda o: -o.area)
    return objects


def _object_levels(
    kern: ModuleType, flat: np.ndarray, contours: list[np.ndarray], default: float,
    default_contrast: float,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_object_level` of several contours with the kernels: the filled contours
    are drawn into one buffer and their medians taken in one call
    (:func:`contour_kernels.objects_medians`)."""
    h, w = flat.shape
    m = 5
    rects = np.empty((len(contours), 5), np.int64)
    total = 0
    for k, c in enumerate(contours):
        x, y, bw, bh = cv2.boundingRect(c)
        x0, y0 = max(0, x - m), max(0, y - m)
        x1, y1 = min(w, x + bw + m), min(h, y + bh + m)
        rects[k] = x0, y0, x1 - x0, y1 - y0, total
        total += (x1 - x0) * (y1 - y0)
    masks = np.zeros(total, np.uint8)
    for c, (x0, y0, rw, rh, o) in zip(contours, rects.tolist(), strict=True):
        cv2.drawContours(masks[o:o + rw * rh].reshape(rh, rw), [c], -1, 1, thickness=-1,
                         offset=(-x0, -y0))
    hi, lo = kern.objects_medians(flat, rects, masks)
    empty = np.isnan(hi)
    return (np.where(empty, default, 0.5 * (hi + lo)),
            np.where(empty, default_contrast, hi - lo))


def _object_level(
    flat: np.ndarray,
    c: np.ndarray,
    default: float,
    default_contrast: float,
    kern: ModuleType | None = None,
) -> tuple[float, float]:
    """Half way between the median flattened level inside the object and just outside it,
    and the difference of the two (the rings and medians by ``kern.object_medians`` when given)."""
    h, w = flat.shape
    x, y, bw, bh = cv2.boundingRect(c)
    m = 5
    x0, y0 = max(0, x - m), max(0, y - m)
    x1, y1 = min(w, x + bw + m), min(h, y + bh + m)
    roi = flat[y0:y1, x0:x1]
    mask = np.zeros(roi.shape, np.uint8)
    cv2.drawContours(mask, [c], -1, 1, thickness=-1, offset=(-x0, -y0))
    if kern is not None:  # the kernel does the erosion, the dilations and the medians
        hi, lo = kern.object_medians(roi, mask)
        if math.isnan(hi):
            return default, default_contrast
        return 0.5 * (hi + lo), hi - lo
    inner = cv2.erode(mask, _BOX5)
    outer = cv2.dilate(mask, _BOX7) - cv2.dilate(mask, _BOX3)
    vin = roi[inner > 0]
    vout = roi[outer > 0]
    if vin.size == 0 or vout.size == 0:
        return default, default_contrast
    hi, lo = _median(vin), _median(vout)
    return 0.5 * (hi + lo), hi - lo
