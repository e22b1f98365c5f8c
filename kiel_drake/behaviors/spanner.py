"""Behaviour 3: learning a gripper trajectory from stereo images — the screw spanner (§3.6).

Demonstration → learning → application, as in report §3.6 (Fig. 11, 23):

1. **Stereo calibration** (§3.4): the robot, gripper empty, stops at a grid of known
   positions; the gripper reference point (the intersection of the fingers' middle line and
   end line, :data:`REFERENCE_IN_FLANGE`) is known there from forward kinematics and is
   tracked in both images (§3.3); ``calibrate_dlt`` gives P1, P2 (saved via the store).
2. **Demonstration**: a scripted operator steers the gripper, holding the spanner, in 30
   steps of 3° about the screw axis (a quarter circle); at each stop a stereo pair is taken.
3. **Learning**: track the reference point through both sequences → triangulate (§3.4) →
   trajectory structure (§3.5.1) → smoothing (§3.5.3); saved via the store.
4. **Application**: the screw and spanner stand at another position and orientation; the
   operator gives the start (the grasp of the handle) and the orientation φ_xy. The robot
   grasps the handle, the start point is measured by the cameras, the structure is placed
   there (§3.5.2), and the :class:`~kiel_drake.systems.trajectory.TrajectoryAttractor`,
   fed with the gripper position reconstructed from the stereo cameras at 10 Hz, drives the
   arm node by node: the spanner turns the screw through the friction grasp, in Drake's
   simulator with hydroelastic contact.
5. **Obstacle** (Fig. 22b, :mod:`kiel_drake.behaviors.spanner_obstacle`): the same learned
   structure executed by the free gripper past a box welded where it blocks one node; the
   next nodes draw the gripper back to the trajectory.

Calibration and demonstration stops are rendered with the arm (and the spanner) *at rest*
at each stop — the joint angles set in the plant context, the screw turned with the
gripper — which is what the cameras see when the robot stands at a stop; no dynamics is
simulated for them. The application is simulated in full (arm PD control, contact,
cameras at 10 Hz). Ground truth (the spanner's pose and joint angle, the true projection
of the reference point) is read only to measure the results, and the operator's inputs
(the grasp pose and φ_xy at the application, the mark of the gripper in the very first
calibration image) are taken from the scenario as an operator would read them off.
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource

from kiel_drake.planning.trajectory import TrajectoryStructure
from kiel_drake.robot.kinematics import forward_kinematics, inverse_kinematics
from kiel_drake.robot.motion import MotionPlan
from kiel_drake.robot.station import (
    Scenario,
    build_station,
    default_scenario_path,
    load_scenario,
    station_plant,
)
from kiel_drake.robot.tool_point import flange_from_tcp, tcp_pose_down
from kiel_drake.systems.camera import GreyCamera, rgba_to_grey
from kiel_drake.systems.stereo import GripperTracker, StereoReconstructor
from kiel_drake.systems.trajectory import ArmCommander, TrajectoryAttractor
from kiel_drake.vision import gripper_tracker as gt
from kiel_drake.vision.stereo import StereoCalibration, reprojection_error

__all__ = [
    "REFERENCE_IN_FLANGE",
    "HANDLE_GRASP_RADIUS",
    "HANDLE_HEIGHT",
    "SpannerPose",
    "DEMO_POSE",
    "APPLICATION_POSE",
    "spanner_scenario",
    "reference_point_world",
    "StopRenderer",
    "calibration_stops",
    "calibrate",
    "demonstrate",
    "learn",
    "apply_trajectory",
    "tracking_benchmark",
    "cli_run",
    "cli_bench",
    "application_pose",
    "tracking_figure",
    "trajectory_plot",
]

#: The gripper reference point (Fig. 14) in the flange frame F: on the finger plates' top
#: faces (F z = 0.05), at their outer end (F x = +0.05, the end line through the corners),
#: midway between the fingers (F y = 0, the middle line).
REFERENCE_IN_FLANGE = np.array([0.05, 0.0, 0.05])
#: Distance of the grasp (TCP) from the screw axis along the handle (m).
HANDLE_GRASP_RADIUS = 0.12
#: Height of the handle's centre above the table (models/scenes/spanner.sdf).
HANDLE_HEIGHT = 0.06
#: Handle width (m); the fingers are commanded ~10 mm below it for a gentle grip.
HANDLE_WIDTH = 0.02
SQUEEZE = 0.01
PATCH = 49


@dataclass(frozen=True)
class SpannerPose:
    """Where the screw stands: axis at (x, y) on the table, handle initially at ``angle``."""

    x: float
    y: float
    angle: float  # rad, direction of the handle about the vertical


DEMO_POSE = SpannerPose(0.55, 0.0, math.radians(-45.0))
APPLICATION_POSE = SpannerPose(0.52, 0.05, math.radians(-30.0))


# --------------------------------------------------------------------------- scene
def spanner_scenario(
    pose: SpannerPose | None = DEMO_POSE, *, camera_size: int | None = None
) -> Scenario:
    """The scenario ``models/scenarios/spanner.yaml`` with the screw at ``pose``.

    ``pose=None`` removes the spanner (the empty workspace used for calibration).
    ``camera_size`` scales both cameras (focal length with the image size).
    """
    text = default_scenario_path("spanner").read_text(encoding="utf-8")
    block = re.compile(
        r"- add_model:\n    name: spanner\n.*?rotation: !Rpy \{deg: \[[^\]]*\]\}\n", re.S
    )
    if block.search(text) is None:
        raise ValueError("spanner.yaml: the spanner directives were not found")
    if pose is None:
        text = block.sub("", text)
    else:
        text = block.sub(
            "- add_model:\n    name: spanner\n    file: package://kiel_drake/scenes/spanner.sdf\n"
            "- add_weld:\n    parent: world\n    child: spanner::post\n    X_PC:\n"
            f"      translation: [{pose.x:.6f}, {pose.y:.6f}, 0.0]\n"
            f"      rotation: !Rpy {{deg: [0.0, 0.0, {math.degrees(pose.angle):.6f}]}}\n",
            text,
        )
    scenario = load_scenario(text=text)
    if camera_size is not None:
        for cam in scenario.cameras:
            scale = camera_size / cam.width
            cam.width = cam.height = int(camera_size)
            cam.focal.x *= scale
            cam.focal.y *= scale
    return scenario


def reference_point_world(q: np.ndarray) -> np.ndarray:
    """3-D gripper reference point of joint angles ``q`` (forward kinematics, §3.4)."""
    return forward_kinematics(np.asarray(q, float)).multiply(REFERENCE_IN_FLANGE)


def true_projection(scenario: Scenario, point: np.ndarray) -> np.ndarray:
    """(2, 2) ideal pinhole images of a world point in the left and right camera.

    For measuring only (ground-truth camera model, never used by the robot)."""
    out = []
    for cam in scenario.cameras[:2]:
        X_WC = cam.X_PB.GetDeterministicValue()
        K = cam.MakeCameras()[0].core().intrinsics().intrinsic_matrix()
        p = K @ X_WC.inverse().multiply(np.asarray(point, float))
        out.append(p[:2] / p[2])
    return np.array(out)


def grasp_tcp(pose: SpannerPose, screw_angle: float = 0.0) -> RigidTransform:
    """TCP pose holding the handle at the screw angle (fingers along the handle)."""
    th = pose.angle + screw_angle
    return tcp_pose_down(
        pose.x + HANDLE_GRASP_RADIUS * math.cos(th),
        pose.y + HANDLE_GRASP_RADIUS * math.sin(th),
        HANDLE_HEIGHT,
        th,
    )


def ik(X_BT: RigidTransform, q_near: np.ndarray) -> np.ndarray:
    return inverse_kinematics(flange_from_tcp(X_BT), q_near=np.asarray(q_near, float))[0]


class StopRenderer:
    """Stereo images of the station with the arm at rest at given joint angles."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.station = build_station(scenario)
        self.context = self.station.CreateDefaultContext()
        self.plant = station_plant(self.station)
        self.plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        self._rx90 = self.plant.GetModelInstanceByName("rx90")
        self._gripper = self.plant.GetModelInstanceByName("gripper")
        self._screw = (
            self.plant.GetJointByName("screw_joint")
            if self.plant.HasJointNamed("screw_joint") else None
        )
        self.names = [cam.name for cam in scenario.cameras[:2]]

    def render(
        self, q: np.ndarray, opening: float = 0.03, screw_angle: float = 0.0
    ) -> tuple[np.ndarray, np.ndarray]:
        self.plant.SetPositions(self.plant_context, self._rx90, np.asarray(q, float))
        self.plant.SetPositions(self.plant_context, self._gripper, [0.5 * opening] * 2)
        if self._screw is not None:
            self._screw.set_angle(self.plant_context, float(screw_angle))
        images = []
        for name in self.names:
            rgba = self.station.GetOutputPort(f"{name}.rgba").Eval(self.context).data
            images.append(rgba_to_grey(rgba))
        return images[0], images[1]


# --------------------------------------------------------------------------- calibration
def calibration_stops(q_start: np.ndarray, grid: tuple[int, int, int] = (4, 4, 3)
                      ) -> list[np.ndarray]:
    """Joint angles of the calibration stops: a grid (default 4×4×3) of reference-point
    positions (x 0.56–0.74 m, y −0.14–0.20 m, height 0.08–0.14 m) visited on a serpentine
    path, the fingers pointing roughly away from the robot (yaw varied by ±10°)."""
    nx, ny, nz = grid
    if min(grid) < 1 or nx * ny * nz < 6:
        raise ValueError(f"the calibration grid needs at least 6 stops, got {grid}")
    xs = np.linspace(0.56, 0.74, nx)
    ys = np.linspace(-0.14, 0.20, ny)
    zs = np.linspace(0.08, 0.14, nz)
    stops, q = [], np.asarray(q_start, float)
    k = 0
    for iz, z in enumerate(zs):
        for ix, x in enumerate(xs if iz % 2 == 0 else xs[::-1]):
            for y in ys if (ix + iz) % 2 == 0 else ys[::-1]:
                yaw = math.atan2(y, x) + math.radians(10.0) * math.sin(0.35 * k)
                k += 1
                # the TCP that puts the reference point at (x, y, z)
                ref_T = np.array([REFERENCE_IN_FLANGE[0], 0.0, 0.09 - REFERENCE_IN_FLANGE[2]])
                tcp = np.array([x - ref_T[0] * math.cos(yaw), y - ref_T[0] * math.sin(yaw),
                                z - ref_T[2]])
                q = ik(tcp_pose_down(*tcp, yaw), q)
                stops.append(q)
    return stops


def track_sequence(
    pairs: list[tuple[np.ndarray, np.ndarray]],
    initial: np.ndarray,
    *,
    grasped: bool,
) -> tuple[np.ndarray, np.ndarray, list]:
    """Track the reference point through a stereo sequence (§3.3, both cameras apart).

    Returns the (N, 2, 2) image points, an (N, 2) found mask and the per-camera results."""
    trackers, points, found, results = [], [], [], []
    for k, pair in enumerate(pairs):
        row_p, row_f, row_r = [], [], []
        for c in (0, 1):
            if k == 0:
                trackers.append(
                    gt.GripperTracker.from_image(pair[c], initial[c], PATCH, grasped=grasped)
                )
            res = trackers[c].update(pair[c])
            row_p.append(res.point)
            row_f.append(res.found)
            row_r.append(res)
        points.append(row_p)
        found.append(row_f)
        results.append(row_r)
    return np.array(points), np.array(found), results


@dataclass
class CalibrationResult:
    calibration: StereoCalibration
    world: np.ndarray
    image_points: np.ndarray
    found: np.ndarray
    reprojection_px: np.ndarray  # per point and camera
    validation_error: np.ndarray  # triangulation errors at held-out stops (m)
    used: np.ndarray  # stops used for the DLT


def calibrate(scenario: Scenario, q_start: np.ndarray,
              grid: tuple[int, int, int] = (4, 4, 3)) -> CalibrationResult:
    """Stereo calibration of §3.4 with the robot-held reference point.

    The arm stops at :func:`calibration_stops` (gripper empty, no spanner in the scene);
    the reference point is known from forward kinematics and tracked in both images; the
    DLT matrices come from the stops where it was found in both. Every fourth stop is held
    out and used only to measure the triangulation error."""
    renderer = StopRenderer(scenario)
    stops = calibration_stops(q_start, grid)
    world = np.array([reference_point_world(q) for q in stops])
    # the cameras record the moves between the stops too (every ~20 mm of the reference
    # point), so that the tracker can follow the gripper from stop to stop
    frames, is_stop = [], []
    for k, q in enumerate(stops):
        if k > 0:
            gap = float(np.linalg.norm(world[k] - world[k - 1]))
            n = int(math.ceil(gap / 0.02))
            for j in range(1, n):
                frames.append(stops[k - 1] + (q - stops[k - 1]) * (j / n))
                is_stop.append(False)
        frames.append(q)
        is_stop.append(True)
    pairs = [renderer.render(q, 0.03) for q in frames]
    # the operator marks the gripper in the first image pair (to about a pixel)
    mark = np.rint(true_projection(scenario, world[0]))
    points, found, _ = track_sequence(pairs, mark, grasped=False)
    is_stop = np.array(is_stop)
    points, found = points[is_stop], found[is_stop]
    both = found.all(axis=1)
    held_out = np.zeros(len(stops), bool)
    held_out[3::4] = True
    train = both & ~held_out
    if train.sum() < 6:
        raise ValueError(
            f"the reference point was found in both images at only {int(train.sum())} "
            "calibration stops; the DLT needs at least 6"
        )
    calib = StereoCalibration.from_correspondences(
        world[train], points[train, 0], points[train, 1]
    )
    # one round of outlier rejection (hand-written, not in the report): a stop whose
    # reprojection error is far above the others (a corner misplaced by aliasing or the
    # wrist's shadow) is dropped and the DLT solved again
    err = np.maximum(reprojection_error(calib.P1, world, points[:, 0]),
                     reprojection_error(calib.P2, world, points[:, 1]))
    limit = max(0.6, 3.0 * float(np.median(err[train])))
    inlier = train & (err <= limit)
    if inlier.sum() >= 12 and inlier.sum() < train.sum():
        train = inlier
        calib = StereoCalibration.from_correspondences(
            world[train], points[train, 0], points[train, 1]
        )
    used = train
    reproj = np.c_[
        reprojection_error(calib.P1, world[train], points[train, 0]),
        reprojection_error(calib.P2, world[train], points[train, 1]),
    ]
    val = both & held_out
    rec = calib.triangulate(points[val, 0], points[val, 1])
    return CalibrationResult(
        calib, world, points, found, reproj, np.linalg.norm(rec - world[val], axis=1), used
    )


# --------------------------------------------------------------------------- demonstration
def demo_stops(pose: SpannerPose, q_start: np.ndarray, steps: int = 30,
               step_deg: float = 3.0) -> tuple[list[np.ndarray], np.ndarray]:
    """Joint angles of the operator's stops: the handle turned in ``steps`` steps of
    ``step_deg`` about the screw axis, the gripper holding it (§3.6)."""
    angles = np.radians(step_deg) * np.arange(steps + 1)
    qs, q = [], np.asarray(q_start, float)
    for a in angles:
        q = ik(grasp_tcp(pose, float(a)), q)
        qs.append(q)
    return qs, angles


@dataclass
class Demonstration:
    pairs: list
    image_points: np.ndarray  # (N, 2, 2)
    found: np.ndarray  # (N, 2)
    results: list
    points3d: np.ndarray  # triangulated reference points (N, 3)
    truth3d: np.ndarray  # forward-kinematics reference points, for measuring (N, 3)
    screw_angles: np.ndarray


def predicted_image_points(calibration: StereoCalibration, q: np.ndarray) -> np.ndarray:
    """Where the reference point of joint angles ``q`` should appear (P1, P2 and forward
    kinematics: proprioception and learned knowledge only)."""
    from kiel_drake.vision.stereo import project

    X = reference_point_world(q)[None]
    return np.array([project(calibration.P1, X)[0], project(calibration.P2, X)[0]])


def demonstrate(scenario: Scenario, pose: SpannerPose, calibration: StereoCalibration,
                q_start: np.ndarray, *, grasped: bool = True) -> Demonstration:
    """Record and track the operator's demonstration (30 stops of 3°, §3.6)."""
    renderer = StopRenderer(scenario)
    qs, angles = demo_stops(pose, q_start)
    pairs = [renderer.render(q, HANDLE_WIDTH, float(a)) for q, a in zip(qs, angles, strict=True)]
    initial = predicted_image_points(calibration, qs[0])
    points, found, results = track_sequence(pairs, initial, grasped=grasped)
    X = calibration.triangulate(points[:, 0], points[:, 1])
    truth = np.array([reference_point_world(q) for q in qs])
    return Demonstration(pairs, points, found, results, X, truth, angles)


@dataclass
class Learned:
    raw: TrajectoryStructure
    smoothed: TrajectoryStructure


def learn(demo: Demonstration, *, eps1: float = 0.0, eps2: float = 0.5,
          iterations: int = 3) -> Learned:
    """Trajectory structure (§3.5.1) of the stops tracked in both images, smoothed (§3.5.3)."""
    ok = demo.found.all(axis=1) & np.all(np.isfinite(demo.points3d), axis=1)
    if ok.sum() < 2:
        raise ValueError(
            f"the reference point was found in both images at only {int(ok.sum())} stops"
        )
    raw = TrajectoryStructure.from_points(demo.points3d[ok])
    return Learned(raw, raw.smooth(eps1, eps2, iterations))


def radius_deviation(nodes_abs: np.ndarray, pose: SpannerPose, radius: float) -> np.ndarray:
    """Horizontal distance of points from the true screw axis minus ``radius`` (m)."""
    d = np.hypot(nodes_abs[:, 0] - pose.x, nodes_abs[:, 1] - pose.y)
    return d - radius


REFERENCE_RADIUS = HANDLE_GRASP_RADIUS + REFERENCE_IN_FLANGE[0]


# --------------------------------------------------------------------------- application
#: The reference point in the TCP frame (TCP 0.09 m along F z, reference point at F z 0.05).
REFERENCE_IN_TCP = np.array([REFERENCE_IN_FLANGE[0], 0.0, REFERENCE_IN_FLANGE[2] - 0.09])


@dataclass
class Application:
    ok: bool
    message: str
    times: np.ndarray  # attractor updates
    measured: np.ndarray  # stereo-measured reference point at the updates (N, 3)
    truth: np.ndarray  # forward-kinematics reference point at the updates (N, 3)
    nodes: np.ndarray  # placed nodes
    screw_turn: float  # rad, ground truth
    path_deviation: np.ndarray  # distance of the true path from the ideal circle (m)
    skipped: list
    tracking_found: float
    sim_time: float
    wall_time: float
    last_pair: tuple | None = None


def grasp_plan(pose: SpannerPose, q0: np.ndarray) -> MotionPlan:
    """The operator's start: approach the handle from above, descend, close gently."""
    grasp = grasp_tcp(pose)
    above = RigidTransform(grasp.rotation(), grasp.translation() + [0.0, 0.0, 0.08])
    plan = MotionPlan(np.asarray(q0, float), opening0=0.06)
    plan.move_joints_to_tcp(above, 2.0).move_tcp(grasp, 1.0)
    plan.gripper(HANDLE_WIDTH - SQUEEZE, 0.5).mark("grasped").wait(0.3)
    return plan


def build_attraction_loop(builder: DiagramBuilder, scenario: Scenario,
                          calibration: StereoCalibration, structure: TrajectoryStructure,
                          plan: MotionPlan, *, grasped: bool, phi_xy: float, step: float,
                          period: float, t_start: float, stall_updates: int,
                          node_count: int, first_node: int = 0):
    """The closed loop of §3.5.2 in ``builder``: stereo cameras → GreyCamera → GripperTracker
    → StereoReconstructor → TrajectoryAttractor → ArmCommander → station.

    ``plan`` is the prepared motion until ``t_start`` (grasp or approach); after it the
    attractor drives the arm from the reference point the cameras measure. Returns the
    station, tracker and attractor systems.
    """
    station = builder.AddNamedSystem("station", build_station(scenario))
    greys = []
    for name in ("left", "right"):
        grey = builder.AddNamedSystem(f"{name}.grey", GreyCamera())
        builder.Connect(station.GetOutputPort(f"{name}.rgba"), grey.get_input_port())
        greys.append(grey)
    initial = predicted_image_points(calibration, plan.q_end)
    tracker = builder.AddNamedSystem("tracker", GripperTracker(
        initial, period=period, offset=0.001, start_time=t_start, patch_size=PATCH,
        grasped=grasped))
    builder.Connect(greys[0].get_output_port(), tracker.GetInputPort("left_image"))
    builder.Connect(greys[1].get_output_port(), tracker.GetInputPort("right_image"))
    recon = builder.AddNamedSystem("reconstructor", StereoReconstructor(calibration))
    builder.Connect(tracker.GetOutputPort("image_points"), recon.get_input_port())
    attractor = builder.AddNamedSystem("attractor", TrajectoryAttractor(
        structure, phi_xy=phi_xy, reference_in_tcp=REFERENCE_IN_TCP, yaw_offset=math.pi,
        step=step, period=period, offset=0.002, start_time=t_start,
        stall_updates=stall_updates, first_node=first_node, node_count=node_count))
    builder.Connect(recon.get_output_port(), attractor.GetInputPort("position"))
    commander = builder.AddNamedSystem("commander", ArmCommander(
        plan.q_trajectory(), t_start + 0.05, period=period, offset=0.003))
    builder.Connect(attractor.GetOutputPort("tcp_pose"), commander.get_input_port())
    builder.Connect(commander.get_output_port(), station.GetInputPort("rx90.position"))
    fingers = builder.AddNamedSystem("fingers", TrajectorySource(plan.gripper_trajectory()))
    builder.Connect(fingers.get_output_port(), station.GetInputPort("gripper.position"))
    return station, tracker, attractor


def apply_trajectory(
    structure: TrajectoryStructure,
    calibration: StereoCalibration,
    pose: SpannerPose = APPLICATION_POSE,
    demo_pose: SpannerPose = DEMO_POSE,
    *,
    camera_size: int | None = None,
    max_nodes: int | None = None,
    step: float = 0.006,
    timeout: float = 20.0,
    log=None,
) -> Application:
    """Execute the learned structure from a new start in Drake's simulator (§3.5.2, §3.6).

    The operator's inputs: the grasp of the handle at ``pose`` (the start pose) and the
    orientation φ_xy = ``pose.angle − demo_pose.angle``. The start point x_s is the
    reference point measured by the stereo cameras once the handle is held. ``max_nodes``
    truncates the structure (short test runs)."""
    t_wall = time.perf_counter()
    scenario = spanner_scenario(pose, camera_size=camera_size)
    q0 = np.asarray(scenario.q0, float)
    plan = grasp_plan(pose, q0)
    t_start = plan.duration
    if max_nodes is not None and max_nodes < 2:
        raise ValueError(f"max_nodes must be >= 2, got {max_nodes}")
    n_nodes = len(structure) if max_nodes is None else min(int(max_nodes), len(structure))
    period = 0.1
    builder = DiagramBuilder()
    station, tracker, attractor = build_attraction_loop(
        builder, scenario, calibration, structure, plan, grasped=True,
        phi_xy=pose.angle - demo_pose.angle, step=step, period=period, t_start=t_start,
        stall_updates=15, node_count=n_nodes)
    arm_log = LogVectorOutput(station.GetOutputPort("rx90.state"), builder, 0.05)  # measuring
    diagram = builder.Build()
    sim = Simulator(diagram)
    context = sim.get_mutable_context()
    plant = station_plant(station)
    plant_context = plant.GetMyContextFromRoot(context)
    screw = plant.GetJointByName("screw_joint")
    sim.Initialize()
    t = 0.0
    end = t_start + timeout
    att_context = attractor.GetMyContextFromRoot(context)
    done_at = None
    while t < end:
        t = min(t + 0.5, end)
        sim.AdvanceTo(t)
        status = attractor.status(att_context)
        if status.done and done_at is None:
            done_at = t
        if done_at is not None and t >= done_at + 0.5:
            break
        if log is not None and abs(t - round(t)) < 1e-9:
            log(f"  t={t:.1f}s node {status.target_index}/{n_nodes - 1}")
    status = attractor.status(att_context)
    track = tracker.GetOutputPort("track_state").Eval(tracker.GetMyContextFromRoot(context))
    turn = float(screw.get_angle(plant_context))
    times = np.array([h[0] for h in status.history])
    measured = np.array([h[1] for h in status.history]).reshape(-1, 3)
    log_data = arm_log.FindLog(context)
    sel = log_data.sample_times() >= t_start + 0.2
    truth = np.array([reference_point_world(q[:6]) for q in log_data.data().T[sel]])
    truth = truth.reshape(-1, 3)
    ideal_z = HANDLE_HEIGHT - REFERENCE_IN_TCP[2]
    dr = radius_deviation(truth, pose, REFERENCE_RADIUS)
    deviation = np.hypot(dr, truth[:, 2] - ideal_z)
    ok = bool(status.done)
    msg = "done" if ok else f"stopped at node {status.target_index} (timeout)"
    return Application(ok, msg, times, measured, truth, status.nodes, turn, deviation,
                       list(status.attractor.skipped if status.attractor else []),
                       float(np.mean([r is not None and r.found for r in track.results])),
                       float(context.get_time()), time.perf_counter() - t_wall,
                       None)



# --------------------------------------------------------------------------- figures
def _draw_patch(patch: np.ndarray, ref, scale: int = 5) -> list[np.ndarray]:
    """Fig. 23 panels of one patch: patch, segmentation (faces), lines + reference point."""
    big = cv2.resize(patch, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    panel_patch = cv2.cvtColor(big, cv2.COLOR_GRAY2BGR)
    seg = np.zeros(patch.shape + (3,), np.uint8)
    if ref is not None and ref.face_mask.size:
        seg[ref.face_mask] = (255, 255, 255)
        seg[ref.edges & ~ref.face_mask] = (0, 160, 255)
    seg = cv2.resize(seg, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    lines = panel_patch.copy()

    def px(p):
        return (int(round((p[0] + 0.5) * scale)), int(round((p[1] + 0.5) * scale)))

    if ref is not None:
        for c in ref.corner_points:
            cv2.circle(seg, px(c), 6, (0, 0, 255), 2)
        for ln, colour in ((ref.middle_line, (0, 255, 0)), (ref.end_line, (255, 128, 0))):
            if ln is not None:
                a = ln.point - 60 * ln.direction
                b = ln.point + 60 * ln.direction
                cv2.line(lines, px(a), px(b), colour, 2, cv2.LINE_AA)
        if ref.point is not None:
            cv2.drawMarker(lines, px(ref.point), (0, 0, 255), cv2.MARKER_CROSS, 24, 2)
    return [panel_patch, seg, lines]


def tracking_figure(demo: Demonstration, indices: list[int]) -> np.ndarray:
    """Fig. 23: per chosen stop, the left image (row 1), the left and right patch
    segmentations with corners (row 2) and lines with the reference point (row 3)."""
    columns = []
    for k in indices:
        left = cv2.cvtColor(demo.pairs[k][0], cv2.COLOR_GRAY2BGR)
        u, v = demo.image_points[k, 0]
        cv2.drawMarker(left, (int(round(u)), int(round(v))), (0, 0, 255),
                       cv2.MARKER_CROSS, 14, 1)
        left = cv2.resize(left, (490, 490))
        panels = []
        for c in (0, 1):
            res = demo.results[k][c]
            o = res.patch_origin.astype(int)
            patch = demo.pairs[k][c][o[1]:o[1] + PATCH, o[0]:o[0] + PATCH]
            panels.append(_draw_patch(patch, res.reference))
        row2 = np.hstack([panels[0][1], panels[1][1]])
        row3 = np.hstack([panels[0][2], panels[1][2]])
        col = np.vstack([left, row2, row3])
        columns.append(np.pad(col, ((4, 4), (4, 4), (0, 0)), constant_values=255))
    return np.hstack(columns)


def trajectory_plot(path: Path, learned: Learned, demo: Demonstration,
                    app: Application | None) -> None:
    """Learned (raw, smoothed) against the true circle; the executed application path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    ax = axes[0]
    th = np.linspace(DEMO_POSE.angle - 0.1, DEMO_POSE.angle + math.pi / 2 + 0.1, 200)
    ax.plot(1000 * (DEMO_POSE.x + REFERENCE_RADIUS * np.cos(th)),
            1000 * (DEMO_POSE.y + REFERENCE_RADIUS * np.sin(th)), "k-", lw=0.8,
            label="true circle")
    raw = learned.raw.origin + learned.raw.vectors
    sm = learned.smoothed.origin + learned.smoothed.vectors
    ax.plot(1000 * raw[:, 0], 1000 * raw[:, 1], "rx", ms=4, label="triangulated")
    ax.plot(1000 * sm[:, 0], 1000 * sm[:, 1], "b.-", ms=4, lw=0.6, label="smoothed")
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title("demonstration: learned trajectory")
    ax.legend(fontsize=8)
    ax = axes[1]
    a0 = DEMO_POSE.angle + demo.screw_angles
    dev_raw = 1000 * radius_deviation(raw, DEMO_POSE, REFERENCE_RADIUS)
    dev_sm = 1000 * radius_deviation(sm, DEMO_POSE, REFERENCE_RADIUS)
    ax.plot(np.degrees(a0[: len(dev_raw)] - DEMO_POSE.angle), dev_raw, "rx", label="triangulated")
    ax.plot(np.degrees(a0[: len(dev_sm)] - DEMO_POSE.angle), dev_sm, "b.-", label="smoothed")
    if app is not None and len(app.truth):
        ang = np.arctan2(app.truth[:, 1] - APPLICATION_POSE.y, app.truth[:, 0] - APPLICATION_POSE.x)
        ang = np.degrees(np.unwrap(ang) - APPLICATION_POSE.angle)
        dev = 1000 * radius_deviation(app.truth, APPLICATION_POSE, REFERENCE_RADIUS)
        ax.plot(ang, dev, "g-", lw=0.8, label="application path (true)")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("angle about the screw axis [deg]")
    ax.set_ylabel("radius deviation [mm]")
    ax.set_title("deviation from the circle's radius")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --------------------------------------------------------------------------- CLI
def _row(metric: str, value, unit: str, target: str = "", ok: bool | None = None) -> dict:
    row = {"metric": metric, "value": value, "unit": unit, "target": target}
    if ok is not None:
        row["ok"] = bool(ok)
    return row


def application_pose(seed: int) -> SpannerPose:
    """The application's spanner pose: :data:`APPLICATION_POSE`, moved by up to ±1 cm and
    turned by up to ±5° for seeds other than 0."""
    if seed == 0:
        return APPLICATION_POSE
    rng = np.random.default_rng(seed)
    dx, dy = rng.uniform(-0.01, 0.01, 2)
    da = math.radians(rng.uniform(-5.0, 5.0))
    p = APPLICATION_POSE
    return SpannerPose(p.x + dx, p.y + dy, p.angle + da)


def cli_run(out: Path, seed: int = 0, log=print) -> tuple[list[dict], bool]:
    """Calibrate, demonstrate, learn and apply (§3.4–3.6), then the same trajectory past an
    obstacle (Fig. 22b, :mod:`kiel_drake.behaviors.spanner_obstacle`); figures under ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    log("calibrating the stereo cameras (robot-held reference point, §3.4) ...")
    empty = spanner_scenario(None)
    q0 = np.asarray(empty.q0, float)
    cal = calibrate(empty, q0)
    cal.calibration.save(out / "stereo_calibration.kd")
    log("demonstration: 30 steps of 3 degrees, tracking, triangulation, smoothing ...")
    scenario = spanner_scenario(DEMO_POSE)
    demo = demonstrate(scenario, DEMO_POSE, cal.calibration, q0)
    learned = learn(demo)
    learned.smoothed.save(out / "trajectory_structure.kd")
    cv2.imwrite(str(out / "spanner_tracking.png"), tracking_figure(demo, [0, 15, 30]))
    pose = application_pose(seed)
    log(f"application: spanner at ({pose.x:.3f}, {pose.y:.3f}) m, "
        f"{math.degrees(pose.angle):.1f} deg ...")
    app = apply_trajectory(learned.smoothed, cal.calibration, pose, log=log)
    trajectory_plot(out / "spanner_trajectory.png", learned, demo, app)
    from kiel_drake.behaviors import spanner_obstacle as so  # imports this module

    log(f"obstacle (Fig. 22b): free gripper, box at node {so.BLOCKED_NODE} ...")
    obstacle = so.apply_with_obstacle(learned.smoothed, cal.calibration, pose, log=log)
    so.obstacle_figure(out / "spanner_obstacle.png", obstacle)
    demo_err = np.linalg.norm(demo.points3d - demo.truth3d, axis=1)
    raw_nodes = learned.raw.origin + learned.raw.vectors
    sm_nodes = learned.smoothed.origin + learned.smoothed.vectors
    dev_raw = np.abs(radius_deviation(raw_nodes, DEMO_POSE, REFERENCE_RADIUS))
    dev_sm = np.abs(radius_deviation(sm_nodes, DEMO_POSE, REFERENCE_RADIUS))
    all_err = np.r_[cal.validation_error, demo_err]
    rms = cal.calibration.reprojection_rms
    turn = math.degrees(app.screw_turn)
    dev_app = float(app.path_deviation.max()) if len(app.path_deviation) else float("nan")
    rows = [
        _row("calibration stops used / tracked", f"{int(cal.used.sum())}/{len(cal.world)}", ""),
        _row("DLT reprojection error (rms)", round(rms, 3), "px", "<= 0.5", rms <= 0.5),
        _row("DLT reprojection error (max)", round(float(cal.reprojection_px.max()), 3), "px"),
        _row("triangulation error, held-out calibration stops (mean)",
             round(1000 * float(cal.validation_error.mean()), 3), "mm"),
        _row("triangulation error, demonstration stops (mean)",
             round(1000 * float(demo_err.mean()), 3), "mm"),
        _row("triangulation error over the workspace (mean)",
             round(1000 * float(all_err.mean()), 3), "mm", "<= 1", all_err.mean() <= 1e-3),
        _row("triangulation error over the workspace (max)",
             round(1000 * float(all_err.max()), 3), "mm"),
        _row("demonstration: reference point found (both cameras)",
             f"{int(demo.found.all(axis=1).sum())}/{len(demo.found)}", ""),
        _row("learned trajectory, raw: max radius deviation",
             round(1000 * float(dev_raw.max()), 3), "mm"),
        _row("learned trajectory, smoothed: max radius deviation",
             round(1000 * float(dev_sm.max()), 3), "mm", "<= 1", dev_sm.max() <= 1e-3),
        _row("application: finished", app.message, "", "done", app.ok),
        _row("application: true gripper path deviation from the ideal circle (max)",
             round(1000 * dev_app, 3), "mm", "<= 2", dev_app <= 2e-3),
        _row("application: screw turned", round(turn, 2), "deg", "90 +- 2",
             abs(turn - 90.0) <= 2.0),
        _row("application: nodes given up (Fig. 22b)", len(app.skipped), ""),
        _row("application: simulated / wall time",
             f"{app.sim_time:.1f} / {app.wall_time:.1f}", "s"),
        *so.obstacle_rows(obstacle, "learned above"),
        _row("total wall time", round(time.perf_counter() - t0, 1), "s"),
    ]
    success = all(r.get("ok", True) for r in rows)
    return rows, success


def tracking_benchmark(seed: int = 0, repeats: int = 3) -> list[dict]:
    """Stereo tracking rate and accuracy on the rendered demonstration (512×512)."""
    scenario = spanner_scenario(DEMO_POSE)
    renderer = StopRenderer(scenario)
    qs, angles = demo_stops(DEMO_POSE, np.asarray(scenario.q0, float))
    pairs = [renderer.render(q, HANDLE_WIDTH, float(a)) for q, a in zip(qs, angles, strict=True)]
    truth = np.array([true_projection(scenario, reference_point_world(q)) for q in qs])
    rng = np.random.default_rng(seed)
    mark = np.rint(truth[0] + rng.uniform(-1.0, 1.0, (2, 2)))
    times, errors, found = [], [], []
    for _ in range(repeats):
        t = time.perf_counter()
        points, f, _ = track_sequence(pairs, mark, grasped=True)
        times.append((time.perf_counter() - t) / len(pairs))
        errors.append(np.linalg.norm(points - truth, axis=2))
        found.append(f)
    err = np.concatenate(errors)
    # occlusion / out of view: the arm moved away from the workspace
    lost_pair = renderer.render(np.asarray(scenario.q0, float), 0.06, 0.0)
    trackers = [gt.GripperTracker.from_image(pairs[-1][c], truth[-1][c], PATCH, grasped=True)
                for c in (0, 1)]
    lost = [trackers[c].update(lost_pair[c]) for c in (0, 1)]
    h, w = pairs[0][0].shape
    return [
        _row("image size", f"{w}x{h}", "px"),
        _row("stereo pairs tracked", len(pairs) * repeats, ""),
        _row("tracking rate (two tracker updates per pair)", round(1.0 / min(times), 1),
             "pairs/s", ">= 20", 1.0 / min(times) >= 20),
        _row("reference point found", round(float(np.mean(found)), 3), "fraction"),
        _row("image error vs. true projection (mean)", round(float(err.mean()), 3), "px"),
        _row("image error vs. true projection (max)", round(float(err.max()), 3), "px"),
        _row("gripper out of view reported lost", all(r.lost for r in lost), "",
             "True", all(r.lost for r in lost)),
    ]


def cli_bench(seed: int = 0) -> list[dict]:
    """Benchmark rows: stereo tracking rate on rendered 512×512 pairs."""
    return tracking_benchmark(seed)
