"""WindowedCamera: a camera that renders only where a tracker looks (issue 16).

The SSD tracker of the report (§3.3.1) searches the gripper patch outwards from its previous
position, and the reference point (§3.3.2) is found inside the patch: while the gripper is
tracked, the pixels far from the previous reference point are never read. This system
renders, frame by frame, only a window of ``half_size`` pixels around the point of its
``look_at`` input; the rest of the full-size image is the camera's background colour.

::

                      ┌────────────────┐
    query_object ────→│                │
    look_at (2) ─────→│ WindowedCamera │──→ rgba  (ImageRgba8U, the camera's full size)
                      └────────────────┘

The window is rendered by Drake's render engine with the camera's own intrinsics, its
principal point moved by the window's corner; the pixels are the camera's own, bit for bit
(``tests/systems/test_window_camera.py`` compares them with the ``RgbdSensor``'s image).
Drake's ``CameraInfo`` needs the principal point inside the image, so the rectangle rendered
is the smallest that holds the window and the principal point: near the image centre a
window of 193² pixels costs 15 % of a 512² image, far from it up to a quarter of the image.

``look_at`` must not depend on ``rgba`` within one evaluation (the tracker's state output,
its last position, is what it is meant for). A ``look_at`` with a NaN renders the whole
image.

Hand-written: Drake's ``RgbdSensor`` renders whole images only.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import ColorRenderCamera, QueryObject, RenderCameraCore
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import CameraInfo, ImageRgba8U, RgbdSensor

__all__ = ["WindowedCamera", "window_rectangle"]


def window_rectangle(u: float, v: float, half_size: int, width: int, height: int,
                     center: tuple[float, float]) -> tuple[int, int, int, int]:
    """``(u0, v0, u1, v1)`` (pixels, end exclusive) of the rectangle rendered for a window
    of ``half_size`` around ``(u, v)`` (OpenCV's pixel coordinates) in a ``width`` ×
    ``height`` image whose principal point is ``center`` (Drake's: pixel i spans
    [i, i + 1)): the window clipped to the image, grown to hold the principal point strictly
    inside. A non-finite ``(u, v)``: the whole image."""
    if not (math.isfinite(u) and math.isfinite(v)):
        return 0, 0, int(width), int(height)
    cu, cv = center
    u0 = max(0, min(int(math.floor(u)) - half_size, int(math.floor(cu))))
    v0 = max(0, min(int(math.floor(v)) - half_size, int(math.floor(cv))))
    u1 = min(int(width), max(int(math.floor(u)) + half_size + 1, int(math.floor(cu)) + 1))
    v1 = min(int(height), max(int(math.floor(v)) + half_size + 1, int(math.floor(cv)) + 1))
    return u0, v0, u1, v1


class WindowedCamera(LeafSystem):
    """The colour image of ``sensor`` (an ``RgbdSensor`` of the same diagram; its pose,
    parent frame and camera are taken from its defaults), rendered only in a window of
    ``half_size`` pixels around ``look_at``; ``background_rgba`` (uint8) elsewhere."""

    def __init__(self, sensor: RgbdSensor, *, half_size: int,
                 background_rgba: tuple[int, int, int, int]) -> None:
        super().__init__()
        if not isinstance(sensor, RgbdSensor):
            raise TypeError(f"sensor must be an RgbdSensor, got {type(sensor).__name__}")
        if isinstance(half_size, bool) or not isinstance(half_size, (int, np.integer)) \
                or half_size < 1:
            raise ValueError(f"half_size must be an int >= 1, got {half_size!r}")
        fill = np.asarray(background_rgba)
        if fill.shape != (4,) or fill.min() < 0 or fill.max() > 255:
            raise ValueError(f"background_rgba must be 4 values in 0..255, got {background_rgba}")
        self._fill = fill.astype(np.uint8)
        self._half = int(half_size)
        self._core = sensor.default_color_render_camera().core()
        self._parent = sensor.default_parent_frame_id()
        self._X_PB = sensor.default_X_PB()
        info = self._core.intrinsics()
        self._size = (info.width(), info.height())
        self._info = info
        self.DeclareAbstractInputPort("query_object", AbstractValue.Make(QueryObject()))
        self.DeclareVectorInputPort("look_at", 2)
        self.DeclareAbstractOutputPort(
            "rgba", lambda: AbstractValue.Make(ImageRgba8U(*self._size)), self._calc)

    def rectangle(self, look_at: np.ndarray) -> tuple[int, int, int, int]:
        """The rectangle rendered for ``look_at`` (see :func:`window_rectangle`)."""
        return window_rectangle(float(look_at[0]), float(look_at[1]), self._half,
                                *self._size, (self._info.center_x(), self._info.center_y()))

    def _calc(self, context, output) -> None:
        query = self.get_input_port(0).Eval(context)
        u0, v0, u1, v1 = self.rectangle(self.get_input_port(1).Eval(context))
        K = self._info
        camera = ColorRenderCamera(RenderCameraCore(
            self._core.renderer_name(),
            CameraInfo(u1 - u0, v1 - v0, K.focal_x(), K.focal_y(), K.center_x() - u0,
                       K.center_y() - v0),
            self._core.clipping(), self._core.sensor_pose_in_camera_body()), False)
        window = query.RenderColorImage(camera, self._parent, self._X_PB).data
        pixels = output.get_mutable_value().mutable_data
        pixels[...] = self._fill
        pixels[v0:v1, u0:u1] = window
