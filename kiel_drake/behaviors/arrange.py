"""Behaviour 1: arranging flat objects by demonstration (report chapter 1, §1.2 items 1–4).

1. **Modelling** (§1.2 item 1, §1.4.3): each object lies alone on the table; its model is
   built from the overhead camera image (appearance based), not from the code's geometry.
2. **Calibration** (§1.2 item 2): the robot places a known block at nine known positions; the
   recogniser finds it in each image; an image → table homography is fitted.
3. **Demonstration** (§1.6, Fig. 4): a scripted operator (standing in for the control panel)
   grasps the triangle block and puts it beside the half-circle block with two corners
   meeting. The vision system alone — images before, two images while the gripper closes
   (§1.5), image after — computes and stores the triple (O_g, R, O_t) of eq. 7.
4. **Application** (§1.6, eq. 8–9, Fig. 5): a new scene, the two objects at random poses plus
   distractors. One closed-loop Diagram: camera → GreyCamera → ObjectExtractor → Recogniser →
   RelationPlanner → TaskSequencer → station. Where the objects are comes only from the
   camera (the arm waits at its home pose, out of view, while the image is taken).

Ground truth (``body_poses``) is read only to measure the restored relation.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource

from kiel_drake.planning.grasp import plan_parallel_grasp
from kiel_drake.planning.relations import Relation, RelationSet, learn_relation
from kiel_drake.robot.kinematics import forward_kinematics
from kiel_drake.robot.motion import (
    MotionPlan,
    plan_pick_and_place,
    tcp_from_flange,
    yaw_of,
)
from kiel_drake.robot.station import (
    Scenario,
    SceneObject,
    build_station,
    load_scenario,
    station_plant,
)
from kiel_drake.systems.arrange import (
    SQUEEZE,
    GraspedObjectDetector,
    RelationPlanner,
    TaskSequencer,
    table_poses,
)
from kiel_drake.systems.camera import GreyCamera, ImageRecorder
from kiel_drake.vision.contours import extract_objects
from kiel_drake.vision.grasped import grasped_object_index
from kiel_drake.vision.plane import PlaneCalibration, fit_height_model, fit_plane_calibration
from kiel_drake.vision.recognition import ModelLibrary, model_from_object, recognise
from kiel_drake.vision.shapes import SHAPES
from kiel_drake.vision.stacked import extract_stacked_objects

__all__ = [
    "TASKS",
    "RelationTask",
    "learn_from_images",
    "calibrate_height",
    "symmetry_order",
    "ArrangeSetup",
    "ArrangeResult",
    "build_models",
    "calibrate",
    "demonstrate",
    "apply_relation",
    "prepare",
    "random_scene",
    "MODEL_OBJECTS",
    "DISTRACTORS",
    "recognise_image",
    "recognise_stacked_image",
    "draw_scene",
]

OBJECT_HEIGHT = 0.015
GRASP_HEIGHT = 0.013  # TCP above the table when grasping: fingertips 3 mm above it
OPENING = 0.075
MODEL_OBJECTS = ["triangle_block", "half_circle_block", "arch", "screw_nut", "calibration_block"]
DISTRACTORS = ["mirrored_triangle", "l_bracket", "disc_distractor"]
CALIBRATION_BLOCK = [[-0.03, -0.02], [0.03, -0.02], [0.03, 0.02], [-0.03, 0.02]]
#: The calibration rig's risers: discs of 45 mm radius, as high as the objects, mid grey, so
#: that the block lying on one is seen inside it (:mod:`kiel_drake.vision.stacked`).
RISER = (0.045 * np.c_[np.cos(np.linspace(0, 2 * np.pi, 48, endpoint=False)),
                       np.sin(np.linspace(0, 2 * np.pi, 48, endpoint=False))]).tolist()
RISER_POSITIONS = [(0.46, -0.19), (0.75, -0.19), (0.75, 0.19), (0.46, 0.19)]
#: Grey levels that differ, so that an object on top of another is seen (§1.6, z offset; an
#: upper object must be the brighter, see :mod:`kiel_drake.vision.stacked`): the grey
#: half-circle block and risers; the others are the default light wood.
COLOURS = {"half_circle_block": [0.62, 0.6, 0.56, 1.0], "riser": [0.6, 0.6, 0.6, 1.0]}
MODEL_SPOT = (0.6, 0.0, 0.0)
VIEW_X = (0.40, 0.80)
VIEW_Y = (-0.20, 0.20)


def _outline(shape: str) -> np.ndarray:
    if shape == "calibration_block":
        return np.asarray(CALIBRATION_BLOCK, dtype=float)
    if shape == "riser":
        return np.asarray(RISER, dtype=float)
    return np.asarray(SHAPES[shape], dtype=float)


def _scene_object(name: str, shape: str, pose, z: float = 0.0) -> SceneObject:
    obj = SceneObject(name=name, outline=_outline(shape).tolist(),
                      pose=[float(v) for v in pose], height=OBJECT_HEIGHT, z=float(z))
    if shape in COLOURS:
        obj.color = list(COLOURS[shape])
    return obj


def overhead_scenario(camera_size: int | None, objects: list[SceneObject]) -> Scenario:
    """The default station scenario holding ``objects``, its cameras ``camera_size`` px square."""
    scenario = load_scenario()
    if camera_size is not None:
        for camera in scenario.cameras:
            scale = camera_size / camera.width
            camera.width = camera.height = camera_size
            camera.focal.x *= scale
            camera.focal.y *= scale
    scenario.objects = objects
    return scenario


def overhead_snapshot(scenario: Scenario) -> np.ndarray:
    """Grey overhead image of a scenario at rest, the arm at home (out of view)."""
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", build_station(scenario))
    grey = builder.AddNamedSystem("grey", GreyCamera())
    builder.Connect(station.GetOutputPort("overhead.rgba"), grey.get_input_port())
    builder.ExportInput(station.GetInputPort("rx90.position"), "q")
    builder.ExportInput(station.GetInputPort("gripper.position"), "g")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    diagram.GetInputPort("q").FixValue(context, scenario.q0)
    diagram.GetInputPort("g").FixValue(context, [OPENING])
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(0.15)
    return grey.get_output_port().Eval(grey.GetMyContextFromRoot(context)).copy()


# --------------------------------------------------------------------------- 1. modelling
def build_models(camera_size: int | None = None, names: list[str] | None = None
                 ) -> tuple[ModelLibrary, dict[str, np.ndarray]]:
    """Model library from an image of each object lying alone on the table (§1.4.3)."""
    library = ModelLibrary()
    images = {}
    for shape in names or MODEL_OBJECTS:
        objects = [_scene_object(shape, shape, MODEL_SPOT)]
        image = overhead_snapshot(overhead_scenario(camera_size, objects))
        objects = [o for o in extract_objects(image) if o.whole]
        if len(objects) != 1:
            raise RuntimeError(f"modelling {shape}: expected one object in view, saw "
                               f"{len(objects)}")
        library.add(model_from_object(shape, objects[0]))
        images[shape] = image
    return library, images


def recognise_image(image: np.ndarray, library: ModelLibrary):
    """Extract the flat objects of a grey image and recognise them against ``library``."""
    return recognise(extract_objects(image), library)


def recognise_stacked_image(image: np.ndarray, library: ModelLibrary):
    """As :func:`recognise_image`, with the objects lying on other objects appended."""
    return recognise([s.object for s in extract_stacked_objects(image)], library)


# --------------------------------------------------------------------------- 2. calibration
def calibration_positions() -> list[tuple[float, float, float]]:
    """The nine known table positions (x, y, yaw) the block is placed at."""
    xs, ys = (0.46, 0.60, 0.74), (-0.16, 0.0, 0.16)
    return [(x, y, 0.35 * k - 1.4) for k, (x, y) in enumerate((x, y) for y in ys for x in xs)]


def _move_block(plan: MotionPlan, q0: np.ndarray, current, target, *, speed: float,
                from_height: float = 0.0, to_height: float = 0.0) -> None:
    """Append picking the calibration block at pose ``current`` and putting it at ``target``
    (x, y, yaw), each ``*_height`` above the table (on a riser), then a ``seen`` mark."""
    grasp = plan_parallel_grasp(_placed_outline("calibration_block", current))
    place_yaw = grasp.yaw + (target[2] - current[2])
    place_xy = np.asarray(target[:2]) + _rotate(target[2] - current[2],
                                                grasp.center - np.asarray(current[:2]))
    plan_pick_and_place(q0, (*grasp.center, grasp.yaw), (*place_xy, place_yaw),
                        grasp_height=GRASP_HEIGHT + from_height,
                        place_height=GRASP_HEIGHT + to_height, opening=OPENING, speed=speed,
                        plan=plan, close_to=grasp.width - SQUEEZE)
    plan.mark(f"seen{len(plan.marks)}")


def _images_after_moves(scenario: Scenario, plan: MotionPlan) -> list[np.ndarray]:
    """Run the robot through ``plan`` (open loop: the rig's known moves) and return the
    overhead image taken 0.15 s after each ``seen`` mark, the arm at home."""
    shot_times = [t + 0.15 for name, t in plan.marks.items() if name.startswith("seen")]
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", build_station(scenario))
    grey = builder.AddNamedSystem("grey", GreyCamera())
    recorder = builder.AddNamedSystem("recorder", ImageRecorder(shot_times))
    q_src = builder.AddNamedSystem("q", TrajectorySource(plan.q_trajectory()))
    g_src = builder.AddNamedSystem("g", TrajectorySource(plan.gripper_trajectory()))
    builder.Connect(q_src.get_output_port(), station.GetInputPort("rx90.position"))
    builder.Connect(g_src.get_output_port(), station.GetInputPort("gripper.position"))
    builder.Connect(station.GetOutputPort("overhead.rgba"), grey.get_input_port())
    builder.Connect(grey.get_output_port(), recorder.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(shot_times[-1] + 0.1)
    shots = recorder.get_output_port().Eval(recorder.GetMyContextFromRoot(
        simulator.get_context()))
    return [image for _, image in shots]


def calibrate(library: ModelLibrary, camera_size: int | None = None, speed: float = 1.6,
              height_model: bool = True) -> tuple[PlaneCalibration, list[dict]]:
    """Fit the image → table homography from the block placed at nine known positions, then
    (``height_model``) the camera centre from the block stacked on the rig's four risers."""
    start = (0.6, 0.0, 0.0)
    block = _scene_object("calibration_block", "calibration_block", start)
    scenario = overhead_scenario(camera_size, [block])
    q0 = np.asarray(scenario.q0)
    plan = MotionPlan(q0, opening0=OPENING)
    current = start
    for target in calibration_positions():
        _move_block(plan, q0, current, target, speed=speed)
        current = target
    shots = _images_after_moves(scenario, plan)
    image_points, table_points, rows = [], [], []
    for image, target in zip(shots, calibration_positions(), strict=True):
        found = [r for r in recognise_image(image, library) if r.model == "calibration_block"]
        if len(found) != 1:
            raise RuntimeError(f"calibration: the block was not found once at {target[:2]} "
                               f"(found {len(found)})")
        image_points.append(found[0].centroid)
        table_points.append(target[:2])
    calibration = fit_plane_calibration(np.asarray(image_points), np.asarray(table_points))
    residual = np.linalg.norm(calibration.image_to_table(np.asarray(image_points))
                              - np.asarray(table_points), axis=1)
    for (u, v), (x, y), e in zip(image_points, table_points, residual, strict=True):
        rows.append({"u_px": float(u), "v_px": float(v), "x_m": x, "y_m": y, "dz_mm": 0.0,
                     "residual_mm": float(e * 1000)})
    if height_model:
        calibration, height_rows = calibrate_height(library, calibration, camera_size, speed)
        rows.extend(height_rows)
    return calibration, rows


def riser_targets() -> list[tuple[float, float, float]]:
    """Where the block is put on the risers (x, y, yaw): on each riser's centre."""
    return [(x, y, 0.6 * k - 0.9) for k, (x, y) in enumerate(RISER_POSITIONS)]


def calibrate_height(library: ModelLibrary, calibration: PlaneCalibration,
                     camera_size: int | None = None, speed: float = 1.6
                     ) -> tuple[PlaneCalibration, list[dict]]:
    """The height model of ``calibration`` (see :mod:`kiel_drake.vision.plane`): the robot
    stacks the block on each of the rig's four risers (known positions, one object height
    high); the block is found inside the riser in the image (it lies on top of it)."""
    start = (0.6, 0.0, 0.0)
    risers = [_scene_object(f"riser{k}", "riser", (x, y, 0.0))
              for k, (x, y) in enumerate(RISER_POSITIONS)]
    block = _scene_object("calibration_block", "calibration_block", start)
    scenario = overhead_scenario(camera_size, [block, *risers])
    q0 = np.asarray(scenario.q0)
    plan = MotionPlan(q0, opening0=OPENING)
    current, height = start, 0.0
    for target in riser_targets():
        _move_block(plan, q0, current, target, speed=speed, from_height=height,
                    to_height=OBJECT_HEIGHT)
        current, height = target, OBJECT_HEIGHT
    shots = _images_after_moves(scenario, plan)
    image_points = []
    for image, target in zip(shots, riser_targets(), strict=True):
        stacked = extract_stacked_objects(image)
        on_top = [s.object for s in stacked if s.support is not None]
        found = [r for r in recognise(on_top, library) if r.model == "calibration_block"]
        if len(found) != 1:
            raise RuntimeError(f"height calibration: the block was not seen once on the riser "
                               f"at {target[:2]} (found {len(found)})")
        image_points.append(found[0].centroid)
    table_points = np.array([t[:2] for t in riser_targets()])
    heights = np.full(len(table_points), OBJECT_HEIGHT)
    fitted = fit_height_model(calibration, np.asarray(image_points), table_points, heights)
    rows = []
    for (u, v), (x, y) in zip(image_points, table_points, strict=True):
        flat = calibration.image_to_table(np.array([[u, v]]))[0]
        lifted = fitted.image_to_table(np.array([[u, v]]), OBJECT_HEIGHT)[0]
        rows.append({"u_px": float(u), "v_px": float(v), "x_m": float(x), "y_m": float(y),
                     "dz_mm": OBJECT_HEIGHT * 1000,
                     "residual_mm": float(np.linalg.norm(lifted - (x, y)) * 1000),
                     "without_height_model_mm": float(np.linalg.norm(flat - (x, y)) * 1000)})
    return fitted, rows


def calibrate_from_snapshots(library: ModelLibrary, camera_size: int | None = None,
                             height_model: bool = True) -> PlaneCalibration:
    """The same calibration from images of the block put at the nine positions (and on the
    four risers) by hand.

    A quick stand-in for :func:`calibrate` (no robot motion) for tests, notebooks and
    behaviour 2; ``library`` must hold the calibration block's model.
    """
    points = []
    for pose in calibration_positions():
        image = overhead_snapshot(overhead_scenario(camera_size, [_scene_object(
            "calibration_block", "calibration_block", pose)]))
        found = [r for r in recognise_image(image, library) if r.model == "calibration_block"]
        if len(found) != 1:
            raise RuntimeError(f"calibration: the block was not found once at {pose[:2]}")
        points.append(found[0].centroid)
    table = np.array([p[:2] for p in calibration_positions()])
    calibration = fit_plane_calibration(np.array(points), table)
    if not height_model:
        return calibration
    risers = [_scene_object(f"riser{k}", "riser", (x, y, 0.0))
              for k, (x, y) in enumerate(RISER_POSITIONS)]
    raised = []
    for pose in riser_targets():
        image = overhead_snapshot(overhead_scenario(camera_size, [*risers, _scene_object(
            "calibration_block", "calibration_block", pose, z=OBJECT_HEIGHT)]))
        on_top = [s.object for s in extract_stacked_objects(image) if s.support is not None]
        found = [r for r in recognise(on_top, library) if r.model == "calibration_block"]
        if len(found) != 1:
            raise RuntimeError(f"calibration: the block was not seen once on the riser at "
                               f"{pose[:2]}")
        raised.append(found[0].centroid)
    return fit_height_model(calibration, np.array(raised),
                            np.array([p[:2] for p in riser_targets()]),
                            np.full(len(raised), OBJECT_HEIGHT))


def _rotate(theta: float, v: np.ndarray) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]]) @ np.asarray(v)


def _placed_outline(shape: str, pose) -> np.ndarray:
    return (_rotate(pose[2], _outline(shape).T)).T + np.asarray(pose[:2])


# --------------------------------------------------------------------------- 3. demonstration
#: The report's demonstration (Fig. 4): the triangle beside the half circle, two corners
#: meeting: the triangle's sharpest corner 4 mm from the right end of the half circle's flat
#: edge, its long leg continuing that edge. (Its sharp corner, not the right angle: the
#: gripper holds the triangle on its hypotenuse and its right-angle corner, and the finger
#: plates there must not touch the half circle.) Pose of the triangle in the half circle's
#: frame.
def demonstrated_triangle_pose(half_circle_pose) -> tuple[float, float, float]:
    hc = _outline("half_circle_block")
    corner = hc[np.argmax(hc[:, 0] - 0.01 * hc[:, 1])]  # the right end of the flat edge
    tri = _outline("triangle_block")
    sharp = tri[np.argmax(tri[:, 0])]  # the 37° corner at the end of the 80 mm leg
    yaw_rel = np.pi
    offset = corner + np.array([0.004, 0.0]) - _rotate(yaw_rel, sharp)
    x, y, yaw = half_circle_pose
    p = np.asarray([x, y]) + _rotate(yaw, offset)
    return float(p[0]), float(p[1]), float(np.arctan2(np.sin(yaw + yaw_rel),
                                                      np.cos(yaw + yaw_rel)))


@dataclass(frozen=True)
class RelationTask:
    """What the scripted operator demonstrates: put ``grasped`` at pose ``relative`` (x, y,
    yaw) in ``target``'s frame, beside it or (``on_top``) lying on it (§1.6: z offset)."""

    name: str
    grasped: str
    target: str
    relative: tuple[float, float, float]
    on_top: bool
    target_pose: tuple[float, float, float]
    grasped_start: tuple[float, float, float]


#: ``beside``: the report's Fig. 4. ``on_top``: the screw nut put on the half-circle block,
#: in the middle of its largest inscribed circle (22.5 mm above the flat edge; the centre of
#: area is 19.1 mm above it), turned by 0.4 rad.
TASKS = {
    "beside": RelationTask("beside", "triangle_block", "half_circle_block",
                           demonstrated_triangle_pose((0.0, 0.0, 0.0)), False,
                           (0.62, 0.08, 0.35), (0.5, -0.14, 1.9)),
    "on_top": RelationTask("on_top", "screw_nut", "half_circle_block",
                           (0.0, 0.0225 - 0.045 * 4 / (3 * np.pi), 0.4), True,
                           (0.66, 0.05, -0.6), (0.5, -0.12, 0.3)),
}


def _task(task: str | RelationTask) -> RelationTask:
    if isinstance(task, RelationTask):
        return task
    if task not in TASKS:
        raise ValueError(f"unknown relation task {task!r} (known: {', '.join(TASKS)})")
    return TASKS[task]


def _compose(pose, relative) -> tuple[float, float, float]:
    """The pose ``relative`` (x, y, yaw) in the frame of ``pose``, in table coordinates."""
    p = np.asarray(pose[:2]) + _rotate(pose[2], np.asarray(relative[:2]))
    yaw = pose[2] + relative[2]
    return float(p[0]), float(p[1]), float(np.arctan2(np.sin(yaw), np.cos(yaw)))


@dataclass
class Demonstration:
    relation: Relation
    before: np.ndarray
    after: np.ndarray
    hull: np.ndarray
    closing_images: list[np.ndarray]
    truth_relative: tuple[float, float, float]  # grasped in target frame, from ground truth
    recognitions_after: list = field(default_factory=list)
    task: str = "beside"
    truth_z: float = 0.0  # grasped above target, from ground truth (m)


def demonstrate(library: ModelLibrary, calibration: PlaneCalibration,
                camera_size: int | None = None, task: str | RelationTask = "beside",
                ) -> Demonstration:
    """The scripted operator performs ``task`` (see :data:`TASKS`); the vision system
    computes the relation triple from the images alone (§1.5–1.6)."""
    task = _task(task)
    scenario = overhead_scenario(camera_size, [
        _scene_object(task.target, task.target, task.target_pose),
        _scene_object(task.grasped, task.grasped, task.grasped_start),
    ])
    q0 = np.asarray(scenario.q0)
    # The operator knows where he put the object and where he wants it.
    goal = _compose(task.target_pose, task.relative)
    start = task.grasped_start
    grasp = plan_parallel_grasp(_placed_outline(task.grasped, start))
    d = goal[2] - start[2]
    place_xy = np.asarray(goal[:2]) + _rotate(d, grasp.center - np.asarray(start[:2]))
    lift = OBJECT_HEIGHT if task.on_top else 0.0
    plan = plan_pick_and_place(q0, (*grasp.center, grasp.yaw), (*place_xy, grasp.yaw + d),
                               grasp_height=GRASP_HEIGHT, place_height=GRASP_HEIGHT + lift,
                               opening=OPENING, close_to=grasp.width - SQUEEZE,
                               release_to=grasp.width + SQUEEZE)
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", build_station(scenario))
    grey = builder.AddNamedSystem("grey", GreyCamera())
    recorder = builder.AddNamedSystem("recorder", ImageRecorder([0.2, plan.duration - 0.05]))
    detector = builder.AddNamedSystem("grasped_object_detector", GraspedObjectDetector())
    q_src = builder.AddNamedSystem("operator_q", TrajectorySource(plan.q_trajectory()))
    g_src = builder.AddNamedSystem("operator_g", TrajectorySource(plan.gripper_trajectory()))
    builder.Connect(q_src.get_output_port(), station.GetInputPort("rx90.position"))
    builder.Connect(g_src.get_output_port(), station.GetInputPort("gripper.position"))
    builder.Connect(station.GetOutputPort("overhead.rgba"), grey.get_input_port())
    builder.Connect(grey.get_output_port(), recorder.get_input_port())
    builder.Connect(grey.get_output_port(), detector.GetInputPort("grey_image"))
    builder.Connect(station.GetOutputPort("gripper.state"), detector.GetInputPort("gripper.state"))
    builder.Connect(station.GetOutputPort("rx90.state"), detector.GetInputPort("rx90.state"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(plan.duration + 0.05)
    context = simulator.get_context()
    (_, before), (_, after) = recorder.get_output_port().Eval(
        recorder.GetMyContextFromRoot(context))
    record = detector.GetOutputPort("grasp_record").Eval(detector.GetMyContextFromRoot(context))
    truth = _relative_truth(station, context, task.grasped, task.target)
    truth_z = _height_above(station, context, task.grasped, task.target)

    # ---- the vision system's part: nothing below reads the scenario, the task or the plant.
    relation, rec_after = learn_from_images(library, calibration, before, after, record)
    return Demonstration(relation, before, after, record.hull.hull, record.images, truth,
                         rec_after, task.name, truth_z)


def learn_from_images(library: ModelLibrary, calibration: PlaneCalibration,
                      before: np.ndarray, after: np.ndarray, record) -> tuple[Relation, list]:
    """The relation triple (eq. 7) from the images before and after a demonstration and what
    the GraspedObjectDetector saw (the gripper hull, the arm's joints at grasp and release).

    The z offset is the TCP height at release minus at grasp (the robot's own joint angles,
    through its kinematics); above 5 mm the grasped object was put on another one, and it is
    looked for lying on an object in the image after (:mod:`kiel_drake.vision.stacked`), its
    pose mapped to the table with the calibration's height model. Returns the relation and
    the recognitions of the image after (those lying on another object included).
    """
    rec_before = recognise_image(before, library)
    if record.hull is None or not record.hull.found:
        raise RuntimeError("demonstration: no gripper motion seen while closing")
    index = grasped_object_index(record.hull.hull, [r.object.polygon for r in rec_before],
                                 before.shape)
    if index is None or not rec_before[index].accepted:
        raise RuntimeError("demonstration: the grasped object was not found")
    grasped_model = rec_before[index].model
    z = 0.0
    if record.q_grasp is not None and record.q_release is not None:
        z = float(tcp_from_flange(forward_kinematics(record.q_release)).translation()[2]
                  - tcp_from_flange(forward_kinematics(record.q_grasp)).translation()[2])
        z = z if abs(z) > 0.005 else 0.0  # below 5 mm: side by side
    stacked = extract_stacked_objects(after)
    rec_after = recognise([s.object for s in stacked], library)
    heights = [0.0 if s.support is None else z for s in stacked]
    poses_after = table_poses(rec_after, library, calibration, heights)
    candidates = [i for i, r in enumerate(rec_after) if r.model == grasped_model
                  and poses_after[i] is not None and (stacked[i].support is not None) == (z > 0)]
    if not candidates:
        where = "lying on another object" if z > 0 else "on the table"
        raise RuntimeError(f"demonstration: the {grasped_model} is not in view {where} "
                           "afterwards")
    moved = max(candidates, key=lambda i: np.linalg.norm(
        rec_after[i].centroid - rec_before[index].centroid))
    if z > 0:
        target = stacked[moved].support
        if poses_after[target] is None:
            raise RuntimeError(f"demonstration: the {grasped_model} lies on an object that is "
                               "not recognised")
    else:
        others = [i for i, p in enumerate(poses_after) if p is not None and i != moved
                  and stacked[i].support is None]
        if not others:
            raise RuntimeError("demonstration: no target object beside the grasped one")
        target = min(others, key=lambda i: np.linalg.norm(poses_after[i].center
                                                          - poses_after[moved].center))
    relation = learn_relation(grasped_model, rec_after[target].model, poses_after[moved],
                              poses_after[target], z)
    return relation, rec_after


def _relative_truth(station, context, grasped: str, target: str) -> tuple[float, float, float]:
    """Ground truth (for measuring only): pose of ``grasped`` in ``target``'s frame."""
    plant = station_plant(station)
    poses = station.GetOutputPort("body_poses").Eval(station.GetMyContextFromRoot(context))
    X_g = poses[int(plant.GetBodyByName(grasped).index())]
    X_t = poses[int(plant.GetBodyByName(target).index())]
    X_tg = X_t.inverse() @ X_g
    return float(X_tg.translation()[0]), float(X_tg.translation()[1]), yaw_of(X_tg)


def _height_above(station, context, upper: str, lower: str) -> float:
    """Ground truth (for measuring only): how much higher ``upper`` lies than ``lower``."""
    plant = station_plant(station)
    poses = station.GetOutputPort("body_poses").Eval(station.GetMyContextFromRoot(context))
    return float(poses[int(plant.GetBodyByName(upper).index())].translation()[2]
                 - poses[int(plant.GetBodyByName(lower).index())].translation()[2])


# --------------------------------------------------------------------------- 4. application
def _radius(shape: str) -> float:
    return float(np.linalg.norm(_outline(shape), axis=1).max())


def random_scene(seed: int, truth_relative: tuple[float, float, float],
                 distractors: list[str] | None = None, task: str | RelationTask = "beside",
                 ) -> list[SceneObject]:
    """``task``'s target and grasped object at random poses plus distractors, the place
    where the relation is restored free (for ``on_top``: the target itself)."""
    task = _task(task)
    rng = np.random.default_rng(seed)
    distractors = DISTRACTORS if distractors is None else distractors
    for _ in range(5000):
        t = (rng.uniform(*VIEW_X), rng.uniform(*VIEW_Y), rng.uniform(-np.pi, np.pi))
        goal = np.asarray(t[:2]) + _rotate(t[2], np.asarray(truth_relative[:2]))
        if not (VIEW_X[0] + 0.03 < goal[0] < VIEW_X[1] - 0.03
                and VIEW_Y[0] + 0.03 < goal[1] < VIEW_Y[1] - 0.03):
            continue
        discs = [(np.asarray(t[:2]), _radius(task.target))]
        if not task.on_top:
            discs.append((goal, _radius(task.grasped)))
        placed = [(task.target, task.target, t)]
        ok = True
        for name in [task.grasped, *distractors]:
            for _ in range(200):
                p = (rng.uniform(*VIEW_X), rng.uniform(*VIEW_Y), rng.uniform(-np.pi, np.pi))
                r = _radius(name)
                if all(np.linalg.norm(np.asarray(p[:2]) - c) > r + rc + 0.045
                       for c, rc in discs):
                    discs.append((np.asarray(p[:2]), r))
                    placed.append((name, name, p))
                    break
            else:
                ok = False
                break
        if ok:
            return [_scene_object(n, s, p) for n, s, p in placed]
    raise RuntimeError(f"seed {seed}: no free random scene found")


def symmetry_order(outline: np.ndarray, tolerance: float = 1e-4) -> int:
    """Largest n ≤ 12 such that turning ``outline`` (centred on its centre of area) by
    2π/n maps its vertices onto themselves (6 for the hexagonal nut, 1 for most shapes)."""
    p = np.asarray(outline, dtype=float)
    for n in range(12, 1, -1):
        q = _rotate(2 * np.pi / n, p.T).T
        if np.all(np.min(np.linalg.norm(q[:, None] - p[None], axis=2), axis=1) < tolerance):
            return n
    return 1


@dataclass
class ArrangeResult:
    """One application trial, measured from ground truth."""

    seed: int
    ok: bool
    message: str
    position_error_mm: float
    rotation_error_deg: float
    picked: str | None
    distractor_picked: bool
    grasp_ok: bool | None
    before: np.ndarray
    after: np.ndarray
    arrangement: object
    sim_time: float
    wall_time: float
    grasp_record: object = None
    task: str = "beside"
    height_error_mm: float = float("nan")  # grasped above target vs demonstrated (on_top)
    grasp_checked_by: str | None = None  # "hull" (camera) or "fingers" (the arm hid them)


def apply_relation(library: ModelLibrary, calibration: PlaneCalibration, relations: RelationSet,
                   objects: list[SceneObject], truth_relative: tuple[float, float, float],
                   *, seed: int = 0, camera_size: int | None = None, meshcat=None,
                   task: str | RelationTask = "beside", truth_z: float = 0.0
                   ) -> ArrangeResult:
    """The closed loop of the application phase on a scene; measures the restored relation
    of ``task``'s two objects against the demonstrated ``truth_relative`` (and, on top,
    ``truth_z``), rotation modulo the grasped object's symmetry."""
    task = _task(task)
    scenario = overhead_scenario(camera_size, objects)
    q0 = np.asarray(scenario.q0)
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", build_station(scenario, meshcat=meshcat))
    grey = builder.AddNamedSystem("grey", GreyCamera())
    from kiel_drake.systems.recognition import ObjectExtractor, Recogniser

    extractor = builder.AddNamedSystem("object_extractor", ObjectExtractor())
    recogniser = builder.AddNamedSystem("recogniser", Recogniser(library))
    planner = builder.AddNamedSystem("relation_planner",
                                     RelationPlanner(library, relations, calibration))
    detector = builder.AddNamedSystem("grasped_object_detector", GraspedObjectDetector())
    sequencer = builder.AddNamedSystem("task_sequencer", TaskSequencer(
        q0, grasp_height=GRASP_HEIGHT, opening=OPENING))
    recorder = builder.AddNamedSystem("recorder", ImageRecorder([0.2]))
    builder.Connect(station.GetOutputPort("overhead.rgba"), grey.get_input_port())
    builder.Connect(grey.get_output_port(), extractor.GetInputPort("grey_image"))
    builder.Connect(grey.get_output_port(), recorder.get_input_port())
    builder.Connect(extractor.GetOutputPort("objects"), recogniser.GetInputPort("objects"))
    builder.Connect(recogniser.GetOutputPort("recognitions"),
                    planner.GetInputPort("recognitions"))
    builder.Connect(planner.GetOutputPort("arrangement"), sequencer.GetInputPort("arrangement"))
    builder.Connect(grey.get_output_port(), detector.GetInputPort("grey_image"))
    builder.Connect(station.GetOutputPort("gripper.state"), detector.GetInputPort("gripper.state"))
    builder.Connect(station.GetOutputPort("rx90.state"), detector.GetInputPort("rx90.state"))
    builder.Connect(detector.GetOutputPort("grasp_record"), sequencer.GetInputPort("grasp_record"))
    builder.Connect(sequencer.GetOutputPort("rx90.position"), station.GetInputPort("rx90.position"))
    builder.Connect(sequencer.GetOutputPort("gripper.position"),
                    station.GetInputPort("gripper.position"))
    diagram = builder.Build()
    diagram.set_name("arrange")
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    seq_context = sequencer.GetMyContextFromRoot(context)
    wall = time.perf_counter()
    simulator.AdvanceTo(0.5)
    status = sequencer.GetOutputPort("status").Eval(seq_context)
    while status.phase == "execute":
        simulator.AdvanceTo(context.get_time() + 1.0)
        status = sequencer.GetOutputPort("status").Eval(seq_context)
    simulator.AdvanceTo(context.get_time() + 0.3)
    wall = time.perf_counter() - wall
    status = sequencer.GetOutputPort("status").Eval(seq_context)
    before = recorder.get_output_port().Eval(recorder.GetMyContextFromRoot(context))[0][1]
    after = grey.get_output_port().Eval(grey.GetMyContextFromRoot(context)).copy()
    arrangement = status.arrangement
    picked = None
    if arrangement is not None and arrangement.ok:
        picked = arrangement.recognitions[arrangement.grasped_index].model
    # ---- measuring only: ground truth of the restored relation.
    names = {o.name for o in objects}
    position_error = rotation_error = height_error = float("nan")
    if {task.grasped, task.target} <= names:
        relative = _relative_truth(station, context, task.grasped, task.target)
        position_error = float(np.hypot(relative[0] - truth_relative[0],
                                        relative[1] - truth_relative[1])) * 1000
        period = 2 * np.pi / symmetry_order(_outline(task.grasped))
        d = (relative[2] - truth_relative[2] + period / 2) % period - period / 2
        rotation_error = abs(float(np.degrees(d)))
        height_error = abs(_height_above(station, context, task.grasped, task.target)
                           - truth_z) * 1000
    moved = _moved_objects(station, context, objects)
    distractor_picked = any(name in moved for name in DISTRACTORS)
    ok = bool(status.phase == "done" and arrangement is not None and arrangement.ok
              and status.grasp_ok and not distractor_picked
              and (not np.isfinite(height_error) or height_error < 3.0))
    record = detector.GetOutputPort("grasp_record").Eval(detector.GetMyContextFromRoot(context))
    return ArrangeResult(seed, ok, status.message, position_error, rotation_error, picked,
                         distractor_picked, status.grasp_ok, before, after, arrangement,
                         context.get_time(), wall, record, task.name, height_error,
                         status.grasp_checked_by)


def _moved_objects(station, context, objects: list[SceneObject]) -> set[str]:
    plant = station_plant(station)
    poses = station.GetOutputPort("body_poses").Eval(station.GetMyContextFromRoot(context))
    moved = set()
    for obj in objects:
        p = poses[int(plant.GetBodyByName(obj.name).index())].translation()
        if np.hypot(p[0] - obj.pose[0], p[1] - obj.pose[1]) > 0.01:
            moved.add(obj.name)
    return moved


# --------------------------------------------------------------------------- knowledge
@dataclass
class ArrangeSetup:
    library: ModelLibrary
    calibration: PlaneCalibration
    relations: RelationSet
    demonstration: Demonstration | None  # the first of ``demonstrations`` (Fig. 4's)
    calibration_rows: list[dict]
    model_images: dict
    demonstrations: dict[str, Demonstration] = field(default_factory=dict)


def prepare(knowledge: Path, camera_size: int | None = None, reuse: bool = True,
            log=print, demonstrate_always: bool = False,
            tasks: tuple[str, ...] = ("beside", "on_top")) -> ArrangeSetup:
    """Modelling, calibration and the demonstrations of ``tasks``, each loaded from
    ``knowledge`` if saved.

    A saved file that cannot be read raises ``StoreError`` and is left as it is; a saved
    calibration without the height model (an older file) gets it added. With
    ``demonstrate_always`` the demonstrations are repeated (each relation added to the saved
    set, replacing a nearly equal older one) so that their ground truth is at hand for
    measuring.
    """
    knowledge = Path(knowledge)
    lib_path = knowledge / "models.json"
    cal_path = knowledge / "plane_calibration.json"
    rel_path = knowledge / "relations.json"
    images: dict = {}
    if reuse and lib_path.exists():
        library = ModelLibrary.load(lib_path)
        log(f"models loaded from {lib_path}")
    else:
        library, images = build_models(camera_size)
        library.save(lib_path)
        log(f"modelling: {len(library)} models from images, saved to {lib_path}")
    rows: list[dict] = []
    if reuse and cal_path.exists():
        calibration = PlaneCalibration.load(cal_path)
        log(f"calibration loaded from {cal_path}")
        if calibration.camera is None:
            calibration, rows = calibrate_height(library, calibration, camera_size)
            calibration.save(cal_path)
            log(f"height model added: camera centre {_camera_text(calibration)}, saved to "
                f"{cal_path}")
    else:
        calibration, rows = calibrate(library, camera_size)
        calibration.save(cal_path)
        log(f"calibration: {calibration.n_points} placements, rms {calibration.rms_error_m*1e3:.2f}"
            f" mm ({calibration.reprojection_error_px:.2f} px); height model from "
            f"{calibration.height_n_points} stacked placements, rms "
            f"{calibration.height_rms_error_m * 1e3:.2f} mm, camera centre "
            f"{_camera_text(calibration)}; saved to {cal_path}")
    demonstrations: dict[str, Demonstration] = {}
    if reuse and rel_path.exists() and not demonstrate_always:
        relations = RelationSet.load(rel_path)
        log(f"relations loaded from {rel_path}")
    else:
        relations = RelationSet.load(rel_path) if rel_path.exists() else RelationSet()
        for name in tasks:
            demo = demonstrate(library, calibration, camera_size, task=name)
            demonstrations[name] = demo
            relations = RelationSet([r for r in relations.relations
                                     if not _same_relation(r, demo.relation)] + [demo.relation])
            r = demo.relation
            log(f"demonstration {name}: learned ({r.grasped}, R=(phi={np.degrees(r.phi):.1f} "
                f"deg, z={r.z * 1000:.1f} mm, v=({r.v[0]:.4f}, {r.v[1]:.4f})), {r.target})")
        relations.save(rel_path)
        log(f"{len(relations)} relation(s) saved to {rel_path}")
    first = next(iter(demonstrations.values()), None)
    return ArrangeSetup(library, calibration, relations, first, rows, images, demonstrations)


def _camera_text(calibration: PlaneCalibration) -> str:
    c = calibration.camera
    return f"({c[0]:.3f}, {c[1]:.3f}) m, {c[2]:.3f} m above the objects' top plane"


def _same_relation(a: Relation, b: Relation) -> bool:
    """Two triples of the same models and (nearly) the same R: the newer replaces the older."""
    return (a.grasped == b.grasped and a.target == b.target and abs(a.z - b.z) < 1e-3
            and abs(np.sin(a.phi - b.phi)) < 0.02 and np.linalg.norm(a.v - b.v) < 0.01)


def draw_scene(image: np.ndarray, recognitions, hull: np.ndarray | None = None) -> np.ndarray:
    """Overhead image with contours, recognised labels and the gripper hull drawn."""
    canvas = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    labelled: list[np.ndarray] = []
    for r in recognitions:
        colour = (60, 200, 60) if r.accepted else (60, 60, 220)
        cv2.polylines(canvas, [np.round(r.object.polygon).astype(np.int32)], True, colour, 1)
        label = r.model if r.accepted else "?"
        u, v = (int(c) for c in r.centroid)
        if any(np.hypot(u - a, v - b) < 12 for a, b in labelled):  # one on top of another
            v = int(r.object.polygon[:, 1].max()) + 12
        labelled.append(np.array([u, v]))
        cv2.putText(canvas, label, (u - 30, v), cv2.FONT_HERSHEY_SIMPLEX, 0.35, colour, 1)
    if hull is not None and len(hull) >= 3:
        cv2.polylines(canvas, [np.round(hull).astype(np.int32)], True, (0, 200, 255), 1)
    return canvas
