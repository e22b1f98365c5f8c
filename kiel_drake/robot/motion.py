"""Motion plans for the RX90: tool poses → analytic IK → smooth joint trajectories (§1.3).

The report's robot controller took a tool pose and solved inverse kinematics itself (§1.3); here
:class:`MotionPlan` does that job. A plan is a sequence of segments — Cartesian straight-line
moves of the tool centre point (TCP), joint-space moves, gripper moves and waits — each
time-scaled with a minimum-jerk profile, sampled, solved with the closed-form IK of
:mod:`kiel_drake.robot.kinematics` (always the solution nearest the previous sample) and
joined into Drake ``PiecewisePolynomial`` trajectories for ``rx90.position`` and
``gripper.position``. Segments that would exceed half the RX90's joint velocity limits are
stretched in time.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.trajectories import PiecewisePolynomial

from kiel_drake.robot.kinematics import V_LIMIT, forward_kinematics, inverse_kinematics
from kiel_drake.robot.tool_point import flange_from_tcp, tcp_from_flange, tcp_pose_down

__all__ = [
    "MotionPlan",
    "plan_pick_and_place",
    "yaw_of",
]

_SAMPLE_DT = 0.05


def _min_jerk(tau: np.ndarray) -> np.ndarray:
    return 10 * tau**3 - 15 * tau**4 + 6 * tau**5


def _interpolate_pose(a: RigidTransform, b: RigidTransform, s: float) -> RigidTransform:
    p = (1 - s) * a.translation() + s * b.translation()
    qa = a.rotation().ToQuaternion()
    qb = b.rotation().ToQuaternion()
    return RigidTransform(RotationMatrix(qa.slerp(s, qb)), p)


@dataclass
class MotionPlan:
    """Builder of joint and gripper trajectories, starting at joint angles ``q0``."""

    q0: np.ndarray
    opening0: float = 0.06
    times: list[float] = field(default_factory=list)
    qs: list[np.ndarray] = field(default_factory=list)
    gripper_times: list[float] = field(default_factory=list)
    openings: list[float] = field(default_factory=list)
    marks: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.q0 = np.asarray(self.q0, dtype=float)
        self.times = [0.0]
        self.qs = [self.q0.copy()]
        self.gripper_times = [0.0]
        self.openings = [float(self.opening0)]

    @property
    def duration(self) -> float:
        return max(self.times[-1], self.gripper_times[-1])

    @property
    def q_end(self) -> np.ndarray:
        return self.qs[-1]

    def tcp_end(self) -> RigidTransform:
        """TCP pose at the end of the plan so far."""
        return tcp_from_flange(forward_kinematics(self.q_end))

    def _append(self, qs: list[np.ndarray], duration: float) -> None:
        start = self.duration
        n = len(qs)
        for k, q in enumerate(qs, start=1):
            self.times.append(start + duration * k / n)
            self.qs.append(q)
        self._hold_gripper_until(self.times[-1])

    def _hold_gripper_until(self, t: float) -> None:
        if t > self.gripper_times[-1] + 1e-9:
            self.gripper_times.append(t)
            self.openings.append(self.openings[-1])

    def _hold_arm_until(self, t: float) -> None:
        if t > self.times[-1] + 1e-9:
            self.times.append(t)
            self.qs.append(self.qs[-1].copy())

    def _stretch(self, qs: list[np.ndarray], duration: float) -> float:
        steps = np.diff(np.vstack([self.q_end] + qs), axis=0)
        # Minimum-jerk peaks at 1.875 × the mean rate; keep below half the joint limits.
        needed = float(np.max(np.abs(steps).sum(axis=0) * 1.875 / (0.5 * V_LIMIT)))
        return max(duration, needed)

    def move_tcp(self, X_BT: RigidTransform, duration: float) -> MotionPlan:
        """Straight-line TCP move to ``X_BT`` (orientation slerped) in about ``duration`` s."""
        if duration <= 0:
            raise ValueError(f"duration must be positive, got {duration}")
        start = self.tcp_end()
        n = max(2, int(np.ceil(duration / _SAMPLE_DT)))
        s_values = _min_jerk(np.arange(1, n + 1) / n)
        qs: list[np.ndarray] = []
        q_prev = self.q_end
        for s in s_values:
            X = _interpolate_pose(start, X_BT, float(s))
            q_prev = inverse_kinematics(flange_from_tcp(X), q_near=q_prev)[0]
            qs.append(q_prev)
        self._append(qs, self._stretch(qs, duration))
        return self

    def follow_tcp_path(self, poses: list[RigidTransform], speed: float) -> MotionPlan:
        """Move the TCP through ``poses`` (a polyline, from the current pose) at ``speed`` m/s.

        One minimum-jerk time scaling over the whole arc length (peak speed ``speed``), so
        the tool glides through the intermediate points without stopping.
        """
        if speed <= 0 or not poses:
            raise ValueError("follow_tcp_path needs poses and a positive speed")
        chain = [self.tcp_end(), *poses]
        points = np.array([X.translation() for X in chain])
        cumulative = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
        total = float(cumulative[-1])
        if total < 1e-9:
            return self
        duration = 1.875 * total / speed
        n = max(2, int(np.ceil(duration / _SAMPLE_DT)))
        qs: list[np.ndarray] = []
        q_prev = self.q_end
        for s in total * _min_jerk(np.arange(1, n + 1) / n):
            k = int(np.clip(np.searchsorted(cumulative, s) - 1, 0, len(chain) - 2))
            span = cumulative[k + 1] - cumulative[k]
            f = 0.0 if span < 1e-12 else float((s - cumulative[k]) / span)
            X = _interpolate_pose(chain[k], chain[k + 1], f)
            q_prev = inverse_kinematics(flange_from_tcp(X), q_near=q_prev)[0]
            qs.append(q_prev)
        self._append(qs, self._stretch(qs, duration))
        return self

    def move_joints(self, q_goal: np.ndarray, duration: float) -> MotionPlan:
        """Joint-space minimum-jerk move to ``q_goal``."""
        q_goal = np.asarray(q_goal, dtype=float)
        n = max(2, int(np.ceil(duration / _SAMPLE_DT)))
        s_values = _min_jerk(np.arange(1, n + 1) / n)
        qs = [self.q_end + s * (q_goal - self.q_end) for s in s_values]
        self._append(qs, self._stretch(qs, duration))
        return self

    def move_joints_to_tcp(self, X_BT: RigidTransform, duration: float) -> MotionPlan:
        """Joint-space move to the IK solution of ``X_BT`` nearest the current joints."""
        q_goal = inverse_kinematics(flange_from_tcp(X_BT), q_near=self.q_end)[0]
        return self.move_joints(q_goal, duration)

    def gripper(self, opening: float, duration: float) -> MotionPlan:
        """Open or close the gripper to ``opening`` (m) while the arm holds still."""
        start = self.duration
        self._hold_arm_until(start)
        self._hold_gripper_until(start)
        self.gripper_times.append(start + duration)
        self.openings.append(float(opening))
        self._hold_arm_until(start + duration)
        return self

    def mark(self, name: str) -> MotionPlan:
        """Remember the current end time of the plan under ``name`` (see :attr:`marks`)."""
        self.marks[name] = self.duration
        return self

    def wait(self, duration: float) -> MotionPlan:
        end = self.duration + duration
        self._hold_arm_until(end)
        self._hold_gripper_until(end)
        return self

    def q_trajectory(self) -> PiecewisePolynomial:
        self._hold_arm_until(self.duration)
        return PiecewisePolynomial.CubicShapePreserving(
            np.asarray(self.times), np.vstack(self.qs).T, zero_end_point_derivatives=True
        )

    def gripper_trajectory(self) -> PiecewisePolynomial:
        self._hold_gripper_until(self.duration)
        return PiecewisePolynomial.FirstOrderHold(
            np.asarray(self.gripper_times), np.asarray(self.openings)[None, :]
        )


def yaw_of(X: RigidTransform) -> float:
    """Rotation about the vertical of a pose's x axis (rad)."""
    return float(RollPitchYaw(X.rotation()).yaw_angle())


def plan_pick_and_place(
    q0: np.ndarray,
    pick: tuple[float, float, float],
    place: tuple[float, float, float],
    *,
    grasp_height: float,
    place_height: float | None = None,
    opening: float = 0.065,
    approach: float = 0.10,
    speed: float = 1.0,
    return_home: bool = True,
    plan: MotionPlan | None = None,
    close_to: float = 0.0,
    release_to: float | None = None,
) -> MotionPlan:
    """Pick at TCP pose ``pick`` = (x, y, gripper yaw) and place at ``place``, pointing down.

    Marks: ``closing`` (the gripper starts to close), ``lifted``, ``released`` (open again)
    and ``home``. ``speed`` > 1 shortens every segment. With ``plan`` given, the segments
    are appended to it (``q0`` is then the home pose to return to). The gripper is commanded
    to ``close_to`` (m): a little below the object's width squeezes gently (the finger
    drive is a spring, so the force is its stiffness times the difference). At the place it
    opens only to ``release_to`` (default ``opening``), so that the fingers do not sweep
    into neighbouring objects, and opens fully once lifted.
    """
    if speed <= 0:
        raise ValueError(f"speed must be positive, got {speed}")
    place_height = grasp_height if place_height is None else place_height
    k = 1.0 / speed
    high_pick = grasp_height + approach
    high_place = place_height + approach
    plan = plan if plan is not None else MotionPlan(q0, opening0=opening)
    plan.move_joints_to_tcp(tcp_pose_down(pick[0], pick[1], high_pick, pick[2]), 2.5 * k)
    plan.move_tcp(tcp_pose_down(pick[0], pick[1], grasp_height, pick[2]), 1.2 * k)
    plan.mark("closing").gripper(close_to, 1.0).wait(0.3)
    plan.move_tcp(tcp_pose_down(pick[0], pick[1], high_pick, pick[2]), 1.2 * k)
    plan.mark("lifted")
    plan.move_joints_to_tcp(tcp_pose_down(place[0], place[1], high_place, place[2]), 2.5 * k)
    plan.move_tcp(tcp_pose_down(place[0], place[1], place_height, place[2]), 1.2 * k)
    release_to = opening if release_to is None else min(release_to, opening)
    plan.mark("opening").gripper(release_to, 1.0).wait(0.2).mark("released")
    plan.move_tcp(tcp_pose_down(place[0], place[1], high_place, place[2]), 1.0 * k)
    if release_to < opening:
        plan.gripper(opening, 0.3)
    if return_home:
        plan.move_joints(q0, 2.0 * k).wait(0.3)
    plan.mark("home")
    return plan
