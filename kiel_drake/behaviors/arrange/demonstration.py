"""The demonstration (report §1.5–1.6, Fig. 4): a scripted operator, standing in for the
robot's control panel, grasps one object and puts it in relation to another; the vision
system alone — images before, two images while the gripper closes (§1.5), the image
after, and the arm's own joint angles at grasp and release — computes and stores the triple
(O_g, R, O_t) of eq. 7.

The operator knows where he put the objects (the scenario); nothing in
:func:`learn_from_images` reads the scenario, the relation or the plant. Ground truth of
the demonstrated relation (``truth_relative``, ``truth_z``) is read from the plant only to
measure the restored relation later.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource

from kiel_drake.behaviors.arrange.measurement import (
    height_above,
    learned_relative_pose,
    relative_truth,
)
from kiel_drake.behaviors.arrange.scenario import ArrangeScenario
from kiel_drake.behaviors.arrange.scene import RelationSpec, scene_object
from kiel_drake.behaviors.arrange.snapshots import supersampled_overhead
from kiel_drake.planning.geometry import compose, placed_outline, rotate
from kiel_drake.planning.grasp import FingerPlates, plan_clear_grasp
from kiel_drake.planning.relations import PlanarPose, Relation, learn_relation
from kiel_drake.robot.kinematics import forward_kinematics
from kiel_drake.robot.motion import plan_pick_and_place, tcp_from_flange
from kiel_drake.robot.scenario_edit import with_objects
from kiel_drake.robot.station import build_station
from kiel_drake.systems.arrange import SQUEEZE, GraspedObjectDetector, GraspRecord, table_poses
from kiel_drake.systems.camera import ImageRecorder
from kiel_drake.vision.contours import extract_objects
from kiel_drake.vision.grasped import grasped_object_index
from kiel_drake.vision.plane import PlaneCalibration
from kiel_drake.vision.recognition import ModelLibrary, Recognition, recognise
from kiel_drake.vision.stacked import extract_stacked_objects

__all__ = ["Demonstration", "DemonstrationError", "demonstrate", "learn_from_images"]


class DemonstrationError(RuntimeError):
    """The vision system could not learn the relation from the demonstration's images."""


@dataclass(frozen=True, kw_only=True)
class Demonstration:
    """One demonstration: the learned triple, the images, and its ground truth."""

    #: Name of the relation in the scenario.
    name: str
    #: The triple learned from the images (eq. 7).
    relation: Relation
    #: Overhead images before and after the demonstration.
    before: np.ndarray
    after: np.ndarray
    #: The gripper hull (image px) of §1.5 and the two closing images it came from.
    hull: np.ndarray
    closing_images: list[np.ndarray]
    #: Ground truth (for measuring only): the grasped object's pose in the target's frame
    #: (x, y, yaw) and how much higher it lies (m).
    truth_relative: tuple[float, float, float]
    truth_z: float
    #: The same relative pose as the vision system measured it (what the triple encodes;
    #: converted to the body frames with the objects' outlines, for measuring only).
    learned_relative: tuple[float, float, float]
    #: Recognitions of the image after (objects lying on others included).
    recognitions_after: list[Recognition] = field(default_factory=list)


def demonstrate(scenario: ArrangeScenario, relation: RelationSpec, library: ModelLibrary,
                calibration: PlaneCalibration) -> Demonstration:
    """The scripted operator performs ``relation``; the vision system computes the triple
    from the images alone (§1.5–1.6)."""
    g = scenario.gripper
    grasped, target = scenario.object(relation.grasped), scenario.object(relation.target)
    poses = relation.demonstration
    station = with_objects(scenario.station, [scene_object(target, poses.target),
                                              scene_object(grasped, poses.grasped_start)])
    q0 = np.asarray(station.q0, float)
    # The operator knows where he put the object and where he wants it.
    goal = compose(poses.target, relation.relative)
    start = poses.grasped_start
    # Like the robot later, the operator takes a grasp whose finger plates stay clear of the
    # target where the object lies and where he puts it.
    turn = goal[2] - start[2]
    c, s = np.cos(turn), np.sin(turn)
    target_outline = [target.placed(poses.target)]
    grasp = plan_clear_grasp(
        placed_outline(grasped.outline_m(), start), FingerPlates(opening=g.opening),
        pick_obstacles=target_outline,
        place_obstacles=() if relation.on_top else target_outline, place_turn=turn,
        place_shift=np.asarray(goal[:2]) - np.array([[c, -s], [s, c]]) @ np.asarray(start[:2]),
        clearance=g.clearance, max_width=g.max_width, name=relation.grasped)
    place_xy = np.asarray(goal[:2]) + rotate(turn, grasp.center - np.asarray(start[:2]))
    lift = scenario.calibration.height if relation.on_top else 0.0
    z_grasp = station.table_height + g.grasp_height
    plan = plan_pick_and_place(q0, (*grasp.center, grasp.yaw), (*place_xy, grasp.yaw + turn),
                               grasp_height=z_grasp, place_height=z_grasp + lift,
                               opening=g.opening, close_to=grasp.width - SQUEEZE,
                               release_to=grasp.width + SQUEEZE, speed=g.speed)
    rendered, grey = supersampled_overhead(station, scenario.camera_supersample)
    builder = DiagramBuilder()
    st = builder.AddNamedSystem("station", build_station(rendered))
    grey = builder.AddNamedSystem("grey", grey)
    recorder = builder.AddNamedSystem("recorder", ImageRecorder([0.2, plan.duration - 0.05]))
    detector = builder.AddNamedSystem("grasped_object_detector", GraspedObjectDetector())
    q_src = builder.AddNamedSystem("operator_q", TrajectorySource(plan.q_trajectory()))
    g_src = builder.AddNamedSystem("operator_g", TrajectorySource(plan.gripper_trajectory()))
    builder.Connect(q_src.get_output_port(), st.GetInputPort("rx90.position"))
    builder.Connect(g_src.get_output_port(), st.GetInputPort("gripper.position"))
    builder.Connect(st.GetOutputPort(f"{station.cameras[0].name}.rgba"), grey.get_input_port())
    builder.Connect(grey.get_output_port(), recorder.get_input_port())
    builder.Connect(grey.get_output_port(), detector.GetInputPort("grey_image"))
    builder.Connect(st.GetOutputPort("gripper.state"), detector.GetInputPort("gripper.state"))
    builder.Connect(st.GetOutputPort("rx90.state"), detector.GetInputPort("rx90.state"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(plan.duration + 0.05)
    context = simulator.get_context()
    (_, before), (_, after) = recorder.get_output_port().Eval(
        recorder.GetMyContextFromRoot(context))
    record = detector.GetOutputPort("grasp_record").Eval(detector.GetMyContextFromRoot(context))
    st_context = st.GetMyContextFromRoot(context)
    truth = relative_truth(st, st_context, relation.grasped, relation.target)
    truth_z = height_above(st, st_context, relation.grasped, relation.target)

    # ---- the vision system's part: nothing below reads the scenario, the relation or the
    # plant.
    learned, rec_after, (pose_g, pose_t) = learn_from_images(library, calibration, before,
                                                             after, record)
    seen = learned_relative_pose(pose_g, pose_t, grasped.outline_m(), target.outline_m(),
                                 scenario.modelling_spot[2])
    return Demonstration(name=relation.name, relation=learned, before=before, after=after,
                         hull=record.hull.hull, closing_images=list(record.images),
                         truth_relative=truth, truth_z=truth_z, learned_relative=seen,
                         recognitions_after=rec_after)


def learn_from_images(library: ModelLibrary, calibration: PlaneCalibration,
                      before: np.ndarray, after: np.ndarray, record: GraspRecord
                      ) -> tuple[Relation, list[Recognition], tuple[PlanarPose, PlanarPose]]:
    """The relation triple (eq. 7) from the images before and after a demonstration and what
    the GraspedObjectDetector saw (the gripper hull, the arm's joints at grasp and release).

    The z offset is the TCP height at release minus at grasp (the robot's own joint angles,
    through its kinematics); above 5 mm the grasped object was put on another one, and it is
    looked for lying on an object in the image after (:mod:`kiel_drake.vision.stacked`), its
    pose mapped to the table with the calibration's height model. Returns the relation, the
    recognitions of the image after (those lying on another object included) and the poses
    of the grasped and the target object the relation was computed from.
    """
    rec_before = recognise(extract_objects(before), library)
    if record.hull is None or not record.hull.found:
        raise DemonstrationError("demonstration: no gripper motion seen while closing")
    index = grasped_object_index(record.hull.hull, [r.object.polygon for r in rec_before],
                                 before.shape)
    if index is None or not rec_before[index].accepted:
        raise DemonstrationError("demonstration: the grasped object was not found")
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
        raise DemonstrationError(f"demonstration: the {grasped_model} is not in view {where} "
                                 "afterwards")
    moved = max(candidates, key=lambda i: np.linalg.norm(
        rec_after[i].centroid - rec_before[index].centroid))
    if z > 0:
        target = stacked[moved].support
        if poses_after[target] is None:
            raise DemonstrationError(f"demonstration: the {grasped_model} lies on an object "
                                     "that is not recognised")
    else:
        others = [i for i, p in enumerate(poses_after) if p is not None and i != moved
                  and stacked[i].support is None]
        if not others:
            raise DemonstrationError("demonstration: no target object beside the grasped one")
        target = min(others, key=lambda i: np.linalg.norm(poses_after[i].center
                                                          - poses_after[moved].center))
    relation = learn_relation(grasped_model, rec_after[target].model, poses_after[moved],
                              poses_after[target], z)
    return relation, rec_after, (poses_after[moved], poses_after[target])
