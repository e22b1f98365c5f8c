"""The spanner scenario (report §3.6): the station, where the spanner stands, the task.

(No ``from __future__ import annotations`` here: Drake's ``yaml_load_typed`` needs the
dataclass field types as real types, not strings.)

The settings are read as :class:`~kiel_drake.behaviors.spanner.scenario.SpannerScenario`
(:mod:`.scenario`: the layered files and the checks of :mod:`.checks`).

The gripper and spanner geometry (the reference point, the handle) are properties of the
models (``models/rx90/gripper.urdf``, ``models/scenes/spanner.sdf``) and stay constants here.
"""

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform

from kiel_drake.robot.faults_config import CameraFaultsConfig
from kiel_drake.robot.kinematics import forward_kinematics, inverse_kinematics
from kiel_drake.robot.scenario_edit import model_names, with_model
from kiel_drake.robot.station import Scenario
from kiel_drake.robot.tool_point import TCP_OFFSET, flange_from_tcp, tcp_pose_down

__all__ = [
    "REFERENCE_IN_FLANGE",
    "REFERENCE_IN_TCP",
    "HANDLE_GRASP_RADIUS",
    "HANDLE_HEIGHT",
    "HANDLE_WIDTH",
    "REFERENCE_RADIUS",
    "REFERENCE_HEIGHT",
    "PATCH",
    "SPANNER",
    "OBSTACLE",
    "SpannerPose",
    "DemonstrationSettings",
    "ApplicationSettings",
    "CalibrationSettings",
    "ObstacleSettings",
    "PoseRange",
    "SpannerSettings",
    "station_with",
    "reference_point_world",
    "grasp_tcp",
    "ik",
    "arc_points",
]

#: The gripper reference point (Fig. 14) in the flange frame F: on the finger plates' top
#: faces (F z = 0.05), at their outer end (F x = +0.05, the end line through the corners),
#: midway between the fingers (F y = 0, the middle line).
REFERENCE_IN_FLANGE = np.array([0.05, 0.0, 0.05])
#: The reference point in the TCP frame (the TCP lies 0.09 m along F z).
REFERENCE_IN_TCP = np.array([REFERENCE_IN_FLANGE[0], 0.0, REFERENCE_IN_FLANGE[2] - TCP_OFFSET])
#: Distance (m) of the grasp (TCP) from the screw axis along the handle.
HANDLE_GRASP_RADIUS = 0.12
#: Height (m) of the handle's centre above the table (models/scenes/spanner.sdf).
HANDLE_HEIGHT = 0.06
#: Handle width (m); the fingers are commanded 10 mm below it for a gentle grip.
HANDLE_WIDTH = 0.02
#: Radius (m) and height (m) of the reference point's circle about the screw axis.
REFERENCE_RADIUS = HANDLE_GRASP_RADIUS + REFERENCE_IN_FLANGE[0]
REFERENCE_HEIGHT = HANDLE_HEIGHT - REFERENCE_IN_TCP[2]
#: Side (px) of the tracker's gripper patch.
PATCH = 49
#: The spanner model (its frame ``post`` stands on the table, z up) and the Fig. 22b box.
SPANNER = ("spanner", "package://kiel_drake/scenes/spanner.sdf", "post")
OBSTACLE = ("obstacle", "package://kiel_drake/scenes/obstacle_box.sdf", "box")


@dataclass
class SpannerPose:
    """Where the screw stands: its axis at (x, y) on the table, the handle turned by
    ``angle_deg`` about the vertical (from world x; the handle turns positively)."""

    #: Screw axis, world x (m).
    x: float = 0.55
    #: Screw axis, world y (m).
    y: float = 0.0
    #: Direction of the handle before the turn (degrees).
    angle_deg: float = -45.0

    @property
    def angle(self) -> float:
        """The handle direction in radians."""
        return math.radians(self.angle_deg)

    def text(self) -> str:
        return f"({self.x:.3f}, {self.y:.3f}) m, {self.angle_deg:.1f} deg"


@dataclass
class DemonstrationSettings:
    """The operator's demonstration (§3.6): the handle turned step by step."""

    #: The spanner's pose during the demonstration.
    pose: SpannerPose = field(default_factory=SpannerPose)
    #: Number of steps (stops = steps + 1) and the turn of each step (degrees).
    steps: int = 30
    step_deg: float = 3.0
    #: Smoothing of the learned structure (none is in the report but "report"): "spline"
    #: (a smoothing spline per coordinate, smoothness by cross-validation; smooths the end
    #: nodes too), "taubin" (λ|μ: keeps the circle's size, the end nodes fixed) or "report"
    #: (§3.5.3 with ε₁ = 0, ε₂ = 0.5: shrinks the circle); the last two with this many
    #: passes.
    smoothing: str = "spline"
    smoothing_passes: int = 5


@dataclass
class ApplicationSettings:
    """Executing the learned trajectory (§3.5.2, §3.6)."""

    #: The spanner's poses at which ``run`` applies the learned trajectory (one episode each).
    poses: list[SpannerPose] = field(
        default_factory=lambda: [SpannerPose(x=0.52, y=0.05, angle_deg=-30.0)])
    #: Largest commanded step of the reference point per attractor update (m).
    step: float = 0.006
    #: Tracker and attractor update period (s): the cameras' frame period.
    period: float = 0.1
    #: A node is given up after this many updates without progress (Fig. 22b).
    stall_updates: int = 15
    #: Simulated seconds allowed after the hand-over to the attractor.
    timeout: float = 20.0
    #: Durations (s) of the prepared motion: to above the handle, down to it, closing the
    #: fingers, settling (the free gripper of Fig. 22b: opening, above, down).
    grasp_durations: list[float] = field(default_factory=lambda: [2.0, 1.0, 0.5, 0.3])
    #: Time (s) at which the attractor takes over; the prepared motion is padded to it.
    handover_time: float = 4.0
    #: ``run --seed N`` with N > 0 moves every application pose by up to this (m) in x and
    #: y and turns it by up to ``seed_jitter_deg`` (degrees).
    seed_jitter: float = 0.01
    seed_jitter_deg: float = 5.0


@dataclass
class CalibrationSettings:
    """The stereo calibration with the robot-held reference point (§3.4)."""

    #: [low, high] (m) of the reference point's x, y and z at the stops. Empty: the box
    #: around the reference point's arcs at every pose of the scenario, plus ``margin``.
    x: list[float] = field(default_factory=list)
    y: list[float] = field(default_factory=list)
    z: list[float] = field(default_factory=list)
    #: Margin (m) around the derived volume.
    margin: float = 0.03
    #: [low, high] (degrees) of the fingers' yaw at the stops. Empty: the range of the
    #: gripper's yaw along the arcs, plus ``yaw_margin_deg``.
    yaw_deg: list[float] = field(default_factory=list)
    yaw_margin_deg: float = 10.0
    #: Number of stops along x, y and z.
    grid: list[int] = field(default_factory=lambda: [5, 5, 3])
    #: Gripper opening (m) at the stops (free gripper).
    opening: float = 0.03
    #: Every n-th stop is held out of the DLT to measure the triangulation error.
    hold_out_every: int = 4


@dataclass
class ObstacleSettings:
    """Fig. 22b: the learned trajectory executed by the free gripper past a fixed box."""

    #: Run the obstacle episode in ``run``.
    enabled: bool = True
    #: Where the trajectory is placed (as an application at this spanner pose would place
    #: it; the spanner itself is not in that scene). None: the first application pose.
    pose: SpannerPose | None = None
    #: The node (0-based) the box blocks; at least two nodes from either end.
    blocked_node: int = 15
    #: How deep (m) the gripper body would reach into the box at the blocked node.
    overlap: float = 0.006
    #: Opening (m) of the free gripper.
    opening: float = 0.03


@dataclass
class PoseRange:
    """Uniform random spanner poses for ``evaluate``: [low, high] of x, y (m) and of the
    handle's angle (degrees)."""

    x: list[float] = field(default_factory=lambda: [0.45, 0.62])
    y: list[float] = field(default_factory=lambda: [-0.04, 0.06])
    angle_deg: list[float] = field(default_factory=lambda: [-60.0, -20.0])


@dataclass
class SpannerSettings:
    """Everything a spanner run is built from (validated as
    :class:`~kiel_drake.behaviors.spanner.scenario.SpannerScenario`)."""

    #: The station: robot, table and stereo cameras (defaults: ``spanner.yaml``).
    station: Scenario = field(default_factory=Scenario)
    demonstration: DemonstrationSettings = field(default_factory=DemonstrationSettings)
    application: ApplicationSettings = field(default_factory=ApplicationSettings)
    calibration: CalibrationSettings = field(default_factory=CalibrationSettings)
    obstacle: ObstacleSettings = field(default_factory=ObstacleSettings)
    #: Where ``evaluate`` draws the spanner's random poses.
    evaluation: PoseRange = field(default_factory=PoseRange)
    #: Faults of the stereo cameras in the application loop (issue 18; ``--faults`` sets
    #: them), seeded per episode; the calibration and the demonstration see clean frames.
    camera_faults: CameraFaultsConfig = field(default_factory=CameraFaultsConfig)

    def all_poses(self) -> list[tuple[str, SpannerPose]]:
        """(field name, pose) of the demonstration, every application and the obstacle."""
        poses = [("demonstration.pose", self.demonstration.pose)]
        poses += [(f"application.poses[{k}]", p) for k, p in enumerate(self.application.poses)]
        if self.obstacle.enabled and self.obstacle.pose is not None:
            poses.append(("obstacle.pose", self.obstacle.pose))
        return poses

    def obstacle_pose(self) -> SpannerPose:
        """Where the Fig. 22b episode places the trajectory."""
        return self.obstacle.pose if self.obstacle.pose is not None \
            else self.application.poses[0]


def station_with(station: Scenario, *, spanner: SpannerPose | None = None,
                 movable_spanner: bool = False, obstacle: RigidTransform | None = None,
                 movable_obstacle: bool = False) -> Scenario:
    """The station scenario with the spanner welded at ``spanner`` (or, ``movable_spanner``,
    as a free body whose pose each episode sets and locks in the Context) and the Fig. 22b
    box welded at ``obstacle`` (or free, ``movable_obstacle``)."""
    for name in (SPANNER[0], OBSTACLE[0]):
        if name in model_names(station):
            raise ValueError(f"the station scenario already has a model '{name}'")
    if spanner is not None or movable_spanner:
        pose = spanner if spanner is not None else SpannerPose()
        kind = {"free_body": SPANNER[2]} if movable_spanner else {"weld_frame": SPANNER[2]}
        station = with_model(station, SPANNER[0], SPANNER[1], translation=[pose.x, pose.y, 0.0],
                             rpy_deg=[0.0, 0.0, pose.angle_deg], **kind)
    if obstacle is not None or movable_obstacle:
        X = obstacle if obstacle is not None else RigidTransform([0.6, 0.0, 0.2])
        rpy = np.degrees(X.rotation().ToRollPitchYaw().vector())
        kind = {"free_body": OBSTACLE[2]} if movable_obstacle else {"weld_frame": OBSTACLE[2]}
        station = with_model(station, OBSTACLE[0], OBSTACLE[1], translation=X.translation(),
                             rpy_deg=rpy, **kind)
    return station


def reference_point_world(q: np.ndarray) -> np.ndarray:
    """3-D gripper reference point of joint angles ``q`` (forward kinematics, §3.4)."""
    return forward_kinematics(np.asarray(q, float)).multiply(REFERENCE_IN_FLANGE)


def grasp_tcp(pose: SpannerPose, screw_angle: float = 0.0) -> RigidTransform:
    """TCP pose holding the handle turned by ``screw_angle`` (rad), fingers along it."""
    th = pose.angle + screw_angle
    return tcp_pose_down(pose.x + HANDLE_GRASP_RADIUS * math.cos(th),
                         pose.y + HANDLE_GRASP_RADIUS * math.sin(th), HANDLE_HEIGHT, th)


def ik(X_BT: RigidTransform, q_near: np.ndarray) -> np.ndarray:
    """Joint angles of TCP pose ``X_BT`` nearest ``q_near`` (analytic IK); raises
    ``UnreachablePoseError``."""
    return inverse_kinematics(flange_from_tcp(X_BT), q_near=np.asarray(q_near, float))[0]


def arc_points(pose: SpannerPose, angles: np.ndarray) -> np.ndarray:
    """(N, 3) reference points on the circle of ``pose`` at screw angles ``angles`` (rad)."""
    th = pose.angle + np.asarray(angles, float)
    return np.c_[pose.x + REFERENCE_RADIUS * np.cos(th), pose.y + REFERENCE_RADIUS * np.sin(th),
                 np.full(th.shape, REFERENCE_HEIGHT)]
