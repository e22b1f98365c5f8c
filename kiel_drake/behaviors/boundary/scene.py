"""The parts of the boundary scenario: objects, scenes (the user's selection and the snake
rule), camera noise, the snake, the follower, the calibration, the random scenes.

(No ``from __future__ import annotations`` here: Drake's ``yaml_load_typed`` needs the
dataclass field types as real types, not strings.) The whole scenario is
:class:`~kiel_drake.behaviors.boundary.scenario.BoundaryScenario`.
"""

from dataclasses import dataclass, field

import numpy as np

from kiel_drake.planning.geometry import placed_outline
from kiel_drake.vision.metrics import convex_hull_polygon
from kiel_drake.vision.shapes import SHAPES

__all__ = [
    "RULES",
    "BoundaryObject",
    "Rectangle",
    "BoundaryScene",
    "CameraNoise",
    "SnakeSettings",
    "FollowerSettings",
    "CalibrationSettings",
    "RandomScenes",
]

#: The snake's calculation rules (§2.3.1 length, §2.3.2 area, §2.4 combined).
RULES = ("combined", "length", "area")


@dataclass
class BoundaryObject:
    """A flat object lying on the table."""

    #: Name, unique within its scene (letters, digits, ``_`` and ``-``).
    name: str = ""
    #: One of the library's shapes (:data:`kiel_drake.vision.shapes.SHAPES`), or ``""`` when
    #: ``outline`` gives the vertices.
    shape: str = ""
    #: Vertices (m) in the object's frame, counter-clockwise, a simple polygon; used when
    #: ``shape`` is empty.
    outline: list[list[float]] = field(default_factory=list)
    #: Height (m). Its top face is the plane the camera calibration maps and the tool
    #: follows: it must equal ``calibration.height``.
    height: float = 0.015
    #: RGBA colour (0..1) for the renderer; the overhead camera sees its grey level (the
    #: table is about 0.36 grey: the snake needs a jump of ``snake.threshold`` levels).
    color: list[float] = field(default_factory=lambda: [0.92, 0.9, 0.85, 1.0])
    #: Pose on the table: x, y (m) in world coordinates and yaw (rad).
    pose: list[float] = field(default_factory=lambda: [0.6, 0.0, 0.0])

    def outline_m(self) -> np.ndarray:
        """The outline (N, 2) in m in the object's frame (``ValueError`` if unknown)."""
        if self.shape:
            if self.shape not in SHAPES:
                raise ValueError(f"unknown shape '{self.shape}' (known: "
                                 f"{', '.join(sorted(SHAPES))})")
            return np.asarray(SHAPES[self.shape], dtype=float)
        return np.asarray(self.outline, dtype=float)

    def placed(self) -> np.ndarray:
        """The outline (N, 2) in table coordinates at :attr:`pose`."""
        return placed_outline(self.outline_m(), self.pose)


@dataclass
class Rectangle:
    """An axis-aligned rectangle on the table (world x, y in m)."""

    #: [x_min, x_max] (m).
    x: list[float] = field(default_factory=lambda: [0.5, 0.7])
    #: [y_min, y_max] (m).
    y: list[float] = field(default_factory=lambda: [-0.1, 0.1])

    def corners(self) -> np.ndarray:
        """The four corners (4, 2), counter-clockwise from (x_min, y_min)."""
        (x0, x1), (y0, y1) = self.x, self.y
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


@dataclass
class BoundaryScene:
    """One scene: objects, the user's selection rectangle round them, the snake rule."""

    #: Name of the scene (for figures and tables).
    name: str = "scene"
    #: Snake rule: ``combined`` (§2.4: length, then area; moulds a non-convex object),
    #: ``length`` (§2.3.1: the convex hull; bridges the gaps of an assembly) or ``area``
    #: (§2.3.2). A scene of several objects takes ``length``: its boundary is their hull.
    rule: str = "combined"
    #: The rectangle the user selects on the table (the report's mouse clicks, §2.6): the
    #: snake starts on it; it must contain every object with some margin.
    selection: Rectangle = field(default_factory=Rectangle)
    #: The objects lying on the table.
    objects: list[BoundaryObject] = field(default_factory=list)

    def truth(self) -> np.ndarray:
        """The boundary to find (N, 2) in table m, for measuring only: the object's
        outline for the area and combined rules, the convex hull for the length rule."""
        placed = [o.placed() for o in self.objects]
        if self.rule == "length":
            return convex_hull_polygon(placed)
        return placed[0]


@dataclass
class CameraNoise:
    """What the grey camera adds to the rendered image (§2.3: small fluctuations)."""

    #: Gaussian noise, standard deviation in grey levels.
    noise_std: float = 2.0
    #: Fraction of pixels set to black or white (impulse noise, §2.3.1).
    salt_pepper: float = 0.0


@dataclass
class SnakeSettings:
    """The snake system (§2.3–2.4)."""

    #: Iterations per periodic update.
    iterations_per_update: int = 40
    #: Update period (s).
    period: float = 0.1
    #: Spacing of the initial points along the selection rectangle in the image (px;
    #: report: 5).
    start_spacing: float = 5.0
    #: Grey-level jump that counts as an edge (report: 20).
    threshold: float = 20.0
    #: Edge hits after which a point is frozen (report: 25).
    max_hits: int = 25


@dataclass
class FollowerSettings:
    """The boundary follower (§2.5)."""

    #: Height of the tool tip above the boundary (m).
    height: float = 0.010
    #: Tool speed along the boundary (m/s, peak).
    speed: float = 0.04
    #: Spacing of the path points along the boundary (m).
    spacing: float = 0.004


@dataclass
class CalibrationSettings:
    """The plane calibration (§1.2 item 2): a block put at known positions, seen by the
    camera; the image → table homography of the block's top plane is fitted."""

    #: Outline (m) of the calibration block, counter-clockwise.
    outline: list[list[float]] = field(default_factory=lambda: [
        [-0.03, -0.02], [0.03, -0.02], [0.03, 0.02], [-0.03, 0.02]])
    #: Height (m): the calibrated plane is the block's top face (the objects' height).
    height: float = 0.015
    #: Known poses x, y (m), yaw (rad) where the block is put (at least 4).
    positions: list[list[float]] = field(default_factory=list)


@dataclass
class RandomScenes:
    """Where the random scenes of ``evaluate`` come from."""

    #: Library shapes the objects are drawn from (without repetition within a scene).
    shapes: list[str] = field(default_factory=lambda: [
        "arch", "triangle_block", "half_circle_block", "screw_nut", "l_bracket"])
    #: Number of objects per scene, [low, high] inclusive.
    count: list[int] = field(default_factory=lambda: [1, 3])
    #: Rule for a scene of one object; scenes of several objects take ``length``.
    rule: str = "combined"
    #: Range of the first object's x (m).
    x: list[float] = field(default_factory=lambda: [0.50, 0.70])
    #: Range of the first object's y (m).
    y: list[float] = field(default_factory=lambda: [-0.12, 0.12])
    #: Range of every object's yaw (rad).
    yaw: list[float] = field(default_factory=lambda: [-3.141592653589793, 3.141592653589793])
    #: Range of the gap between an added object and the nearest other one (m).
    gap: list[float] = field(default_factory=lambda: [0.010, 0.025])
    #: Margin of the selection rectangle round the objects (m).
    margin: float = 0.03
    #: RGBA colour of the random objects.
    color: list[float] = field(default_factory=lambda: [0.92, 0.9, 0.85, 1.0])
