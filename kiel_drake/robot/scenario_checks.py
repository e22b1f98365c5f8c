"""Checks of scenario values before any simulation: one-line errors naming file and field.

Used by the station scenario (:meth:`kiel_drake.robot.station.Scenario.validate`) and by
every behaviour's scenario. Each check raises
:class:`~kiel_drake.robot.station.ScenarioError` (a ``ValueError``) as
``"<where>: field '<field>': <reason>"``. (:class:`ScenarioError` lives here; the station
module imports it.)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = [
    "ScenarioError",
    "MAX_CAMERA_SIDE",
    "MAX_CAMERA_PIXELS",
    "fail",
    "check_number",
    "check_vector",
    "check_camera",
    "check_simple_polygon",
    "FieldProblem",
    "finite_numbers",
    "number_in",
    "number_range",
]

#: Largest camera image side (pixels) a scenario may ask for.
MAX_CAMERA_SIDE = 4096
#: Largest camera image (pixels): 4096 × 4096 = 16.8 Mpx (the vision stages' limit too).
MAX_CAMERA_PIXELS = MAX_CAMERA_SIDE * MAX_CAMERA_SIDE


class ScenarioError(ValueError):
    """A scenario file is missing or malformed, or holds a value that cannot be used."""


def fail(where: str, field: str, reason: str) -> None:
    """Raise the one-line scenario error."""
    raise ScenarioError(f"{where}: field '{field}': {reason}")


def check_number(value: Any, where: str, field: str, *, low: float | None = None,
                 high: float | None = None, low_open: bool = False,
                 high_open: bool = False) -> float:
    """A finite number within [low, high] (open ends with ``*_open``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating,
                                                         np.integer)):
        fail(where, field, f"expected a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        fail(where, field, f"must be a finite number, got {x}")
    if low is not None and (x < low or (low_open and x == low)):
        fail(where, field, f"must be {'>' if low_open else '>='} {low:g}, got {x:g}")
    if high is not None and (x > high or (high_open and x == high)):
        fail(where, field, f"must be {'<' if high_open else '<='} {high:g}, got {x:g}")
    return x


def check_vector(value: Any, where: str, field: str, size: int | None = None) -> np.ndarray:
    """A finite vector (of ``size`` entries when given)."""
    try:
        v = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        fail(where, field, f"expected a list of numbers, got {value!r}")
    if size is not None and v.size != size:
        fail(where, field, f"expected {size} numbers, got {v.size}")
    if not np.all(np.isfinite(v)):
        fail(where, field, "must be finite numbers, got [" + ", ".join(f"{x:g}" for x in v)
             + "]")
    return v


def check_camera(camera: Any, where: str, field: str) -> None:
    """A Drake ``CameraConfig`` with a sane size, focal length, clipping and finite pose."""
    from pydrake.systems.sensors import CameraConfig

    for side in ("width", "height"):
        n = getattr(camera, side)
        if not isinstance(n, int) or n < 1:
            fail(where, f"{field}.{side}", f"must be a positive number of pixels, got {n}")
        if n > MAX_CAMERA_SIDE:
            fail(where, f"{field}.{side}", f"{n} px is larger than the limit of "
                 f"{MAX_CAMERA_SIDE} px per side")
    focal = camera.focal
    if isinstance(focal, CameraConfig.FocalLength):
        for axis in ("x", "y"):
            f = getattr(focal, axis)
            if f is not None:
                check_number(f, where, f"{field}.focal.{axis}", low=0.0, low_open=True)
        if focal.x is None and focal.y is None:
            fail(where, f"{field}.focal", "needs x or y")
    else:
        for axis in ("x", "y"):
            f = getattr(focal, axis)
            if f is not None:
                check_number(f, where, f"{field}.focal.{axis}", low=0.0, high=180.0,
                             low_open=True, high_open=True)
    for name in ("center_x", "center_y"):
        c = getattr(camera, name)
        if c is not None:
            check_number(c, where, f"{field}.{name}")
    near = check_number(camera.clipping_near, where, f"{field}.clipping_near", low=0.0,
                        low_open=True)
    check_number(camera.clipping_far, where, f"{field}.clipping_far", low=near, low_open=True)
    check_number(camera.fps, where, f"{field}.fps", low=0.0, low_open=True, high=1000.0)
    for pose in ("X_PB", "X_BC", "X_BD"):
        transform = getattr(camera, pose)
        check_vector(transform.translation, where, f"{field}.{pose}.translation", 3)
        rotation = transform.rotation.value
        for attr in ("deg", "angle_deg", "axis"):
            if hasattr(rotation, attr):
                check_vector(getattr(rotation, attr), where, f"{field}.{pose}.rotation.{attr}")


def check_simple_polygon(vertices: Sequence[Sequence[float]], where: str, field: str,
                         min_area: float = 1e-6) -> np.ndarray:
    """(N ≥ 3, 2) finite vertices of a simple polygon (no self-intersection) with area."""
    try:
        p = np.asarray(vertices, dtype=float)
    except (TypeError, ValueError):
        fail(where, field, "expected a list of [x, y] vertices")
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
        fail(where, field, f"needs at least 3 [x, y] vertices, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        fail(where, field, "vertices must be finite numbers")
    x, y = p[:, 0], p[:, 1]
    area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
    if area < min_area:
        fail(where, field, f"the polygon has (almost) no area ({area:.2g} m²)")
    n = len(p)

    def cross(o, a, b) -> float:
        return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    for i in range(n):
        a, b = p[i], p[(i + 1) % n]
        for j in range(i + 1, n):
            if j == i or (j + 1) % n == i or j == (i + 1) % n:
                continue  # neighbouring edges share a vertex
            c, d = p[j], p[(j + 1) % n]
            d1, d2 = cross(c, d, a), cross(c, d, b)
            d3, d4 = cross(a, b, c), cross(a, b, d)
            if (d1 * d2 < 0) and (d3 * d4 < 0):
                fail(where, field, f"not a simple polygon: edges {i} and {j} cross")
    return p


class FieldProblem(Exception):
    """What is wrong with one field (``field``, ``reason``); a behaviour's checks catch it
    and raise the one-line :class:`ScenarioError` naming the file."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(field, reason)
        self.field, self.reason = field, reason


def finite_numbers(values: object, size: int | None, field: str) -> np.ndarray:
    """``values`` as a float array of ``size`` finite numbers, else :class:`FieldProblem`."""
    try:
        a = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise FieldProblem(field, f"expected numbers, got {values!r}") from None
    if size is not None and a.shape != (size,):
        raise FieldProblem(field, f"expected {size} numbers, got "
                                  f"{[float(v) for v in np.ravel(a)]}")
    if not np.all(np.isfinite(a)):
        raise FieldProblem(field, "must be finite numbers")
    return a


def number_in(value: object, low: float, high: float, field: str, unit: str = "",
              low_open: bool = False) -> float:
    """``value`` as a float in [low, high] (or (low, high]), else :class:`FieldProblem`."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise FieldProblem(field, f"expected a number, got {value!r}")
    x = float(value)
    if not (np.isfinite(x) and (low < x if low_open else low <= x) and x <= high):
        left = "(" if low_open else "["
        raise FieldProblem(field, f"must lie in {left}{low:g}, {high:g}]{unit}, got {value!r}")
    return x


def number_range(values: Sequence[float], field: str, low: float = -np.inf,
                 high: float = np.inf) -> np.ndarray:
    """``[low, high]`` pair of finite numbers within the bounds, else :class:`FieldProblem`."""
    a = finite_numbers(values, 2, field)
    if a[0] > a[1] or a[0] < low or a[1] > high:
        raise FieldProblem(field, f"expected [low, high] with {low:g} <= low <= high <= "
                                  f"{high:g}, got {list(values)}")
    return a
