"""Is this camera frame worth a decision? Flags the frames a faulty camera delivers (issue 18).

A loop that acts on what it sees should not decide on a frame that shows no scene: all
black or uniform (a dropped frame), identical to the previous one (a frozen camera: with
sensor noise two real exposures never agree in every pixel), or with a global brightness
jump against the previous good frame (an exposure or lighting glitch). :func:`frame_is_plausible`
checks those three; the loop skips the decision and waits for the next frame.

The brightness test estimates the global gain as the median, over the pixels, of the ratio
of this frame to the previous one (pixels above ``min_level`` in the previous frame, every
``step``-th pixel in each direction). A global change moves every ratio and hence the median;
the robot arm entering part of the view, salt-and-pepper pixels or sensor noise move only
some ratios and leave the median near 1. A constant brightness offset of the camera
(every frame ×0.75) is no jump and passes. The uniformity test looks at the grey-level
spread of the 3 × 3 median-filtered frame (``cv2.medianBlur``), so impulse noise on a black
frame does not make it look like a scene.

The frozen-frame test is only meaningful for a camera with sensor noise: a noise-free
simulated camera looking at a still scene delivers identical frames legitimately; pass
``check_frozen=False`` for it. Hand-written (a few lines of numpy and OpenCV).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from kiel_drake.vision.images import check_image_size

__all__ = ["FrameCheck", "frame_is_plausible"]


@dataclass(frozen=True)
class FrameCheck:
    """The verdict of :func:`frame_is_plausible`; true in a boolean context if plausible.

    Attributes
    ----------
    plausible : bool
        Whether a decision may be taken on the frame.
    reason : str
        Why not (``""`` if plausible): ``"blank"``, ``"frozen"``, ``"brightness jump"`` or
        ``"size changed"``, followed by the measured value.
    gain : float or None
        Estimated global brightness ratio to ``previous`` (None without one).
    """

    plausible: bool
    reason: str = ""
    gain: float | None = None

    def __bool__(self) -> bool:
        return self.plausible


def _grey(name: str, image: object) -> np.ndarray:
    if not isinstance(image, np.ndarray):
        raise TypeError(f"{name} must be a numpy uint8 grey image, got {type(image).__name__}")
    if image.dtype != np.uint8 or image.ndim != 2:
        raise ValueError(f"{name} must be an (H, W) uint8 grey image, got {image.dtype} of "
                         f"shape {image.shape}")
    if min(image.shape) < 3:
        raise ValueError(f"{name} must be at least 3 × 3 pixels, got shape {image.shape}")
    check_image_size(image, name)
    return image


def frame_is_plausible(
    image: np.ndarray,
    previous: np.ndarray | None = None,
    *,
    min_spread: float = 12.0,
    max_gain_change: float = 0.12,
    check_frozen: bool = True,
    min_level: int = 24,
    step: int = 4,
) -> FrameCheck:
    """Whether a loop may take a decision on ``image`` (see the module docstring).

    Parameters
    ----------
    image : (H, W) uint8
        The new frame.
    previous : (H, W) uint8, optional
        The last frame judged plausible (None at the start: only the blank test runs).
    min_spread : float
        A frame whose 3×3-median-filtered grey levels span less than this (maximum minus
        minimum) is blank (all black or uniform).
    max_gain_change : float
        A global brightness ratio to ``previous`` outside ``1 ± max_gain_change`` is a jump.
    check_frozen : bool
        Flag a frame identical to ``previous`` (needs a camera with sensor noise).
    min_level : int
        Pixels darker than this in ``previous`` are left out of the gain estimate.
    step : int
        Sampling step of the gain estimate, pixels.

    Returns
    -------
    FrameCheck
        ``bool(check)`` is the verdict; ``check.reason`` says why not.
    """
    image = _grey("image", image)
    if previous is not None:
        previous = _grey("previous", previous)
    for name, value, low in (("min_spread", min_spread, 0.0),
                             ("max_gain_change", max_gain_change, 0.0)):
        if not np.isfinite(value) or value < low:
            raise ValueError(f"{name} must be a finite number >= {low:g}, got {value!r}")
    if isinstance(step, bool) or not isinstance(step, (int, np.integer)) or step < 1:
        raise ValueError(f"step must be an int >= 1, got {step!r}")
    if not 0 <= min_level < 255:
        raise ValueError(f"min_level must lie in [0, 255), got {min_level!r}")

    low, high, _, _ = cv2.minMaxLoc(cv2.medianBlur(image, 3))
    spread = float(high - low)
    if spread < min_spread:
        return FrameCheck(False, f"blank (grey levels span {spread:.0f} < {min_spread:g})")
    if previous is None:
        return FrameCheck(True)
    if previous.shape != image.shape:
        return FrameCheck(False, f"size changed ({previous.shape} -> {image.shape})")
    if check_frozen and np.array_equal(image, previous):
        return FrameCheck(False, "frozen (identical to the previous frame)", 1.0)
    a = image[::step, ::step].astype(np.float32)
    b = previous[::step, ::step].astype(np.float32)
    lit = b >= min_level
    if np.count_nonzero(lit) < 16:
        return FrameCheck(True)  # the previous frame was too dark to compare with
    gain = float(np.median(a[lit] / b[lit]))
    if abs(gain - 1.0) > max_gain_change:
        return FrameCheck(False, f"brightness jump (×{gain:.2f} of the previous frame)", gain)
    return FrameCheck(True, "", gain)
