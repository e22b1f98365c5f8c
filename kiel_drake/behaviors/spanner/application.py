"""Applying the learned trajectory: the spanner turns the screw (report §3.5.2, §3.6).

The screw and spanner stand at a new pose; the operator gives the start (the grasp of the
handle) and the orientation φ_xy = (the handle's angle) − (its angle at the
demonstration). The robot grasps the handle (a prepared motion), the start point is the
reference point measured by the cameras once the handle is held, the structure is placed
there (§3.5.2), and the :class:`~kiel_drake.systems.trajectory.TrajectoryAttractor`, fed
with the stereo reconstruction at 10 Hz, drives the arm node by node: the spanner turns the
screw through the friction grasp, in Drake's simulator with hydroelastic contact.

:class:`SpannerApplications` builds the loop once (:class:`~.loop.AttractionLoop`, the
spanner a free body) and runs an episode per pose. The result is measured from ground truth
after the fact (the screw angle, the joint angles' forward kinematics).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform

from kiel_drake.behaviors.spanner.checks import APPROACH_HEIGHT
from kiel_drake.behaviors.spanner.knowledge import SpannerKnowledge
from kiel_drake.behaviors.spanner.loop import AttractionLoop
from kiel_drake.behaviors.spanner.measurement import (
    circle_deviation,
    polyline_distance,
    reference_path,
)
from kiel_drake.behaviors.spanner.scene import HANDLE_WIDTH, SpannerPose, SpannerSettings, grasp_tcp
from kiel_drake.robot.motion import MotionPlan

__all__ = ["GRIP_SQUEEZE", "DECLARED_PATH_MM", "ApplicationResult", "grasp_plan",
           "SpannerApplications"]

#: The fingers are commanded this far (m) below the handle's width: a gentle grip.
GRIP_SQUEEZE = 0.01
#: The loop calls its run a success when its measured path stayed this close (mm) to the
#: placed nodes (the evaluation's bound on the true path is 2 mm).
DECLARED_PATH_MM = 2.0


@dataclass(frozen=True, kw_only=True)
class ApplicationResult:
    """One application episode, measured from ground truth after the fact."""

    pose: SpannerPose
    done: bool
    message: str
    #: Attractor updates: times (N,), stereo-measured input (N, 3), commanded reference
    #: point (N, 3) and the true reference point then (N, 3, forward kinematics).
    times: np.ndarray
    measured: np.ndarray
    commanded: np.ndarray
    truth_at_updates: np.ndarray
    #: The nodes as placed at the measured start point (M, 3).
    nodes: np.ndarray
    #: The true reference-point path after the hand-over (20 Hz) and its distance from the
    #: ideal circle of the true pose (m).
    path: np.ndarray
    path_deviation: np.ndarray
    #: Error sources (m): the stereo error of the start point; the placed nodes' distance
    #: from the ideal circle; the true path's distance from the placed nodes' polyline.
    start_error: float
    node_deviation: np.ndarray
    following_error: np.ndarray
    #: The screw's turn (rad, ground truth) and the final pose (x, y, yaw) of its post.
    screw_turn: float
    spanner_final: tuple[float, float, float]
    skipped: tuple[int, ...]
    tracking_found: float
    sim_time: float
    wall_time: float
    #: What the loop itself believes (from its cameras, never ground truth): it reached the
    #: last node without stopping, and its measured reference points stayed within
    #: ``DECLARED_PATH_MM`` of its placed nodes (the median of each three consecutive
    #: measurements); why not; that largest distance (m).
    declared_success: bool = False
    declared_reason: str = ""
    measured_deviation: float = float("nan")
    frames_skipped: int = 0

    @property
    def stereo_error(self) -> np.ndarray:
        """|measured − true| reference point at the attractor updates (m)."""
        return np.linalg.norm(self.measured - self.truth_at_updates, axis=1)


def grasp_plan(pose: SpannerPose, q0: np.ndarray, opening0: float = 0.06,
               durations: tuple[float, ...] = (2.0, 1.0, 0.5, 0.3)) -> MotionPlan:
    """The operator's start: to above the handle, down to it, close gently, settle (the
    four ``durations``, s)."""
    grasp = grasp_tcp(pose)
    above = RigidTransform(grasp.rotation(), grasp.translation() + [0.0, 0.0, APPROACH_HEIGHT])
    plan = MotionPlan(np.asarray(q0, float), opening0=opening0)
    plan.move_joints_to_tcp(above, durations[0]).move_tcp(grasp, durations[1])
    plan.gripper(HANDLE_WIDTH - GRIP_SQUEEZE, durations[2]).mark("grasped").wait(durations[3])
    return plan


class SpannerApplications:
    """The application loop, built once; :meth:`run` applies the structure at a pose.

    ``max_nodes`` executes only the first nodes (short test runs)."""

    def __init__(self, scenario: SpannerSettings, knowledge: SpannerKnowledge, *,
                 max_nodes: int | None = None, meshcat=None) -> None:
        if max_nodes is not None and not 2 <= int(max_nodes):
            raise ValueError(f"max_nodes must be >= 2, got {max_nodes}")
        structure = knowledge.structure
        count = len(structure) if max_nodes is None else min(int(max_nodes), len(structure))
        self.scenario, self.knowledge = scenario, knowledge
        self.loop = AttractionLoop(scenario, knowledge.calibration, structure, grasped=True,
                                   with_spanner=True, node_count=count, meshcat=meshcat)

    def run(self, pose: SpannerPose, *, log=None, seed: int = 0) -> ApplicationResult:
        """Grasp the handle at ``pose`` and execute the learned structure from there
        (``seed``: the camera faults', if the scenario has any)."""
        station = self.scenario.station
        plan = grasp_plan(pose, np.asarray(station.q0, float), station.gripper_opening0,
                          tuple(self.scenario.application.grasp_durations))
        phi_xy = pose.angle - self.knowledge.demonstration_pose.angle
        episode = self.loop.run(plan, phi_xy=phi_xy, spanner=pose, log=log, fault_seed=seed)
        status = episode.status
        history = status.history
        times = np.array([h[0] for h in history])
        measured = np.array([h[1] for h in history]).reshape(-1, 3)
        commanded = np.array([h[3] for h in history]).reshape(-1, 3)
        # ---- measuring only: ground truth from the joint angles and the screw
        handover = self.loop.handover
        after = episode.arm_times >= handover + 0.2
        path = reference_path(episode.arm_times[after], episode.arm_q[after])
        truth_at = reference_path(episode.arm_times, episode.arm_q, times)
        nodes = status.nodes if status.started else np.zeros((0, 3))
        start_error = float(np.linalg.norm(measured[0] - truth_at[0])) if len(times) \
            else float("nan")
        following = (polyline_distance(path, nodes)[0] if len(nodes) >= 2 and len(path)
                     else np.zeros(0))
        done = bool(status.done)
        if episode.stopped:
            message = f"stopped at node {status.target_index}: {episode.stopped}"
        else:
            message = "done" if done else f"stopped at node {status.target_index} (timeout)"
        # ---- the loop's own account: its measurements against its own placed nodes
        own = (polyline_distance(measured[1:], status.nodes)[0]
               if status.started and len(status.nodes) >= 2 and len(measured) > 1
               else np.zeros(0))
        # a single stereo measurement off by a millimetre or two is no path deviation: the
        # loop judges the median of each three consecutive ones
        if len(own) >= 3:
            own = np.median(np.lib.stride_tricks.sliding_window_view(own, 3), axis=1)
        own_max = float(own.max()) if len(own) else float("nan")
        if not done or episode.stopped:
            declared = message
        elif not own_max * 1e3 <= DECLARED_PATH_MM:
            declared = f"measured path {own_max * 1e3:.2f} mm off the nodes"
        else:
            declared = ""
        return ApplicationResult(
            pose=pose, done=done, message=message, times=times, measured=measured,
            commanded=commanded, truth_at_updates=truth_at, nodes=nodes, path=path,
            path_deviation=circle_deviation(path, pose) if len(path) else np.zeros(0),
            start_error=start_error,
            node_deviation=circle_deviation(nodes, pose) if len(nodes) else np.zeros(0),
            following_error=following,
            screw_turn=episode.screw_angle, spanner_final=episode.spanner_final,
            skipped=tuple(status.attractor.skipped if status.attractor else ()),
            tracking_found=float(np.mean(episode.found_both)) if len(episode.found_both)
            else 0.0,
            sim_time=episode.sim_time, wall_time=episode.wall_time,
            declared_success=declared == "", declared_reason=declared,
            measured_deviation=own_max, frames_skipped=episode.frames_skipped)
