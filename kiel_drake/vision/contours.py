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

Limitations: the table must fill most of the view (objects covering more than half of the
median window are taken for table); objects closer than about 2 px merge; with
``polarity="dark"`` a dark shadow touching an object merges with it.

Segmentation, step by step
--------------------------
1. Light Gaussian blur (``blur_sigma`` px) against sensor noise.
2. Background flattening: the table is estimated by a median filter over a square of
   ``background_size`` px, computed on a 4× reduced image and smoothed. The median ignores
   whatever covers less than half of its window — objects, and soft shadows — but follows
   slow illumination changes and shading. The flattened image ``F`` (blurred image minus
   table, or table minus blurred image for dark objects) is about 0 on the table and large
   on objects; for bright objects the shadows are negative and drop out.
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
   the half-pixel bias of pixel contours.
6. ``cv2.approxPolyDP`` on that boundary with tolerance ``epsilon`` px, restarted from the
   sharpest corner, then pruned of every vertex whose neighbours' chord stays within
   ``epsilon`` of the boundary (OpenCV forces vertices at its start and farthest points).
   The rounding of anti-aliased corners makes Douglas–Peucker cut corners with short
   *chamfer* edges; corners between straight edges (and chamfered corners) are restored as
   the intersection of lines fitted to the boundary along the adjacent edges (see
   ``_polish``). Should the polygon not be simple (rare: thin, noisy parts), it is redone
   with 1.5 × ``epsilon``, on the raw pixel contour, and with 2.5 × ``epsilon``; failing
   all, the first polygon is kept and the recogniser reports the object as unknown.

``polarity="auto"`` picks "bright" or "dark" by the stronger deviation from the table: the
99.9th percentile of the deviation is compared with (minus) the 0.1st. Soft shadows are
weaker than the objects, so they do not flip the choice; pass the polarity explicitly when
that cannot be relied on.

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

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from kiel_drake.vision.turning import clean_polygon

__all__ = ["FlatObject", "extract_objects", "check_grey_image"]

_POLARITIES = ("bright", "dark", "auto")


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
        Wrong dtype or shape.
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
    return np.ascontiguousarray(image)


def _background(blur: np.ndarray, size: int) -> np.ndarray | np.float32:
    """Table estimate: median filter over ``size`` px at reduced scale, then smoothed.

    The median ignores whatever covers less than half of its window: objects, and shadows,
    bright or dark alike, while following slow changes of illumination.
    """
    if size <= 0:
        return np.float32(np.median(blur))
    h, w = blur.shape
    f = int(max(1, min(4, size // 8, h // 8, w // 8)))
    small = cv2.resize(blur, (max(1, w // f), max(1, h // f)), interpolation=cv2.INTER_AREA)
    k = max(3, int(round(size / f)) | 1)
    k = max(3, min(k, (min(small.shape) // 2) * 2 - 1))
    small8 = np.clip(np.round(small), 0, 255).astype(np.uint8)
    bg = cv2.medianBlur(small8, k).astype(np.float32)
    bg = cv2.GaussianBlur(bg, (0, 0), max(1.0, k / 6.0), borderType=cv2.BORDER_REPLICATE)
    return cv2.resize(bg, (w, h), interpolation=cv2.INTER_LINEAR)


def _auto_bright(blur: np.ndarray, bg: np.ndarray | np.float32) -> bool:
    """True when the strongest deviations from the table are brighter than it.

    The 99.9th and 0.1st percentiles of the deviation from the table are compared.
    """
    dev = (blur - bg)[::2, ::2]
    hi, lo = np.percentile(dev, [99.9, 0.1])
    return float(hi) >= -float(lo)


def _check_number(value: Any, name: str, minimum: float, strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name}: expected a number, got {type(value).__name__}")
    value = float(value)
    if not np.isfinite(value) or value < minimum or (strict and value == minimum):
        rel = ">" if strict else ">="
        raise ValueError(f"{name}: expected a finite number {rel} {minimum}, got {value}")
    return value


def _signed_area(p: np.ndarray) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _centroid(p: np.ndarray) -> tuple[float, np.ndarray]:
    """Signed area and centre of area of a closed polygon (Green's theorem)."""
    x, y = p[:, 0], p[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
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
    level: float,
    contrast: float,
) -> np.ndarray:
    """Move contour pixels along the gradient to the sub-pixel ``level`` crossing of ``flat``."""
    u = points[:, 0]
    v = points[:, 1]
    g = np.column_stack((gx[v, u], gy[v, u])).astype(np.float64)
    norm = np.hypot(g[:, 0], g[:, 1])
    ok = norm > 1e-6
    n = np.zeros_like(g)
    n[ok] = g[ok] / norm[ok, None]
    steps = np.arange(-3.0, 3.0001, 0.25)
    mx = (u[:, None] + steps[None, :] * n[:, :1]).astype(np.float32)
    my = (v[:, None] + steps[None, :] * n[:, 1:]).astype(np.float32)
    prof = cv2.remap(flat, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    prof = prof.astype(np.float64)
    # local level: half way between the plateaus 2.5-3 px inside and outside (handles
    # shadows and uneven lighting along the contour); the object's level where the local
    # contrast is weak (corners, neighbours)
    inside = prof[:, -3:].mean(axis=1)
    outside = prof[:, :3].mean(axis=1)
    local = 0.5 * (inside + outside)
    weak = (inside - outside) < 0.5 * contrast
    prof = prof - np.where(weak, level, local)[:, None]
    cross = (prof[:, :-1] <= 0.0) & (prof[:, 1:] > 0.0)
    mid = np.abs(0.5 * (steps[:-1] + steps[1:]))
    dist = np.where(cross, mid[None, :], np.inf)
    i = np.argmin(dist, axis=1)
    found = np.isfinite(dist[np.arange(len(i)), i]) & ok
    rows = np.arange(len(i))
    p0 = prof[rows, i]
    p1 = prof[rows, i + 1]
    frac = np.where(p1 != p0, -p0 / np.where(p1 != p0, p1 - p0, 1.0), 0.5)
    k = steps[i] + frac * (steps[1] - steps[0])
    k = np.where(found, k, 0.0)
    return points.astype(np.float64) + k[:, None] * n


def _simple_polygon(boundary: np.ndarray, raw: np.ndarray, epsilon: float):
    """A simple polygon of the boundary; retried coarser and on the raw pixels if needed."""
    first = None
    for pts, eps in ((boundary, epsilon), (boundary, 1.5 * epsilon), (raw, epsilon),
                     (boundary, 2.5 * epsilon)):
        pts = pts.astype(np.float64)
        poly, idx = _approx(pts, eps)
        if poly.shape[0] < 3:
            continue
        polished = _polish(poly, idx, pts, eps)
        try:
            clean_polygon(polished, name="contour polygon")
            return polished
        except ValueError:
            pass
        if first is None:
            first = poly
        try:
            clean_polygon(poly, name="contour polygon")
        except ValueError:
            continue
        return poly
    return first


def _line_fit(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Total-least-squares line: a point on it and its unit direction."""
    c = points.mean(axis=0)
    d = points - c
    sxx, syy, sxy = float(np.dot(d[:, 0], d[:, 0])), float(np.dot(d[:, 1], d[:, 1])), float(
        np.dot(d[:, 0], d[:, 1])
    )
    a = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
    return c, np.array([np.cos(a), np.sin(a)])


def _polish(
    poly: np.ndarray, idx: np.ndarray, boundary: np.ndarray, epsilon: float
) -> np.ndarray:
    """Sharpen the corners of a Douglas–Peucker polygon.

    The rounding of an anti-aliased, blurred corner makes Douglas–Peucker cut it with a
    short *chamfer* edge (or put the vertex a little inside). Here an edge is a chamfer when
    it is shorter than 10 px and than 0.4 × either neighbour. Every other edge at least
    ``max(4, 3 ε)`` px long gets a total-least-squares line through the boundary points
    along it (2 px trimmed at both ends); it counts as *straight* when the RMS residual is
    at most ε/4 (chords of arcs are not). Where two consecutive non-chamfer edges with lines
    meet at more than 10° — both straight, or with a chamfer between them — the corner (one
    DP vertex, or the chamfer) is replaced by the intersection of their lines, provided
    that lies within 3 px plus the chamfer length of the DP corner. Everything else is
    kept.
    """
    n = poly.shape[0]
    m = boundary.shape[0]
    if n < 3 or m < 8 or idx.shape[0] != n:
        return poly
    step = np.linalg.norm(np.roll(boundary, -1, axis=0) - boundary, axis=1)
    cum = np.concatenate(([0.0], np.cumsum(step)))
    total = cum[-1]
    chord = np.linalg.norm(np.roll(poly, -1, axis=0) - poly, axis=1)
    neighbour = np.minimum(np.roll(chord, 1), np.roll(chord, -1))
    chamfer = (chord < 10.0) & (chord < 0.4 * neighbour)
    if np.all(chamfer) or not np.any(~chamfer):
        return poly
    long_min = max(4.0, 3.0 * epsilon)
    straight_rms = 0.25 * epsilon
    lines: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    straight: dict[int, bool] = {}
    for k in np.flatnonzero(~chamfer & (chord >= long_min)):
        i0, i1 = int(idx[k]), int(idx[(k + 1) % n])
        sel = np.arange(i0, i1 + 1) if i1 >= i0 else np.concatenate(
            (np.arange(i0, m), np.arange(0, i1 + 1))
        )
        arc = (cum[sel] - cum[i0]) % total
        length = arc[-1] if arc[-1] > 0 else chord[k]
        trim = min(2.0, 0.2 * length)
        inner = sel[(arc >= trim) & (arc <= length - trim)]
        if inner.size < 3:
            continue
        c, u = _line_fit(boundary[inner])
        resid = (boundary[inner] - c) @ np.array([-u[1], u[0]])
        lines[int(k)] = (c, u)
        straight[int(k)] = float(np.sqrt(np.mean(resid**2))) <= straight_rms
    edges = [int(k) for k in np.flatnonzero(~chamfer)]
    out: list[np.ndarray] = []
    sin_min = np.sin(np.radians(10.0))
    for a, k in enumerate(edges):
        k_next = edges[(a + 1) % len(edges)]
        stop = k_next + (n if k_next <= k else 0)
        region = [j % n for j in range(k + 1, stop + 1)]  # vertices between the two edges
        keep = [poly[j] for j in region]
        has_chamfer = len(region) > 1
        if k in lines and k_next in lines and (has_chamfer or (straight[k] and straight[k_next])):
            c1, u1 = lines[k]
            c2, u2 = lines[k_next]
            sin = float(u1[0] * u2[1] - u1[1] * u2[0])
            if abs(sin) >= sin_min:
                rhs = c2 - c1
                x = c1 + (float(rhs[0] * u2[1] - rhs[1] * u2[0]) / sin) * u1
                short = float(sum(chord[j] for j in region[:-1]))
                near = min(float(np.linalg.norm(x - poly[j])) for j in region)
                if near <= 3.0 + short:
                    keep = [x]
        out.extend(keep)
    res = np.array(out, dtype=np.float64)
    return res if res.shape[0] >= 3 else poly


def _approx(boundary: np.ndarray, epsilon: float) -> tuple[np.ndarray, np.ndarray]:
    """approxPolyDP, restarted at the sharpest corner, then pruned.

    OpenCV's closed-curve Douglas–Peucker forces a vertex at the start point and at the
    point farthest from it, which may lie in the middle of an edge; restarting at the
    sharpest corner and then removing every vertex whose neighbours' chord stays within
    ``epsilon`` of the boundary between them removes such spurious vertices. Returns the
    vertices and their indices in ``boundary``.
    """
    pts32 = boundary.astype(np.float32).reshape(-1, 1, 2)
    poly = cv2.approxPolyDP(pts32, epsilon, True).reshape(-1, 2).astype(np.float64)
    if poly.shape[0] < 3:
        return poly, np.zeros(0, dtype=np.int64)
    e_out = np.roll(poly, -1, axis=0) - poly
    e_in = np.roll(e_out, 1, axis=0)
    turn = np.abs(
        np.arctan2(
            e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0],
            np.einsum("ij,ij->i", e_in, e_out),
        )
    )
    corner = poly[int(np.argmax(turn))]
    start = int(np.argmin(np.sum((boundary - corner) ** 2, axis=1)))
    rolled = np.roll(boundary, -start, axis=0)
    poly = cv2.approxPolyDP(rolled.astype(np.float32).reshape(-1, 1, 2), epsilon, True)
    poly = poly.reshape(-1, 2).astype(np.float64)
    m = rolled.shape[0]
    idx = np.argmin(((poly[:, None, :] - rolled[None, :, :]) ** 2).sum(axis=2), axis=1)
    idx = np.sort(idx)
    idx = list(idx[np.concatenate(([True], np.diff(idx) > 0))])
    if len(idx) < 3:
        return poly, np.zeros(0, dtype=np.int64)

    def deviation(j: int) -> float:
        a, b = idx[j - 1], idx[(j + 1) % len(idx)]
        sel = np.arange(a, b + 1) if b > a else np.concatenate((np.arange(a, m), np.arange(b + 1)))
        p0, p1 = rolled[a], rolled[b]
        d = p1 - p0
        L = float(np.hypot(d[0], d[1]))
        q = rolled[sel] - p0
        if L == 0.0:
            return float(np.max(np.hypot(q[:, 0], q[:, 1])))
        return float(np.max(np.abs(q[:, 0] * d[1] - q[:, 1] * d[0]) / L))

    while len(idx) > 3:
        devs = [deviation(j) for j in range(len(idx))]
        j = int(np.argmin(devs))
        if devs[j] > epsilon:
            break
        del idx[j]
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
    if int(img.max()) - int(img.min()) < min_contrast:
        return []

    gray = img.astype(np.float32)
    blur = cv2.GaussianBlur(gray, (0, 0), blur_sigma) if blur_sigma > 0 else gray
    bg = _background(blur, size)
    bright = polarity == "bright" if polarity != "auto" else _auto_bright(blur, bg)
    flat = np.ascontiguousarray((blur - bg) if bright else (bg - blur), dtype=np.float32)

    f8 = np.clip(flat, 0.0, 255.0).astype(np.uint8)
    thr, _ = cv2.threshold(f8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    above = flat > thr
    n_above = int(above.sum())
    if n_above == 0 or n_above == above.size:
        return []
    pos = np.maximum(flat, 0.0)  # the opposite polarity is no evidence of objects
    contrast = float(pos[above].mean()) - float(pos[~above].mean())
    if contrast < min_contrast:
        return []
    # Otsu splits table from the *average* object; a dim object would be cut. Lower the
    # threshold to just above the table's own spread (median + 6 MAD of the table class).
    table = flat[::3, ::3][~above[::3, ::3]]
    med = float(np.median(table))
    mad = 1.4826 * float(np.median(np.abs(table - med)))
    thr = min(float(thr), med + max(6.0 * mad, 0.5 * min_contrast))
    mask = (flat > thr).astype(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if refine:
        gx = cv2.Sobel(flat, cv2.CV_32F, 1, 0, ksize=3)
        gy = cv2.Sobel(flat, cv2.CV_32F, 0, 1, ksize=3)

    objects: list[FlatObject] = []
    for c in contours:
        raw = c.reshape(-1, 2)
        if raw.shape[0] < 3:
            continue
        if cv2.contourArea(c) + 0.5 * cv2.arcLength(c, True) < min_area:
            continue
        u_raw, v_raw = raw[:, 0], raw[:, 1]
        whole = not bool(
            np.any((u_raw <= 0) | (u_raw >= w - 1) | (v_raw <= 0) | (v_raw >= h - 1))
        )
        boundary = raw.astype(np.float64)
        if refine:
            level, obj_contrast = _object_level(flat, c, float(thr), contrast)
            boundary = _refine(raw, flat, gx, gy, level, obj_contrast)
        polygon = _simple_polygon(boundary, raw, epsilon)
        if polygon is None:
            continue
        # interior on the left in the y-up frame (u, -v): negative shoelace area in (u, v)
        if _signed_area(polygon) > 0:
            polygon = polygon[::-1].copy()
            boundary = boundary[::-1].copy()
            raw = raw[::-1].copy()
        signed, cen = _centroid(boundary)
        area = abs(signed)
        if area < min_area:
            continue
        length = float(np.sum(np.linalg.norm(np.roll(polygon, -1, axis=0) - polygon, axis=1)))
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
    objects.sort(key=lambda o: -o.area)
    return objects


def _object_level(
    flat: np.ndarray, c: np.ndarray, default: float, default_contrast: float
) -> tuple[float, float]:
    """Half way between the median flattened level inside the object and just outside it,
    and the difference of the two."""
    h, w = flat.shape
    x, y, bw, bh = cv2.boundingRect(c)
    m = 5
    x0, y0 = max(0, x - m), max(0, y - m)
    x1, y1 = min(w, x + bw + m), min(h, y + bh + m)
    roi = flat[y0:y1, x0:x1]
    mask = np.zeros(roi.shape, np.uint8)
    cv2.drawContours(mask, [c - np.array([x0, y0], dtype=c.dtype)], -1, 1, thickness=-1)
    inner = cv2.erode(mask, np.ones((5, 5), np.uint8))
    outer = cv2.dilate(mask, np.ones((7, 7), np.uint8)) - cv2.dilate(
        mask, np.ones((3, 3), np.uint8)
    )
    vin = roi[inner > 0]
    vout = roi[outer > 0]
    if vin.size == 0 or vout.size == 0:
        return default, default_contrast
    hi, lo = float(np.median(vin)), float(np.median(vout))
    return 0.5 * (hi + lo), hi - lo
