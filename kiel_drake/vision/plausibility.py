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

A loop keeps a :class:`FrameGate` in its Context and passes every new frame through
:func:`gate_frame`, which first removes impulse noise (:func:`remove_impulse_noise`: only
when it is there, so a clean camera's frames are used untouched), then accepts the frame
for a decision only when it is plausible *against the previous accepted frame*: not blank,
not identical to the frame before it, no global brightness jump and no jump of the noise
level (:func:`noise_level`; a noise burst). The first frame of an episode is only taken as
the reference a second frame is checked against. A change that persists (the same new
brightness or noise level over ``reanchor`` frames in a row, or more than ``max_frozen``
identical frames: a still scene seen by a camera without sensor noise) is accepted as the
new normal. What is constant from the start (every frame darker, every frame noisy) is no
jump and passes.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from kiel_drake.vision.images import check_image_size

__all__ = ["FrameCheck", "FrameGate", "GateResult", "frame_is_plausible", "gate_frame",
           "noise_level", "remove_impulse_noise", "still_frames_agree"]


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


# --------------------------------------------------------------------------- the gate
#: Immerkær's noise kernel (the difference of two Laplacians): zero on linear ramps, std 6σ
#: on white noise of std σ.
_NOISE_KERNEL = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], np.float32)


def noise_level(image: np.ndarray, step: int = 2) -> float:
    """Robust estimate of the std (grey levels) of white sensor noise in ``image``.

    Immerkær's kernel (J. Immerkær, "Fast noise variance estimation", CVIU 64(2), 1996)
    filtered with ``cv2.filter2D``; the median absolute response (over every ``step``-th
    pixel) instead of the mean, so that object edges, a minority of the pixels, leave the
    estimate alone: σ ≈ median|N∗I| / (0.6745 · 6).
    """
    image = _grey("image", image)
    response = cv2.filter2D(image.astype(np.float32), -1, _NOISE_KERNEL,
                            borderType=cv2.BORDER_REFLECT)[1:-1:step, 1:-1:step]
    return float(np.median(np.abs(response)) / (0.6745 * 6.0))


def remove_impulse_noise(image: np.ndarray, *, jump: int = 60, min_fraction: float = 0.002
                         ) -> tuple[np.ndarray, float]:
    """Salt-and-pepper pixels replaced by their 3×3 median, when there are any.

    An impulse is a saturated pixel (0 or 255) that differs from the median of its 3×3
    neighbourhood (``cv2.medianBlur``) by at least ``jump`` grey levels. When their fraction
    of the image is below ``min_fraction`` (a clean camera: at most a few saturated
    highlights) the image is returned unchanged; otherwise only the impulse pixels are
    replaced, every other pixel keeps its value. Returns (image, impulse fraction).
    """
    image = _grey("image", image)
    if not 0 <= jump <= 255:
        raise ValueError(f"jump must lie in [0, 255], got {jump!r}")
    if not 0.0 <= min_fraction <= 1.0:
        raise ValueError(f"min_fraction must lie in [0, 1], got {min_fraction!r}")
    median = cv2.medianBlur(image, 3)
    saturated = (image == 0) | (image == 255)
    impulse = saturated & (np.abs(image.astype(np.int16) - median.astype(np.int16)) >= jump)
    fraction = float(np.count_nonzero(impulse)) / impulse.size
    if fraction < min_fraction:
        return image, fraction
    clean = image.copy()
    clean[impulse] = median[impulse]
    return clean, fraction


@dataclass(frozen=True)
class FrameGate:
    """What a loop remembers of its camera between frames (keep it in the Context).

    Attributes
    ----------
    reference : (H, W) uint8 or None
        The last accepted frame (impulse noise removed), None before the first frame.
    reference_noise : float
        Its :func:`noise_level`.
    last : (H, W) uint8 or None
        The previous non-blank frame as delivered (for the frozen test).
    last_clean : (H, W) uint8 or None
        The same with impulse noise removed (for the persistence test).
    rejected : int
        Frames not accepted in a row.
    agreeing : int
        Rejected non-blank frames in a row that agree with the one before them.
    accepted : int
        Frames accepted so far.
    """

    reference: np.ndarray | None = None
    reference_noise: float = 0.0
    last: np.ndarray | None = None
    last_clean: np.ndarray | None = None
    rejected: int = 0
    agreeing: int = 0
    accepted: int = 0


@dataclass(frozen=True)
class GateResult:
    """What :func:`gate_frame` says of a frame; true in a boolean context if accepted.

    ``image`` is the frame to decide on (impulse noise removed), ``reason`` why it was not
    accepted, ``gate`` the state to keep for the next frame, ``impulses`` the fraction of
    salt-and-pepper pixels found.
    """

    accepted: bool
    image: np.ndarray
    reason: str
    gate: FrameGate
    impulses: float = 0.0

    def __bool__(self) -> bool:
        return self.accepted


def _agree(image: np.ndarray, noise: float, other: np.ndarray, other_noise: float,
           max_gain_change: float, max_noise_ratio: float, noise_margin: float) -> str:
    """Why ``image`` does not agree with ``other`` (``""`` if it does)."""
    check = frame_is_plausible(image, other, max_gain_change=max_gain_change,
                               check_frozen=False)
    if not check:
        return check.reason
    if noise > max_noise_ratio * other_noise + noise_margin:
        return (f"noise burst (noise {noise:.1f} against {other_noise:.1f} grey levels "
                f"before)")
    return ""


def gate_frame(gate: FrameGate, image: np.ndarray, *, check_frozen: bool = True,
               max_frozen: int = 2, reanchor: int = 6, max_gain_change: float = 0.12,
               max_noise_ratio: float = 1.6, noise_margin: float = 2.0) -> GateResult:
    """Pass a new frame through the gate (see the module docstring).

    Parameters
    ----------
    gate : FrameGate
        What the loop kept from the previous frames (``FrameGate()`` at the start).
    image : (H, W) uint8
        The new frame.
    check_frozen : bool
        Refuse a frame identical to the previous one.
    max_frozen : int
        Identical frames refused in a row; the next identical ones are accepted (a still
        scene seen by a camera without sensor noise) until the frame changes, >= 0.
    reanchor : int
        Rejected frames in a row that agree with each other after which the change is
        taken as the new normal (>= 1).
    max_gain_change, max_noise_ratio, noise_margin : float
        A frame agrees with the reference when its global brightness ratio lies within
        ``1 ± max_gain_change`` and its noise level is at most ``max_noise_ratio`` times
        the reference's plus ``noise_margin`` grey levels.
    """
    if not isinstance(gate, FrameGate):
        raise TypeError(f"gate must be a FrameGate, got {type(gate).__name__}")
    image = _grey("image", image)
    if isinstance(reanchor, bool) or not isinstance(reanchor, (int, np.integer)) or reanchor < 1:
        raise ValueError(f"reanchor must be an int >= 1, got {reanchor!r}")
    if isinstance(max_frozen, bool) or not isinstance(max_frozen, (int, np.integer)) \
            or max_frozen < 0:
        raise ValueError(f"max_frozen must be an int >= 0, got {max_frozen!r}")
    clean, impulses = remove_impulse_noise(image)

    def reject(reason: str, **changes) -> GateResult:
        new = replace(gate, rejected=gate.rejected + 1, **changes)
        return GateResult(False, clean, reason, new, impulses)

    blank = frame_is_plausible(clean)
    if not blank:
        return reject(blank.reason, agreeing=0)
    if gate.last is not None and gate.last.shape != image.shape:
        return reject(f"size changed ({gate.last.shape} -> {image.shape})", last=image.copy(),
                      last_clean=clean.copy(), agreeing=0, reference=None)
    still = False
    if check_frozen and gate.last is not None and np.array_equal(image, gate.last):
        if gate.agreeing < max_frozen:
            return reject("frozen (identical to the previous frame)",
                          agreeing=gate.agreeing + 1)
        # a still scene seen by a camera without sensor noise: accept it, and the next
        # identical frames too, until the scene changes
        still = True
    noise = noise_level(clean)
    image_copy, clean_copy = image.copy(), clean.copy()
    if gate.reference is None:
        return reject("first frame: kept to check the next one against", reference=clean_copy,
                      reference_noise=noise, last=image_copy, last_clean=clean_copy,
                      agreeing=0)
    reason = _agree(clean, noise, gate.reference, gate.reference_noise, max_gain_change,
                    max_noise_ratio, noise_margin)
    if reason and gate.last_clean is not None:
        persists = _agree(clean, noise, gate.last_clean, noise_level(gate.last_clean),
                          max_gain_change, max_noise_ratio, noise_margin) == ""
        if not (persists and gate.agreeing + 1 >= reanchor):
            return reject(reason, last=image_copy, last_clean=clean_copy,
                          agreeing=gate.agreeing + 1 if persists else 0)
    elif reason:
        return reject(reason, last=image_copy, last_clean=clean_copy, agreeing=0)
    new = FrameGate(reference=clean_copy, reference_noise=noise, last=image_copy,
                    last_clean=clean_copy, rejected=0, agreeing=gate.agreeing if still else 0,
                    accepted=gate.accepted + 1)
    return GateResult(True, clean, "", new, impulses)


# --------------------------------------------------------------------------- a moving camera
def still_frames_agree(first: np.ndarray, second: np.ndarray, *, check_frozen: bool = True,
                       min_level: float = 12.0, max_fraction: float = 0.01,
                       max_noise_ratio: float = 1.5) -> FrameCheck:
    """Whether ``second`` may be used, taken one frame after ``first`` by a camera at rest.

    For a camera that moves between decisions (the refrigerator's eye-in-hand camera) the
    previous accepted frame shows another view, so the test of :func:`frame_is_plausible`
    against it does not apply. At rest, two consecutive frames of a working camera show the
    same picture up to sensor noise. ``second`` is refused when it is blank, identical to
    ``first`` (frozen; ``check_frozen`` for a camera with sensor noise), noisier than
    ``first`` by more than ``max_noise_ratio`` (a burst), or when more than ``max_fraction``
    of the pixels differ, after a 3 × 3 median filter (salt-and-pepper removed), by more than
    ``max(min_level, 6 σ)`` (σ: :func:`noise_level` of ``first``): a dropped or frozen frame
    before it, or a brightness change between the two. A change present in every frame
    (a darker camera, constant noise) passes. Hand-written (numpy and OpenCV).
    """
    first, second = _grey("first", first), _grey("second", second)
    blank = frame_is_plausible(second)
    if not blank:
        return blank
    if first.shape != second.shape:
        return FrameCheck(False, f"size changed ({first.shape} -> {second.shape})")
    if check_frozen and np.array_equal(first, second):
        return FrameCheck(False, "frozen (identical to the previous frame)", 1.0)
    sigma_first, sigma_second = noise_level(first), noise_level(second)
    if sigma_second > max_noise_ratio * max(sigma_first, 1.0):
        return FrameCheck(False, f"noise jump (σ {sigma_first:.1f} -> {sigma_second:.1f})")
    a = cv2.medianBlur(first, 3).astype(np.int16)
    b = cv2.medianBlur(second, 3).astype(np.int16)
    level = max(float(min_level), 6.0 * sigma_first)
    changed = float(np.count_nonzero(np.abs(a - b) > level)) / a.size
    if changed > max_fraction:
        return FrameCheck(False, f"changed ({100 * changed:.1f} % of the pixels differ from "
                          "the frame before by more than the noise)")
    return FrameCheck(True)
