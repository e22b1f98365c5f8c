"""Checks of a boundary scenario before any simulation: one line naming the field and why.

Refused: non-finite or out-of-range numbers, an unknown shape or rule, an outline that is
not a simple polygon, objects overlapping or touching, an object or the selection out of
the overhead camera's view, a selection that does not contain its objects or that the arm
cannot reach with the tool pointing down at the boundary height, an object whose height is
not the calibrated plane's.

The view test projects through the scenario's camera (geometry of the scenario, not an
input of the loop); the reach test asks the arm's closed-form inverse kinematics.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from kiel_drake.behaviors.boundary.scene import (
    RULES,
    BoundaryObject,
    BoundaryScene,
    CalibrationSettings,
    CameraNoise,
    FollowerSettings,
    RandomScenes,
    Rectangle,
    SnakeSettings,
)
from kiel_drake.planning.geometry import outline_radius, placed_outline
from kiel_drake.planning.polygons import polygon_gap, simple_polygon_problem
from kiel_drake.robot.kinematics import UnreachablePoseError, inverse_kinematics
from kiel_drake.robot.scenario_checks import (
    FieldProblem,
    finite_numbers,
    number_in,
    number_range,
)
from kiel_drake.robot.station import Scenario, ScenarioError, project_to_overhead_image
from kiel_drake.robot.tool_point import flange_from_tcp, tcp_pose_down
from kiel_drake.systems.boundary import TIP_BELOW_TCP
from kiel_drake.vision.shapes import SHAPES

__all__ = [
    "check_scenario",
    "scene_problem",
    "image_margin_px",
    "unreachable_point",
    "tool_height",
    "MIN_SELECTION_MARGIN",
    "MIN_OBJECT_GAP",
    "APPROACH",
]

#: The selection rectangle must keep this far (m) from every object: the snake starts on
#: the table, not on an object.
MIN_SELECTION_MARGIN = 0.005
#: Objects closer than this (m) count as touching (they would be in contact).
MIN_OBJECT_GAP = 0.001
#: The tool comes down from this far (m) above the path (see the follower).
APPROACH = 0.08
#: Points of the view kept this many px from the image border.
VIEW_MARGIN_PX = 2.0
_NAME = re.compile(r"^[A-Za-z0-9_-]+$")


@dataclass(frozen=True)
class _Parts:
    """The scenario's parts the checks read (the scenario itself imports this module)."""

    station: Scenario
    calibration: CalibrationSettings
    follower: FollowerSettings
    camera: CameraNoise | None = None
    snake: SnakeSettings | None = None
    random: RandomScenes | None = None


def tool_height(station: Scenario, calibration: CalibrationSettings,
                follower: FollowerSettings) -> float:
    """Height (m) of the tool centre point while following the boundary."""
    return station.table_height + calibration.height + follower.height + TIP_BELOW_TCP


def image_margin_px(station: Scenario, xy: np.ndarray, z: float) -> float:
    """Smallest distance (px) of the image points of table points ``xy`` at height ``z``
    from the overhead image's border (negative: outside the view)."""
    camera = station.cameras[0]
    uv = project_to_overhead_image(station, np.asarray(xy, float).reshape(-1, 2), z)
    return float(min(uv[:, 0].min(), uv[:, 1].min(), camera.width - 1 - uv[:, 0].max(),
                     camera.height - 1 - uv[:, 1].max()))


def unreachable_point(rectangle: np.ndarray, z_tcp: float, n: int = 5
                      ) -> tuple[float, float, float] | None:
    """A point (x, y, z) of an ``n`` × ``n`` grid over the rectangle (its 4 corners, (4, 2))
    at TCP heights ``z_tcp`` and ``z_tcp + APPROACH`` that the arm cannot reach with the
    tool pointing down; ``None`` when all are reachable."""
    c = np.asarray(rectangle, float)
    for s in np.linspace(0.0, 1.0, n):
        for t in np.linspace(0.0, 1.0, n):
            x, y = (1 - s) * (1 - t) * c[0] + s * (1 - t) * c[1] + s * t * c[2] + (
                1 - s) * t * c[3]
            for z in (z_tcp, z_tcp + APPROACH):
                try:
                    inverse_kinematics(flange_from_tcp(tcp_pose_down(x, y, z, 0.0)))
                except UnreachablePoseError:
                    return float(x), float(y), float(z)
    return None


def _check_object(obj: BoundaryObject, scenario: _Parts, field: str) -> np.ndarray:
    if not obj.name or not _NAME.match(obj.name):
        raise FieldProblem(f"{field}.name", f"needs letters, digits, '_' or '-', got '{obj.name}'")
    if obj.shape and obj.outline:
        raise FieldProblem(f"{field}.outline", "give a shape or an outline, not both")
    if obj.shape and obj.shape not in SHAPES:
        raise FieldProblem(f"{field}.shape", f"unknown shape '{obj.shape}' (known: "
                                      f"{', '.join(sorted(SHAPES))})")
    if not obj.shape:
        if not obj.outline:
            raise FieldProblem(f"{field}.outline", "give a shape or the outline's vertices")
        problem = simple_polygon_problem(obj.outline)
        if problem is not None:
            raise FieldProblem(f"{field}.outline", problem)
        if outline_radius(obj.outline_m()) > 0.2:
            raise FieldProblem(f"{field}.outline", "reaches more than 0.2 m from the object's "
                                            "origin (give it in metres, about its centre)")
    number_in(obj.height, 0.005, 0.1, f"{field}.height", " m")
    if abs(obj.height - scenario.calibration.height) > 1e-9:
        raise FieldProblem(f"{field}.height", f"{obj.height} m is not the calibrated plane's "
                                       f"{scenario.calibration.height} m "
                                       "(calibration.height)")
    color = finite_numbers(obj.color, 4, f"{field}.color")
    if np.any(color < 0) or np.any(color > 1):
        raise FieldProblem(f"{field}.color", f"RGBA values must lie in [0, 1], got {obj.color}")
    finite_numbers(obj.pose, 3, f"{field}.pose")
    placed = obj.placed()
    z = scenario.station.table_height + obj.height
    if image_margin_px(scenario.station, placed, z) < VIEW_MARGIN_PX:
        raise FieldProblem(f"{field}.pose", f"{list(obj.pose)} puts the object (partly) out of the "
                                     "overhead camera's view")
    return placed


def _check_selection(rect: Rectangle, scenario: _Parts, field: str) -> np.ndarray:
    number_range(rect.x, f"{field}.x")
    number_range(rect.y, f"{field}.y")
    corners = rect.corners()
    if rect.x[1] - rect.x[0] < 0.01 or rect.y[1] - rect.y[0] < 0.01:
        raise FieldProblem(field, "is smaller than 10 mm x 10 mm")
    z = scenario.station.table_height + scenario.calibration.height
    if image_margin_px(scenario.station, corners, z) < VIEW_MARGIN_PX:
        raise FieldProblem(field,
                           f"x {rect.x}, y {rect.y} is (partly) out of the overhead camera's "
                           "view")
    far = unreachable_point(corners, tool_height(scenario.station, scenario.calibration,
                                                   scenario.follower))
    if far is not None:
        raise FieldProblem(field, f"out of reach: the tool cannot point down at ({far[0]:.3f}, "
                           f"{far[1]:.3f}) m, {far[2]:.3f} m high")
    return corners


def _check_scene(scene: BoundaryScene, scenario: _Parts, field: str) -> None:
    if not scene.name or not _NAME.match(scene.name):
        raise FieldProblem(f"{field}.name",
                           f"needs letters, digits, '_' or '-', got '{scene.name}'")
    if scene.rule not in RULES:
        raise FieldProblem(f"{field}.rule",
                           f"unknown rule '{scene.rule}' (known: {', '.join(RULES)})")
    if not scene.objects:
        raise FieldProblem(f"{field}.objects", "a scene needs at least one object")
    if len(scene.objects) > 1 and scene.rule != "length":
        raise FieldProblem(f"{field}.rule", f"'{scene.rule}' moulds one object; a scene of "
                                     f"{len(scene.objects)} objects needs 'length' (its "
                                     "boundary is their convex hull)")
    names = [o.name for o in scene.objects]
    placed = [_check_object(o, scenario, f"{field}.objects[{k}]")
              for k, o in enumerate(scene.objects)]
    if len(set(names)) != len(names):
        raise FieldProblem(f"{field}.objects", f"object names must be unique, got {names}")
    for i in range(len(placed)):
        for j in range(i):
            gap = polygon_gap(placed[i], placed[j])
            if gap < MIN_OBJECT_GAP:
                raise FieldProblem(f"{field}.objects[{i}].pose",
                            f"'{names[i]}' overlaps or touches '{names[j]}' (gap "
                            f"{gap * 1000:.1f} mm)")
    corners = _check_selection(scene.selection, scenario, f"{field}.selection")
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    for name, outline in zip(names, placed, strict=True):
        inside = min(float((outline - lo).min()), float((hi - outline).min()))
        if inside < MIN_SELECTION_MARGIN:
            raise FieldProblem(f"{field}.selection", f"does not contain '{name}' with a margin of "
                                              f"{MIN_SELECTION_MARGIN * 1000:.0f} mm")


def _check_settings(s: _Parts) -> None:
    if not s.station.cameras:
        raise FieldProblem("station.cameras", "the behaviour needs the overhead camera")
    number_in(s.camera.noise_std, 0.0, 50.0, "camera.noise_std")
    if not 0.0 <= s.camera.salt_pepper < 0.5:
        raise FieldProblem("camera.salt_pepper",
                           f"must lie in [0, 0.5), got {s.camera.salt_pepper}")
    if s.snake.iterations_per_update < 1:
        raise FieldProblem("snake.iterations_per_update", "must be at least 1")
    number_in(s.snake.period, 0.0, 1.0, "snake.period", " s", low_open=True)
    number_in(s.snake.start_spacing, 1.0, 50.0, "snake.start_spacing", " px")
    number_in(s.snake.threshold, 0.0, 255.0, "snake.threshold", low_open=True)
    if s.snake.max_hits < 1:
        raise FieldProblem("snake.max_hits", "must be at least 1")
    number_in(s.follower.height, 0.0, 0.2, "follower.height", " m", low_open=True)
    number_in(s.follower.speed, 0.0, 0.5, "follower.speed", " m/s", low_open=True)
    number_in(s.follower.spacing, 0.001, 0.05, "follower.spacing", " m")
    c = s.calibration
    problem = simple_polygon_problem(c.outline)
    if problem is not None:
        raise FieldProblem("calibration.outline", problem)
    number_in(c.height, 0.005, 0.1, "calibration.height", " m")
    if len(c.positions) < 4:
        raise FieldProblem("calibration.positions", "needs at least 4 poses for a homography")
    for k, pose in enumerate(c.positions):
        finite_numbers(pose, 3, f"calibration.positions[{k}]")
        block = placed_outline(np.asarray(c.outline, float), pose)
        if image_margin_px(s.station, block, s.station.table_height + c.height) < 1:
            raise FieldProblem(f"calibration.positions[{k}]", f"{list(pose)} is out of view")


def _check_random(s: _Parts) -> None:
    r = s.random
    if not r.shapes:
        raise FieldProblem("random.shapes", "needs at least one shape")
    for k, shape in enumerate(r.shapes):
        if shape not in SHAPES:
            raise FieldProblem(f"random.shapes[{k}]", f"unknown shape '{shape}' (known: "
                                               f"{', '.join(sorted(SHAPES))})")
    if len(set(r.shapes)) != len(r.shapes):
        raise FieldProblem("random.shapes", "list each shape once")
    if len(r.count) != 2 or not 1 <= r.count[0] <= r.count[1] <= len(r.shapes):
        raise FieldProblem("random.count", f"expected [low, high] with 1 <= low <= high <= "
                                    f"{len(r.shapes)} (the number of shapes), got {r.count}")
    if r.rule not in RULES:
        raise FieldProblem("random.rule", f"unknown rule '{r.rule}' (known: {', '.join(RULES)})")
    x, y = number_range(r.x, "random.x"), number_range(r.y, "random.y")
    number_range(r.yaw, "random.yaw")
    number_range(r.gap, "random.gap", low=MIN_OBJECT_GAP, high=0.2)
    number_in(r.margin, MIN_SELECTION_MARGIN, 0.1, "random.margin", " m")
    color = finite_numbers(r.color, 4, "random.color")
    if np.any(color < 0) or np.any(color > 1):
        raise FieldProblem("random.color", f"RGBA values must lie in [0, 1], got {r.color}")
    area = np.array([[x[0], y[0]], [x[1], y[0]], [x[1], y[1]], [x[0], y[1]]])
    z = s.station.table_height + s.calibration.height
    if image_margin_px(s.station, area, z) < VIEW_MARGIN_PX:
        raise FieldProblem("random", f"x {r.x}, y {r.y} reaches out of the overhead camera's view")
    far = unreachable_point(area, tool_height(s.station, s.calibration, s.follower))
    if far is not None:
        raise FieldProblem("random", f"x {r.x}, y {r.y} is out of reach at ({far[0]:.3f}, "
                              f"{far[1]:.3f}) m")


def check_scenario(where: str, *, station: Scenario, scenes: Sequence[BoundaryScene],
                   camera: CameraNoise, snake: SnakeSettings, follower: FollowerSettings,
                   calibration: CalibrationSettings, random: RandomScenes) -> None:
    """Raise :class:`ScenarioError` (``"<where>: field '<f>': <reason>"``) at the first
    bad value of a boundary scenario (given by its parts)."""
    parts = _Parts(station=station, calibration=calibration, follower=follower, camera=camera,
                   snake=snake, random=random)
    try:
        _check_settings(parts)
        names = [s.name for s in scenes]
        if len(set(names)) != len(names):
            raise FieldProblem("scenes", f"scene names must be unique, got {names}")
        for k, scene in enumerate(scenes):
            _check_scene(scene, parts, f"scenes[{k}]")
        _check_random(parts)
    except FieldProblem as fail:
        raise ScenarioError(f"{where}: field '{fail.field}': {fail.reason}") from None


def scene_problem(scene: BoundaryScene, *, station: Scenario, calibration: CalibrationSettings,
                  follower: FollowerSettings) -> str | None:
    """Why ``scene`` is not a valid scene on ``station`` (``None`` if it is one)."""
    try:
        _check_scene(scene, _Parts(station=station, calibration=calibration,
                                   follower=follower), "scene")
    except FieldProblem as fail:
        return f"{fail.field}: {fail.reason}"
    return None
