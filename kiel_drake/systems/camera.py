"""GreyCamera: the report's grey-level SONY cameras (§1.3, §3.4, §4.2) from Drake's RGBA images.

Converts the RGBA colour image of a Drake ``RgbdSensor`` to a grey uint8 image (ITU-R 601
luma, as ``cv2.cvtColor``), optionally applies radial lens distortion (OpenCV's model with
k1, k2; barrel distortion for the wide-angle lens of §4.3 has k1 < 0), additive Gaussian
noise and salt-and-pepper noise from a seeded generator.

::

                   ┌────────────┐
    rgba_image ───→│ GreyCamera │──→ grey_image
                   └────────────┘

``grey_image`` is an abstract port carrying an ``(H, W)`` uint8 numpy array. The output is a
pure function of the input (plus the noise stream, advanced once per new input image), so it
is recomputed only when the upstream camera publishes a new frame.
"""

from __future__ import annotations

import cv2
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

__all__ = ["GreyCamera", "ImageRecorder", "rgba_to_grey", "distortion_maps"]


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
        Seed of the noise generator.
    source_size:
        (width, height) of the rendered input when it is larger than the output (same
        focal length, centred): the output (``width`` x ``height``) is then cut from it
        through the lens model, filled to the corners (see :func:`distortion_maps`).
    supersample:
        The input is rendered ``supersample`` times larger (focal length too) and reduced
        by area averaging first: anti-aliased edges, sub-pixel accurate features (§4.3).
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
    ):
        super().__init__()
        if isinstance(supersample, bool) or int(supersample) != supersample or supersample < 1:
            raise ValueError(f"supersample must be a positive int, got {supersample!r}")
        self._supersample = int(supersample)
        if not 0.0 <= salt_pepper < 0.5:
            raise ValueError(f"salt_pepper must be a fraction in [0, 0.5), got {salt_pepper}")
        self._salt_pepper = float(salt_pepper)
        if noise_std < 0:
            raise ValueError(f"noise_std must be >= 0, got {noise_std}")
        self._maps = None
        self._source_shape = None
        if k1 != 0.0 or k2 != 0.0:
            if width is None or height is None or focal is None:
                raise ValueError("distortion needs width, height and focal")
            self._maps = distortion_maps(width, height, focal, k1, k2, source_size)
        self._source_shape = None if source_size is None else (int(source_size[1]),
                                                               int(source_size[0]))
        self._noise_std = float(noise_std)
        self._rng = np.random.default_rng(seed)
        self.DeclareAbstractInputPort("rgba_image", AbstractValue.Make(ImageRgba8U()))
        self.DeclareAbstractOutputPort(
            "grey_image", lambda: AbstractValue.Make(np.zeros((1, 1), np.uint8)), self._calc
        )

    def convert(self, rgba: np.ndarray) -> np.ndarray:
        """Apply the camera model to one RGBA array (usable without a Diagram)."""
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
        if self._noise_std > 0:
            noisy = grey.astype(np.float32) + self._rng.normal(0.0, self._noise_std, grey.shape)
            grey = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
        if self._salt_pepper > 0:
            grey = grey.copy()
            hit = self._rng.random(grey.shape) < self._salt_pepper
            grey[hit] = np.where(self._rng.random(int(hit.sum())) < 0.5, 0, 255)
        return grey

    def _calc(self, context, output: AbstractValue) -> None:
        image = self.get_input_port(0).Eval(context)
        output.set_value(self.convert(np.asarray(image.data)))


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
