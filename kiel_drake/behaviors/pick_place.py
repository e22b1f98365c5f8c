"""First closed loop: pick a flat block at a *given* pose and place it at a given pose.

Not a behaviour of the report but the base every behaviour stands on: pose goals → analytic
IK (:mod:`kiel_drake.robot.kinematics`) → smooth joint trajectory (Drake
``PiecewisePolynomial``) → the station's joint-level controllers. The block is held by the
fingers' friction alone (no weld, no teleport). Ground truth (``body_poses``) is read only at
the end, to measure the final pose error.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource

from kiel_drake.robot.kinematics import UnreachablePoseError
from kiel_drake.robot.motion import MotionPlan, plan_pick_and_place, yaw_of
from kiel_drake.robot.station import (
    Scenario,
    SceneObject,
    build_station,
    load_scenario,
    station_plant,
)
from kiel_drake.systems.camera import GreyCamera

__all__ = ["PickPlaceResult", "random_poses", "run_pick_place", "BLOCK_OUTLINE", "BLOCK_NAME"]

BLOCK_NAME = "block"
#: A 60 mm x 40 mm x 20 mm block, grasped across its 40 mm width.
BLOCK_OUTLINE = [[-0.03, -0.02], [0.03, -0.02], [0.03, 0.02], [-0.03, 0.02]]
BLOCK_HEIGHT = 0.02
OPEN = 0.065
GRASP_TCP_HEIGHT = 0.013  # TCP above the table when grasping: fingertips 3 mm clear of it


@dataclass
class PickPlaceResult:
    """Outcome of one pick-and-place episode, measured from ground truth."""

    pick: tuple[float, float, float]
    place: tuple[float, float, float]
    final: tuple[float, float, float]
    position_error_mm: float
    rotation_error_deg: float
    lifted: bool
    sim_time: float
    wall_time: float
    final_image: np.ndarray | None

    @property
    def realtime_factor(self) -> float:
        return self.sim_time / self.wall_time if self.wall_time > 0 else float("inf")


def random_poses(seed: int) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """A random pick pose and place pose (x, y, yaw) on the table, at least 0.12 m apart."""
    rng = np.random.default_rng(seed)
    while True:
        a = (rng.uniform(0.45, 0.75), rng.uniform(-0.2, 0.2), rng.uniform(-np.pi, np.pi))
        b = (rng.uniform(0.45, 0.75), rng.uniform(-0.2, 0.2), rng.uniform(-np.pi, np.pi))
        if np.hypot(a[0] - b[0], a[1] - b[1]) > 0.12:
            return a, b


def _grasp_yaw(object_yaw: float) -> float:
    """Gripper yaw closing across the block's 40 mm side, the equivalent nearest zero."""
    return float((object_yaw + np.pi / 2) % np.pi - np.pi / 2)


def plan_pick_place(
    q0: np.ndarray,
    pick: tuple[float, float, float],
    place: tuple[float, float, float],
    table_height: float = 0.0,
) -> MotionPlan:
    """The joint and gripper trajectory of one pick and place (block poses as x, y, yaw)."""
    grasp_yaw = _grasp_yaw(pick[2])
    place_yaw = float(np.arctan2(np.sin(grasp_yaw + place[2] - pick[2]),
                                 np.cos(grasp_yaw + place[2] - pick[2])))
    z_grasp = table_height + GRASP_TCP_HEIGHT
    return plan_pick_and_place(q0, (pick[0], pick[1], grasp_yaw), (place[0], place[1], place_yaw),
                               grasp_height=z_grasp, place_height=z_grasp + 0.001, opening=OPEN)


def run_pick_place(
    pick: tuple[float, float, float] | None = None,
    place: tuple[float, float, float] | None = None,
    *,
    seed: int = 0,
    scenario: Scenario | None = None,
    camera_size: int | None = None,
    meshcat=None,
) -> PickPlaceResult:
    """Simulate one pick and place; ``pick``/``place`` default to :func:`random_poses(seed)`.

    Raises :class:`~kiel_drake.robot.kinematics.UnreachablePoseError` (a ValueError) before
    simulating anything when a pose cannot be reached.
    """
    if pick is None or place is None:
        random_pick, random_place = random_poses(seed)
        pick = pick or random_pick
        place = place or random_place
    scenario = scenario or load_scenario()
    if camera_size is not None:
        for camera in scenario.cameras:
            scale = camera_size / camera.width
            camera.width = camera.height = camera_size
            camera.focal.x = camera.focal.x * scale if camera.focal.x else None
            camera.focal.y = camera.focal.y * scale if camera.focal.y else None
    scenario.objects = [
        obj for obj in scenario.objects if obj.name != BLOCK_NAME
    ] + [SceneObject(name=BLOCK_NAME, outline=BLOCK_OUTLINE, pose=list(pick), height=BLOCK_HEIGHT,
                     color=[0.95, 0.93, 0.88, 1.0])]
    try:
        plan = plan_pick_place(np.asarray(scenario.q0), pick, place, scenario.table_height)
    except UnreachablePoseError as err:
        raise UnreachablePoseError(f"pick {pick} / place {place}: {err}") from None

    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", build_station(scenario, meshcat=meshcat))
    q_source = builder.AddNamedSystem("q_plan", TrajectorySource(plan.q_trajectory()))
    g_source = builder.AddNamedSystem("gripper_plan", TrajectorySource(plan.gripper_trajectory()))
    builder.Connect(q_source.get_output_port(), station.GetInputPort("rx90.position"))
    builder.Connect(g_source.get_output_port(), station.GetInputPort("gripper.position"))
    grey = None
    if scenario.cameras:
        grey = builder.AddNamedSystem("overhead_grey", GreyCamera())
        builder.Connect(station.GetOutputPort(f"{scenario.cameras[0].name}.rgba"),
                        grey.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant = station_plant(station)
    block = plant.GetBodyByName(BLOCK_NAME)

    wall_start = time.perf_counter()
    simulator.AdvanceTo(plan.marks["lifted"])
    station_context = station.GetMyContextFromRoot(context)
    X_WB = station.GetOutputPort("body_poses").Eval(station_context)[int(block.index())]
    lifted = bool(X_WB.translation()[2] > scenario.table_height + 0.05)
    simulator.AdvanceTo(plan.duration)
    wall = time.perf_counter() - wall_start

    X_WB: RigidTransform = station.GetOutputPort("body_poses").Eval(station_context)[
        int(block.index())
    ]
    final = (float(X_WB.translation()[0]), float(X_WB.translation()[1]), yaw_of(X_WB))
    position_error = float(np.hypot(final[0] - place[0], final[1] - place[1])) * 1000.0
    dyaw = final[2] - place[2]
    rotation_error = abs(float(np.degrees(np.arctan2(np.sin(dyaw), np.cos(dyaw)))))
    image = None
    if grey is not None:
        image = grey.get_output_port().Eval(grey.GetMyContextFromRoot(context))
    return PickPlaceResult(
        pick=tuple(pick), place=tuple(place), final=final,
        position_error_mm=position_error, rotation_error_deg=rotation_error, lifted=lifted,
        sim_time=plan.duration, wall_time=wall, final_image=image,
    )
