"""Reading a user's image files (PNG, JPEG, and whatever else OpenCV decodes).

Used by ``kiel-drake model add`` and ``kiel-drake recognise``; the arrays go to
:mod:`kiel_drake.vision.image_recognition`. OpenCV does the decoding (``cv2.imdecode``);
this module only turns its failures into errors that name the file (with OpenCV's own log
silenced while it decodes), and OpenCV's BGR order into RGB.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

__all__ = ["read_image"]


def read_image(path: str | os.PathLike) -> np.ndarray:
    """Read an image file as an array.

    Parameters
    ----------
    path : str or path-like
        A PNG or JPEG file (or another format OpenCV reads: BMP, TIFF, WebP...).

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` grey, ``(H, W, 3)`` RGB or ``(H, W, 4)`` RGBA; uint8, or uint16 for
        16-bit files.

    Raises
    ------
    ValueError
        The file is missing, a directory, empty, not an image, or an image without pixels;
        the message names the file.
    """
    path = Path(path)
    if not path.exists():
        raise ValueError(f"{path}: no such file")
    if path.is_dir():
        raise ValueError(f"{path}: is a directory, not an image file")
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except OSError as err:
        raise ValueError(f"{path}: cannot read ({err.strerror or err})") from None
    if data.size == 0:
        raise ValueError(f"{path}: empty file, not an image")
    image = _decode_quietly(data)
    if image is None:
        raise ValueError(f"{path}: not an image file, or a damaged one (expected PNG or JPEG)")
    if image.size == 0:
        raise ValueError(f"{path}: empty image (no pixels)")
    if image.ndim == 3 and image.shape[2] == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
    elif image.ndim == 3 and image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2RGBA)
    if image.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"{path}: unsupported pixel type {image.dtype} (expected 8 or 16 "
                         "bits per channel)")
    return image


def _decode_quietly(data: np.ndarray) -> np.ndarray | None:
    """``cv2.imdecode`` with OpenCV's own log silenced: a damaged file (a PNG signature
    followed by garbage) made it print ``[ERROR:0@0.7] global grfmt_png.cpp ...`` on stderr
    before the one-line error this module raises."""
    logging = getattr(getattr(cv2, "utils", None), "logging", None)
    if logging is None:  # pragma: no cover - an OpenCV build without cv2.utils.logging
        return cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    previous = logging.getLogLevel()
    logging.setLogLevel(logging.LOG_LEVEL_SILENT)
    try:
        return cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    finally:
        logging.setLogLevel(previous)
