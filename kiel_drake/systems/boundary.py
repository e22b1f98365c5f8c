"""BoundaryFollower: move the end effector along a boundary found by the snake (report §2.5).

"Using a simple camera arrangement with the optical axis directed perpendicular to the flat
objects, it is easy to reconstruct the image snake points into real world coordinates. Thus
a manipulator end-effector can move along the boundaries of arranged objects, e.g. to weld
the objects together." (§2.5)

The image contour goes through the plane calibration (image → table homography of the
objects' top plane, :mod:`kiel_drake.vision.plane`), is resampled at a fixed spacing, and
becomes a closed tool path ``height`` above the boundary with the tool orthogonal to the
plane; the arm then runs round it once at a set speed and returns home.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.trajectories import PiecewisePolynomial

from kiel_drake.robot.kinematics import UnreachablePoseError
from kiel_drake.robot.motion import MotionPlan
from kiel_drake.robot.tool_point import tcp_pose_down
from kiel_drake.vision.plane import PlaneCalibration
from kiel_drake.vision.snake import resample_closed

__all__ = ["BoundaryFollower", "FollowerStatus", "TIP_BELOW_TCP", "boundary_path"]

#: The tool tip is the closed fingertips, 10 mm past the TCP along the tool axis.
TIP_BELOW_TCP = 0.010


def boundary_path(contour_px: np.ndarray, calibration: PlaneCalibration,
                  spacing: float = 0.004) -> np.ndarray:
    """Closed table-plane path (M, 2) in m from an image contour (N, 2) in px."""
    contour = np.asarray(contour_px, dtype=float)
    if contour.ndim != 2 or contour.shape[1] != 2 or len(contour) < 3:
        raise ValueError(f"a contour needs at least 3 (u, v) points, got shape {contour.shape}")
    table = calibration.image_to_table(contour)
    return resample_closed(table, spacing)


@dataclass(frozen=True, kw_only=True)
class FollowerStatus:
    """The follower's abstract state (replaced, never changed, by an update)."""

    #: ``wait`` (for the snake) → ``follow`` → ``done``; or ``failed``.
    phase: str = "wait"
    #: What happened, for people.
    message: str = ""
    #: The closed table path (M, 2) in m, once planned.
    path: np.ndarray | None = None
    #: Joint trajectory of the run round the boundary (local time from ``t0``).
    q_trajectory: PiecewisePolynomial | None = None
    #: Time (s) the plan was made and started.
    t0: float = 0.0
    #: Times (s) the tool starts and ends going round the boundary.
    start_follow: float = 0.0
    end_follow: float = 0.0
    #: Duration (s) of the whole plan (approach, round, lift, home).
    duration: float = 0.0


class BoundaryFollower(LeafSystem):
    """Snake contour in the image → end-effector path along the boundary (§2.5).

    ::

                     ┌──────────────────┐
        contour ────→│                  │──→ rx90.position
        converged ──→│ BoundaryFollower │──→ gripper.position
                     │                  │──→ status
                     └──────────────────┘

    An empty ``contour`` (the snake finished without finding a boundary) ends it with
    "no boundary found"; the arm does not move. Otherwise it waits until ``converged`` is 1,
    then plans once: approach above the first path point,
    descend to ``height`` above the boundary plane (z = ``plane_z``), run round the closed
    path at ``speed`` m/s with the tool pointing down, lift, go home.
    """

    def __init__(self, calibration: PlaneCalibration, q_home: np.ndarray, *, plane_z: float,
                 height: float = 0.010, speed: float = 0.04, yaw: float = 0.0,
                 spacing: float = 0.004, period: float = 0.1, offset: float = 0.06):
        super().__init__()
        if height <= 0:
            raise ValueError(f"height must be positive, got {height}")
        self._calibration, self._q_home = calibration, np.asarray(q_home, dtype=float)
        self._plane_z, self._height, self._speed = plane_z, height, speed
        self._yaw, self._spacing = yaw, spacing
        self.DeclareAbstractInputPort("contour", AbstractValue.Make(np.zeros((0, 2))))
        self.DeclareVectorInputPort("converged", 1)
        self._status = self.DeclareAbstractState(AbstractValue.Make(FollowerStatus()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, offset, self._update)
        # The commands depend on the clock and the status only: computed once per plant step.
        tickets = {self.time_ticket(), self.abstract_state_ticket(self._status)}
        self.DeclareVectorOutputPort("rx90.position", 6, self._calc_q, tickets)
        self.DeclareVectorOutputPort("gripper.position", 1, self._calc_gripper, tickets)
        self.DeclareStateOutputPort("status", self._status)

    def plan(self, contour_px: np.ndarray) -> tuple[MotionPlan, np.ndarray]:
        """The motion plan (and table path) for one run round the contour."""
        path = boundary_path(contour_px, self._calibration, self._spacing)
        z_tcp = self._plane_z + self._height + TIP_BELOW_TCP
        plan = MotionPlan(self._q_home, opening0=0.0)
        x0, y0 = path[0]
        plan.move_joints_to_tcp(tcp_pose_down(x0, y0, z_tcp + 0.08, self._yaw), 2.5)
        plan.move_tcp(tcp_pose_down(x0, y0, z_tcp, self._yaw), 1.2).wait(0.2)
        plan.mark("follow")
        loop = [tcp_pose_down(x, y, z_tcp, self._yaw) for x, y in np.vstack([path[1:], path[:1]])]
        plan.follow_tcp_path(loop, self._speed)
        plan.mark("followed")
        plan.move_tcp(tcp_pose_down(x0, y0, z_tcp + 0.08, self._yaw), 1.0)
        plan.move_joints(self._q_home, 2.0).wait(0.2)
        return plan, path

    def _update(self, context, state) -> None:
        s: FollowerStatus = context.get_abstract_state(self._status).get_value()
        t = context.get_time()
        new = s
        if s.phase == "wait" and len(self.get_input_port(0).Eval(context)) == 0:
            new = replace(s, phase="failed",
                          message="no boundary found (the snake found no object)")
        elif s.phase == "wait" and self.get_input_port(1).Eval(context)[0] > 0.5:
            contour = self.get_input_port(0).Eval(context)
            try:
                plan, path = self.plan(contour)
            except (ValueError, UnreachablePoseError) as err:
                new = replace(s, phase="failed", message=f"no path along the boundary: {err}")
            else:
                length = float(np.linalg.norm(np.diff(np.vstack([path, path[:1]]), axis=0),
                                              axis=1).sum())
                new = FollowerStatus(
                    phase="follow", t0=t, path=path, q_trajectory=plan.q_trajectory(),
                    start_follow=t + plan.marks["follow"], end_follow=t + plan.marks["followed"],
                    duration=plan.duration,
                    message=f"following a {length * 1000:.0f} mm boundary, {len(path)} points, "
                            f"{self._height * 1000:.0f} mm above it")
        elif s.phase == "follow" and t >= s.t0 + s.duration:
            new = replace(s, phase="done")
        if new is not s:
            state.get_mutable_abstract_state(self._status).set_value(new)

    def _local(self, context) -> tuple[FollowerStatus, float]:
        s: FollowerStatus = context.get_abstract_state(self._status).get_value()
        return s, float(np.clip(context.get_time() - s.t0, 0.0, s.duration))

    def _calc_q(self, context, output: BasicVector) -> None:
        s, local = self._local(context)
        if s.q_trajectory is None:
            output.SetFromVector(self._q_home)
        else:
            output.SetFromVector(s.q_trajectory.value(local).ravel())

    def _calc_gripper(self, context, output: BasicVector) -> None:
        output.SetFromVector([0.0])  # fingers closed: their tips are the tool
