"""Drake systems of the vision-based navigation (report §4.2–4.5).

:class:`ObstacleDetector` (§4.2–4.3): SUSAN corners in the eye-in-hand image, Lucas–Kanade
correspondences into the next image after the hand has backed off 50 mm along its tool axis
(the calibrated motion of §4.3 item 1), the HME of RBF networks → 3D points relative to the
camera, and the camera pose from the forward kinematics of the *measured* joints → world
points. :class:`RBFInverseKinematics` (§4.4): hand position → joint angles by the mixture of
RBF networks. :class:`RBFNavigator` (§4.5, eq. 14–16): steps the hand through the force
field, alternating short sensing moves (back off 50 mm, come back) with navigation steps; the
obstacle points seen become repellers, local minima virtual repellers
(:class:`~kiel_drake.planning.force_field.Navigator`). The systems are thin: the algorithms
live in ``vision/``, ``learning/`` and ``planning/``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem

from kiel_drake.learning.hme import HMEReconstructor
from kiel_drake.learning.ik_mixture import IKMixture
from kiel_drake.planning.force_field import ForceField, Navigator
from kiel_drake.vision.flow import track_points
from kiel_drake.vision.susan import susan_corners

__all__ = [
    "ObstacleObservation",
    "ObstacleDetector",
    "RBFInverseKinematics",
    "NavigatorStatus",
    "RBFNavigator",
    "detect_obstacles",
]


@dataclass
class ObstacleObservation:
    """What the detector has seen so far (world frame)."""

    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    n_pairs: int = 0
    corners: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    camera_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    key_image: np.ndarray | None = None
    key_pose: RigidTransform | None = None
    first_near: np.ndarray | None = None
    first_corners: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


def detect_obstacles(
    near: np.ndarray,
    far: np.ndarray,
    hme: HMEReconstructor,
    X_WC_far: RigidTransform,
    *,
    susan_t: float = 18.0,
    max_corners: int = 300,
    depth_range: tuple[float, float] = (0.12, 0.8),
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Corners in ``near``, their flow into ``far`` (camera 50 mm back), HME → 3D (§4.3).

    Returns (corners in ``near`` (N, 2), points in the far camera frame (M, 3), points in the
    world (M, 3)); empty arrays when no corner is seen or tracked.
    """
    if not isinstance(X_WC_far, RigidTransform):
        raise TypeError("X_WC_far must be a RigidTransform")
    corners = susan_corners(near, susan_t, max_corners=max_corners)
    empty = np.zeros((0, 3))
    if corners.shape[0] == 0:
        return corners, empty, empty
    p1, p2, ok = track_points(near, far, corners)
    if not ok.any():
        return corners, empty, empty
    xyz = hme.reconstruct(p1[ok], p2[ok])
    good = np.all(np.isfinite(xyz), axis=1) & (xyz[:, 2] > depth_range[0]) & (
        xyz[:, 2] < depth_range[1])
    xyz = xyz[good]
    world = X_WC_far.multiply(xyz.T).T if xyz.size else empty
    return corners, xyz, world


class ObstacleDetector(LeafSystem):
    """Obstacle points from eye-in-hand images while the hand backs off (§4.2–4.3).

    ::

                      ┌──────────────────┐
        grey_image ──→│                  │──→ obstacles  (ObstacleObservation)
        rx90.state ──→│ ObstacleDetector │
                      └──────────────────┘

    Every ``period`` s, when the arm is at rest, the current image and camera pose (forward
    kinematics of the measured joints, ``camera_pose(q)``) are compared with the last key
    image: if the camera now stands ``step`` m behind it along its optical axis (within
    ``tolerance``), the pair is reconstructed and the world points appended; the current
    image becomes the new key image either way.
    """

    def __init__(
        self,
        hme: HMEReconstructor,
        camera_pose: Callable[[np.ndarray], RigidTransform],
        *,
        step: float = 0.05,
        tolerance: float = 0.004,
        period: float = 0.1,
        offset: float = 0.02,
        rest_speed: float = 0.01,
        susan_t: float = 18.0,
    ) -> None:
        super().__init__()
        if not isinstance(hme, HMEReconstructor) or not hme.is_fitted:
            raise TypeError("hme must be a trained HMEReconstructor")
        if not callable(camera_pose):
            raise TypeError("camera_pose must be callable q -> RigidTransform")
        self._hme, self._camera_pose = hme, camera_pose
        self._step, self._tol, self._rest = float(step), float(tolerance), float(rest_speed)
        self._susan_t = float(susan_t)
        self.DeclareAbstractInputPort("grey_image", AbstractValue.Make(np.zeros((1, 1), np.uint8)))
        self.DeclareVectorInputPort("rx90.state", 12)
        self._obs = self.DeclareAbstractState(AbstractValue.Make(ObstacleObservation()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, offset, self._update)
        self.DeclareStateOutputPort("obstacles", self._obs)

    def _update(self, context, state) -> None:
        x = self.get_input_port(1).Eval(context)
        if np.max(np.abs(x[6:])) > self._rest:
            return
        obs: ObstacleObservation = context.get_abstract_state(self._obs).get_value()
        X_WC = self._camera_pose(np.asarray(x[:6]))
        backed_off = False
        if obs.key_pose is not None:
            d = obs.key_pose.inverse().multiply(X_WC.translation())  # in the key camera frame
            angle = (obs.key_pose.rotation().inverse() @ X_WC.rotation()).ToAngleAxis().angle()
            backed_off = bool(np.hypot(d[0], d[1]) < self._tol
                              and abs(-d[2] - self._step) < self._tol and angle < 0.01)
            if not backed_off and np.linalg.norm(d) < 1e-3:
                return  # the same pose: keep the older key image (and render no new one)
        image = self.get_input_port(0).Eval(context)
        new = ObstacleObservation(obs.points, obs.n_pairs, obs.corners, obs.camera_points,
                                  image.copy(), X_WC, obs.first_near, obs.first_corners)
        if obs.key_pose is not None:
            if backed_off:
                corners, cam, world = detect_obstacles(obs.key_image, image, self._hme, X_WC,
                                                       susan_t=self._susan_t)
                new.points = np.vstack([obs.points, world])
                new.n_pairs = obs.n_pairs + 1
                new.corners, new.camera_points = corners, cam
                if obs.first_near is None:
                    new.first_near, new.first_corners = obs.key_image, corners
        state.get_mutable_abstract_state(self._obs).set_value(new)


class RBFInverseKinematics(LeafSystem):
    """Hand position → joint angles by the mixture of RBF networks (§4.4).

    ::

                         ┌──────────────────────┐
        hand_position ──→│ RBFInverseKinematics │──→ rx90.position
                         └──────────────────────┘

    A position outside the trained workspace raises ``ValueError`` (never an extrapolated
    joint vector); check goals with ``IKMixture.contains`` before the simulation.
    """

    def __init__(self, ik: IKMixture) -> None:
        super().__init__()
        if not isinstance(ik, IKMixture) or not ik.networks:
            raise TypeError("ik must be a trained IKMixture")
        self._ik = ik
        self.DeclareVectorInputPort("hand_position", 3)
        # A function of the input alone: recomputed when the commanded hand position changes
        # (the navigator's period), not at every plant step.
        self.DeclareVectorOutputPort("rx90.position", ik.n_joints, self._calc,
                                     {self.all_input_ports_ticket()})

    def _calc(self, context, output: BasicVector) -> None:
        p = np.asarray(self.get_input_port(0).Eval(context), dtype=float)
        output.SetFromVector(self._ik.query(p))


@dataclass
class NavigatorStatus:
    """State of :class:`RBFNavigator`."""

    phase: str = "start"
    target: np.ndarray = field(default_factory=lambda: np.zeros(3))
    anchor: np.ndarray = field(default_factory=lambda: np.zeros(3))
    travelled: float = 0.0
    pairs_seen: int = 0
    path: list = field(default_factory=list)
    opening: float = 0.08
    t_phase: float = 0.0
    n_sensing: int = 0
    message: str = ""


class RBFNavigator(LeafSystem):
    """Steps the hand through the force field of §4.5 (eq. 14–16) and grasps the goal.

    ::

                       ┌──────────────┐
        obstacles ────→│              │──→ hand_position
        rx90.state ───→│ RBFNavigator │──→ gripper.position
                       │              │──→ status
                       └──────────────┘

    Phases: ``sense`` (hold, then back off ``sense_step`` along −x, let the detector take
    the pair, come back), ``navigate`` (one field step of ``step_length`` every period; after
    ``sense_every`` m of path, sense again while the goal is further than ``sense_until``),
    ``approach`` (only when ``grasp_goal`` differs from the field's goal, see below),
    ``arrive``, ``grasp`` (close the gripper to ``grip_opening``), ``lift`` and ``done``. Steps
    are clipped into ``bounds`` (lower, upper corner), e.g. the IK mixture's trained box. The
    hand position is measured by ``hand_position(q)`` (forward kinematics of the measured
    joints). Obstacle points within ``goal_radius`` (horizontally) of the grasp goal are the
    goal's own corners and are not made repellers.

    **Pre-goal approach** (an engineering addition to §4.5, documented): a parallel-jaw hand
    can only close around the can if it arrives along its tool axis, centred on the can. When
    ``grasp_goal`` is given, the force field's goal is a *pre-goal* in front of the can (the
    caller puts it there); once the field has brought the hand to it, the hand moves in a
    straight line to ``grasp_goal`` at ``approach_step`` per period (slowing near the goal),
    then grasps. The lift is ramped at ``lift_step`` per period (a gentle grip tolerates no
    jerk).
    """

    def __init__(
        self,
        navigator: Navigator,
        hand_position: Callable[[np.ndarray], np.ndarray],
        *,
        start: np.ndarray,
        period: float = 0.1,
        offset: float = 0.05,
        sense_step: float = 0.05,
        sense_every: float = 0.08,
        sense_until: float = 0.16,
        max_sensing: int = 2,
        goal_radius: float = 0.10,
        grip_opening: float = 0.05,
        lift: float = 0.04,
        rest_speed: float = 0.01,
        settle: float = 0.4,
        bounds: tuple[np.ndarray, np.ndarray] | None = None,
        grasp_goal: np.ndarray | None = None,
        approach_step: float | None = None,
        lift_step: float | None = None,
        grip_time: float = 1.2,
        hold_time: float = 1.0,
    ) -> None:
        super().__init__()
        self._bounds = None if bounds is None else (np.asarray(bounds[0], dtype=float),
                                                    np.asarray(bounds[1], dtype=float))
        if not isinstance(navigator, Navigator):
            raise TypeError("navigator must be a force_field.Navigator")
        self._nav, self._hand = navigator, hand_position
        self._start = np.asarray(start, dtype=float)
        self._sense_step, self._sense_every = float(sense_step), float(sense_every)
        self._sense_until, self._max_sensing = float(sense_until), int(max_sensing)
        self._goal_radius, self._grip = float(goal_radius), float(grip_opening)
        self._lift, self._rest, self._settle = float(lift), float(rest_speed), float(settle)
        self._grasp_goal = (navigator.field.goal.copy() if grasp_goal is None
                            else np.asarray(grasp_goal, dtype=float).copy())
        if self._grasp_goal.shape != navigator.field.goal.shape or not np.all(
                np.isfinite(self._grasp_goal)):
            raise ValueError(f"grasp_goal must be a finite {navigator.field.goal.shape} vector, "
                             f"got {np.shape(grasp_goal)}")
        L = navigator.step_length
        self._approach_step = L if approach_step is None else float(approach_step)
        self._lift_step = L if lift_step is None else float(lift_step)
        if not (self._approach_step > 0 and self._lift_step > 0):
            raise ValueError("approach_step and lift_step must be positive")
        self._grip_time, self._hold_time = float(grip_time), float(hold_time)
        self._period = float(period)
        self._seen = 0
        self.DeclareAbstractInputPort("obstacles", AbstractValue.Make(ObstacleObservation()))
        self.DeclareVectorInputPort("rx90.state", 12)
        init = NavigatorStatus(target=self._start.copy(), anchor=self._start.copy())
        self._status = self.DeclareAbstractState(AbstractValue.Make(init))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, offset, self._update)
        self.DeclareVectorOutputPort("hand_position", 3, self._calc_hand,
                                     {self.all_state_ticket()})
        self.DeclareVectorOutputPort("gripper.position", 1, self._calc_gripper,
                                     {self.all_state_ticket()})
        self.DeclareStateOutputPort("status", self._status)

    @property
    def field(self) -> ForceField:
        """The force field as built so far (shared with the Navigator)."""
        return self._nav.field

    def _observe(self, obs: ObstacleObservation) -> None:
        if obs.points.shape[0] <= self._seen:
            return
        pts = obs.points[self._seen:]
        self._seen = obs.points.shape[0]
        g = self._grasp_goal
        far = np.hypot(pts[:, 0] - g[0], pts[:, 1] - g[1]) > self._goal_radius
        self._nav.observe(pts[far])

    def _update(self, context, state) -> None:
        s: NavigatorStatus = context.get_abstract_state(self._status).get_value()
        new = NavigatorStatus(**{k: getattr(s, k) for k in s.__dataclass_fields__})
        new.path = list(s.path)
        t = context.get_time()
        x = self.get_input_port(1).Eval(context)
        at_rest = np.max(np.abs(x[6:])) < self._rest
        obs: ObstacleObservation = self.get_input_port(0).Eval(context)
        P = np.asarray(self._hand(np.asarray(x[:6])))
        goal = self._grasp_goal
        phase = s.phase
        back = s.anchor - np.array([self._sense_step, 0.0, 0.0])
        if phase == "start":
            new.phase, new.t_phase = "sense_hold", t
            new.path.append(P.copy())
        elif phase == "sense_hold":
            # Rest at the anchor long enough for the detector to take the key image.
            if at_rest and t - s.t_phase >= self._settle:
                new.phase, new.target, new.t_phase = "sense_back", back, t
                new.pairs_seen = obs.n_pairs
        elif phase == "sense_back":
            new.target = self._ramp(s.target, back)
            if obs.n_pairs > s.pairs_seen or t - s.t_phase > 4.0:
                if obs.n_pairs == s.pairs_seen:
                    new.message += "sensing pair missed; "
                self._observe(obs)
                new.phase, new.target, new.t_phase = "return", s.anchor.copy(), t
                new.n_sensing = s.n_sensing + 1
        elif phase == "return":
            new.target = self._ramp(s.target, s.anchor)
            if np.linalg.norm(P - s.anchor) < 0.003 and at_rest:
                new.phase, new.travelled = "navigate", 0.0
        elif phase == "navigate":
            self._observe(obs)
            nxt = self._nav.advance(s.target)
            if self._bounds is not None:  # stay inside the workspace the IK was trained on
                nxt = np.clip(nxt, self._bounds[0], self._bounds[1])
            new.travelled = s.travelled + float(np.linalg.norm(nxt - s.target))
            new.target = nxt
            new.path.append(nxt.copy())
            if self._nav.reached:
                new.phase, new.t_phase = "approach", t
            elif (new.travelled >= self._sense_every and s.n_sensing < self._max_sensing
                  and np.linalg.norm(goal - nxt) > self._sense_until):
                new.phase, new.anchor, new.t_phase = "sense_hold", nxt.copy(), t
        elif phase == "approach":
            # Straight along the tool axis to the grasp goal, slowing down over the last 2 cm.
            left = float(np.linalg.norm(goal - s.target))
            step = self._approach_step * min(1.0, max(0.25, left / 0.02))
            new.target = self._ramp(s.target, goal, step)
            new.path.append(new.target.copy())
            if np.linalg.norm(new.target - goal) < 1e-9:
                new.phase, new.t_phase = "arrive", t
        elif phase == "arrive":
            if at_rest and np.linalg.norm(P - goal) < 0.01 or t - s.t_phase > 2.0:
                new.phase, new.t_phase, new.opening = "grasp", t, self._grip
        elif phase == "grasp":
            if t - s.t_phase > self._grip_time:
                new.phase, new.t_phase = "lift", t
        elif phase == "lift":
            top = goal + np.array([0.0, 0.0, self._lift])
            new.target = self._ramp(s.target, top, self._lift_step)
            ramp_time = self._period * np.ceil(self._lift / self._lift_step)
            if np.linalg.norm(new.target - top) < 1e-9 and (
                    t - s.t_phase > ramp_time + self._hold_time):
                new.phase = "done"
        state.get_mutable_abstract_state(self._status).set_value(new)

    def _ramp(self, a: np.ndarray, b: np.ndarray, step: float | None = None) -> np.ndarray:
        d = b - a
        n = float(np.linalg.norm(d))
        L = self._nav.step_length if step is None else step
        return b.copy() if n <= L else a + d * (L / n)

    def _calc_hand(self, context, output: BasicVector) -> None:
        s: NavigatorStatus = context.get_abstract_state(self._status).get_value()
        output.SetFromVector(s.target)

    def _calc_gripper(self, context, output: BasicVector) -> None:
        s: NavigatorStatus = context.get_abstract_state(self._status).get_value()
        output.SetFromVector([s.opening])
