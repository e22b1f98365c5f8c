"""The application phase of chapter 1 (§1.6, eq. 8–9, Fig. 5) as one closed loop, built once
and reset per trial.

One Diagram: overhead camera → GreyCamera [→ CameraFaults] → ObjectExtractor → Recogniser
→ RelationPlanner → TaskSequencer → station; the GraspedObjectDetector (§1.5) watches the
closing gripper and the sequencer checks the grasp with it; a FrameMonitor judges the
frames a decision may use (dropped, frozen, brightness jump: no decision is taken on it,
issue 18): the sequencer's ``camera_wanted`` says which, so the camera (rendered 2× and
averaged down, ``camera_supersample``) renders 19 frames of a 9.8 s trial, not 98 (a
faulty camera's CameraFaults keeps only the frames looked at, too), and the render engine is
in the Context only while frames may be read (:meth:`ArrangeLoop._camera_when_wanted`: the
scene's perception geometries are not moved at every physics step, 12 % less CPU a trial,
the same trials); the RelationChecker
looks at the result with the arm back home, and the sequencer declares success only when
the camera sees the relation restored. Where the objects are comes
only from the camera (the arm waits at its home pose, out of view, while the image is
taken). The objects are free bodies of a fixed pool (every object of the scenario); a
trial puts its scene's objects at their poses in the Context and leaves the others parked
5 m below the table (out of view, touching nothing), so that trial after trial runs
without rebuilding the diagram. Every object is held still (locked) once it has settled
until the robot, or a moving object (the carried part), comes near it
(:class:`~kiel_drake.robot.resting.RestingBodies`): the distractors far from the robot's
path cost no contact at all.

Ground truth (``body_poses``) is read only to measure the restored relation
(:mod:`.measurement`).
"""

from __future__ import annotations

import functools
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from kiel_drake.behaviors.arrange.knowledge import ArrangeKnowledge
from kiel_drake.behaviors.arrange.measurement import (
    HEIGHT_MM,
    POSITION_MM,
    ROTATION_DEG,
    body_poses,
    moved_objects,
    relation_errors,
)
from kiel_drake.behaviors.arrange.scenario import ArrangeScenario
from kiel_drake.behaviors.arrange.scene import RelationSpec, scene_object
from kiel_drake.behaviors.arrange.snapshots import parked, supersampled_overhead
from kiel_drake.planning.geometry import relative_pose
from kiel_drake.planning.grasp import FingerPlates
from kiel_drake.robot.resting import WAKE_CHECK, RestingBodies
from kiel_drake.robot.scenario_edit import with_objects
from kiel_drake.robot.station import Renderers, build_station, station_plant
from kiel_drake.systems.arrange import (
    Arrangement,
    GraspedObjectDetector,
    GraspRecord,
    RelationChecker,
    RelationPlanner,
    SequencerStatus,
    TaskSequencer,
)
from kiel_drake.systems.camera import (
    FAULT_FRAMES_PER_SEED,
    CameraFaults,
    FaultState,
    ImageRecorder,
)
from kiel_drake.systems.frames import FrameMonitor
from kiel_drake.systems.recognition import ObjectExtractor, Recogniser

__all__ = ["ArrangeResult", "ArrangeLoop", "TIME_LIMIT"]

Pose2 = tuple[float, float, float]
#: A trial gives up after this many simulated seconds.
TIME_LIMIT = 40.0
#: When the image "before" is kept (s): the arm is at home, out of view.
BEFORE_TIME = 0.2


@dataclass(frozen=True, kw_only=True)
class ArrangeResult:
    """One application trial: what the robot did and said, measured from ground truth."""

    #: The trial's seed (it chose the random scene) and the scene's name.
    seed: int
    scene: str
    #: The relation the scene was made for (its ground truth is the reference).
    relation: str
    #: The sequencer's account: the planner's message, the grasp check, why it stopped.
    message: str
    #: The sequencer's last phase (``done``, ``idle`` after a refusal, ``stopped`` after a
    #: declared failure, ``execute`` when the time ran out).
    phase: str
    #: Model picked (None when the robot did not act) and whether a distractor was moved.
    picked: str | None
    distractor_picked: bool
    #: The grasp check (§1.5): its verdict and how (``hull`` or ``fingers``).
    grasp_ok: bool | None
    grasp_checked_by: str | None
    #: What the robot declared: it restored the relation (its own checks, from its camera),
    #: and how far from restored the camera saw the relation afterwards (NaN: not looked).
    declared_success: bool
    seen_position_mm: float
    seen_rotation_deg: float
    #: Implausible camera frames a decision waited through.
    skipped_frames: int
    #: The restored relation against the demonstrated one, from ground truth.
    position_error_mm: float
    rotation_error_deg: float
    height_error_mm: float
    #: The restored relation against the learned one (the relative pose the vision system
    #: measured in the demonstration), from ground truth: what success is judged on.
    placement_error_mm: float
    placement_rotation_deg: float
    #: Where the scene's objects were put and their final ground-truth poses (x, y, yaw),
    #: and heights (m) above the table; for measuring only.
    placed: dict[str, Pose2]
    final_poses: dict[str, Pose2]
    final_heights: dict[str, float]
    #: Overhead images before and after, the planner's answer, the detector's record.
    before: np.ndarray
    after: np.ndarray
    arrangement: Arrangement | None
    grasp_record: GraspRecord | None
    sim_time: float
    wall_time: float

    @property
    def reason(self) -> str:
        """Why the trial failed against ground truth (``""`` when it succeeded)."""
        if self.distractor_picked:
            return "a distractor was moved"
        if self.phase != "done" or self.picked is None:
            return self.message or f"stopped in phase {self.phase}"
        if not self.grasp_ok:
            return "grasp check failed"
        if not self.placement_error_mm <= POSITION_MM:
            return (f"placed {self.placement_error_mm:.2f} mm from the learned relation "
                    f"> {POSITION_MM:g} mm")
        if not self.placement_rotation_deg <= ROTATION_DEG:
            return (f"turned {self.placement_rotation_deg:.2f} deg from the learned relation "
                    f"> {ROTATION_DEG:g} deg")
        if np.isfinite(self.height_error_mm) and not self.height_error_mm <= HEIGHT_MM:
            return f"height {self.height_error_mm:.2f} mm > {HEIGHT_MM:g} mm"
        return ""

    @property
    def ok(self) -> bool:
        return self.reason == ""


class ArrangeLoop:
    """The chapter-1 application diagram for ``scenario`` and ``knowledge``, built once.

    ``meshcat`` (optional) shows every trial.
    """

    def __init__(self, scenario: ArrangeScenario, knowledge: ArrangeKnowledge, *,
                 meshcat=None) -> None:
        self.scenario, self.knowledge = scenario, knowledge
        pool = [scene_object(o, o.pose) for o in scenario.objects]
        self.station_scenario = with_objects(scenario.station,
                                             [parked(o, k) for k, o in enumerate(pool)])
        st = self.station_scenario
        g = scenario.gripper
        q0 = np.asarray(st.q0, float)
        camera = st.cameras[0]
        rendered, grey = supersampled_overhead(st, scenario.camera_supersample)
        builder = DiagramBuilder()
        self._station = builder.AddNamedSystem("station",
                                               build_station(rendered, meshcat=meshcat))
        self._grey = builder.AddNamedSystem("grey", grey)
        image_port = self._grey.get_output_port()
        self._faults = None
        faults = scenario.camera_faults
        if faults.active:
            self._faults = builder.AddNamedSystem("camera_faults", CameraFaults(
                faults.spec(), period=1.0 / camera.fps, seed=0))
            builder.Connect(image_port, self._faults.GetInputPort("grey_image"))
            image_port = self._faults.GetOutputPort("grey_image")
        # A noisy camera's frozen frames are identical to the previous one; a noise-free
        # camera on a still scene gives identical frames legitimately (faults.noise is the
        # camera's sensor noise).
        monitor = self._monitor = builder.AddNamedSystem("frame_monitor", FrameMonitor(
            period=1.0 / camera.fps, offset=0.03,
            check_frozen=faults.noise > 0 or faults.burst > 0))
        builder.Connect(image_port, monitor.GetInputPort("grey_image"))
        extractor = builder.AddNamedSystem("object_extractor",
                                           ObjectExtractor(suppress_impulses=True))
        checker = builder.AddNamedSystem("relation_checker", RelationChecker(
            knowledge.library, knowledge.relations, knowledge.calibration))
        recogniser = builder.AddNamedSystem("recogniser", Recogniser(knowledge.library))
        planner = builder.AddNamedSystem("relation_planner", RelationPlanner(
            knowledge.library, knowledge.relations, knowledge.calibration,
            max_grasp_width=g.max_width, plates=FingerPlates(opening=g.opening),
            clearance=g.clearance))
        self._detector = builder.AddNamedSystem("grasped_object_detector",
                                                GraspedObjectDetector())
        self._sequencer = builder.AddNamedSystem("task_sequencer", TaskSequencer(
            q0, grasp_height=st.table_height + g.grasp_height, opening=g.opening,
            speed=g.speed))
        self._recorder = builder.AddNamedSystem("recorder", ImageRecorder([BEFORE_TIME]))
        self._image = image_port
        builder.Connect(self._station.GetOutputPort(f"{camera.name}.rgba"),
                        self._grey.get_input_port())
        builder.Connect(image_port, extractor.GetInputPort("grey_image"))
        builder.Connect(image_port, self._recorder.get_input_port())
        builder.Connect(extractor.GetOutputPort("objects"), recogniser.GetInputPort("objects"))
        builder.Connect(recogniser.GetOutputPort("recognitions"),
                        planner.GetInputPort("recognitions"))
        builder.Connect(planner.GetOutputPort("arrangement"),
                        self._sequencer.GetInputPort("arrangement"))
        builder.Connect(image_port, self._detector.GetInputPort("grey_image"))
        builder.Connect(self._station.GetOutputPort("gripper.state"),
                        self._detector.GetInputPort("gripper.state"))
        builder.Connect(self._station.GetOutputPort("rx90.state"),
                        self._detector.GetInputPort("rx90.state"))
        builder.Connect(self._detector.GetOutputPort("grasp_record"),
                        self._sequencer.GetInputPort("grasp_record"))
        builder.Connect(image_port, checker.get_input_port())
        builder.Connect(checker.GetOutputPort("relation_check"),
                        self._sequencer.GetInputPort("relation_check"))
        for system in (self._detector, self._sequencer):
            builder.Connect(monitor.GetOutputPort("frame_ok"), system.GetInputPort("frame_ok"))
        # only the frames a decision may use are looked at, so only those are rendered
        builder.Connect(self._sequencer.GetOutputPort("camera_wanted"),
                        monitor.GetInputPort("watch"))
        if self._faults is not None:  # it keeps (and renders) only the frames looked at
            builder.Connect(monitor.GetOutputPort("looked"), self._faults.GetInputPort("watch"))
        for port in ("rx90.position", "gripper.position"):
            builder.Connect(self._sequencer.GetOutputPort(port),
                            self._station.GetInputPort(port))
        self.diagram = builder.Build()
        self.diagram.set_name("arrange")
        self._simulator = Simulator(self.diagram)
        self._plant = station_plant(self._station)
        self._renderers = Renderers(self._station, list(rendered.cameras))
        self._bodies = {o.name: self._plant.GetBodyByName(o.name) for o in scenario.objects}
        self._models = {name: self._plant.GetModelInstanceName(body.model_instance())
                        for name, body in self._bodies.items()}
        # objects at rest far from the robot are held (robot/resting.py)
        self._resting = RestingBodies(self._station, self._plant, self._models.values())

    def _status(self, context) -> SequencerStatus:
        return self._sequencer.GetOutputPort("status").Eval(
            self._sequencer.GetMyContextFromRoot(context))

    def run(self, placed: Sequence[tuple[str, Sequence[float]]], relation: RelationSpec, *,
            seed: int = 0, scene: str = "", start_time: float = 0.0) -> ArrangeResult:
        """One trial from a reset Context starting at ``start_time``: the objects ``placed``
        (name, pose) on the table, the others parked; measured against ``relation``'s
        demonstrated ground truth."""
        placed = [(name, tuple(float(v) for v in pose)) for name, pose in placed]
        unknown = [n for n, _ in placed if n not in self._bodies]
        if unknown:
            raise ValueError(f"objects {unknown} are not in the scenario's objects")
        context = self._simulator.get_mutable_context()
        self.diagram.SetDefaultContext(context)
        context.SetTime(float(start_time))
        plant_context = self._plant.GetMyMutableContextFromRoot(context)
        table = self.station_scenario.table_height
        for name, (x, y, yaw) in placed:
            self._plant.SetFreeBodyPose(plant_context, self._bodies[name], RigidTransform(
                RollPitchYaw(0.0, 0.0, yaw), [x, y, table]))
        self._sequencer.set_start_time(self._sequencer.GetMyMutableContextFromRoot(context),
                                       float(start_time))
        if self._faults is not None:
            # Each trial's faults hit other frames: the camera's frame counter (its only
            # state) starts at a number of the seed's.
            self._faults.GetMyMutableContextFromRoot(context).get_mutable_abstract_state(
                0).set_value(FaultState(frame=FAULT_FRAMES_PER_SEED * int(seed)))
        # the parked objects held still; those on the table once they have settled, until
        # something comes near them
        on_table = [self._models[name] for name, _ in placed]
        self._resting.start()
        self._resting.hold(context, [m for m in self._models.values() if m not in on_table])
        self._simulator.Initialize()

        wall = time.perf_counter()
        advance = functools.partial(self._resting.advance, self._simulator, on_table,
                                    between=self._camera_when_wanted)
        advance(start_time + 0.5)
        status = self._status(context)
        while (status.phase in ("settle", "execute", "verify")
               and context.get_time() < start_time + TIME_LIMIT):
            advance(context.get_time() + 1.0)
            status = self._status(context)
        advance(context.get_time() + 0.3)
        self._renderers.on(context)
        wall = time.perf_counter() - wall
        status = self._status(context)
        shots = self._recorder.get_output_port().Eval(
            self._recorder.GetMyContextFromRoot(context))
        before = shots[0][1] if shots else np.zeros((1, 1), np.uint8)
        after = self._image.Eval(self._faults_context(context)).copy()
        arrangement = status.arrangement
        picked = None
        if arrangement is not None and arrangement.ok and status.plan is not None:
            picked = arrangement.recognitions[arrangement.grasped_index].model
        record = self._detector.GetOutputPort("grasp_record").Eval(
            self._detector.GetMyContextFromRoot(context))

        # ---- measuring only: ground truth of the restored relation.
        names = [n for n, _ in placed]
        final = body_poses(self._station, self._station.GetMyContextFromRoot(context), names)
        truth = self.knowledge.truths[relation.name]
        position = rotation = height = placement = placement_rotation = float("nan")
        if {relation.grasped, relation.target} <= set(names):
            relative = relative_pose(final[relation.target][0], final[relation.grasped][0])
            dz = final[relation.grasped][1] - final[relation.target][1]
            outline_g = self.scenario.object(relation.grasped).outline_m()
            position, rotation, height = relation_errors(relative, truth.relative, outline_g,
                                                         dz, truth.z)
            placement, placement_rotation, _ = relation_errors(
                relative, truth.learned_relative, outline_g)
        moved = moved_objects(dict(placed), final)
        distractors = {o.name for o in self.scenario.objects if o.role == "distractor"}
        declared = status.declared_success
        return ArrangeResult(
            seed=int(seed), scene=scene, relation=relation.name, message=status.message,
            phase=status.phase, picked=picked, distractor_picked=bool(moved & distractors),
            grasp_ok=status.grasp_ok, grasp_checked_by=status.grasp_checked_by,
            declared_success=declared, seen_position_mm=status.seen_position_mm,
            seen_rotation_deg=status.seen_rotation_deg, skipped_frames=status.skipped_frames,
            position_error_mm=position,
            rotation_error_deg=rotation, height_error_mm=height, placement_error_mm=placement,
            placement_rotation_deg=placement_rotation, placed=dict(placed),
            final_poses={n: p for n, (p, _) in final.items()},
            final_heights={n: z - table for n, (_, z) in final.items()},
            before=before, after=after, arrangement=arrangement, grasp_record=record,
            sim_time=context.get_time() - start_time, wall_time=wall)

    def _camera_when_wanted(self, root_context) -> None:
        """The render engine in the Context only while a frame may be read.

        Called every :data:`~kiel_drake.robot.resting.WAKE_CHECK` (50 ms) of simulated time
        between the steps. The sequencer's ``camera_wanted`` (which the FrameMonitor's reads
        follow) can turn True only with the clock between two of its updates, and the other
        systems that read frames do so while it is True; so the engine is put back when it
        is wanted within the next check and a margin (with camera faults also while the
        FrameMonitor has just looked: the CameraFaults stage keeps that frame at the next
        0.1 s), and is absent otherwise (SceneGraph
        not moving the scene's perception geometries at every step). A frame asked for
        without it raises (no silent blank image).
        """
        context = self._sequencer.GetMyContextFromRoot(root_context)
        wanted = self._sequencer.camera_wanted_within(context, WAKE_CHECK + 0.02)
        if self._faults is not None and not wanted:
            # a faulty camera keeps the frame at the next 0.1 s after the monitor looked
            wanted = bool(self._monitor.GetOutputPort("looked").Eval(
                self._monitor.GetMyContextFromRoot(root_context)))
        (self._renderers.on if wanted else self._renderers.off)(root_context)

    def _faults_context(self, context):
        system = self._image.get_system()
        return system.GetMyContextFromRoot(context)
