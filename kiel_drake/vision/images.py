"""The size limit for images given to the vision functions, kept in one place.

The report's cameras give 512 × 512 grey images (§1.3); the simulated ones here are of that
order. The per-pixel algorithms (SUSAN, the snakes, contour extraction, optical flow, the
gripper tracker) need time and memory in proportion to the pixel count: a 10000 × 10000
image took 42–49 s and 2.3 GB in ``susan_corners`` and in the snakes (issue 18), with no
result anyone waits for. Every public entry point of those modules therefore refuses images
with more than :data:`MAX_IMAGE_PIXELS` pixels (4096 × 4096, 16.8 Mpx: 64 times the report's
image, about 17 MB as uint8) with a :class:`ValueError` that states the limit, before any
work or allocation. At the limit ``susan_corners`` takes about 12 s and 0.46 GB
(measured on a shared 2-core machine; 2048² about 2 s, 512² 0.08 s).
"""

from __future__ import annotations

import numpy as np

__all__ = ["MAX_IMAGE_PIXELS", "MAX_IMAGE_SIDE", "check_image_size"]

#: Largest image (pixels, H × W) the vision functions accept: 4096 × 4096.
MAX_IMAGE_PIXELS = 4096 * 4096
#: Largest side accepted (so that a 1 × 16 Mpx strip is refused too); 4 × 4096.
MAX_IMAGE_SIDE = 4 * 4096


def check_image_size(image: np.ndarray | tuple[int, ...], name: str = "image") -> None:
    """Raise ValueError if ``image`` (an array or its shape) exceeds the size limit.

    The limit is :data:`MAX_IMAGE_PIXELS` pixels (H × W, channels not counted) and
    :data:`MAX_IMAGE_SIDE` pixels a side. ``name`` is the argument named in the message.
    """
    shape = tuple(image.shape) if isinstance(image, np.ndarray) else tuple(image)
    if len(shape) < 2:
        return
    h, w = int(shape[0]), int(shape[1])
    if h * w > MAX_IMAGE_PIXELS or max(h, w) > MAX_IMAGE_SIDE:
        raise ValueError(
            f"{name} is {h} × {w} = {h * w} pixels, more than the limit of "
            f"{MAX_IMAGE_PIXELS} (4096 × 4096, at most {MAX_IMAGE_SIDE} a side; "
            "kiel_drake.vision.images.MAX_IMAGE_PIXELS): scale it down first"
        )
