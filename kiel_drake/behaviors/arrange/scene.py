"""The parts of the arrange scenario: the objects on the table, the relations to
demonstrate, fixed scenes, the random scenes of ``evaluate``, the calibration rig and the
gripper (report chapter 1, §1.2 items 1–4). The whole scenario is
:class:`~kiel_drake.behaviors.arrange.scenario.ArrangeScenario`.

(No ``from __future__ import annotations`` here: Drake's ``yaml_load_typed`` needs the
dataclass field types as real types, not strings.)

Lengths in m, angles in rad.
"""

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from kiel_drake.planning.geometry import placed_outline
from kiel_drake.robot.station import SceneObject
from kiel_drake.vision.shapes import SHAPES

__all__ = [
    "ROLES",
    "TableObject",
    "DemonstrationPoses",
    "RelationSpec",
    "PlacedObject",
    "ArrangeScene",
    "RandomScenes",
    "CalibrationRig",
    "GripperSettings",
    "grey_colour",
    "scene_object",
]

#: What an object is for: a ``model`` is modelled from its image (§1.4.3) and may take part
#: in a relation; a ``distractor`` is never modelled and must never be picked (§1.4.1).
ROLES = ("model", "distractor")


@dataclass
class TableObject:
    """A flat object that may lie on the table (§1.2: objects are flat)."""

    #: Name, unique in the scenario (letters, digits, ``_`` and ``-``): the model's name in
    #: the library and the body's name in the plant.
    name: str = ""
    #: One of the library's shapes (:data:`kiel_drake.vision.shapes.SHAPES`), or ``""``
    #: when ``outline`` gives the vertices.
    shape: str = ""
    #: Vertices (m) in the object's frame, counter-clockwise, a simple polygon; used when
    #: ``shape`` is empty.
    outline: list[list[float]] = field(default_factory=list)
    #: Height (m). All objects of a scenario lie in one plane: the calibration maps the
    #: objects' top face (``calibration.height``), so every height must equal it.
    height: float = 0.015
    #: Grey level (0..1, ITU-R 601 luma of its neutral colour) the overhead camera sees;
    #: the table is about 0.36. An object that is put on another one must be brighter than
    #: it by at least 0.15 (it is found inside its support by its grey level,
    #: :mod:`kiel_drake.vision.stacked`).
    grey: float = 0.9
    #: ``model`` or ``distractor`` (:data:`ROLES`).
    role: str = "model"
    #: Pose x, y (m), yaw (rad) where the object lies in the scenario's fixed ``scenes``
    #: that name it without a pose of their own.
    pose: list[float] = field(default_factory=lambda: [0.6, 0.0, 0.0])

    def outline_m(self) -> np.ndarray:
        """The outline (N, 2) in m in the object's frame (``ValueError`` if unknown)."""
        if self.shape:
            if self.shape not in SHAPES:
                raise ValueError(f"unknown shape '{self.shape}' (known: "
                                 f"{', '.join(sorted(SHAPES))})")
            return np.asarray(SHAPES[self.shape], dtype=float)
        return np.asarray(self.outline, dtype=float)

    def placed(self, pose: Sequence[float]) -> np.ndarray:
        """The outline (N, 2) in table coordinates at ``pose``."""
        return placed_outline(self.outline_m(), pose)


@dataclass
class DemonstrationPoses:
    """Where the scripted operator demonstrates a relation (§1.6, Fig. 4)."""

    #: Pose of the target object on the table during the demonstration.
    target: list[float] = field(default_factory=lambda: [0.62, 0.08, 0.35])
    #: Where the grasped object lies before the operator picks it.
    grasped_start: list[float] = field(default_factory=lambda: [0.5, -0.14, 1.9])


@dataclass
class RelationSpec:
    """One relation to demonstrate: put ``grasped`` at ``relative`` in ``target``'s frame
    (§1.6, eq. 7: the vision system learns the triple from the images alone)."""

    #: Name of the relation (``run/evaluate arrange --relation NAME``).
    name: str = "beside"
    #: The object the operator grasps and moves (a model).
    grasped: str = "triangle_block"
    #: The object it is related to (a model).
    target: str = "half_circle_block"
    #: Pose x, y (m), yaw (rad) of the grasped object's frame in the target's frame.
    relative: list[float] = field(default_factory=lambda: [0.1, 0.0, 0.0])
    #: ``beside`` (on the table) or ``on_top`` (lying on the target: the z offset of §1.6).
    placement: str = "beside"
    #: The demonstration scene.
    demonstration: DemonstrationPoses = field(default_factory=DemonstrationPoses)

    @property
    def on_top(self) -> bool:
        return self.placement == "on_top"


@dataclass
class PlacedObject:
    """One of the scenario's ``objects`` at a pose in a scene."""

    #: Name of the object.
    name: str = ""
    #: Pose x, y (m), yaw (rad); empty: the object's own :attr:`TableObject.pose`.
    pose: list[float] = field(default_factory=list)


@dataclass
class ArrangeScene:
    """A fixed scene ``run`` applies a relation to (instead of the random scene of the seed)."""

    #: Name of the scene (figures and tables).
    name: str = "scene"
    #: The relation whose objects it holds (its ground truth is what the result is
    #: measured against; the robot itself chooses from all learned relations, eq. 9).
    relation: str = "beside"
    #: The objects on the table.
    objects: list[PlacedObject] = field(default_factory=list)


@dataclass
class RandomScenes:
    """The random scenes of ``evaluate`` and of ``run`` without fixed scenes: the
    relation's two objects and distractors at uniform random poses, none touching, the
    place where the relation is restored free (for on-top relations: the target)."""

    #: Distractors drawn from (names of ``distractor`` objects).
    distractors: list[str] = field(default_factory=lambda: [
        "mirrored_triangle", "l_bracket", "disc_distractor"])
    #: How many distractors per scene, [low, high] inclusive (all of them, in order, when
    #: both equal the list's length).
    count: list[int] = field(default_factory=lambda: [3, 3])
    #: Range of the objects' x (m) (inside the camera's view).
    x: list[float] = field(default_factory=lambda: [0.40, 0.80])
    #: Range of the objects' y (m).
    y: list[float] = field(default_factory=lambda: [-0.20, 0.20])
    #: Range of the objects' yaw (rad).
    yaw: list[float] = field(default_factory=lambda: [-3.141592653589793, 3.141592653589793])
    #: Smallest free gap (m) between the circumcircles of two objects (and of the place).
    clearance: float = 0.045
    #: The restored relation's place stays this far (m) inside the x, y ranges.
    margin: float = 0.03


@dataclass
class CalibrationRig:
    """The plane calibration (§1.2 item 2): the robot places a block at known positions,
    the recogniser finds it in each image, an image → table homography is fitted; then it
    stacks the block on risers (one object height high) for the height model."""

    #: Outline (m) of the calibration block, counter-clockwise (a model of the library).
    outline: list[list[float]] = field(default_factory=lambda: [
        [-0.03, -0.02], [0.03, -0.02], [0.03, 0.02], [-0.03, 0.02]])
    #: Height (m): the calibrated plane is the block's top face, the objects' top face.
    height: float = 0.015
    #: Grey level of the block (0..1).
    grey: float = 0.9
    #: Known poses x, y (m), yaw (rad) where the block is put, at least 4.
    positions: list[list[float]] = field(default_factory=list)
    #: Centres x, y (m) of the risers (discs as high as the objects), at least 3; empty:
    #: no height model (on-top relations need it).
    risers: list[list[float]] = field(default_factory=list)
    #: Radius (m) of the risers.
    riser_radius: float = 0.045
    #: Grey level of the risers (darker than the block: it is seen inside them).
    riser_grey: float = 0.6
    #: Where the block lies before the robot moves it, x, y (m), yaw (rad).
    start: list[float] = field(default_factory=lambda: [0.6, 0.0, 0.0])
    #: ``true``: the robot moves the block (§1.2 item 2); ``false``: images of the block
    #: put there by hand (faster, for tests).
    by_robot: bool = True


@dataclass
class GripperSettings:
    """How the parallel gripper picks and places the flat objects."""

    #: Tool point above the table when grasping (m): finger tips 3 mm above it.
    grasp_height: float = 0.013
    #: Opening before closing on an object and after releasing it (m).
    opening: float = 0.075
    #: Widest object the fingers may close on (m).
    max_width: float = 0.07
    #: Clearance (m) the open finger plates keep from every other object at pick and place.
    clearance: float = 0.003
    #: Speed scale of the arm's motion, the robot's and the operator's demonstration (1: the
    #: base durations of :func:`kiel_drake.robot.motion.plan_pick_and_place`; arrange.yaml
    #: sets 2).
    speed: float = 1.0


def grey_colour(grey: float) -> list[float]:
    """The neutral RGBA colour whose luma is ``grey``."""
    g = float(grey)
    return [g, g, g, 1.0]


def scene_object(obj: TableObject, pose: Sequence[float], *, z: float = 0.0,
                 name: str | None = None) -> SceneObject:
    """The station's free body for ``obj`` lying at ``pose`` (``z`` above the table)."""
    return SceneObject(name=name or obj.name, outline=obj.outline_m().tolist(),
                       pose=[float(v) for v in pose], height=float(obj.height),
                       color=grey_colour(obj.grey), z=float(z))
