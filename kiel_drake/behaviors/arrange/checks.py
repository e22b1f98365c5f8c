"""Checks of an arrange scenario before any simulation: one line naming the field and why.

Refused: non-finite or out-of-range numbers; an unknown shape, role or placement; an
outline that is not a simple polygon; object names that repeat; a relation whose objects
are not models, or that puts the grasped object into the target (beside: the outlines
overlap or touch; on top: the grasped outline is not inside the target's, or is not
brighter than it); objects of a demonstration or a fixed scene that overlap, lie (partly)
out of the overhead camera's view, or out of the arm's reach; random-scene ranges that are
not [low, high] or leave the view; a calibration with fewer than four positions.

The view test projects through the scenario's camera (geometry of the scenario, not an
input of the loop); the reach test asks the arm's closed-form inverse kinematics for the
tool pointing down at the grasp height and 8 cm above it.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

import numpy as np

from kiel_drake.behaviors.arrange.scene import ROLES, TableObject
from kiel_drake.planning.geometry import compose, outline_radius, placed_outline
from kiel_drake.planning.polygons import points_in_polygon, polygon_gap, simple_polygon_problem
from kiel_drake.robot.kinematics import UnreachablePoseError, inverse_kinematics
from kiel_drake.robot.scenario_checks import (
    FieldProblem,
    fail,
    finite_numbers,
    number_in,
    number_range,
)
from kiel_drake.robot.station import project_to_overhead_image
from kiel_drake.robot.tool_point import flange_from_tcp, tcp_pose_down
from kiel_drake.vision.shapes import SHAPES

#: An :class:`~kiel_drake.behaviors.arrange.scenario.ArrangeScenario` (that module imports
#: this one).
ArrangeScenario = Any

__all__ = ["check_scenario", "image_margin_px", "reach_problem", "placement_problem",
           "MIN_OBJECT_GAP", "ON_TOP_GREY_STEP"]

#: Objects closer than this (m) count as touching (they would be in contact).
MIN_OBJECT_GAP = 0.001
#: An object put on another one must be this much brighter (grey level 0..1).
ON_TOP_GREY_STEP = 0.15
#: The arm comes down from this far (m) above the grasp height.
APPROACH = 0.08
#: Points of the view kept this many px from the image border.
VIEW_MARGIN_PX = 2.0
_NAME = re.compile(r"^[A-Za-z0-9_-]+$")
_PLACEMENTS = ("beside", "on_top")


def image_margin_px(station, xy: np.ndarray, z: float) -> float:
    """Smallest distance (px) of the image points of table points ``xy`` at height ``z``
    from the overhead image's border (negative: outside the view)."""
    camera = station.cameras[0]
    uv = project_to_overhead_image(station, np.asarray(xy, float).reshape(-1, 2), z)
    return float(min(uv[:, 0].min(), uv[:, 1].min(), camera.width - 1 - uv[:, 0].max(),
                     camera.height - 1 - uv[:, 1].max()))


def reach_problem(xy: Sequence[float], z_tcp: float) -> str | None:
    """Why the arm cannot reach the table point ``xy`` with the tool pointing down at TCP
    height ``z_tcp`` and ``APPROACH`` above it (any gripper yaw of four), or None."""
    for z in (z_tcp, z_tcp + APPROACH):
        for yaw in (0.0, np.pi / 4, np.pi / 2, -np.pi / 4):
            try:
                inverse_kinematics(flange_from_tcp(tcp_pose_down(float(xy[0]), float(xy[1]),
                                                                 z, yaw)))
                break
            except UnreachablePoseError:
                continue
        else:
            return f"({xy[0]:.3f}, {xy[1]:.3f}) m is out of the arm's reach at {z:.3f} m"
    return None


def placement_problem(scenario: ArrangeScenario, placed: Sequence[tuple[str, Sequence[float]]],
                      *, on_top_of: dict[str, str] | None = None) -> str | None:
    """Why objects ``placed`` (name, pose) cannot lie like that (out of view, out of reach,
    overlapping), or None. ``on_top_of`` maps an object to the one it lies on (not an
    overlap)."""
    station = scenario.station
    z = station.table_height + scenario.calibration.height
    z_tcp = station.table_height + scenario.gripper.grasp_height
    outlines = []
    on_top_of = on_top_of or {}
    for name, pose in placed:
        outline = scenario.object(name).placed(pose)
        if image_margin_px(station, outline, z) < VIEW_MARGIN_PX:
            return f"{name} at {[round(float(v), 4) for v in pose]} is (partly) out of the " \
                   "overhead camera's view"
        problem = reach_problem(pose[:2], z_tcp + (scenario.calibration.height
                                                   if name in on_top_of else 0.0))
        if problem is not None:
            return f"{name}: {problem}"
        for other, other_outline in outlines:
            if on_top_of.get(name) == other or on_top_of.get(other) == name:
                continue
            if polygon_gap(outline, other_outline) < MIN_OBJECT_GAP:
                return f"{name} and {other} overlap or touch"
        outlines.append((name, outline))
    return None


def _check_object(obj: TableObject, k: int, height: float) -> None:
    field = f"objects[{k}]"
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
        if outline_radius(obj.outline_m()) > 0.15:
            raise FieldProblem(f"{field}.outline", "reaches more than 0.15 m from the object's "
                                            "origin (give it in metres, about its centre)")
    number_in(obj.height, 0.005, 0.1, f"{field}.height", " m")
    if abs(obj.height - height) > 1e-9:
        raise FieldProblem(f"{field}.height", f"{obj.height} m is not the calibrated plane's "
                                       f"{height} m (calibration.height)")
    number_in(obj.grey, 0.0, 1.0, f"{field}.grey")
    if obj.role not in ROLES:
        raise FieldProblem(f"{field}.role", f"must be one of {', '.join(ROLES)}, got '{obj.role}'")
    finite_numbers(obj.pose, 3, f"{field}.pose")


def _check_relation(s: ArrangeScenario, k: int) -> None:
    rel = s.relations[k]
    field = f"relations[{k}]"
    if not rel.name or not _NAME.match(rel.name) or rel.name in ("both", "all"):
        raise FieldProblem(f"{field}.name", f"needs letters, digits, '_' or '-' (not 'both' or "
                                     f"'all'), got '{rel.name}'")
    names = {o.name: o for o in s.objects}
    for part in ("grasped", "target"):
        name = getattr(rel, part)
        if name not in names:
            raise FieldProblem(f"{field}.{part}", f"no object '{name}' (objects: "
                                           f"{', '.join(names)})")
        if names[name].role != "model":
            raise FieldProblem(f"{field}.{part}", f"'{name}' is a {names[name].role}, not a model")
    if rel.grasped == rel.target:
        raise FieldProblem(f"{field}.target", "the grasped object cannot be its own target")
    if rel.placement not in _PLACEMENTS:
        raise FieldProblem(f"{field}.placement", f"must be one of {', '.join(_PLACEMENTS)}, got "
                                          f"'{rel.placement}'")
    relative = finite_numbers(rel.relative, 3, f"{field}.relative")
    grasped, target = names[rel.grasped], names[rel.target]
    at = grasped.placed(relative)
    base = target.placed((0.0, 0.0, 0.0))
    if rel.on_top:
        if not np.all(points_in_polygon(at, base)):
            raise FieldProblem(f"{field}.relative", f"puts the {rel.grasped} partly off the "
                                             f"{rel.target} it should lie on")
        if grasped.grey < target.grey + ON_TOP_GREY_STEP:
            raise FieldProblem(f"{field}.grasped",
                               f"the {rel.grasped} (grey {grasped.grey:g}) must "
                        f"be at least {ON_TOP_GREY_STEP:g} brighter than the {rel.target} "
                        f"(grey {target.grey:g}) to be seen on it")
        if not s.calibration.risers:
            raise FieldProblem(f"{field}.placement", "on_top needs the height model "
                                              "(calibration.risers is empty)")
    elif polygon_gap(at, base) < MIN_OBJECT_GAP:
        raise FieldProblem(f"{field}.relative", f"puts the {rel.grasped} into the {rel.target} "
                                         "(their outlines overlap or touch)")
    d = rel.demonstration
    target_pose = finite_numbers(d.target, 3, f"{field}.demonstration.target")
    start = finite_numbers(d.grasped_start, 3, f"{field}.demonstration.grasped_start")
    goal = compose(target_pose, relative)
    problem = placement_problem(s, [(rel.target, target_pose), (rel.grasped, start)])
    if problem is not None:
        raise FieldProblem(f"{field}.demonstration", problem)
    problem = placement_problem(s, [(rel.target, target_pose), (rel.grasped, goal)],
                                on_top_of={rel.grasped: rel.target} if rel.on_top else None)
    if problem is not None:
        raise FieldProblem(f"{field}.demonstration.target", f"the demonstrated goal: {problem}")


def _check_scene(s: ArrangeScenario, k: int) -> None:
    scene = s.scenes[k]
    field = f"scenes[{k}]"
    if scene.relation not in [r.name for r in s.relations]:
        raise FieldProblem(f"{field}.relation", f"no relation '{scene.relation}' (relations: "
                                         f"{', '.join(r.name for r in s.relations)})")
    names = [o.name for o in s.objects]
    placed = []
    for j, p in enumerate(scene.objects):
        if p.name not in names:
            raise FieldProblem(f"{field}.objects[{j}].name", f"no object '{p.name}'")
        pose = finite_numbers(p.pose, 3, f"{field}.objects[{j}].pose") if p.pose else \
            np.asarray(s.object(p.name).pose, float)
        placed.append((p.name, pose))
    if len({n for n, _ in placed}) != len(placed):
        raise FieldProblem(f"{field}.objects", "an object appears twice")
    rel = s.relation(scene.relation)
    if not {rel.grasped, rel.target} <= {n for n, _ in placed}:
        raise FieldProblem(f"{field}.objects", f"the scene lacks the {rel.grasped} or the "
                                        f"{rel.target} of relation '{rel.name}'")
    problem = placement_problem(s, placed)
    if problem is not None:
        raise FieldProblem(f"{field}.objects", problem)


def _check_random(s: ArrangeScenario) -> None:
    r = s.random
    names = {o.name: o for o in s.objects}
    for j, name in enumerate(r.distractors):
        if name not in names:
            raise FieldProblem(f"random.distractors[{j}]", f"no object '{name}'")
        if names[name].role != "distractor":
            raise FieldProblem(f"random.distractors[{j}]", f"'{name}' is a model, not a distractor")
    count = r.count
    if (len(count) != 2 or any(isinstance(c, bool) or not isinstance(c, int) for c in count)
            or not 0 <= count[0] <= count[1] <= len(r.distractors)):
        raise FieldProblem("random.count",
                           f"expected [low, high] integers with 0 <= low <= high <= "
                                    f"{len(r.distractors)} (the distractors), got {count}")
    x, y = number_range(r.x, "random.x"), number_range(r.y, "random.y")
    number_range(r.yaw, "random.yaw", -2 * np.pi, 2 * np.pi)
    number_in(r.clearance, 0.0, 0.2, "random.clearance", " m")
    number_in(r.margin, 0.0, 0.2, "random.margin", " m")
    corners = np.array([[x[0], y[0]], [x[1], y[0]], [x[1], y[1]], [x[0], y[1]]])
    z = s.station.table_height + s.calibration.height
    if image_margin_px(s.station, corners, z) < VIEW_MARGIN_PX:
        raise FieldProblem("random.x", f"the random area x {list(r.x)}, y {list(r.y)} leaves the "
                                "overhead camera's view")


def _check_calibration(s: ArrangeScenario) -> None:
    c = s.calibration
    problem = simple_polygon_problem(c.outline)
    if problem is not None:
        raise FieldProblem("calibration.outline", problem)
    number_in(c.height, 0.005, 0.1, "calibration.height", " m")
    number_in(c.grey, 0.0, 1.0, "calibration.grey")
    number_in(c.riser_grey, 0.0, 1.0, "calibration.riser_grey")
    number_in(c.riser_radius, 0.01, 0.2, "calibration.riser_radius", " m")
    if len(c.positions) < 4:
        raise FieldProblem("calibration.positions", f"needs at least 4 known poses, got "
                                             f"{len(c.positions)}")
    for j, p in enumerate(c.positions):
        finite_numbers(p, 3, f"calibration.positions[{j}]")
    if c.risers and len(c.risers) < 3:
        raise FieldProblem("calibration.risers", f"needs at least 3 risers (or none), got "
                                          f"{len(c.risers)}")
    for j, p in enumerate(c.risers):
        finite_numbers(p, 2, f"calibration.risers[{j}]")
    finite_numbers(c.start, 3, "calibration.start")
    z = s.station.table_height + c.height
    block = np.asarray(c.outline, float)
    for j, p in enumerate([c.start, *c.positions]):
        if image_margin_px(s.station, placed_outline(block, p), z) < VIEW_MARGIN_PX:
            raise FieldProblem("calibration.positions" if j else "calibration.start",
                        f"{list(p)} puts the block out of the overhead camera's view")


def _check_gripper(s: ArrangeScenario) -> None:
    from kiel_drake.robot.station import GRIPPER_MAX_OPENING

    g = s.gripper
    number_in(g.grasp_height, 0.0, 0.1, "gripper.grasp_height", " m", low_open=True)
    number_in(g.opening, 0.01, GRIPPER_MAX_OPENING, "gripper.opening", " m")
    number_in(g.max_width, 0.005, g.opening - 0.002, "gripper.max_width", " m")
    number_in(g.clearance, 0.0, 0.05, "gripper.clearance", " m")
    number_in(g.speed, 0.2, 3.0, "gripper.speed")


def check_scenario(s: ArrangeScenario, where: str) -> None:
    """Raise :class:`~kiel_drake.robot.station.ScenarioError` ``"<where>: field '<f>':
    <reason>"`` for the first bad value of ``s`` (see the module docstring)."""
    try:
        if not s.station.cameras:
            raise FieldProblem("station.cameras", "arrange needs the overhead camera")
        ss = s.camera_supersample
        if isinstance(ss, bool) or not isinstance(ss, int) or ss not in (1, 2, 3, 4):
            raise FieldProblem("camera_supersample", f"1, 2, 3 or 4, got {ss!r}")
        names = [o.name for o in s.objects]
        for k, obj in enumerate(s.objects):
            _check_object(obj, k, s.calibration.height)
            if obj.name in names[:k]:
                raise FieldProblem(f"objects[{k}].name", f"'{obj.name}' appears twice")
        if "calibration_block" in names:
            raise FieldProblem("objects", "'calibration_block' is the calibration rig's name")
        _check_calibration(s)
        _check_gripper(s)
        finite_numbers(s.modelling_spot, 3, "modelling_spot")
        if not s.relations:
            raise FieldProblem("relations", "give at least one relation to demonstrate")
        for k, rel in enumerate(s.relations):
            if rel.name in [r.name for r in s.relations[:k]]:
                raise FieldProblem(f"relations[{k}].name", f"'{rel.name}' appears twice")
            _check_relation(s, k)
        _check_random(s)
        for k in range(len(s.scenes)):
            _check_scene(s, k)
        models = [o for o in s.objects if o.role == "model"]
        for obj in models:
            problem = placement_problem(s, [(obj.name, s.modelling_spot)])
            if problem is not None:
                raise FieldProblem("modelling_spot", problem)
    except FieldProblem as err:
        fail(where, err.field, err.reason)
