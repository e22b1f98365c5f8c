"""The closed loop of §3.5.2, built once and reset per episode.

::

    station ─ left.rgba ──→ GreyCamera ─┐
            ─ right.rgba ─→ GreyCamera ─┴→ GripperTracker → StereoReconstructor
                                             → TrajectoryAttractor → ArmCommander → station
    ContextTrajectorySource (gripper plan) ──────────────────────────────────────→ station

The prepared motion (the grasp of the handle, or the approach of the free gripper) runs
until the hand-over time; then the attractor drives the arm from the reference point the
cameras measure, at the cameras' 10 Hz. Everything an episode changes — the spanner's and
the box's poses (free bodies, locked in place), the prepared motion, the gripper plan, the
application's orientation φ_xy and where the tracker starts — is set in the Context after
``SetDefaultContext``, so one diagram runs episode after episode and each episode is the
same as in a fresh diagram. Ground truth (the arm's joint angles, the screw angle) is
logged for measuring only.

The cameras render only a window of :data:`WINDOW` pixels around where the tracker searches
next (:class:`~kiel_drake.systems.window_camera.WindowedCamera`, the tracker's ``look_at``):
the same pixels there as the whole image, a third to a sixth of the rendering. With camera
faults the whole frames are rendered, as the tracker's gate judges whole frames.

With ``camera_faults`` (issue 18) a :class:`~kiel_drake.systems.camera.CameraFaults` stage
follows each grey camera, seeded per episode in the Context (``fault_seed``: the left
camera 2·seed, the right 2·seed + 1, independent faults). The tracker then gates every frame
(:func:`~kiel_drake.vision.plausibility.gate_frame`) and gives no
measurement for a refused one, so the attractor holds its command until the next good
pair.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, LogVectorOutput

from kiel_drake.behaviors.spanner.demonstration import predicted_image_points
from kiel_drake.behaviors.spanner.scene import (
    OBSTACLE,
    PATCH,
    REFERENCE_IN_TCP,
    SPANNER,
    SpannerPose,
    SpannerSettings,
    station_with,
)
from kiel_drake.planning.trajectory import TrajectoryStructure
from kiel_drake.robot.motion import MotionPlan
from kiel_drake.robot.station import build_station, station_plant
from kiel_drake.systems.camera import CameraFaults, GreyCamera
from kiel_drake.systems.stereo import GripperTracker, StereoReconstructor
from kiel_drake.systems.trajectory import (
    ArmCommander,
    AttractorStatus,
    ContextTrajectorySource,
    TrajectoryAttractor,
)
from kiel_drake.systems.window_camera import WindowedCamera
from kiel_drake.vision.opencv_threads import single_threaded_opencv
from kiel_drake.vision.stereo import StereoCalibration

__all__ = ["AttractionLoop", "EpisodeLog", "YAW_OFFSET", "MIN_CONTRAST", "WINDOW"]

#: The gripper's x axis points against the node orientation's direction (fingers along
#: the handle, the reference point at the outer end of the fingers).
YAW_OFFSET = math.pi
#: Contrast floor (grey levels) of the gripper's top faces in the tracker: the reference
#: point's default of 40 at an exposure 25 % darker.
MIN_CONTRAST = 30.0
#: Half the side of the window each camera renders around the tracker's last position
#: (pixels): the first search radius (32) and the widest second one (64) with half the
#: patch (24) fit inside it.
WINDOW = 96


@dataclass(frozen=True, kw_only=True)
class EpisodeLog:
    """What one episode of :class:`AttractionLoop` recorded (ground truth for measuring)."""

    status: AttractorStatus
    #: Arm joint angles (N, 6) at ``arm_times`` (20 Hz), from the plant: measuring only.
    arm_times: np.ndarray
    arm_q: np.ndarray
    #: Per tracker update after the hand-over: reference point found in both images.
    found_both: np.ndarray
    #: Screw angle (rad) at the end; NaN without the spanner. Ground truth.
    screw_angle: float
    #: Final ground-truth pose (x, y, yaw) of the spanner's post, or None.
    spanner_final: tuple[float, float, float] | None
    sim_time: float
    wall_time: float
    #: Frames the tracker's gate refused (left + right), and why the loop itself stopped
    #: early (``""``: it did not; e.g. the gripper lost in a camera). Not ground truth.
    frames_skipped: int = 0
    stopped: str = ""


def _log_message(log, text: str) -> None:
    if log is not None:
        log(text)


class AttractionLoop:
    """The diagram of the module docstring for ``structure`` and ``calibration``.

    ``grasped``: the tracker's grasped-object heuristic (the handle between the fingers).
    ``with_spanner`` / ``with_obstacle``: the spanner / the Fig. 22b box is in the scene as
    a free body each episode places. ``first_node``/``node_count``: the part of the
    structure executed. ``meshcat`` shows (and records) the episodes. ``full_frames``:
    the cameras render whole images (always with camera faults), not the tracker's window.
    """

    def __init__(self, scenario: SpannerSettings, calibration: StereoCalibration,
                 structure: TrajectoryStructure, *, grasped: bool, with_spanner: bool,
                 with_obstacle: bool = False, first_node: int = 0,
                 node_count: int | None = None, meshcat=None,
                 full_frames: bool = False) -> None:
        if not isinstance(calibration, StereoCalibration):
            raise TypeError(f"calibration must be a StereoCalibration, got "
                            f"{type(calibration).__name__}")
        if not isinstance(structure, TrajectoryStructure):
            raise TypeError(f"structure must be a TrajectoryStructure, got "
                            f"{type(structure).__name__}")
        a = scenario.application
        self.scenario, self.calibration, self.structure = scenario, calibration, structure
        self.handover = float(a.handover_time)
        self.first_node = int(first_node)
        count = len(structure) - self.first_node if node_count is None else int(node_count)
        self.node_count = count
        station_scenario = station_with(scenario.station, movable_spanner=with_spanner,
                                        movable_obstacle=with_obstacle)
        q0 = np.asarray(scenario.station.q0, float)
        placeholder = MotionPlan(q0, opening0=scenario.station.gripper_opening0)
        placeholder.wait(self.handover)  # the shape of a plan; each episode loads its own
        builder = DiagramBuilder()
        station = builder.AddNamedSystem("station", build_station(station_scenario,
                                                                  meshcat=meshcat))
        spec = scenario.camera_faults.spec()
        self.windowed = not (full_frames or spec.active)
        images, self.faults, windows = [], [], []
        configs = {c.name: c for c in station_scenario.cameras}
        for name in ("left", "right"):
            grey = builder.AddNamedSystem(f"{name}.grey", GreyCamera())
            if self.windowed:
                window = builder.AddNamedSystem(f"{name}.window", WindowedCamera(
                    station.GetSubsystemByName(f"rgbd_sensor_{name}"), half_size=WINDOW,
                    background_rgba=tuple(int(round(255 * c))
                                          for c in configs[name].background.rgba)))
                builder.Connect(station.GetOutputPort("query_object"),
                                window.GetInputPort("query_object"))
                builder.Connect(window.get_output_port(), grey.get_input_port())
                windows.append(window)
            else:
                builder.Connect(station.GetOutputPort(f"{name}.rgba"), grey.get_input_port())
            image = grey.get_output_port()
            if spec.active:
                faults = builder.AddNamedSystem(f"{name}.faults", CameraFaults(
                    spec, period=a.period))
                builder.Connect(image, faults.GetInputPort("grey_image"))
                image = faults.GetOutputPort("grey_image")
                self.faults.append(faults)
            images.append(image)
        # With camera faults every frame passes the tracker's gate (without them the gate
        # would only delay the first measurement after the hand-over by its reference
        # frame). The grey cameras have no sensor noise: a frozen frame is told from a still
        # scene only while the arm moves (see gate_frame's max_frozen). The top faces'
        # contrast floor allows a 25 % darker exposure (the reference point's default, 40
        # grey levels, x 0.75).
        self.tracker = builder.AddNamedSystem("tracker", GripperTracker(
            np.zeros((2, 2)), period=a.period, offset=0.001, start_time=self.handover,
            patch_size=PATCH, grasped=grasped, frame_gate={} if spec.active else None,
            tracker_options={"reference_options": {"min_contrast": MIN_CONTRAST}}))
        builder.Connect(images[0], self.tracker.GetInputPort("left_image"))
        builder.Connect(images[1], self.tracker.GetInputPort("right_image"))
        if windows:
            split = builder.AddNamedSystem("look_at", Demultiplexer([2, 2]))
            builder.Connect(self.tracker.GetOutputPort("look_at"), split.get_input_port())
            for k, window in enumerate(windows):
                builder.Connect(split.get_output_port(k), window.GetInputPort("look_at"))
        recon = builder.AddNamedSystem("reconstructor", StereoReconstructor(calibration))
        builder.Connect(self.tracker.GetOutputPort("image_points"), recon.get_input_port())
        self.attractor = builder.AddNamedSystem("attractor", TrajectoryAttractor(
            structure, reference_in_tcp=REFERENCE_IN_TCP, yaw_offset=YAW_OFFSET, step=a.step,
            period=a.period, offset=0.002, start_time=self.handover,
            stall_updates=a.stall_updates, first_node=self.first_node, node_count=count))
        builder.Connect(recon.get_output_port(), self.attractor.GetInputPort("position"))
        self.commander = builder.AddNamedSystem("commander", ArmCommander(
            placeholder.q_trajectory(), self.handover + 0.05, period=a.period, offset=0.003))
        builder.Connect(self.attractor.GetOutputPort("tcp_pose"),
                        self.commander.get_input_port())
        builder.Connect(self.commander.get_output_port(), station.GetInputPort("rx90.position"))
        self.fingers = builder.AddNamedSystem(
            "fingers", ContextTrajectorySource(placeholder.gripper_trajectory()))
        builder.Connect(self.fingers.get_output_port(), station.GetInputPort("gripper.position"))
        self._arm_log = LogVectorOutput(station.GetOutputPort("rx90.state"), builder, 0.05)
        self._found_log = LogVectorOutput(self.tracker.GetOutputPort("found"), builder,
                                          a.period)
        self.diagram = builder.Build()
        self.diagram.set_name("spanner_attraction")
        self.station = station
        self.simulator = Simulator(self.diagram)
        self.plant = station_plant(station)
        self._spanner = self.plant.GetBodyByName(SPANNER[2]) if with_spanner else None
        self._box = self.plant.GetBodyByName(OBSTACLE[2]) if with_obstacle else None
        self._screw = self.plant.GetJointByName("screw_joint") if with_spanner else None

    def _place(self, plant_context, body, X: RigidTransform) -> None:
        self.plant.SetFreeBodyPose(plant_context, body, X)
        # the free body's joint (named after it) locked: the body stands where it is put
        self.plant.GetJointByName(body.name(), body.model_instance()).Lock(plant_context)

    def run(self, plan: MotionPlan, *, phi_xy: float, spanner: SpannerPose | None = None,
            obstacle: RigidTransform | None = None, log=None, context=None,
            fault_seed: int = 0) -> EpisodeLog:
        """One episode from a reset Context: the prepared ``plan`` (at most until the
        hand-over time), then the attractor with the structure turned by ``phi_xy``.

        ``context``: run in this Context of :attr:`diagram` (default: the loop's own);
        ``fault_seed``: the seed of the camera faults (if the scenario has any)."""
        if plan.duration > self.handover + 1e-9:
            raise ValueError(f"the prepared motion takes {plan.duration:.2f} s, longer than "
                             f"the hand-over at {self.handover:.2f} s")
        if (spanner is None) != (self._spanner is None):
            raise ValueError("give the spanner's pose exactly when the loop has the spanner")
        if (obstacle is None) != (self._box is None):
            raise ValueError("give the box's pose exactly when the loop has the box")
        plan.wait(self.handover - plan.duration)  # the plan is padded to the hand-over
        wall = time.perf_counter()
        simulator = self.simulator if context is None else Simulator(self.diagram, context)
        context = simulator.get_mutable_context()
        self.diagram.SetDefaultContext(context)
        context.SetTime(0.0)
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        if spanner is not None:
            self._place(plant_context, self._spanner, RigidTransform(
                RollPitchYaw(0.0, 0.0, spanner.angle), [spanner.x, spanner.y, 0.0]))
        if obstacle is not None:
            self._place(plant_context, self._box, obstacle)
        self.plant.SetPositions(plant_context, self.plant.GetModelInstanceByName("rx90"),
                                plan.q0)
        sub = self.diagram.GetMutableSubsystemContext
        self.commander.set_prepared_trajectory(sub(self.commander, context),
                                               plan.q_trajectory())
        self.fingers.set_trajectory(sub(self.fingers, context), plan.gripper_trajectory())
        self.attractor.set_orientation(sub(self.attractor, context), phi_xy)
        self.tracker.set_initial_points(sub(self.tracker, context),
                                        predicted_image_points(self.calibration, plan.q_end))
        for k, faults in enumerate(self.faults):
            faults.set_seed(sub(faults, context), 2 * int(fault_seed) + k)
        for logger in (self._arm_log, self._found_log):
            logger.FindMutableLog(context).Clear()
        simulator.Initialize()
        att_context = self.attractor.GetMyContextFromRoot(context)
        end = self.handover + float(self.scenario.application.timeout)
        tracker_context = self.tracker.GetMyContextFromRoot(context)
        t, done_at, stopped = 0.0, None, ""
        while t < end:
            t = min(t + 0.5, end)
            with single_threaded_opencv():  # its idle pool would spin against the renderer
                simulator.AdvanceTo(t)
            status = self.attractor.status(att_context)
            track = self.tracker.GetOutputPort("track_state").Eval(tracker_context)
            if t > self.handover and not status.done and track.lost.any():
                # the loop declares failure and stops: the arm is not driven any further
                cameras = [n for n, x in zip(("left", "right"), track.lost, strict=True) if x]
                stopped = f"the gripper was lost in the {' and '.join(cameras)} camera"
                _log_message(log, f"  t={t:.1f}s {stopped}: stopped")
                break
            if status.done and done_at is None:
                done_at = t
            if done_at is not None and t >= done_at + 0.5:
                break
            if abs(t - round(t)) < 1e-9 and t > self.handover:
                _log_message(log, f"  t={t:.1f}s node {self.first_node + status.target_index}"
                             f"/{self.first_node + self.node_count - 1}")
        arm = self._arm_log.FindLog(context)
        found = self._found_log.FindLog(context)
        after = found.sample_times() > self.handover + 0.05
        screw, final = float("nan"), None
        if self._spanner is not None:
            screw = float(self._screw.get_angle(plant_context))
            X = self.plant.GetFreeBodyPose(plant_context, self._spanner)
            final = (float(X.translation()[0]), float(X.translation()[1]),
                     float(RollPitchYaw(X.rotation()).yaw_angle()))
        return EpisodeLog(
            status=self.attractor.status(att_context), arm_times=arm.sample_times().copy(),
            arm_q=arm.data()[:6].T.copy(),
            found_both=found.data()[:, after].min(axis=0) > 0.5 if after.any()
            else np.zeros(0, bool),
            screw_angle=screw, spanner_final=final, sim_time=float(context.get_time()),
            wall_time=time.perf_counter() - wall,
            frames_skipped=int(self.tracker.GetOutputPort("track_state").Eval(
                tracker_context).skipped.sum()), stopped=stopped)
