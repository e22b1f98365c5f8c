"""SUSAN corner detector (Smith & Brady 1997), for the obstacle points of report §4.2.

Report §4.2: "The SUSAN edge detector [22] is used for extracting greylevel corners probably
arising from obstacles." [22] S. M. Smith, J. M. Brady, "SUSAN — a new approach to low
level image processing", IJCV 23(1):45–78, 1997.

Hand-written: OpenCV and SciPy have no SUSAN (scikit-image neither). The detector:

* a circular mask of 37 pixels (radius 3.4) around every nucleus r0;
* brightness similarity c(r, r0) = exp(−((I(r) − I(r0)) / t)^6), t the brightness
  threshold (default 25 grey levels) — the smooth form of the paper's eq. 4;
* the USAN area n(r0) = Σ_r c(r, r0) over the mask (nucleus included, so n_max = 37);
* the corner response R(r0) = g − n(r0) where n(r0) < g, else 0, with the geometric
  threshold g = n_max / 2 (paper eq. 3);
* false-positive suppression (paper §5.2): the USAN's centre of gravity must lie more than
  1/√2 pixel from the nucleus, and the pixels on the line from the nucleus towards it
  (at steps 1, 2 and 3) must all belong to the USAN (contiguity);
* non-maximum suppression in a (2 nms_radius + 1)² window.

Image size: at least 7 × 7 pixels (the mask's diameter; a smaller image cannot hold one
whole mask, and an empty one has nothing to detect: both raise ``ValueError``), at most
:data:`kiel_drake.vision.images.MAX_IMAGE_PIXELS`.

Choosing t: SUSAN assumes edges sharper than about a pixel. On a slightly defocused image
(Gaussian blur σ ≈ 0.8 px) corners are found reliably when t is at most about a fifth of the
object/background contrast (t = 25 for a contrast of about 120 grey levels); with
anti-aliased or more blurred edges the intermediate edge pixels count as "similar" and
inflate the USAN of the corner pixel, so use a smaller t (Smith's reference ``susan.c``
defaults to t = 20). A threshold above the contrast finds nothing.

Vectorised: n and the USAN's first moments are accumulated over the 37 mask offsets on
shifted views of the padded image (``cv2.absdiff``, a 256-entry ``cv2.LUT`` and
``cv2.scaleAdd`` per offset); the contiguity test is then evaluated only at the remaining
candidate pixels, gathered with numpy fancy indexing.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy import ndimage

from kiel_drake.vision.images import check_image_size

__all__ = ["susan_response", "susan_corners", "MASK_OFFSETS", "MIN_IMAGE_SIDE"]

_RADIUS = 3.4


def _mask_offsets() -> np.ndarray:
    r = int(np.floor(_RADIUS))
    dy, dx = np.mgrid[-r : r + 1, -r : r + 1]
    keep = dx * dx + dy * dy <= _RADIUS * _RADIUS
    return np.column_stack([dy[keep], dx[keep]]).astype(int)


#: The 37 (dy, dx) offsets of the circular SUSAN mask of radius 3.4.
MASK_OFFSETS = _mask_offsets()
_PAD = 3


def _lut(t: float) -> np.ndarray:
    d = np.arange(256, dtype=np.float64)
    return np.exp(-((d / t) ** 6)).astype(np.float32)


#: Smallest image side: the circular mask's diameter (2·3 + 1 pixels). A smaller image
#: cannot hold one whole mask, so every response would come from replicated border pixels.
MIN_IMAGE_SIDE = 2 * _PAD + 1


def _check_image(image: np.ndarray) -> np.ndarray:
    if not isinstance(image, np.ndarray):
        raise TypeError(f"image must be a numpy array, got {type(image).__name__}")
    if image.ndim != 2:
        raise ValueError(f"image must be a 2-D grey image (H, W), got shape {image.shape}")
    if image.dtype != np.uint8:
        raise ValueError(f"image must have dtype uint8 (grey levels), got {image.dtype}")
    if image.size == 0:
        raise ValueError(f"image is empty (shape {image.shape})")
    if min(image.shape) < MIN_IMAGE_SIDE:
        raise ValueError(
            f"image is {image.shape[0]} × {image.shape[1]}: SUSAN needs at least "
            f"{MIN_IMAGE_SIDE} × {MIN_IMAGE_SIDE} pixels (one whole 37-pixel mask)"
        )
    check_image_size(image, "image")
    return np.ascontiguousarray(image)


def _check_t(t: float) -> float:
    if isinstance(t, bool) or not isinstance(t, (int, float, np.integer, np.floating)):
        raise TypeError(f"t must be a number, got {type(t).__name__}")
    if not np.isfinite(t) or t <= 0:
        raise ValueError(f"brightness threshold t must be positive, got {t!r}")
    return float(t)


def _check_g(g: float | None) -> float:
    n_max = float(len(MASK_OFFSETS))
    if g is None:
        return n_max / 2.0
    if isinstance(g, bool) or not isinstance(g, (int, float, np.integer, np.floating)):
        raise TypeError(f"g must be a number or None, got {type(g).__name__}")
    if not 0 < g <= n_max:
        raise ValueError(f"geometric threshold g must be in (0, {n_max:g}], got {g!r}")
    return float(g)


def _usan_moments(
    padded: np.ndarray, lut: np.ndarray, h: int, w: int, moments: bool
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """USAN area n and (optionally) first moments sum c*dx, sum c*dy over the 37 offsets."""
    centre = padded[_PAD : _PAD + h, _PAD : _PAD + w]
    n = np.zeros((h, w), dtype=np.float32)
    sx = np.zeros((h, w), dtype=np.float32) if moments else None
    sy = np.zeros((h, w), dtype=np.float32) if moments else None
    diff = np.empty((h, w), dtype=np.uint8)
    for dy, dx in MASK_OFFSETS:
        shifted = padded[_PAD + dy : _PAD + dy + h, _PAD + dx : _PAD + dx + w]
        cv2.absdiff(shifted, centre, dst=diff)
        c = cv2.LUT(diff, lut).reshape(h, w)
        n += c
        if moments:
            if dx:
                cv2.scaleAdd(c, float(dx), sx, dst=sx)
            if dy:
                cv2.scaleAdd(c, float(dy), sy, dst=sy)
    return n, sx, sy


def susan_response(
    image: np.ndarray, t: float = 25, g: float | None = None, *, suppress_false: bool = True
) -> np.ndarray:
    """SUSAN corner response map R = g − n where n < g (Smith & Brady 1997, eq. 3–4).

    Parameters
    ----------
    image : ndarray of uint8, shape (H, W)
        Grey image, at least 7 × 7 (:data:`MIN_IMAGE_SIDE`) and at most
        :data:`~kiel_drake.vision.images.MAX_IMAGE_PIXELS` pixels.
    t : float
        Brightness threshold (grey levels) of the similarity c = exp(−((I − I0) / t)^6).
    g : float, optional
        Geometric threshold; default n_max / 2 = 18.5.
    suppress_false : bool
        Apply the centre-of-gravity and contiguity tests (paper §5.2); pixels failing them
        get response 0.

    Returns
    -------
    ndarray of float32, shape (H, W)
        Corner response (0 where no corner). The image border is handled by replicating
        edge pixels.
    """
    image = _check_image(image)
    t = _check_t(t)
    g = _check_g(g)
    h, w = image.shape
    R = np.zeros((h, w), dtype=np.float32)
    lut = _lut(t)
    padded = cv2.copyMakeBorder(image, _PAD, _PAD, _PAD, _PAD, cv2.BORDER_REPLICATE)
    n, mx, my = _usan_moments(padded, lut, h, w, suppress_false)
    candidate = n < g
    if suppress_false:
        # Centre of gravity more than 1/sqrt(2) px from the nucleus: |sum c r|^2 > n^2 / 2.
        candidate &= mx * mx + my * my > 0.5 * n * n
    cand_v, cand_u = np.nonzero(candidate)
    if cand_v.size == 0:
        return R
    resp = g - n[cand_v, cand_u]
    if suppress_false:
        pv = cand_v + _PAD
        pu = cand_u + _PAD
        i0 = padded[pv, pu].astype(np.int16)
        sx = mx[cand_v, cand_u].astype(np.float64)
        sy = my[cand_v, cand_u].astype(np.float64)
        # Contiguity: the pixels at steps 1..3 towards the centre of gravity are in the USAN.
        ax, ay = np.abs(sx), np.abs(sy)
        along_x = ay < ax
        slope_x = np.divide(sy, ax, out=np.zeros_like(sy), where=along_x)
        slope_y = np.divide(sx, ay, out=np.zeros_like(sx), where=~along_x & (ay > 0))
        sgn_x = np.sign(sx).astype(int)
        sgn_y = np.sign(sy).astype(int)
        contiguous = np.ones(cand_v.size, dtype=bool)
        for k in (1, 2, 3):
            du = np.where(along_x, k * sgn_x, np.rint(k * slope_y).astype(int))
            dv = np.where(along_x, np.rint(k * slope_x).astype(int), k * sgn_y)
            val = padded[pv + dv, pu + du].astype(np.int16)
            contiguous &= lut[np.abs(val - i0)] > 0.9
        resp = np.where(contiguous, resp, 0.0)
    R[cand_v, cand_u] = resp
    return R


def susan_corners(
    image: np.ndarray,
    t: float = 25,
    g: float | None = None,
    *,
    nms_radius: int = 3,
    max_corners: int | None = None,
    min_response: float = 0.0,
    suppress_false: bool = True,
) -> np.ndarray:
    """Detect SUSAN corners (Smith & Brady 1997), strongest first (report §4.2).

    Parameters
    ----------
    image : ndarray of uint8, shape (H, W)
        Grey image, at least 7 × 7 (:data:`MIN_IMAGE_SIDE`) and at most
        :data:`~kiel_drake.vision.images.MAX_IMAGE_PIXELS` pixels.
    t : float
        Brightness threshold (default 25 grey levels).
    g : float, optional
        Geometric threshold (default n_max / 2).
    nms_radius : int
        Non-maximum suppression window half-size: a corner is the strongest response in
        its (2 nms_radius + 1)² neighbourhood (2 → 5×5, 3 → 7×7), and no two corners lie
        within that window of each other.
    max_corners : int, optional
        Keep at most this many (the strongest).
    min_response : float
        Discard corners with response ≤ this.
    suppress_false : bool
        Centre-of-gravity and contiguity tests (see :func:`susan_response`).

    Returns
    -------
    ndarray of float, shape (N, 2)
        Corner positions (u, v), sorted by decreasing response; shape (0, 2) if none.

    Raises
    ------
    ValueError
        An image that is not 2-D uint8, empty, smaller than 7 × 7 or larger than the
        limit; a threshold or window out of range.
    TypeError
        An image that is not a numpy array, or a non-numeric parameter.
    """
    if isinstance(nms_radius, bool) or not isinstance(nms_radius, (int, np.integer)):
        raise TypeError(f"nms_radius must be an int, got {type(nms_radius).__name__}")
    if nms_radius < 1:
        raise ValueError(f"nms_radius must be >= 1, got {nms_radius}")
    if max_corners is not None:
        if isinstance(max_corners, bool) or not isinstance(max_corners, (int, np.integer)):
            raise TypeError(f"max_corners must be an int or None, got {type(max_corners).__name__}")
        if max_corners < 0:
            raise ValueError(f"max_corners must be >= 0, got {max_corners}")
    if isinstance(min_response, bool) or not isinstance(
        min_response, (int, float, np.integer, np.floating)
    ):
        raise TypeError(f"min_response must be a number, got {type(min_response).__name__}")
    if not np.isfinite(min_response):
        raise ValueError(f"min_response must be finite, got {min_response!r}")
    R = susan_response(image, t, g, suppress_false=suppress_false)
    empty = np.zeros((0, 2), dtype=float)
    size = 2 * int(nms_radius) + 1
    peak = (R > max(float(min_response), 0.0)) & (R >= ndimage.maximum_filter(R, size=size))
    v, u = np.nonzero(peak)
    if v.size == 0:
        return empty
    score = R[v, u]
    order = np.lexsort((u, v, -score))
    v, u, score = v[order], u[order], score[order]
    # Plateaus of equal response: keep the first (strongest, then top-left) of any cluster.
    keep = np.ones(v.size, dtype=bool)
    if v.size > 1:
        taken = np.zeros(R.shape, dtype=bool)
        r = int(nms_radius)
        hh, ww = R.shape
        for i in range(v.size):
            if taken[v[i], u[i]]:
                keep[i] = False
                continue
            taken[
                max(v[i] - r, 0) : min(v[i] + r + 1, hh), max(u[i] - r, 0) : min(u[i] + r + 1, ww)
            ] = True
    pts = np.column_stack([u[keep], v[keep]]).astype(float)
    if max_corners is not None:
        pts = pts[: int(max_corners)]
    return pts
