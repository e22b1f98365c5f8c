"""GreyCamera: the report's grey-level SONY cameras (§1.3, §3.4, §4.2) from Drake's RGBA images;
CameraFaults: what real cameras do to frames, for measuring robustness (issue 18).

GreyCamera converts the RGBA colour image of a Drake ``RgbdSensor`` to a grey uint8 image
(ITU-R 601 luma, as ``cv2.cvtColor``), optionally applies radial lens distortion (OpenCV's
model with k1, k2; barrel distortion for the wide-angle lens of §4.3 has k1 < 0), additive
Gaussian noise and salt-and-pepper noise.

::

                   ┌────────────┐
    rgba_image ───→│ GreyCamera │──→ grey_image
                   └────────────┘

``grey_image`` is an abstract port carrying an ``(H, W)`` uint8 numpy array. The noise is a
pure function of ``(seed, frame)``: the frame index is ``floor(t / frame_period)`` when a
``frame_period`` is given (the camera's, so that every evaluation within one camera frame
sees the same noise), else the time in microseconds. Nothing changes in the system
between evaluations, so two contexts, or one context reset with ``SetDefaultContext``,
give identical images.

CameraFaults sits between a GreyCamera and its consumers and adds the faults of a
:class:`~kiel_drake.vision.faults.FaultSpec` (dropped, frozen, darker or brighter frames,
noise bursts, Gaussian and salt-and-pepper noise); see its docstring.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import cv2
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from kiel_drake.vision.faults import FaultSpec, FrameFaults, apply_faults, frame_faults

__all__ = [
    "GreyCamera", "CameraFaults", "FaultSpec", "FaultState", "ImageRecorder", "rgba_to_grey",
    "distortion_maps", "FAULT_FRAMES_PER_SEED",
]


def rgba_to_grey(rgba: np.ndarray) -> np.ndarray:
    """Grey uint8 image of an (H, W, 4) or (H, W, 3) uint8 colour image."""
    rgba = np.asarray(rgba)
    if rgba.dtype != np.uint8 or rgba.ndim != 3 or rgba.shape[2] not in (3, 4):
        raise ValueError(
            f"expected an (H, W, 4) uint8 RGBA image, got {rgba.dtype} of shape {rgba.shape}"
        )
    code = cv2.COLOR_RGBA2GRAY if rgba.shape[2] == 4 else cv2.COLOR_RGB2GRAY
    return cv2.cvtColor(np.ascontiguousarray(rgba), code)


def distortion_maps(
    width: int, height: int, focal: float, k1: float, k2: float = 0.0,
    source_size: tuple[int, int] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Remap tables that turn an ideal pinhole image into one seen through a radial lens.

    For each pixel of the distorted output, the source pixel in the ideal image is found by
    undistorting its position (``cv2.undistortPoints`` with the same intrinsics), so that a
    world point projecting to x_u in the ideal image appears at x_d = x_u (1 + k1 r² + k2 r⁴)
    in the output, r measured in normalised coordinates.

    ``source_size`` (width, height): the ideal image is larger than the output (same focal
    length, centred), so that a barrel-distorted output is filled to its corners instead of
    replicating the ideal image's border; default: the output size.
    """
    if width <= 0 or height <= 0 or focal <= 0:
        raise ValueError("width, height and focal must be positive")
    K = np.array([[focal, 0, (width - 1) / 2.0], [0, focal, (height - 1) / 2.0], [0, 0, 1.0]])
    sw, sh = (width, height) if source_size is None else (int(source_size[0]),
                                                          int(source_size[1]))
    if sw < width or sh < height:
        raise ValueError(f"source_size must be at least {width}x{height}, got {sw}x{sh}")
    P = np.array([[focal, 0, (sw - 1) / 2.0], [0, focal, (sh - 1) / 2.0], [0, 0, 1.0]])
    dist = np.array([k1, k2, 0.0, 0.0, 0.0])
    u, v = np.meshgrid(np.arange(width, dtype=np.float32), np.arange(height, dtype=np.float32))
    pts = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
    ideal = cv2.undistortPoints(pts, K, dist, P=P).reshape(height, width, 2)
    return ideal[..., 0].astype(np.float32), ideal[..., 1].astype(np.float32)


def _check_seed(seed: object) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an int >= 0, got {seed!r}")
    return int(seed)


def _frame_index(time: float, frame_period: float | None) -> int:
    """The frame a time belongs to (``frame_period``) or the time in microseconds."""
    if frame_period is None:
        return int(round(time * 1e6))
    return int(math.floor(time / frame_period + 1e-6))


class GreyCamera(LeafSystem):
    """RGBA → grey uint8, with optional radial distortion (k1, k2) and Gaussian noise.

    Parameters
    ----------
    width, height:
        Image size; needed only for distortion (the maps are built once).
    focal:
        Focal length in pixels, needed only for distortion.
    k1, k2:
        Radial distortion coefficients (OpenCV model). Zero: no distortion.
    noise_std:
        Standard deviation of additive Gaussian noise in grey levels (0: none).
    salt_pepper:
        Fraction of pixels set to black or white at random (impulse noise, §2.3.1).
    seed:
        Seed of the noise (an int >= 0). The noise of a frame is a pure function of
        ``(seed, frame index)``, see the module docstring.
    source_size:
        (width, height) of the rendered input when it is larger than the output (same
        focal length, centred): the output (``width`` x ``height``) is then cut from it
        through the lens model, filled to the corners (see :func:`distortion_maps`).
    supersample:
        The input is rendered ``supersample`` times larger (focal length too) and reduced
        by area averaging first: anti-aliased edges, sub-pixel accurate features (§4.3).
    frame_period:
        The upstream camera's frame period (s): all evaluations within one frame get the
        same noise. None: the noise changes with every distinct evaluation time.
    """

    def __init__(
        self,
        *,
        width: int | None = None,
        height: int | None = None,
        focal: float | None = None,
        k1: float = 0.0,
        k2: float = 0.0,
        noise_std: float = 0.0,
        seed: int = 0,
        source_size: tuple[int, int] | None = None,
        salt_pepper: float = 0.0,
        supersample: int = 1,
        frame_period: float | None = None,
    ):
        super().__init__()
        if isinstance(supersample, bool) or int(supersample) != supersample or supersample < 1:
            raise ValueError(f"supersample must be a positive int, got {supersample!r}")
        self._supersample = int(supersample)
        if not 0.0 <= salt_pepper < 0.5:
            raise ValueError(f"salt_pepper must be a fraction in [0, 0.5), got {salt_pepper}")
        self._salt_pepper = float(salt_pepper)
        if not np.isfinite(noise_std) or noise_std < 0:
            raise ValueError(f"noise_std must be finite and >= 0, got {noise_std}")
        if frame_period is not None and not (np.isfinite(frame_period) and frame_period > 0):
            raise ValueError(f"frame_period must be a positive number of seconds or None, "
                             f"got {frame_period!r}")
        self._frame_period = None if frame_period is None else float(frame_period)
        self._seed = _check_seed(seed)
        self._maps = None
        self._source_shape = None
        if k1 != 0.0 or k2 != 0.0:
            if width is None or height is None or focal is None:
                raise ValueError("distortion needs width, height and focal")
            self._maps = distortion_maps(width, height, focal, k1, k2, source_size)
        self._source_shape = None if source_size is None else (int(source_size[1]),
                                                               int(source_size[0]))
        self._noise_std = float(noise_std)
        self.DeclareAbstractInputPort("rgba_image", AbstractValue.Make(ImageRgba8U()))
        self.DeclareAbstractOutputPort(
            "grey_image", lambda: AbstractValue.Make(np.zeros((1, 1), np.uint8)), self._calc
        )

    def convert(self, rgba: np.ndarray, frame: int | None = None) -> np.ndarray:
        """Apply the camera model to one RGBA array (usable without a Diagram).

        ``frame``: the frame index the noise is drawn for. None (use outside a Diagram):
        the noise is drawn from a hash of the image, so the same picture always gets the
        same noise and different pictures get different noise.
        """
        grey = rgba_to_grey(rgba)
        if self._supersample > 1:
            s = self._supersample
            h, w = grey.shape
            if h % s or w % s:
                raise ValueError(f"image {grey.shape} is not a multiple of supersample={s}")
            grey = cv2.resize(grey, (w // s, h // s), interpolation=cv2.INTER_AREA)
        if self._maps is not None:
            expected = self._source_shape or self._maps[0].shape
            if grey.shape != expected:
                raise ValueError(
                    f"image is {grey.shape}, the distortion was set up for {expected}"
                )
            grey = cv2.remap(grey, self._maps[0], self._maps[1], cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_REPLICATE)
        if self._noise_std == 0 and self._salt_pepper == 0:
            return grey
        if frame is None:
            digest = hashlib.blake2b(np.ascontiguousarray(rgba).tobytes(), digest_size=8)
            key = [self._seed, 1, int.from_bytes(digest.digest(), "little")]
        else:
            key = [self._seed, 0, int(frame) & 0xFFFFFFFFFFFFFFFF]
        rng = np.random.default_rng(key)
        if self._noise_std > 0:
            noisy = grey.astype(np.float32) + rng.normal(0.0, self._noise_std, grey.shape)
            grey = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
        if self._salt_pepper > 0:
            grey = grey.copy()
            hit = rng.random(grey.shape) < self._salt_pepper
            grey[hit] = np.where(rng.random(int(hit.sum())) < 0.5, 0, 255)
        return grey

    def _calc(self, context, output: AbstractValue) -> None:
        image = self.get_input_port(0).Eval(context)
        frame = _frame_index(context.get_time(), self._frame_period)
        output.set_value(self.convert(np.asarray(image.data), frame))


#: Camera faults in an evaluation: trial ``seed`` starts the fault pattern at frame
#: seed × this (a prime: the trials' patterns do not repeat one another).
FAULT_FRAMES_PER_SEED = 100003


@dataclass(frozen=True)
class FaultState:
    """What :class:`CameraFaults` carries from one frame to the next (its abstract state).

    ``frame``: index of the frame shown now; ``last``: the previous output frame (None
    before the first, and after one nobody watched); ``burst_left``: burst frames still due
    from an earlier frame.
    """

    frame: int = 0
    last: np.ndarray | None = None
    burst_left: int = 0


class CameraFaults(LeafSystem):
    """Camera faults between a :class:`GreyCamera` and its consumers (issue 18).

    ::

                     ┌──────────────┐
    grey_image ────→ │              │ ──→ grey_image
    watch ─────────→ │ CameraFaults │ ──→ faults
                     └──────────────┘

    ``grey_image`` (in and out): abstract ports carrying ``(H, W)`` uint8 arrays, so the
    system drops in wherever a GreyCamera's output was connected. ``faults``: an abstract
    port with the :class:`~kiel_drake.vision.faults.FrameFaults` of the frame shown (for
    measuring; a loop must not read it to decide).

    Frames advance with a periodic update every ``period`` s (give the camera's frame
    period, and its offset): at each update the frame shown until then is stored (for a
    later frozen frame) and the next frame begins. Between updates the output is a pure
    function of the input image and the state, so every evaluation within a frame sees the
    same picture. Which faults hit frame k is a pure function of ``(seed, k)``
    (:func:`~kiel_drake.vision.faults.frame_faults`); the frame index, the last frame and
    the burst counter live in the Context (:class:`FaultState`), nothing in ``self``
    changes. Two contexts, or one reset with ``SetDefaultContext``, give the same frames.

    The optional ``watch`` input (bool; True when not connected) says at each update
    whether the frame that ends was looked at (a FrameMonitor's ``looked``): a frame nobody
    looked at is not kept (nor rendered for it), and the next frame cannot freeze (there is
    no frame a consumer saw to repeat); the frame index advances all the same, so every
    other fault of frame k stays a function of (seed, k).

    Parameters
    ----------
    spec : FaultSpec
        The faults and their rates.
    period : float
        Frame period, s (the upstream camera's).
    offset : float
        Time of the first frame change, s (the camera's offset; default 0).
    seed : int
        Seed of all fault decisions and noise (int >= 0): the default of a Context
        parameter that :meth:`set_seed` changes per episode (one built diagram, another
        fault pattern per trial).
    """

    def __init__(self, spec: FaultSpec, *, period: float, offset: float = 0.0,
                 seed: int = 0) -> None:
        super().__init__()
        if not isinstance(spec, FaultSpec):
            raise TypeError(f"spec must be a FaultSpec, got {type(spec).__name__}")
        for name, value, positive in (("period", period, True), ("offset", offset, False)):
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer,
                                                                 np.floating)):
                raise TypeError(f"{name} must be a number of seconds, got {value!r}")
            if not np.isfinite(value) or value < 0 or (positive and value == 0):
                raise ValueError(f"{name} must be a finite number of seconds "
                                 f"{'> 0' if positive else '>= 0'}, got {value!r}")
        self.spec = spec
        self._seed_index = self.DeclareAbstractParameter(AbstractValue.Make(_check_seed(seed)))
        self._input = self.DeclareAbstractInputPort(
            "grey_image", AbstractValue.Make(np.zeros((1, 1), np.uint8)))
        self._watch = self.DeclareAbstractInputPort("watch", AbstractValue.Make(True))
        self._state = self.DeclareAbstractState(AbstractValue.Make(FaultState()))
        prerequisites = {self._input.ticket(), self.abstract_state_ticket(self._state),
                         self.all_parameters_ticket()}
        self.DeclareAbstractOutputPort(
            "grey_image", lambda: AbstractValue.Make(np.zeros((1, 1), np.uint8)),
            self._calc_image, prerequisites_of_calc=prerequisites)
        self.DeclareAbstractOutputPort(
            "faults", lambda: AbstractValue.Make(FrameFaults(0)), self._calc_faults,
            prerequisites_of_calc={self.abstract_state_ticket(self._state),
                                   self.all_parameters_ticket()})
        self.DeclarePeriodicUnrestrictedUpdateEvent(float(period), float(offset),
                                                    self._next_frame)

    def seed(self, context) -> int:
        """The seed of the faults in this system's ``context``."""
        return int(context.get_abstract_parameter(self._seed_index).get_value())

    def set_seed(self, context, seed: int) -> None:
        """Seed the faults in this system's ``context`` (int >= 0; call after a reset)."""
        context.get_mutable_abstract_parameter(self._seed_index).set_value(_check_seed(seed))

    def _faults(self, context, state: FaultState) -> FrameFaults:
        return frame_faults(self.spec, self.seed(context), state.frame, state.burst_left,
                            can_freeze=state.last is not None)

    def _calc_faults(self, context, output: AbstractValue) -> None:
        output.set_value(self._faults(context,
                                      context.get_abstract_state(self._state).get_value()))

    def _calc_image(self, context, output: AbstractValue) -> None:
        state = context.get_abstract_state(self._state).get_value()
        image = self._input.Eval(context)
        faults = self._faults(context, state)
        if faults.frozen and state.last.shape != image.shape:
            faults = FrameFaults(faults.frame, burst=faults.burst, burst_left=faults.burst_left)
        output.set_value(apply_faults(image, self.spec, self.seed(context), faults,
                                      state.last))

    def _next_frame(self, context, state) -> None:
        current = context.get_abstract_state(self._state).get_value()
        faults = self._faults(context, current)
        last = None
        if not self._watch.HasValue(context) or bool(self._watch.Eval(context)):
            last = self.get_output_port(0).Eval(context).copy()
        state.get_mutable_abstract_state(self._state).set_value(
            FaultState(current.frame + 1, last, faults.burst_left))


class ImageRecorder(LeafSystem):
    """Keeps the grey image seen at each of a list of times (an operator's "take a picture").

    ::

                   ┌───────────────┐
    grey_image ───→│ ImageRecorder │──→ images   (list of (time, image))
                   └───────────────┘

    A periodic update every ``period`` s (offset ``offset``) stores the current input image
    the first time the clock has passed each requested time.
    """

    def __init__(self, times: list[float], period: float = 0.1, offset: float = 0.05):
        super().__init__()
        self._times = sorted(float(t) for t in times)
        self.DeclareAbstractInputPort(
            "grey_image", AbstractValue.Make(np.zeros((1, 1), np.uint8)))
        self._images = self.DeclareAbstractState(AbstractValue.Make([]))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, offset, self._update)
        self.DeclareStateOutputPort("images", self._images)

    def _update(self, context, state) -> None:
        images = list(context.get_abstract_state(self._images).get_value())
        if len(images) < len(self._times) and context.get_time() >= self._times[len(images)]:
            images.append((context.get_time(), self.get_input_port(0).Eval(context).copy()))
            state.get_mutable_abstract_state(self._images).set_value(images)
