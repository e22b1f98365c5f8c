"""The closed loop of chapter 2, built once and reset per episode.

One Diagram: overhead camera → GreyCamera (small grey-level fluctuations, or salt and
pepper) → Snake (§2.3–2.4, started on the user's selection rectangle mapped into the image
through the plane calibration) → BoundaryFollower (§2.5) → station. The objects are free
bodies of a fixed pool (the objects of every scene that will be run); an episode puts its
scene's objects at their poses in the Context and leaves the others parked 5 m below the
table (their default pose: they fall freely there, out of view, touching nothing), so that
scene after scene runs without rebuilding the diagram.

The grey camera's noise is a pure function of (seed 0, frame time) (``systems/camera.py``).
With ``camera_faults`` (issue 18) a :class:`~kiel_drake.systems.camera.CameraFaults` stage
sits between the grey camera and the snake, seeded per episode in the Context (the trial's
seed); the snake then starts only on a frame its gate accepts (not blank, frozen, with a
brightness jump or a noise burst; impulse noise removed) and waits for the next otherwise.

What the loop itself believes (``declared_success``): the snake converged on a boundary,
its contour agrees with the object segmented in the snake's own frame
(:func:`~kiel_drake.behaviors.boundary.selfcheck.contour_agreement`, within the rule's
bounds), and the follower went round. A contour that does not agree is refused before the
arm moves: the loop declares failure and the arm stays home.

Ground truth (the objects' placed outlines, the arm's measured joint angles) is read only
to measure the result (:mod:`.measure`).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import VectorLogSink

from kiel_drake.behaviors.boundary.layout import initial_points
from kiel_drake.behaviors.boundary.measure import (
    failure_reason,
    path_errors,
    snake_errors,
    tip_positions,
)
from kiel_drake.behaviors.boundary.scenario import BoundaryScenario
from kiel_drake.behaviors.boundary.scene import BoundaryObject, BoundaryScene
from kiel_drake.behaviors.boundary.selfcheck import contour_agreement
from kiel_drake.robot.motion import yaw_of
from kiel_drake.robot.scenario_edit import with_objects
from kiel_drake.robot.station import (
    Scenario,
    SceneObject,
    build_station,
    project_to_overhead_image,
    station_plant,
)
from kiel_drake.systems.boundary import BoundaryFollower, FollowerStatus
from kiel_drake.systems.camera import CameraFaults, GreyCamera
from kiel_drake.systems.snake import Snake
from kiel_drake.vision.plane import PlaneCalibration

__all__ = ["BoundaryResult", "BoundaryLoop", "PARK_DEPTH", "WAIT_LIMIT"]

Pose2 = tuple[float, float, float]
#: Parked pool objects lie this far (m) below the table, out of the camera's view.
PARK_DEPTH = 5.0
#: The loop gives up waiting for the snake after this many simulated seconds.
WAIT_LIMIT = 30.0
_LOG_PERIOD = 0.02


@dataclass(frozen=True, kw_only=True)
class BoundaryResult:
    """One episode: the snake's contour, the tool's path, and their errors from the truth."""

    scene: str
    rule: str
    #: The trial's seed (it chose the random scene; it does not seed the camera noise).
    seed: int
    #: The snake found a boundary (a closed contour of at least 3 points).
    found: bool
    #: The arm went round the boundary.
    followed: bool
    #: The follower's account (planned path length, or why it failed).
    message: str
    snake_mean_px: float
    snake_hausdorff_px: float
    path_rms_mm: float
    path_max_mm: float
    #: The widest stretch (mm) of the true boundary the path's projection stays away from.
    largest_gap_mm: float
    #: Where the objects were put (x, y, yaw) and their final ground-truth poses (for
    #: measuring only), by name; and the largest displacement between the two (mm).
    placed: dict[str, Pose2]
    final_poses: dict[str, Pose2]
    objects_moved_mm: float
    #: The true boundary in table m and projected into the image (px).
    truth: np.ndarray
    truth_px: np.ndarray
    #: The frame the snake worked on, its initial points and its final contour (px).
    image: np.ndarray
    initial_points: np.ndarray
    contour: np.ndarray
    #: The table path the follower planned (M, 2, m) and the tool tip's measured path
    #: while following (K, 3, m); empty when it did not follow.
    planned_path: np.ndarray
    tip_path: np.ndarray
    #: The boundary's plane (table + object height) and the tool's set height above it (m).
    plane_z: float
    tool_height: float
    sim_time: float
    wall_time: float
    #: What the loop itself believes: the snake's contour agreed with its own frame and the
    #: arm went round (never read from ground truth), and why not.
    declared_success: bool = False
    declared_reason: str = ""
    #: Frames the snake's gate refused before it started, and the contour's agreement
    #: (mean, Hausdorff px) with the object segmented in the snake's frame.
    frames_skipped: int = 0
    agreement_px: tuple[float, float] = (float("nan"), float("nan"))

    @property
    def reason(self) -> str:
        """Why the episode misses its bounds (``""`` when it meets them)."""
        return failure_reason(rule=self.rule, found=self.found, followed=self.followed,
                              snake_mean_px=self.snake_mean_px,
                              snake_hausdorff_px=self.snake_hausdorff_px,
                              path_rms_mm=self.path_rms_mm, path_max_mm=self.path_max_mm,
                              message=self.message)

    @property
    def ok(self) -> bool:
        return self.reason == ""


def _pool_object(obj: BoundaryObject, k: int) -> SceneObject:
    return SceneObject(name=obj.name, outline=obj.outline_m().tolist(), height=obj.height,
                       color=list(obj.color), pose=[-2.0 - 0.5 * k, 0.0, 0.0], z=-PARK_DEPTH)


class BoundaryLoop:
    """The chapter-2 diagram for ``scenario``, with ``pool`` as its free bodies, built once.

    ``calibration`` is the plane calibration the follower maps the image contour with (and
    the snake's start is mapped by); ``meshcat`` (optional) shows every episode.
    """

    def __init__(self, scenario: BoundaryScenario, calibration: PlaneCalibration,
                 pool: Sequence[BoundaryObject], *, meshcat=None) -> None:
        names = [o.name for o in pool]
        if len(set(names)) != len(names):
            raise ValueError(f"pool object names must be unique, got {names}")
        self.scenario, self.calibration = scenario, calibration
        self._pool = {o.name: o for o in pool}
        self.station_scenario: Scenario = with_objects(
            scenario.station, [_pool_object(o, k) for k, o in enumerate(pool)])
        st = self.station_scenario
        self.plane_z = st.table_height + scenario.calibration.height
        q0 = np.asarray(st.q0, dtype=float)
        builder = DiagramBuilder()
        self._station = builder.AddNamedSystem("station", build_station(st, meshcat=meshcat))
        noise = scenario.camera
        self._grey = builder.AddNamedSystem("grey", GreyCamera(
            noise_std=noise.noise_std, salt_pepper=noise.salt_pepper, seed=0))
        spec = scenario.camera_faults.spec()
        self._faults = None
        if spec.active:
            self._faults = builder.AddNamedSystem("camera_faults", CameraFaults(
                spec, period=1.0 / float(st.cameras[0].fps)))
        sn = scenario.snake
        # A placeholder start; every episode sets its own in the Context.
        placeholder = np.array([[1.0, 1.0], [10.0, 1.0], [10.0, 10.0]])
        # the gate's frozen test needs sensor noise (a noise-free camera repeats itself)
        gate = {"check_frozen": noise.noise_std > 0 or spec.noise > 0}
        self._snake = builder.AddNamedSystem("snake", Snake(
            placeholder, rule="combined", iterations_per_update=sn.iterations_per_update,
            period=sn.period, frame_gate=gate, verify=partial(
                contour_agreement, threshold=sn.threshold),
            threshold=sn.threshold, max_hits=sn.max_hits))
        fo = scenario.follower
        self._follower = builder.AddNamedSystem("boundary_follower", BoundaryFollower(
            calibration, q0, plane_z=self.plane_z, height=fo.height, speed=fo.speed,
            spacing=fo.spacing))
        self._logger = builder.AddNamedSystem("joint_log", VectorLogSink(12, _LOG_PERIOD))
        camera = st.cameras[0].name
        builder.Connect(self._station.GetOutputPort(f"{camera}.rgba"), self._grey.get_input_port())
        image = self._grey.get_output_port()
        if self._faults is not None:
            builder.Connect(image, self._faults.GetInputPort("grey_image"))
            image = self._faults.GetOutputPort("grey_image")
        builder.Connect(image, self._snake.GetInputPort("grey_image"))
        builder.Connect(self._snake.GetOutputPort("contour"),
                        self._follower.GetInputPort("contour"))
        builder.Connect(self._snake.GetOutputPort("converged"),
                        self._follower.GetInputPort("converged"))
        for port in ("rx90.position", "gripper.position"):
            builder.Connect(self._follower.GetOutputPort(port), self._station.GetInputPort(port))
        builder.Connect(self._station.GetOutputPort("rx90.state"), self._logger.get_input_port())
        self.diagram = builder.Build()
        self.diagram.set_name("boundary")
        self._simulator = Simulator(self.diagram)
        self._plant = station_plant(self._station)
        self._bodies = {name: self._plant.GetBodyByName(name) for name in names}

    def _pool_body(self, obj: BoundaryObject):
        known = self._pool.get(obj.name)
        if known is None:
            raise ValueError(f"object '{obj.name}' is not in this loop's pool "
                             f"({', '.join(self._pool)})")
        same = (np.allclose(known.outline_m(), obj.outline_m()) and known.height == obj.height
                and np.allclose(known.color, obj.color))
        if not same:
            raise ValueError(f"object '{obj.name}' differs from the pool's body of that name "
                             "(outline, height or colour)")
        return self._bodies[obj.name]

    def _status(self, context) -> FollowerStatus:
        return self._follower.GetOutputPort("status").Eval(
            self._follower.GetMyContextFromRoot(context))

    def run(self, scene: BoundaryScene, *, seed: int = 0, follow: bool = True,
            home: bool = True, start_time: float = 0.0) -> BoundaryResult:
        """One episode of ``scene`` from a reset Context starting at ``start_time``: the
        snake, then (``follow``) the arm round the boundary and (``home``) back home; with
        ``home=False`` the episode ends when the tool has gone round."""
        bodies = [self._pool_body(o) for o in scene.objects]
        context = self._simulator.get_mutable_context()
        self.diagram.SetDefaultContext(context)
        context.SetTime(float(start_time))
        plant_context = self._plant.GetMyMutableContextFromRoot(context)
        for obj, body in zip(scene.objects, bodies, strict=True):
            x, y, yaw = (float(v) for v in obj.pose)
            self._plant.SetFreeBodyPose(plant_context, body, RigidTransform(
                RollPitchYaw(0.0, 0.0, yaw), [x, y, self.station_scenario.table_height]))
        start = initial_points(scene.selection, self.calibration,
                               self.scenario.snake.start_spacing)
        snake_context = self._snake.GetMyMutableContextFromRoot(context)
        self._snake.set_start(snake_context, start, scene.rule)
        if self._faults is not None:
            self._faults.set_seed(self._faults.GetMyMutableContextFromRoot(context), int(seed))
        self._logger.GetMutableLog(self._logger.GetMyMutableContextFromRoot(context)).Clear()
        self._simulator.Initialize()

        wall = time.perf_counter()
        status = self._status(context)
        while status.phase == "wait" and context.get_time() < start_time + WAIT_LIMIT:
            self._simulator.AdvanceTo(context.get_time() + 0.5)
            status = self._status(context)
            if not follow and status.phase != "wait":
                break
        snake_state = self._snake.get_snake_state(snake_context)
        contour = np.array(self._snake.GetOutputPort("contour").Eval(snake_context), float)
        image = snake_state.image.copy() if snake_state.image is not None else np.zeros(
            (self.station_scenario.cameras[0].height, self.station_scenario.cameras[0].width),
            np.uint8)
        followed = False
        went_round = False
        tips = np.zeros((0, 3))
        if follow and status.phase == "follow":
            end = status.t0 + status.duration if home else status.end_follow
            self._simulator.AdvanceTo(end + 0.1)
            went_round = self._status(context).phase in ("follow", "done") and \
                context.get_time() >= status.end_follow
            log = self._logger.GetLog(self._logger.GetMyContextFromRoot(context))
            times, states = log.sample_times(), log.data().T
            during = (times >= status.start_follow) & (times <= status.end_follow)
            tips = tip_positions(states[during, :6])
            followed = len(tips) > 0
        wall = time.perf_counter() - wall
        refused = snake_state.refused
        if refused:
            declared = refused
        elif status.phase == "failed" or status.phase == "wait":
            declared = status.message or "no boundary found in time"
        elif follow and not went_round:
            declared = "the arm did not go round"
        else:
            declared = ""

        # ---- measuring only: ground truth.
        truth = scene.truth()
        truth_px = project_to_overhead_image(self.station_scenario, truth, self.plane_z)
        mean_px, hausdorff_px = snake_errors(contour, truth_px)
        rms, largest, gap = path_errors(tips, truth, self.plane_z + self.scenario.follower.height)
        placed = {o.name: tuple(float(v) for v in o.pose) for o in scene.objects}
        final = self._final_poses(context, scene.objects)
        moved = max(float(np.hypot(final[n][0] - p[0], final[n][1] - p[1])) * 1000
                    for n, p in placed.items())
        return BoundaryResult(
            scene=scene.name, rule=scene.rule, seed=int(seed), found=len(contour) >= 3,
            followed=followed, message=status.message or "no boundary found",
            snake_mean_px=mean_px, snake_hausdorff_px=hausdorff_px, path_rms_mm=rms,
            path_max_mm=largest, largest_gap_mm=gap, placed=placed, final_poses=final,
            objects_moved_mm=moved, truth=truth, truth_px=truth_px, image=image,
            initial_points=start, contour=contour,
            planned_path=np.zeros((0, 2)) if status.path is None else np.array(status.path),
            tip_path=tips, plane_z=self.plane_z, tool_height=self.scenario.follower.height,
            sim_time=context.get_time() - start_time, wall_time=wall,
            declared_success=declared == "", declared_reason=declared,
            frames_skipped=len(snake_state.skipped), agreement_px=snake_state.agreement)

    def _final_poses(self, context, objects: Sequence[BoundaryObject]) -> dict[str, Pose2]:
        poses = self._station.GetOutputPort("body_poses").Eval(
            self._station.GetMyContextFromRoot(context))
        out = {}
        for obj in objects:
            X = poses[int(self._bodies[obj.name].index())]
            out[obj.name] = (float(X.translation()[0]), float(X.translation()[1]), yaw_of(X))
        return out
