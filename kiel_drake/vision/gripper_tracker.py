"""Tracking the gripper and locating its reference point (report §3.3, Fig. 12–18).

Implements the two-step procedure of Fig. 12 for one camera:

1. §3.3.1 — locating the gripper region: the sum-of-squared-distances correlation image
   ``C(k, l) = Σ (B(i, j) − P(i − k + n/2, j − l + n/2))²`` of the scene image B and the
   gripper patch P (``cv2.matchTemplate`` with ``TM_SQDIFF``), searched outwards from the
   previous position in growing windows (:func:`locate_patch`).
2. §3.3.2 — locating the reference point in the patch (:func:`reference_point`): the top
   faces of the two fingers (free gripper: the 2nd and 3rd largest regions of a region
   segmentation, Fig. 15; grasped object: the brightest regions, Fig. 16); the *middle
   straight line* through the points at equal city-block distance from both faces
   (Fig. 17); the *end straight line* through the finger corners found with the rotating
   binary mask of Fig. 18; the reference point is their intersection (Fig. 14).

:class:`GripperTracker` chains both over an image sequence, using the gripper appearance
of the previous image as the next template (§3.1).

What is hand-written because no library has it: the region heuristics for the finger
faces, the city-block middle points, the rotating-mask corner test of Fig. 18 and the
line intersection. Library parts: ``cv2.matchTemplate`` (SSD), ``cv2.connectedComponents-
WithStats`` (regions), ``cv2.Sobel`` and ``cv2.Canny`` (gradient magnitude threshold with
non-maximum suppression, i.e. one-pixel-wide edges), ``cv2.cornerMinEigenVal`` (ranks
neighbouring corner candidates), ``cv2.cornerSubPix`` (sub-pixel refinement of the corners
found by the mask), ``cv2.fitLine`` (both straight lines).

Readings and choices (documented where used):

* Region segmentation: the grey levels are classified by a 1-D k-means (``levels``
  classes, default 3: background, gripper body, top faces). For the free gripper the top
  faces are the 2nd and 3rd largest regions *of the brightest class* — all darker classes
  are merged into the background, so that a darker gripper body or shadow visible in the
  patch cannot take the place of a finger (the report's patches show little of the body).
  For a grasped object the faces are the two brightest sizeable regions above a
  high-percentile threshold (white top-hat reading of "highest grey level").
* Middle points are located to sub-pixel accuracy: each face edge along a scan line is
  placed by the area (coverage) of the grey transition between the face level and the
  local gap level; the city-block midpoint is the middle of the two edges.
* The rotating mask is a ray of ``corner_ray`` pixels from the rotation point (the
  "middle vertical axis" of Fig. 18 from the centre to the border), turned in
  ``corner_step_deg`` steps over [0°, 360°). A straight edge gives two peaks 180° apart, a
  corner two peaks about 90° apart (accepted: 90° ± 35°, which allows for the oblique
  view); a third strong peak (a junction) rejects the point.
* The finger axis is oriented from the body to the tips by ``axis_hint`` (the tracker
  passes the previous axis), else by which end of the faces is cut by the patch border,
  else by which end lies nearer the patch centre (the tracker centres the patch on the
  previous reference point).

Image coordinates are ``(u, v)``: u = column, v = row, pixel centres at integers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import cv2
import numpy as np

from kiel_drake.vision.images import check_image_size

__all__ = [
    "Line2D",
    "ReferencePointResult",
    "TrackResult",
    "GripperTracker",
    "locate_patch",
    "reference_point",
    "draw_synthetic_gripper",
]


# --------------------------------------------------------------------------- helpers
class Line2D(NamedTuple):
    """A straight line ``point + t · direction`` in image coordinates (u, v)."""

    point: np.ndarray
    direction: np.ndarray

    def intersect(self, other: Line2D, min_sin: float = 1e-6) -> np.ndarray | None:
        """Intersection point, or None if the lines are parallel (|sin| < ``min_sin``)."""
        d1, d2 = self.direction, other.direction
        cross = d1[0] * d2[1] - d1[1] * d2[0]
        if abs(cross) < min_sin:
            return None
        diff = other.point - self.point
        t = (diff[0] * d2[1] - diff[1] * d2[0]) / cross
        return self.point + t * d1

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Unsigned distances of (N, 2) points to the line."""
        normal = np.array([-self.direction[1], self.direction[0]])
        return np.abs((np.asarray(points, float) - self.point) @ normal)


def _check_grey(name: str, image: object, min_size: int = 1) -> np.ndarray:
    if not isinstance(image, np.ndarray):
        raise TypeError(f"{name} must be a numpy uint8 grey image, got {type(image).__name__}")
    if image.dtype != np.uint8:
        raise ValueError(f"{name} must have dtype uint8 (grey levels), got {image.dtype}")
    if image.ndim != 2:
        raise ValueError(f"{name} must be a 2-D grey image (rows, cols), got shape {image.shape}")
    if min(image.shape) < min_size:
        raise ValueError(f"{name} must be at least {min_size}×{min_size}, got {image.shape}")
    check_image_size(image, name)
    return image


def _check_point(name: str, value: object) -> np.ndarray:
    if value is None or isinstance(value, (str, bytes)):
        raise TypeError(f"{name} must be a (u, v) pair, got {type(value).__name__}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a numeric (u, v) pair, got {value!r}") from None
    if arr.shape != (2,):
        raise ValueError(f"{name} must have shape (2,), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    return arr


def _fit_line(points: np.ndarray, robust: bool = False) -> Line2D:
    pts = np.asarray(points, dtype=np.float32).reshape(-1, 1, 2)
    dist = cv2.DIST_HUBER if robust else cv2.DIST_L2
    vx, vy, x0, y0 = cv2.fitLine(pts, dist, 0, 0.01, 0.01).ravel()
    d = np.array([vx, vy], float)
    return Line2D(np.array([x0, y0], float), d / np.linalg.norm(d))


# --------------------------------------------------------------------------- §3.3.1
def _ssd_window(
    image: np.ndarray, template: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, float, bool] | None:
    """SSD search of template centres (top-left corners) in [lo, hi] (u, v), inclusive."""
    th, tw = template.shape
    h, w = image.shape
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [w - tw, h - th])
    if np.any(hi < lo):
        return None
    sub = image[lo[1] : hi[1] + th, lo[0] : hi[0] + tw]
    C = cv2.matchTemplate(sub, template, cv2.TM_SQDIFF)
    _, _, min_loc, _ = cv2.minMaxLoc(C)
    k, l = min_loc  # (u, v) inside C
    best = float(max(C[l, k], 0.0))
    # sub-pixel peak: a parabola through the minimum and its two neighbours, per axis
    off = np.zeros(2)
    for axis, (idx, size) in enumerate(((k, C.shape[1]), (l, C.shape[0]))):
        if 0 < idx < size - 1:
            if axis == 0:
                cm, c0, cp = C[l, k - 1], C[l, k], C[l, k + 1]
            else:
                cm, c0, cp = C[l - 1, k], C[l, k], C[l + 1, k]
            denom = cm - 2.0 * c0 + cp
            if denom > 0:
                off[axis] = float(np.clip(0.5 * (cm - cp) / denom, -0.5, 0.5))
    top_left = lo + np.array([k, l], float) + off
    # the minimum sits on the window's edge (and the window could grow there): not final
    interior = (
        (k > 0 or lo[0] == 0)
        and (l > 0 or lo[1] == 0)
        and (k < C.shape[1] - 1 or hi[0] == w - tw)
        and (l < C.shape[0] - 1 or hi[1] == h - th)
    )
    return top_left, best, interior


def locate_patch(
    image: np.ndarray,
    template: np.ndarray,
    previous_center: np.ndarray | None = None,
    search_radii: tuple[int | None, ...] = (32, 64, 128, None),
    *,
    accept_score: float = 0.25,
    lost_score: float = 0.6,
) -> tuple[np.ndarray, float, bool]:
    """Locate the gripper patch by SSD correlation, searching outwards (§3.3.1).

    Computes the correlation image ``C(k, l) = Σ (B(i, j) − P(i − k + n/2, j − l + n/2))²``
    (``cv2.matchTemplate(..., TM_SQDIFF)``) first for template centres within
    ``search_radii[0]`` pixels of ``previous_center``, then in larger windows, until the
    best score is at most ``accept_score`` and not on the window's edge. ``None`` in
    ``search_radii`` means the whole image. The minimum is refined to sub-pixel accuracy by
    a parabola fit in u and in v.

    The score is ``min C / Σ (P − mean P)²``: 0 is a perfect match, 1 what a flat image at
    the template's mean grey would give.

    Parameters
    ----------
    image : (H, W) uint8
        Scene image B.
    template : (h, w) uint8
        Gripper patch P (appearance in the previous image), smaller than the image.
    previous_center : (2,) array_like or None
        Centre ``(u, v)`` of the patch in the previous image; None searches the whole image.
    search_radii : tuple of int or None
        Growing search radii in pixels; must be increasing, None (whole image) last.
    accept_score : float
        Stop growing the window once the best score is at most this.
    lost_score : float
        If even the final (largest) search's best score exceeds this the gripper is not
        in view (left the image or occluded).

    Returns
    -------
    center : (2,) ndarray
        Sub-pixel centre ``(u, v)`` of the best match, i.e. the image position of the
        template centre ``((w − 1)/2, (h − 1)/2)``. When not found: ``previous_center``
        (the last good position) if given, else the best (poor) match.
    score : float
        The normalised SSD of the best match.
    found : bool
        False when the gripper is lost.
    """
    image = _check_grey("image", image)
    template = _check_grey("template", template, min_size=3)
    if template.shape[0] > image.shape[0] or template.shape[1] > image.shape[1]:
        raise ValueError(
            f"template {template.shape} must not be larger than the image {image.shape}"
        )
    prev = None if previous_center is None else _check_point("previous_center", previous_center)
    if not isinstance(search_radii, (tuple, list)) or len(search_radii) == 0:
        raise TypeError(f"search_radii must be a non-empty tuple, got {search_radii!r}")
    radii: list[int | None] = []
    for r in search_radii:
        if r is None:
            radii.append(None)
            continue
        if isinstance(r, bool) or not isinstance(r, (int, np.integer)) or r < 0:
            raise ValueError(f"search_radii must hold ints >= 0 or None, got {r!r}")
        if radii and (radii[-1] is None or r <= radii[-1]):
            raise ValueError(f"search_radii must increase with None last, got {search_radii!r}")
        radii.append(int(r))
    for name, value in (("accept_score", accept_score), ("lost_score", lost_score)):
        if not isinstance(value, (int, float)) or not value > 0:
            raise ValueError(f"{name} must be a float > 0, got {value!r}")
    th, tw = template.shape
    centre_offset = np.array([(tw - 1) / 2.0, (th - 1) / 2.0])
    tf = template.astype(np.float64)
    energy = float(np.sum((tf - tf.mean()) ** 2))
    energy = max(energy, 1e-6 * tf.size)
    if prev is None:
        radii = [None]
    h, w = image.shape
    best: tuple[np.ndarray, float] | None = None
    for r in radii:
        if r is None:
            lo, hi = np.array([0, 0]), np.array([w - tw, h - th])
        else:
            tl = np.rint(prev - centre_offset).astype(int)
            lo, hi = tl - r, tl + r
        res = _ssd_window(image, template, lo, hi)
        if res is None:
            continue
        top_left, ssd, interior = res
        score = ssd / energy
        if best is None or score <= best[1]:
            best = (top_left + centre_offset, score)
        if interior and score <= accept_score and best[1] <= accept_score:
            break
    if best is None:  # no window fitted (previous centre far outside): search everything
        top_left, ssd, _ = _ssd_window(image, template, np.array([0, 0]),
                                       np.array([w - tw, h - th]))
        best = (top_left + centre_offset, ssd / energy)
    centre, score = best
    found = score <= lost_score
    if not found and prev is not None:
        centre = prev.copy()
    return centre, float(score), bool(found)


# --------------------------------------------------------------------------- §3.3.2
@dataclass
class ReferencePointResult:
    """Result of :func:`reference_point`, with the intermediate products of §3.3.2.

    All coordinates are ``(u, v)`` in the patch.

    Attributes
    ----------
    point : (2,) ndarray or None
        Reference point: intersection of middle and end straight line (Fig. 14).
    found : bool
        True if ``point`` was determined.
    reason : str
        Why not, if not found ("" otherwise).
    labels : (h, w) int32 ndarray
        Region segmentation (connected components; 0 = no region).
    face_labels : tuple of int
        Labels of the two finger top faces in ``labels`` (empty if not found).
    face_mask : (h, w) bool ndarray
        Pixels of both top faces.
    middle_points : (K, 2) ndarray
        The set M of points at equal city-block distance to both faces (Fig. 17).
    middle_line : Line2D or None
        Middle straight line, direction oriented from the body to the finger tips.
    edges : (h, w) bool ndarray
        Binary grey-level edges (gradient magnitude threshold).
    corner_points : (C, 2) ndarray
        All corners found by the rotating mask near the top faces (sub-pixel).
    tip_corners : (T, 2) ndarray
        The corners at the finger tips, through which the end line is fitted.
    end_line : Line2D or None
        End straight line.
    end_line_method : str
        "edges" (fit through the sub-pixel end edges of both faces), "corners" (fit
        through ≥ 2 tip corners), "corner+normal" (one corner, normal to the middle line)
        or "face_extent" (no corner: normal to the middle line at the faces' tip extent).
    axis : (2,) ndarray or None
        Unit finger direction, body → tips.
    middle_line_method : str
        "edges" (bisector of the faces' sub-pixel inner edges) or "middle points" (the
        line through M).
    end_edge_points, inner_edge_points : (K, 2) ndarray
        The sub-pixel edge points of the refinement (tip ends; inner edges).
    """

    point: np.ndarray | None
    found: bool
    reason: str = ""
    labels: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.int32))
    face_labels: tuple[int, ...] = ()
    face_mask: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), bool))
    middle_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    middle_line: Line2D | None = None
    edges: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), bool))
    corner_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    tip_corners: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    end_line: Line2D | None = None
    end_line_method: str = ""
    axis: np.ndarray | None = None
    middle_line_method: str = "middle points"
    end_edge_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    inner_edge_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


def _kmeans_1d(values: np.ndarray, k: int, iterations: int = 30) -> np.ndarray:
    """Class centres (ascending) of a 1-D k-means of uint8 grey values, via the histogram."""
    hist = np.bincount(values.ravel(), minlength=256).astype(float)
    grey = np.arange(256, dtype=float)
    cdf = np.cumsum(hist) / max(hist.sum(), 1.0)
    centres = np.array([np.searchsorted(cdf, (i + 0.5) / k) for i in range(k)], float)
    for _ in range(iterations):
        bounds = 0.5 * (centres[1:] + centres[:-1])
        cls = np.searchsorted(bounds, grey)
        wsum = np.bincount(cls, weights=hist, minlength=k)
        gsum = np.bincount(cls, weights=hist * grey, minlength=k)
        new = np.where(wsum > 0, gsum / np.maximum(wsum, 1e-12), centres)
        if np.allclose(new, centres, atol=1e-3):
            centres = new
            break
        centres = new
    return np.sort(centres)


def _top_class_threshold(
    patch: np.ndarray, levels: int, min_contrast: float, min_area: int
) -> float | None:
    """Grey threshold of the brightest class (k-means; the class is split again while it
    still holds two well separated grey levels, e.g. a small body and the faces when the
    textured background took two classes). None if the patch has too little contrast."""
    centres = _kmeans_1d(patch, levels)
    if centres[-1] - centres[0] < min_contrast:
        return None
    thr = 0.5 * (centres[-1] + centres[-2])
    for _ in range(3):
        upper = patch[patch >= thr]
        if upper.size < 2 * min_area:
            break
        c2 = _kmeans_1d(upper, 2)
        t2 = 0.5 * (c2[0] + c2[1])
        if c2[1] - c2[0] < min_contrast or np.count_nonzero(upper >= t2) < 2 * min_area:
            break
        thr = t2
    return thr


def _components(mask: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    return n, labels, stats


def _segment_faces(
    patch: np.ndarray, grasped: bool, levels: int, min_area: int, min_contrast: float
) -> tuple[np.ndarray, tuple[int, int] | None, str]:
    """Label image and the two top-face labels (see module docstring)."""
    if grasped:
        lo, hi = np.percentile(patch, [50.0, 99.5])
        if hi - lo < min_contrast:
            return np.zeros(patch.shape, np.int32), None, "no bright top faces (low contrast)"
        bright = patch >= hi - 0.3 * (hi - lo)
    else:
        thr = _top_class_threshold(patch, levels, min_contrast, min_area)
        if thr is None:
            return np.zeros(patch.shape, np.int32), None, "no bright top faces (low contrast)"
        bright = patch >= thr
    n_b, lab_b, stats_b = _components(bright)
    n_d, lab_d, stats_d = _components(~bright)
    # one label image: bright regions 1..n_b-1, darker regions after them
    labels = lab_b.astype(np.int32)
    dark = lab_d > 0
    labels[dark] = lab_d[dark] + (n_b - 1)
    areas_b = stats_b[1:, cv2.CC_STAT_AREA]
    cand = [i + 1 for i in np.argsort(-areas_b) if areas_b[i] >= min_area]
    if grasped:
        means = {i: float(patch[lab_b == i].mean()) for i in cand}
        biggest = max((areas_b[i - 1] for i in cand), default=0)
        cand = [i for i in cand if areas_b[i - 1] >= 0.2 * biggest]
        cand.sort(key=lambda i: -means[i])
    if len(cand) < 2:
        return labels, None, "fewer than two finger top faces found"
    return labels, (int(cand[0]), int(cand[1])), ""


def _edge_forward(row: np.ndarray, k: int, start: int, stop: int, a: float, b: float) -> float:
    """Sub-pixel end of a bright run whose last pixel is k (coverage of the transition)."""
    j0, j1 = max(start, k - 1), min(stop, k + 2)
    cov = np.clip((row[j0 : j1 + 1] - b) / (a - b), 0.0, 1.0)
    return j0 - 0.5 + float(cov.sum())


def _edge_backward(row: np.ndarray, k: int, start: int, stop: int, a: float, b: float) -> float:
    """Sub-pixel start of a bright run whose first pixel is k."""
    j0, j1 = max(start, k - 2), min(stop, k + 1)
    cov = np.clip((row[j0 : j1 + 1] - b) / (a - b), 0.0, 1.0)
    return j1 + 0.5 - float(cov.sum())


_SCAN_STEPS = np.array([[1, 0], [0, 1], [1, 1], [1, -1]])


def _scan_lines(shape: tuple[int, int], direction: int) -> list[np.ndarray]:
    """Pixel paths (L, 2) of (u, v) along rows, columns, diagonals or anti-diagonals."""
    h, w = shape
    if direction == 0:
        return [np.c_[np.arange(w), np.full(w, v)] for v in range(h)]
    if direction == 1:
        return [np.c_[np.full(h, u), np.arange(h)] for u in range(w)]
    lines = []
    if direction == 2:  # u - v = const, stepping (+1, +1)
        for k in range(-(h - 1), w):
            u0, v0 = max(k, 0), max(-k, 0)
            n = min(w - u0, h - v0)
            if n >= 3:
                i = np.arange(n)
                lines.append(np.c_[u0 + i, v0 + i])
    else:  # u + v = const, stepping (+1, -1)
        for k in range(0, h + w - 1):
            u0 = max(0, k - (h - 1))
            v0 = k - u0
            n = min(w - u0, v0 + 1)
            if n >= 3:
                i = np.arange(n)
                lines.append(np.c_[u0 + i, v0 - i])
    return lines


_SCAN_CACHE: dict[tuple[int, int, int], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _scan_index(
    shape: tuple[int, int], direction: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flattened scan lines: pixel (u, v), line id, position in the line (cached)."""
    key = (shape[0], shape[1], direction)
    if key not in _SCAN_CACHE:
        lines = _scan_lines(shape, direction)
        uv = np.concatenate(lines)
        line_id = np.concatenate([np.full(len(ln), i) for i, ln in enumerate(lines)])
        pos = np.concatenate([np.arange(len(ln)) for ln in lines])
        _SCAN_CACHE[key] = (uv, line_id, pos)
    return _SCAN_CACHE[key]


def _middle_points(
    grey: np.ndarray, faces: np.ndarray, a: float, directions: tuple[int, ...] = (0, 1)
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """City-block middle points between the faces along scan lines (Fig. 17).

    ``faces`` holds 0 (neither), 1 (face A), 2 (face B). Along every scan line (rows,
    columns, and if asked diagonals) where a run of one face is followed, after a gap, by
    a run of the other, the middle of the two sub-pixel edges is a point of M. Returns the
    midpoints (K, 2), the pairs of edge points (K, 2, 2) and the scan direction of each.
    """
    mids, pairs, dirs = [], [], []
    for direction in directions:
        uv, line_id, _ = _scan_index(grey.shape, direction)
        lab_all = faces[uv[:, 1], uv[:, 0]]
        # only lines that contain both faces
        has_a = np.bincount(line_id, weights=lab_all == 1, minlength=line_id.max() + 1) > 0
        has_b = np.bincount(line_id, weights=lab_all == 2, minlength=line_id.max() + 1) > 0
        wanted = np.flatnonzero(has_a & has_b)
        if wanted.size == 0:
            continue
        bounds = np.r_[0, np.flatnonzero(np.diff(line_id)) + 1, line_id.size]
        step = _SCAN_STEPS[direction].astype(float)
        for lid in wanted:
            sl = slice(bounds[lid], bounds[lid + 1])
            lab = lab_all[sl]
            coords = uv[sl]
            row = grey[coords[:, 1], coords[:, 0]]
            change = np.flatnonzero(np.diff(lab)) + 1
            starts = np.r_[0, change]
            ends = np.r_[change - 1, lab.size - 1]
            run_lab = lab[starts]
            for r in range(1, len(starts) - 1):
                if run_lab[r] != 0:
                    continue
                la, lb = run_lab[r - 1], run_lab[r + 1]
                if la == 0 or lb == 0 or la == lb:
                    continue
                g0, g1 = starts[r], ends[r]  # the gap between the two faces
                gap = row[g0 : g1 + 1]
                # the gap's grey level next to each edge, beyond the transition pixel
                if gap.size >= 6:
                    b1, b2 = float(sorted(gap[1:4])[1]), float(sorted(gap[-4:-1])[1])
                else:
                    b1 = b2 = float(np.median(gap[1:-1] if gap.size > 2 else gap))
                if a - max(b1, b2) < 10.0:
                    continue
                e1 = _edge_forward(row, g0 - 1, starts[r - 1], g1, a, b1)
                e2 = _edge_backward(row, g1 + 1, g0, ends[r + 1], a, b2)
                p1 = coords[0] + e1 * step
                p2 = coords[0] + e2 * step
                mids.append(0.5 * (p1 + p2))
                pairs.append((p1, p2))
                dirs.append(direction)
    if not mids:
        return np.zeros((0, 2)), np.zeros((0, 2, 2)), np.zeros(0, int)
    return np.array(mids, float), np.array(pairs, float), np.array(dirs, int)


def _ray_offsets(ray: int, step_deg: float) -> tuple[np.ndarray, np.ndarray]:
    angles = np.deg2rad(np.arange(0.0, 360.0, step_deg))
    radii = np.arange(1, ray + 1, dtype=float)
    du = np.rint(np.cos(angles)[:, None] * radii).astype(int)
    dv = np.rint(np.sin(angles)[:, None] * radii).astype(int)
    return du, dv  # (A, ray)


def _rotating_mask_corners(
    edges: np.ndarray,
    candidates: np.ndarray,
    ray: int,
    step_deg: float,
    angle_tol_deg: float,
) -> np.ndarray:
    """Boolean per candidate (N, 2 as (u, v)): is it a corner by the mask of Fig. 18?

    For every candidate the mask's axis (a ray of ``ray`` pixels) is turned in
    ``step_deg`` steps; the response is the number of edge pixels under the axis. A corner
    has exactly two response peaks, ``90° ± angle_tol_deg`` apart.
    """
    if candidates.size == 0:
        return np.zeros(0, bool)
    du, dv = _ray_offsets(ray, step_deg)
    padded = np.pad(edges.astype(np.uint8), ray)
    u = candidates[:, 0][:, None, None] + du[None] + ray
    v = candidates[:, 1][:, None, None] + dv[None] + ray
    counts = padded[v, u].sum(axis=2).astype(float)  # (N, A)
    smooth = 0.25 * (np.roll(counts, 1, axis=1) + 2 * counts + np.roll(counts, -1, axis=1))
    above = smooth >= 0.75 * ray
    n_bins = above.shape[1]
    # peaks = circular runs of bins above the threshold; a corner has exactly two
    rising = above & ~np.roll(above, 1, axis=1)
    rows = np.flatnonzero(rising.sum(axis=1) == 2)
    result = np.zeros(len(candidates), bool)
    if rows.size == 0:
        return result
    first = np.argmax(rising[rows], axis=1)
    idx = (first[:, None] + np.arange(n_bins)[None]) % n_bins
    run = above[rows[:, None], idx]
    lobe = np.cumsum(rising[rows[:, None], idx], axis=1) * run  # 1, 2 inside the runs
    pos = np.arange(n_bins, dtype=float)[None]
    centres = []
    for j in (1, 2):
        sel = lobe == j
        centres.append((pos * sel).sum(axis=1) / np.maximum(sel.sum(axis=1), 1))
    sep = np.abs(centres[1] - centres[0]) * step_deg
    sep = np.minimum(sep, 360.0 - sep)
    result[rows] = np.abs(sep - 90.0) <= angle_tol_deg
    return result


#: Sampling step (px) along an edge profile, and how far (px) it reaches either side.
_PROFILE_STEP = 0.1
_PROFILE_REACH = 3.0


def _edge_offsets(grey: np.ndarray, origins: np.ndarray, outward: np.ndarray, a: float,
                  min_step: float) -> np.ndarray:
    """Sub-pixel positions of a bright face's edge along profiles (hand-written).

    Each profile starts at an origin (the centre of the face's last pixel along it) and runs
    along the unit vector ``outward``; the grey levels are sampled bilinearly
    (``cv2.remap``) every 0.1 px from −3 to +3 px. The edge is where the profile falls
    through the level halfway between the face level ``a`` and the darkest level beyond
    the origin (background, gap or a visible side face). Returns the offsets along
    ``outward`` (NaN where the step is below ``min_step`` or no crossing is found).
    """
    if len(origins) == 0:
        return np.zeros(0)
    offsets = np.arange(-_PROFILE_REACH, _PROFILE_REACH + 1e-9, _PROFILE_STEP)
    xy = origins[:, None, :] + offsets[None, :, None] * outward[None, None, :]
    prof = cv2.remap(grey, xy[..., 0].astype(np.float32), xy[..., 1].astype(np.float32),
                     cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).astype(float)
    beyond = offsets > 1.0
    b = prof[:, beyond].min(axis=1)
    thr = 0.5 * (a + b)
    above = prof >= thr[:, None]
    fall = above[:, :-1] & ~above[:, 1:]
    # the first fall after the face's own samples (offset >= -1)
    fall[:, offsets[:-1] < -1.0] = False
    has = fall.any(axis=1) & (a - b >= min_step)
    i = np.argmax(fall, axis=1)
    rows = np.arange(len(origins))
    p0, p1 = prof[rows, i], prof[rows, i + 1]
    frac = np.clip((p0 - thr) / np.maximum(p0 - p1, 1e-9), 0.0, 1.0)
    out = offsets[i] + frac * _PROFILE_STEP
    out[~has] = np.nan
    return out


def _extreme_near(coord: np.ndarray, value: np.ndarray, at: np.ndarray,
                  excluded: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each position in ``at``: the pixel with the largest ``value`` among those whose
    ``coord`` lies within 0.75 px, and whether there is one that is not ``excluded``."""
    near = np.abs(coord[None, :] - at[:, None]) <= 0.75
    masked = np.where(near, value[None, :], -np.inf)
    k = np.argmax(masked, axis=1)
    ok = near.any(axis=1) & ~excluded[k]
    return k, ok


def _robust_line(points: np.ndarray, min_points: int) -> Line2D | None:
    """Line through edge points (Huber, then least squares on the points within 3 MADs or
    0.3 px); None with fewer than ``min_points`` or a residual above 0.35 px rms."""
    if len(points) < min_points:
        return None
    line = _fit_line(points, robust=True)
    resid = line.distance(points)
    keep = resid <= max(0.3, 3.0 * 1.4826 * float(np.median(resid)))
    if keep.sum() < min_points:
        return None
    line = _fit_line(points[keep])
    if float(np.sqrt(np.mean(line.distance(points[keep]) ** 2))) > 0.35:
        return None
    return line


def _face_edge_lines(
    grey: np.ndarray, labels: np.ndarray, face_labels: tuple[int, int], line: Line2D,
    a: float, min_step: float,
) -> tuple[Line2D | None, list[Line2D | None], np.ndarray, np.ndarray]:
    """Sub-pixel straight lines of the finger top faces' edges (refinement of Fig. 17/18).

    Hand-written (no library fits these edges): the end edge of both faces at the tips
    (profiles along the middle line ``line``, every 0.5 px across each face) and each
    face's inner edge, the one towards the other finger (profiles across the middle line,
    every 0.5 px along the face, clear of the tip and of the patch border). On rendered
    images without anti-aliasing these lines are about five times more precise than the
    tip corners (measured in the spanner benchmark). Returns the end line, the two inner
    edge lines (None where too few edge points were found) and the edge points.
    """
    h, w = grey.shape
    t = line.direction
    n = np.array([-t[1], t[0]])
    tip_points, inner_points, inner_lines = [], [], []
    for lab in face_labels:
        uv = np.argwhere(labels == lab)[:, ::-1].astype(float)
        s = (uv - line.point) @ t
        r = (uv - line.point) @ n
        on_border = (uv[:, 0] <= 0) | (uv[:, 1] <= 0) | (uv[:, 0] >= w - 1) | (uv[:, 1] >= h - 1)
        # the end edge: profiles along t, across the face (1.5 px clear of its long edges)
        rs = np.arange(r.min() + 1.5, r.max() - 1.5 + 1e-9, 0.5)
        k, ok = _extreme_near(r, s, rs, on_border)
        origins = line.point + s[k][ok, None] * t + rs[ok, None] * n
        off = _edge_offsets(grey, origins, t, a, min_step)
        tip_points.append(origins[np.isfinite(off)] + off[np.isfinite(off), None] * t)
        # the inner edge: profiles across t towards the middle line
        side = -1.0 if float(np.mean(r)) > 0 else 1.0  # outward = towards the middle line
        ss = np.arange(s.min() + 1.5, s.max() - 2.0 + 1e-9, 0.5)
        k, ok = _extreme_near(s, side * r, ss, on_border)
        origins = line.point + ss[ok, None] * t + r[k][ok, None] * n
        off = _edge_offsets(grey, origins, side * n, a, min_step)
        pts = origins[np.isfinite(off)] + off[np.isfinite(off), None] * (side * n)
        inner_points.append(pts)
        inner_lines.append(_robust_line(pts, 5))
    tips = np.concatenate(tip_points)
    end_line = None
    if all(len(p) >= 2 for p in tip_points):
        end_line = _robust_line(tips, 6)
    return end_line, inner_lines, tips, np.concatenate(inner_points)


def reference_point(
    patch: np.ndarray,
    grasped: bool = False,
    *,
    axis_hint: np.ndarray | None = None,
    levels: int = 3,
    min_region_area: int = 12,
    min_contrast: float = 40.0,
    corner_ray: int | None = None,
    corner_step_deg: float = 5.0,
    corner_angle_tol_deg: float = 35.0,
) -> ReferencePointResult:
    """Locate the gripper reference point in a patch (§3.3.2, Fig. 14–18).

    1. Top faces of the fingers (Fig. 15/16): free gripper — the 2nd and 3rd largest
       regions of the grey-level segmentation (largest = background), restricted to the
       brightest class; grasped object — the two brightest regions above a high percentile.
    2. Middle straight line (Fig. 17): along every row and column (and, only if these give
       fewer than 6 points — short fingers far apart on a diagonal — also along the two
       diagonals), where face A lies on one side and face B on the other, the point of
       equal (city-block) distance to both is added to M (sub-pixel, from the grey
       transitions); a line is fitted through M with ``cv2.fitLine`` (Huber, then L2 on the
       scan directions crossing the fingers most steeply, without points at the face ends
       and without outliers).
    3. End straight line (Fig. 18): grey-level edges by a gradient-magnitude threshold
       (thinned by Canny's non-maximum suppression); at every edge pixel near the faces a
       ray mask is rotated over [0°, 360°); a point with exactly two peaks about 90° apart
       is a corner. One point per corner is kept (strongest Shi-Tomasi response) and
       refined with ``cv2.cornerSubPix``; the corners near each finger's tip end are fitted
       with a line.
    4. Refinement (not in the report): both lines are fitted again through sub-pixel
       points of the top faces' edges — the end line through the end edges of both
       faces, the middle line as the bisector of their inner edges — wherever enough
       edge points are found (``end_line_method``/``middle_line_method`` "edges").
    5. The reference point is the intersection of the two lines.

    Parameters
    ----------
    patch : (h, w) uint8
        Gripper image region, at least 16×16.
    grasped : bool
        Use the grasped-object heuristic for the top faces.
    axis_hint : (2,) array_like, optional
        Approximate finger direction body → tips, e.g. from the previous image.
    levels : int
        Number of grey classes of the free-gripper segmentation (≥ 2).
    min_region_area : int
        Smallest face region in pixels.
    min_contrast : float
        Smallest grey difference between the faces and the background.
    corner_ray : int, optional
        Length of the rotating mask's axis in pixels (default from the finger width).
    corner_step_deg : float
        Rotation step of the mask in degrees.
    corner_angle_tol_deg : float
        Accepted deviation of the two peaks' separation from 90°.

    Returns
    -------
    ReferencePointResult
        ``found=False`` with a ``reason`` when the faces, lines or intersection cannot be
        determined (never an exception for image content).
    """
    patch = _check_grey("patch", patch, min_size=16)
    if not isinstance(grasped, (bool, np.bool_)):
        raise TypeError(f"grasped must be a bool, got {type(grasped).__name__}")
    hint = None if axis_hint is None else _check_point("axis_hint", axis_hint)
    if hint is not None and np.linalg.norm(hint) == 0:
        raise ValueError("axis_hint must be a non-zero vector")
    if isinstance(levels, bool) or not isinstance(levels, (int, np.integer)) or levels < 2:
        raise ValueError(f"levels must be an int >= 2, got {levels!r}")
    if corner_ray is not None and (
        isinstance(corner_ray, bool) or not isinstance(corner_ray, (int, np.integer))
        or corner_ray < 2
    ):
        raise ValueError(f"corner_ray must be an int >= 2 or None, got {corner_ray!r}")
    if not isinstance(corner_step_deg, (int, float)) or not 0 < corner_step_deg <= 30:
        raise ValueError(f"corner_step_deg must lie in (0, 30], got {corner_step_deg!r}")

    h, w = patch.shape
    labels, pair, reason = _segment_faces(
        patch, bool(grasped), int(levels), int(min_region_area), float(min_contrast)
    )
    result = ReferencePointResult(point=None, found=False, labels=labels)
    if pair is None:
        result.reason = reason
        result.face_mask = np.zeros(patch.shape, bool)
        return result
    la, lb = pair
    faces = np.zeros(patch.shape, np.uint8)
    faces[labels == la] = 1
    faces[labels == lb] = 2
    face_mask = faces > 0
    result.face_labels = (la, lb)
    result.face_mask = face_mask
    grey = patch.astype(np.float64)
    core = cv2.erode(face_mask.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    a = float(np.median(grey[core] if core.sum() >= 10 else grey[face_mask]))

    # ---- middle straight line (Fig. 17)
    mids, pairs, dirs = _middle_points(grey, faces, a, (0, 1))
    if len(mids) < 6:  # short fingers far apart on a diagonal: no row/column meets both
        mids, pairs, dirs = _middle_points(grey, faces, a, (0, 1, 2, 3))
    result.middle_points = mids
    if len(mids) < 3:
        result.reason = "too few points between the finger faces for the middle line"
        return result
    line = _fit_line(mids, robust=True)
    t = line.direction
    # keep the scan directions that cross the fingers most steeply
    normal0 = np.array([-t[1], t[0]])
    steps = _SCAN_STEPS / np.linalg.norm(_SCAN_STEPS, axis=1, keepdims=True)
    steepness = np.abs(steps @ normal0)
    present = np.unique(dirs)
    best = steepness[present].max()
    good_dirs = [d for d in present if steepness[d] >= best - 0.1]
    want = np.isin(dirs, good_dirs)
    # drop points whose edges touch the face ends (rows crossing an end face)
    face_uv = np.argwhere(face_mask)[:, ::-1].astype(float)
    s_faces = (face_uv - line.point) @ t
    s_lo, s_hi = s_faces.min(), s_faces.max()
    s_edges = (pairs - line.point) @ t  # (K, 2)
    margin = 1.5
    inside = (s_edges.min(axis=1) > s_lo + margin) & (s_edges.max(axis=1) < s_hi - margin)
    keep = want & inside
    if keep.sum() >= 3:
        sub = mids[keep]
        resid = line.distance(sub)
        mad = float(np.median(np.abs(resid - np.median(resid)))) + 1e-9
        good = resid <= max(1.0, 3.0 * 1.4826 * mad)
        if good.sum() >= 3:
            sub = sub[good]
        line = _fit_line(sub, robust=False)
        t = line.direction
    # gap width across the fingers
    normal = np.array([-t[1], t[0]])
    gap = np.median(np.abs((pairs[:, 1] - pairs[:, 0]) @ normal))

    # ---- orientation body → tips
    s_faces = (face_uv - line.point) @ t
    s_lo, s_hi = float(s_faces.min()), float(s_faces.max())
    if hint is not None:
        sign = 1.0 if float(t @ hint) >= 0 else -1.0
    else:
        border = (face_uv[:, 0] <= 0) | (face_uv[:, 1] <= 0) | (face_uv[:, 0] >= w - 1) | (
            face_uv[:, 1] >= h - 1
        )
        cut_hi = bool(np.any(border & (s_faces > s_hi - 2.0)))
        cut_lo = bool(np.any(border & (s_faces < s_lo + 2.0)))
        if cut_hi != cut_lo:
            sign = -1.0 if cut_hi else 1.0
        else:
            centre = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
            s_centre = float((centre - line.point) @ t)
            sign = 1.0 if abs(s_hi - s_centre) <= abs(s_lo - s_centre) else -1.0
    if sign < 0:
        t = -t
        s_faces = -s_faces
        s_lo, s_hi = -s_hi, -s_lo
        line = Line2D(line.point, t)
    result.middle_line = line
    result.axis = t.copy()

    # ---- edges and corners (Fig. 18)
    dist = cv2.distanceTransform(face_mask.astype(np.uint8), cv2.DIST_L2, 3)
    width = 2.0 * float(dist.max())
    ray = int(corner_ray) if corner_ray is not None else int(np.clip(round(0.5 * width), 4, 10))
    blurred = cv2.GaussianBlur(patch, (0, 0), 0.8)
    gu = cv2.Sobel(blurred, cv2.CV_32F, 1, 0, ksize=3)
    gv = cv2.Sobel(blurred, cv2.CV_32F, 0, 1, ksize=3)
    mag = np.hypot(gu, gv)
    kernel = np.ones((3, 3), np.uint8)
    near = cv2.dilate(face_mask.astype(np.uint8), kernel, iterations=2) > 0
    band = cv2.dilate(face_mask.astype(np.uint8), kernel, iterations=ray + 1) > 0
    # gradient-magnitude threshold; Canny's non-maximum suppression thins the edges so
    # that narrow faces are not filled with edge pixels
    thr = 0.35 * float(np.percentile(mag[band], 99.0))
    thin = cv2.Canny(blurred, 0.5 * thr, thr, L2gradient=True) > 0
    edges = thin & band
    result.edges = edges
    lookup = cv2.dilate(edges.astype(np.uint8), kernel) > 0  # tolerant ray look-up
    cand = np.argwhere(edges & near)[:, ::-1]  # (u, v)
    is_corner = _rotating_mask_corners(lookup, cand, ray, corner_step_deg, corner_angle_tol_deg)
    corners = np.zeros((0, 2))
    if np.any(is_corner):
        # one point per corner: strongest first (Shi-Tomasi response), neighbours suppressed
        pts = cand[is_corner]
        strength = cv2.cornerMinEigenVal(blurred, 3)[pts[:, 1], pts[:, 0]]
        radius = max(2.0, 0.6 * width)
        chosen: list[np.ndarray] = []
        for k in np.argsort(-strength):
            if all(np.hypot(*(pts[k] - c)) > radius for c in chosen):
                chosen.append(pts[k])
        seeds = np.array(chosen, np.float32)
        half = int(np.clip(min(width, max(gap, 2.0)) / 2.0 - 1.0, 2, 5))
        criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 0.001)
        refined = cv2.cornerSubPix(
            grey.astype(np.float32), seeds.reshape(-1, 1, 2).copy(), (half, half), (-1, -1),
            criteria,
        ).reshape(-1, 2)
        moved = np.linalg.norm(refined - seeds, axis=1) > max(2.5, 0.4 * min(width, gap))
        refined[moved] = seeds[moved]
        corners = refined.astype(float)
    result.corner_points = corners

    # ---- end straight line through the tip corners
    # a corner belongs to the face it is nearest to; the tip corners of a face lie near
    # that face's own tip extent (the end line may be oblique to the middle line)
    tol_tip = max(3.0, 0.5 * width)
    tips = np.zeros((0, 2))
    if len(corners):
        s_c = (corners - line.point) @ t
        cu = np.clip(np.rint(corners[:, 0]).astype(int), 0, w - 1)
        cv = np.clip(np.rint(corners[:, 1]).astype(int), 0, h - 1)
        dists, s_tip = [], []
        for lab in (1, 2):
            outside = (faces != lab).astype(np.uint8)
            dists.append(cv2.distanceTransform(outside, cv2.DIST_L2, 3)[cv, cu])
            s_tip.append(float(s_faces[faces[face_mask] == lab].max()))
        dists = np.array(dists)
        owner = np.argmin(dists, axis=0)
        close = dists.min(axis=0) <= 3.0
        tip_s = np.array(s_tip)[owner]
        tips = corners[close & (s_c >= tip_s - tol_tip)]
    result.tip_corners = tips
    if len(tips) >= 2 and np.ptp(tips @ normal) >= 0.5 * width:
        end_line = _fit_line(tips)
        result.end_line_method = "corners"
    elif len(tips) >= 1:
        end_line = Line2D(tips.mean(axis=0), normal.copy())
        result.end_line_method = "corner+normal"
    else:
        end_line = Line2D(line.point + (s_hi + 0.5) * t, normal.copy())
        result.end_line_method = "face_extent"

    # ---- refinement: the same two lines from sub-pixel edges of the top faces
    edge_end, inner, result.end_edge_points, result.inner_edge_points = _face_edge_lines(
        grey.astype(np.float32), labels, (la, lb), line, a, 0.5 * float(min_contrast))
    if edge_end is not None and abs(t @ edge_end.direction) < math.cos(math.radians(30.0)):
        end_line = edge_end
        result.end_line_method = "edges"
    result.end_line = end_line
    inner_points = None
    if all(ln is not None for ln in inner):
        d = [ln.direction * (1.0 if ln.direction @ t >= 0 else -1.0) for ln in inner]
        if d[0] @ d[1] > math.cos(math.radians(10.0)):
            hits = [ln.intersect(end_line) for ln in inner]
            if all(h_ is not None for h_ in hits):
                inner_points = hits
                bisector = (d[0] + d[1]) / np.linalg.norm(d[0] + d[1])
                line = Line2D(0.5 * (hits[0] + hits[1]), bisector)
                t = bisector
                result.middle_line = line
                result.middle_line_method = "edges"
                result.axis = t.copy()

    # ---- reference point (Fig. 14)
    sin_angle = abs(t[0] * end_line.direction[1] - t[1] * end_line.direction[0])
    if sin_angle < math.sin(math.radians(30.0)):
        result.reason = "middle and end straight lines are nearly parallel"
        return result
    point = line.point.copy() if inner_points is not None else line.intersect(end_line)
    if point is None or not (-0.5 * w <= point[0] <= 1.5 * w and -0.5 * h <= point[1] <= 1.5 * h):
        result.reason = "the lines intersect far outside the patch"
        return result
    result.point = point
    result.found = True
    return result


# --------------------------------------------------------------------------- tracking
@dataclass
class TrackResult:
    """One :meth:`GripperTracker.update`.

    Attributes
    ----------
    point : (2,) ndarray
        Gripper reference point ``(u, v)`` in the image: exact if ``found``; the correlation
        estimate if only the patch was located; the last good position if ``lost``.
    found : bool
        The reference point was determined geometrically in this image.
    lost : bool
        The correlation search failed: the gripper left the view or is occluded.
    patch_center : (2,) ndarray
        Sub-pixel centre of the best SSD match (§3.3.1).
    score : float
        Its normalised SSD score (see :func:`locate_patch`).
    patch_origin : (2,) ndarray of int
        Image position ``(u, v)`` of the patch's top-left pixel (patch → image offset).
    reference : ReferencePointResult or None
        The §3.3.2 analysis of the patch (None when lost).
    """

    point: np.ndarray
    found: bool
    lost: bool
    patch_center: np.ndarray
    score: float
    patch_origin: np.ndarray
    reference: ReferencePointResult | None = None


class GripperTracker:
    """Track the gripper reference point through one camera's image sequence (Fig. 12).

    Each :meth:`update` locates the gripper patch by SSD correlation starting at the
    previous position (§3.3.1), cuts the n×n patch there, determines the reference point
    in it (§3.3.2), and — if found — takes the patch around the new reference point as the
    template for the next image ("the gripper appearance in the previous image").

    Parameters
    ----------
    template : (n, n) uint8
        Gripper appearance in the starting image, centred on the reference point.
    position : (2,) array_like
        Reference point ``(u, v)`` in the starting image.
    grasped : bool
        An object is grasped (top-face heuristic of Fig. 16).
    axis : (2,) array_like, optional
        Finger direction body → tips in the starting image, if known.
    search_radii, accept_score, lost_score
        Passed to :func:`locate_patch`.
    update_template : bool
        Replace the template after every image in which the reference point was found.
    reference_options : dict, optional
        Keyword arguments of :func:`reference_point` (e.g. ``min_contrast``).
    """

    def __init__(
        self,
        template: np.ndarray,
        position: np.ndarray,
        *,
        grasped: bool = False,
        axis: np.ndarray | None = None,
        search_radii: tuple[int | None, ...] = (32, 64, 128, None),
        accept_score: float = 0.25,
        lost_score: float = 0.6,
        update_template: bool = True,
        reference_options: dict | None = None,
    ) -> None:
        template = _check_grey("template", template, min_size=16)
        self.reference_options = dict(reference_options or {})
        self.template = template.copy()
        self.position = _check_point("position", position)
        self.grasped = bool(grasped)
        self.axis = None if axis is None else _check_point("axis", axis)
        self.search_radii = tuple(search_radii)
        self.accept_score = float(accept_score)
        self.lost_score = float(lost_score)
        self.update_template = bool(update_template)
        self.lost = False
        # template centre position minus the reference point (sub-pixel offset)
        self._offset = np.zeros(2)

    @property
    def patch_size(self) -> tuple[int, int]:
        """(rows, cols) of the template/patch."""
        return self.template.shape  # type: ignore[return-value]

    @classmethod
    def from_image(
        cls,
        image: np.ndarray,
        position: np.ndarray,
        patch_size: int = 65,
        *,
        refine: bool = True,
        **kwargs: object,
    ) -> GripperTracker:
        """Start tracking from the first image and an approximate reference point.

        The n×n template is cut around ``position`` (shifted inside the image if needed);
        with ``refine`` the reference point is first determined in that patch.
        """
        image = _check_grey("image", image, min_size=16)
        position = _check_point("position", position)
        if isinstance(patch_size, bool) or not isinstance(patch_size, (int, np.integer)):
            raise TypeError(f"patch_size must be an int, got {type(patch_size).__name__}")
        if not 16 <= patch_size <= min(image.shape):
            raise ValueError(f"patch_size must lie in [16, {min(image.shape)}], got {patch_size}")
        tracker_axis = kwargs.pop("axis", None)
        grasped = bool(kwargs.get("grasped", False))
        patch, origin = _cut(image, position, int(patch_size))
        if refine:
            ref = reference_point(patch, grasped, axis_hint=tracker_axis,
                                  **dict(kwargs.get("reference_options") or {}))
            if ref.found:
                position = origin + ref.point
                tracker_axis = ref.axis
                patch, origin = _cut(image, position, int(patch_size))
        tracker = cls(patch, position, axis=tracker_axis, **kwargs)  # type: ignore[arg-type]
        tracker._offset = origin + _centre(patch.shape) - position
        return tracker

    def update(self, image: np.ndarray) -> TrackResult:
        """Locate the gripper and its reference point in the next image of the sequence."""
        image = _check_grey("image", image)
        n_rows, n_cols = self.template.shape
        if image.shape[0] < n_rows or image.shape[1] < n_cols:
            raise ValueError(f"image {image.shape} is smaller than the patch {self.template.shape}")
        prev_centre = self.position + self._offset
        centre, score, ok = locate_patch(
            image,
            self.template,
            prev_centre,
            self.search_radii,
            accept_score=self.accept_score,
            lost_score=self.lost_score,
        )
        if not ok:
            self.lost = True
            return TrackResult(
                self.position.copy(), False, True, centre, score, np.zeros(2, int), None
            )
        self.lost = False
        estimate = centre - self._offset
        patch, origin = _cut(image, estimate, n_cols, n_rows)
        ref = reference_point(patch, self.grasped, axis_hint=self.axis,
                              **self.reference_options)
        if ref.found and np.linalg.norm(origin + ref.point - estimate) <= 0.25 * min(
            n_rows, n_cols
        ):
            point = origin + ref.point
            self.axis = ref.axis
            found = True
            if self.update_template:
                new, new_origin = _cut(image, point, n_cols, n_rows)
                self.template = new.copy()
                self._offset = new_origin + _centre(new.shape) - point
        else:
            point = estimate
            found = False
        self.position = np.asarray(point, float).copy()
        return TrackResult(self.position.copy(), found, False, centre, score, origin, ref)


def _centre(shape: tuple[int, ...]) -> np.ndarray:
    return np.array([(shape[1] - 1) / 2.0, (shape[0] - 1) / 2.0])


def _cut(
    image: np.ndarray, centre: np.ndarray, n_cols: int, n_rows: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Patch of n_rows×n_cols around ``centre`` (u, v), shifted to lie inside the image."""
    n_rows = n_cols if n_rows is None else n_rows
    h, w = image.shape
    u0 = int(np.clip(np.rint(centre[0] - (n_cols - 1) / 2.0), 0, w - n_cols))
    v0 = int(np.clip(np.rint(centre[1] - (n_rows - 1) / 2.0), 0, h - n_rows))
    return image[v0 : v0 + n_rows, u0 : u0 + n_cols], np.array([u0, v0])


# --------------------------------------------------------------------------- synthetic data
def draw_synthetic_gripper(
    shape: tuple[int, int] = (96, 96),
    point: tuple[float, float] | None = None,
    angle: float = 0.0,
    opening: float = 20.0,
    *,
    finger_width: float = 12.0,
    finger_length: float = 40.0,
    body_length: float = 24.0,
    body_margin: float = 4.0,
    face_grey: float = 235.0,
    body_grey: float = 120.0,
    background_grey: float = 75.0,
    texture: float = 10.0,
    noise: float = 2.0,
    squash: float = 1.0,
    object_grey: float | None = None,
    background: np.ndarray | None = None,
    supersample: int = 8,
    rng: np.random.Generator | int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Draw a two-finger gripper seen from above, with a known reference point.

    Two parallel bright finger top faces (``finger_width`` × ``finger_length`` pixels,
    ``opening`` apart) attached to a darker body, on a textured background, anti-aliased by
    ``supersample``-fold area sampling, plus Gaussian noise. The reference point (Fig. 14) —
    the middle of the gap on the line through the finger tips — is placed at ``point``.
    ``angle`` is the finger direction body → tips (radians from +u towards +v). ``squash``
    scales the drawing along v about the point (foreshortening of an oblique view; lines
    stay parallel, the reference point stays put). ``object_grey`` adds a grasped object
    between the fingers.

    Returns
    -------
    image : (H, W) uint8
    point : (2,) ndarray
        The true reference point ``(u, v)``.
    """
    if not (isinstance(shape, (tuple, list)) and len(shape) == 2):
        raise TypeError(f"shape must be (rows, cols), got {shape!r}")
    h, w = int(shape[0]), int(shape[1])
    if h < 8 or w < 8:
        raise ValueError(f"shape must be at least 8×8, got {shape}")
    if supersample < 1:
        raise ValueError(f"supersample must be >= 1, got {supersample}")
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    pt = np.array([(w - 1) / 2.0, (h - 1) / 2.0]) if point is None else _check_point("point", point)
    if background is None:
        coarse = gen.normal(0.0, 1.0, (max(2, h // 12), max(2, w // 12)))
        tex = cv2.resize(coarse.astype(np.float32), (w, h), interpolation=cv2.INTER_CUBIC)
        tex = tex / (tex.std() + 1e-9)
        img = background_grey + texture * tex.astype(np.float64)
    else:
        bg = _check_grey("background", background)
        if bg.shape != (h, w):
            raise ValueError(f"background must have shape {(h, w)}, got {bg.shape}")
        img = bg.astype(np.float64)
    t = np.array([math.cos(angle), math.sin(angle)])
    nrm = np.array([-t[1], t[0]])

    def to_image(xl: float, yl: float) -> np.ndarray:
        p = xl * t + yl * nrm
        return pt + np.array([p[0], squash * p[1]])

    g, fw, L = opening / 2.0, finger_width, finger_length
    outer = g + fw + body_margin
    rects = [
        ((-L - body_length, -L + 1.0, -outer, outer), body_grey),
    ]
    if object_grey is not None:
        rects.append(((-0.7 * L, -0.15 * L, -g - 0.5, g + 0.5), object_grey))
    rects += [((-L, 0.0, g, g + fw), face_grey), ((-L, 0.0, -g - fw, -g), face_grey)]
    s = int(supersample)
    half_hr = 0.5 / s  # cv2.fillPoly also fills the pixels on the outline: shrink by ½ sample
    for (x0, x1, y0, y1), grey in rects:
        x0, x1, y0, y1 = x0 + half_hr, x1 - half_hr, y0 + half_hr, y1 - half_hr
        poly = np.array([to_image(x0, y0), to_image(x1, y0), to_image(x1, y1), to_image(x0, y1)])
        lo = np.floor(poly.min(axis=0)).astype(int) - 2
        hi = np.ceil(poly.max(axis=0)).astype(int) + 2
        lo = np.maximum(lo, 0)
        hi = np.minimum(hi, [w - 1, h - 1])
        if np.any(hi < lo):
            continue
        rw, rh = hi[0] - lo[0] + 1, hi[1] - lo[1] + 1
        hr = np.zeros((rh * s, rw * s), np.uint8)
        hr_pts = ((poly - lo + 0.5) * s - 0.5) * 16.0
        cv2.fillPoly(hr, [np.rint(hr_pts).astype(np.int32).reshape(-1, 1, 2)], 255,
                     lineType=cv2.LINE_8, shift=4)
        alpha = cv2.resize(hr, (rw, rh), interpolation=cv2.INTER_AREA).astype(np.float64) / 255.0
        region = img[lo[1] : hi[1] + 1, lo[0] : hi[0] + 1]
        region[:] = region * (1.0 - alpha) + grey * alpha
    if noise > 0:
        img = img + gen.normal(0.0, noise, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8), pt
