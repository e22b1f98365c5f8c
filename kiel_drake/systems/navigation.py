"""Drake systems of the vision-based navigation (report §4.2–4.5).

:class:`ObstacleDetector` (§4.2–4.3): SUSAN corners in the eye-in-hand image, Lucas–Kanade
correspondences into the next image after the hand has backed off 50 mm along its tool axis
(the calibrated motion of §4.3 item 1), the HME of RBF networks → 3D points relative to the
camera, and the camera pose from the forward kinematics of the *measured* joints → world
points. :class:`RBFInverseKinematics` (§4.4): hand position → joint angles by the mixture of
RBF networks. :class:`RBFNavigator` (§4.5, eq. 14–16): steps the hand through the force
field, alternating short sensing moves (back off 50 mm, come back) with navigation steps; the
obstacle points seen become repellers, local minima virtual repellers
(:class:`~kiel_drake.planning.force_field.Navigator`). :class:`SeededImageNoise` adds the
camera's grey-level noise. The systems are thin: the algorithms live in ``vision/``,
``learning/`` and ``planning/``.

All changing state lives in the Context (abstract state, replaced by a new value at every
update, never changed in place; the noise seed is a parameter): the same diagram run from two
fresh contexts, or again after ``SetDefaultContext``, gives the same outputs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem
from scipy.spatial import cKDTree

from kiel_drake.learning.hme import HMEReconstructor
from kiel_drake.learning.ik_mixture import IKMixture
from kiel_drake.planning.force_field import Navigator, NavigatorState
from kiel_drake.planning.goal_points import estimate_goal
from kiel_drake.vision.flow import track_points
from kiel_drake.vision.plausibility import (
    frame_is_plausible,
    remove_impulse_noise,
    still_frames_agree,
)
from kiel_drake.vision.susan import susan_corners

__all__ = [
    "SeededImageNoise",
    "ObstacleObservation",
    "ObstacleDetector",
    "RBFInverseKinematics",
    "NavigatorStatus",
    "RBFNavigator",
    "GoalEstimator",
    "detect_obstacles",
]


class SeededImageNoise(LeafSystem):
    """Additive Gaussian grey-level noise, drawn per frame from (seed, time): no generator state.

    ::

                      ┌──────────────────┐
        grey_image ──→│ SeededImageNoise │──→ grey_image
                      └──────────────────┘

    The camera noise of §4.2's video camera. The noise of the frame at time t is drawn from a
    generator seeded with (``seed``, round(t / 1 ms)), so it is a pure function of the image,
    the time and the seed; the seed is a numeric parameter of the Context
    (:meth:`set_seed`), so a trial sets its own without rebuilding the diagram.
    """

    def __init__(self, noise_std: float = 1.0, seed: int = 0) -> None:
        super().__init__()
        if not (np.isfinite(noise_std) and noise_std >= 0):
            raise ValueError(f"noise_std must be a finite number >= 0, got {noise_std!r}")
        self._std = float(noise_std)
        self._seed = self.DeclareNumericParameter(BasicVector([float(int(seed))]))
        self.DeclareAbstractInputPort("grey_image", AbstractValue.Make(np.zeros((1, 1), np.uint8)))
        self.DeclareAbstractOutputPort(
            "grey_image", lambda: AbstractValue.Make(np.zeros((1, 1), np.uint8)), self._calc,
            {self.all_input_ports_ticket(), self.time_ticket(), self.all_parameters_ticket()})

    def set_seed(self, context, seed: int) -> None:
        """Use ``seed`` in ``context`` (this system's context)."""
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be an int >= 0, got {seed!r}")
        context.get_mutable_numeric_parameter(self._seed).SetAtIndex(0, float(seed))

    def _calc(self, context, output: AbstractValue) -> None:
        image = np.asarray(self.get_input_port(0).Eval(context))
        if self._std == 0.0:
            output.set_value(image.copy())
            return
        seed = int(context.get_numeric_parameter(self._seed).GetAtIndex(0))
        rng = np.random.default_rng([seed, int(round(context.get_time() * 1000.0))])
        noisy = image.astype(np.float32) + rng.normal(0.0, self._std, image.shape)
        output.set_value(np.clip(np.rint(noisy), 0, 255).astype(np.uint8))


@dataclass(frozen=True)
class ObstacleObservation:
    """What the detector has seen so far (world frame); a value, replaced at each update.

    ``points``: all reconstructed world points so far; ``n_pairs``: sensing pairs used;
    ``corners`` / ``camera_points``: the last pair's corners and camera-frame points;
    ``key_image`` / ``key_pose``: the image and camera pose the next pair starts from;
    ``first_near`` / ``first_corners``: the first pair's near image and its corners (Fig. 25);
    ``viewpoints``: for every point, the position of the camera that reconstructed it (the
    pair's far camera, world; the depth error of flow grows with the distance, so nearer
    views are trusted more).
    """

    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    viewpoints: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    n_pairs: int = 0
    corners: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    camera_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    key_image: np.ndarray | None = None
    key_pose: RigidTransform | None = None
    first_near: np.ndarray | None = None
    first_corners: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    #: Frames read at rest and refused by the frame check (``confirm_frames``).
    skipped_frames: int = 0


def detect_obstacles(
    near: np.ndarray,
    far: np.ndarray,
    hme: HMEReconstructor,
    X_WC_far: RigidTransform,
    *,
    susan_t: float = 18.0,
    max_corners: int = 300,
    depth_range: tuple[float, float] = (0.12, 0.8),
    baseline_scale: float = 1.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Corners in ``near``, their flow into ``far`` (camera 50 mm back), HME → 3D (§4.3).

    ``baseline_scale``: the back-off of this pair over the one the HME was trained for. The
    pair of a scene seen with back-off b' is the pair of the scene scaled by b/b' seen with
    back-off b (the camera moves along its axis; the image of a scaled scene from a scaled
    distance is the same image), so the HME's points times b'/b are this scene's: exact for
    any camera model, distortion included. ``depth_range`` applies after the scaling.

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
    xyz = hme.reconstruct(p1[ok], p2[ok]) * float(baseline_scale)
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
        rx90.state ──→│ ObstacleDetector │──→ looked     (bool: the last update read a frame)
        watch ───────→│                  │
                      └──────────────────┘

    Every ``period`` s, when the arm is at rest, the current image and camera pose (forward
    kinematics of the measured joints, ``camera_pose(q)``) are compared with the last key
    image: if the camera now stands ``step`` m behind it along its optical axis (within
    ``tolerance``), the pair is reconstructed and the world points appended; the current
    image becomes the new key image either way. A shorter back-off, from ``near_step`` up to
    ``step`` (the low look of :class:`RBFNavigator` at obstacles too near for the trained
    range, or a back-off the workspace's edge cut short), is a pair too: every pair is
    reconstructed with the HME's points scaled by the measured back-off over ``step``
    (:func:`detect_obstacles`); of a shorter pair only the points within ``near_max_depth``
    are kept (its flow is smaller, its far points less certain).

    With ``confirm_frames`` (a camera that may fail: dropped, frozen, noisy frames) an image
    is used only when the frame after it, at the same rest pose, agrees with it
    (:func:`~kiel_drake.vision.plausibility.still_frames_agree`); the later frame is used,
    salt-and-pepper pixels removed (:func:`~kiel_drake.vision.plausibility.remove_impulse_noise`,
    which leaves a clean frame untouched). Each pose then costs one frame period more.

    The optional ``watch`` input (bool; True when not connected) says whether a look is
    wanted now (:class:`RBFNavigator`'s ``camera_wanted``: only the holds and back-offs of
    its sensing moves make pairs): when False the detector reads no frame, so none is
    rendered for it, and keeps its key image. ``looked`` (state) tells a
    :class:`~kiel_drake.systems.camera.CameraFaults` upstream (its ``watch``) whether the
    frame of the last update was read.
    """

    def __init__(
        self,
        hme: HMEReconstructor,
        camera_pose: Callable[[np.ndarray], RigidTransform],
        *,
        step: float = 0.05,
        near_step: float = 0.0,
        near_max_depth: float = 0.2,
        tolerance: float = 0.004,
        period: float = 0.1,
        offset: float = 0.02,
        rest_speed: float = 0.01,
        susan_t: float = 18.0,
        confirm_frames: bool = False,
        check_frozen: bool = True,
    ) -> None:
        super().__init__()
        if not isinstance(hme, HMEReconstructor) or not hme.is_fitted:
            raise TypeError("hme must be a trained HMEReconstructor")
        if not callable(camera_pose):
            raise TypeError("camera_pose must be callable q -> RigidTransform")
        self._hme, self._camera_pose = hme, camera_pose
        self._step, self._tol, self._rest = float(step), float(tolerance), float(rest_speed)
        self._near_step, self._near_max = float(near_step), float(near_max_depth)
        self._susan_t = float(susan_t)
        self._confirm, self._check_frozen = bool(confirm_frames), bool(check_frozen)
        self.DeclareAbstractInputPort("grey_image", AbstractValue.Make(np.zeros((1, 1), np.uint8)))
        self.DeclareVectorInputPort("rx90.state", 12)
        self._watch = self.DeclareAbstractInputPort("watch", AbstractValue.Make(True))
        self._obs = self.DeclareAbstractState(AbstractValue.Make(ObstacleObservation()))
        # (camera pose, image) of the frame waiting for the next one to confirm it
        self._candidate = self.DeclareAbstractState(AbstractValue.Make((None, None)))
        self._looked = self.DeclareAbstractState(AbstractValue.Make(False))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, offset, self._update)
        self.DeclareStateOutputPort("obstacles", self._obs)
        self.DeclareStateOutputPort("looked", self._looked)

    def _update(self, context, state) -> None:
        wanted = not self._watch.HasValue(context) or bool(self._watch.Eval(context))
        looked = wanted and self._look(context, state)
        state.get_mutable_abstract_state(self._looked).set_value(looked)

    def _look(self, context, state) -> bool:
        """One look (see the class docstring); whether a frame was read."""
        x = self.get_input_port(1).Eval(context)
        if np.max(np.abs(x[6:])) > self._rest:
            return False
        obs: ObstacleObservation = context.get_abstract_state(self._obs).get_value()
        X_WC = self._camera_pose(np.asarray(x[:6]))
        backed_off, near_pair, back = False, False, 0.0
        if obs.key_pose is not None:
            d = obs.key_pose.inverse().multiply(X_WC.translation())  # in the key camera frame
            angle = (obs.key_pose.rotation().inverse() @ X_WC.rotation()).ToAngleAxis().angle()
            back = float(-d[2])
            along = bool(np.hypot(d[0], d[1]) < self._tol and angle < 0.01)
            backed_off = along and abs(back - self._step) < self._tol
            # A shorter back-off along the axis (the low look's, or one the workspace's
            # edge cut short) is a pair too: its points are scaled by the back-off.
            near_pair = bool(along and not backed_off and self._near_step > 0
                             and self._near_step - self._tol <= back < self._step)
            backed_off = backed_off or near_pair
            if not backed_off and np.linalg.norm(d) < 1e-3:
                return False  # the same pose: keep the older key image (render no new one)
        image = np.array(self.get_input_port(0).Eval(context), copy=True)
        if self._confirm:
            image = self._confirmed(context, state, X_WC, image)
            if image is None:
                return True
        new = replace(obs, key_image=image, key_pose=X_WC)
        if backed_off:
            corners, cam, world = detect_obstacles(
                obs.key_image, image, self._hme, X_WC, susan_t=self._susan_t,
                baseline_scale=back / self._step,
                depth_range=(0.12 * back / self._step,
                             self._near_max if near_pair else 0.8))
            new = replace(new, points=np.vstack([obs.points, world]), n_pairs=obs.n_pairs + 1,
                          corners=corners, camera_points=cam,
                          viewpoints=np.vstack([obs.viewpoints, np.tile(
                              X_WC.translation(), (world.shape[0], 1))]))
            if obs.first_near is None:
                new = replace(new, first_near=obs.key_image, first_corners=corners)
        state.get_mutable_abstract_state(self._obs).set_value(new)
        return True

    def _confirmed(self, context, state, X_WC: RigidTransform, image: np.ndarray
                   ) -> np.ndarray | None:
        """``image`` (impulses removed) if the frame before it, at this pose, agrees with it;
        else None, keeping ``image`` to be confirmed by the next frame."""
        pose, first = context.get_abstract_state(self._candidate).get_value()
        same = pose is not None and np.linalg.norm(
            pose.inverse().multiply(X_WC.translation())) < 1e-3
        check = (still_frames_agree(first, image, check_frozen=self._check_frozen)
                 if same and first is not None and first.shape == image.shape else None)
        if check is not None and check.plausible:
            state.get_mutable_abstract_state(self._candidate).set_value((None, None))
            return remove_impulse_noise(image)[0]
        # a blank frame is no reference for the next one; anything else is
        keep = image if frame_is_plausible(image).plausible else None
        if check is not None or keep is None:  # refused (the first frame at a pose waits)
            obs = context.get_abstract_state(self._obs).get_value()
            state.get_mutable_abstract_state(self._obs).set_value(
                replace(obs, skipped_frames=obs.skipped_frames + 1))
        state.get_mutable_abstract_state(self._candidate).set_value(
            (X_WC if keep is not None else None, keep))
        return None


class RBFInverseKinematics(LeafSystem):
    """Hand position → joint angles by the mixture of RBF networks (§4.4).

    ::

                         ┌──────────────────────┐
        hand_position ──→│ RBFInverseKinematics │──→ rx90.position
                         └──────────────────────┘

    A position outside the trained workspace raises ``ValueError`` (never an extrapolated
    joint vector); check goals with ``IKMixture.contains`` before the simulation. Stateless:
    the output is a function of the input (recomputed only when the input changes).
    """

    def __init__(self, ik: IKMixture) -> None:
        super().__init__()
        if not isinstance(ik, IKMixture) or not ik.networks:
            raise TypeError("ik must be a trained IKMixture")
        self._ik = ik
        self.DeclareVectorInputPort("hand_position", 3)
        self.DeclareVectorOutputPort("rx90.position", ik.n_joints, self._calc,
                                     {self.all_input_ports_ticket()})

    def _calc(self, context, output: BasicVector) -> None:
        p = np.asarray(self.get_input_port(0).Eval(context), dtype=float)
        output.SetFromVector(self._ik.query(p))


@dataclass(frozen=True)
class NavigatorStatus:
    """The phase and targets of :class:`RBFNavigator` (a value, replaced at each update).

    ``target``: commanded hand position; ``anchor``: where a sensing move returns to;
    ``goal``: the grasp goal read from the ``goal`` input at the last update; ``travelled``:
    path since the last sensing; ``pairs_seen``: detector pairs when the sensing move began;
    ``seen``: obstacle points already turned into repellers; ``path``: commanded positions
    (the measured start first); ``opening``: commanded gripper opening; ``t_phase``: when
    the phase began; ``n_sensing``: sensing moves done; ``message``: what went wrong;
    ``holds``: field steps refused in a row by the guard; ``path_length``: field path so far;
    ``near_sensed``: whether the last look from ``sense_near`` has been taken.
    """

    phase: str = "start"
    target: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    anchor: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    goal: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    travelled: float = 0.0
    pairs_seen: int = 0
    seen: int = 0
    path: tuple[np.ndarray, ...] = ()
    opening: float = 0.08
    t_phase: float = 0.0
    n_sensing: int = 0
    message: str = ""
    holds: int = 0
    path_length: float = 0.0
    near_sensed: bool = False


#: The approach direction: the tool axis of the horizontal approach, world +x.
APPROACH_AXIS = np.array([1.0, 0.0, 0.0])
#: The phases of :class:`RBFNavigator` whose images make the sensing pairs (the key image at
#: the hold, the far image at the back-off): its ``camera_wanted`` output is True in them.
LOOK_PHASES = frozenset({"low_hold", "low_back", "sense_hold", "sense_back"})


class RBFNavigator(LeafSystem):
    """Steps the hand through the force field of §4.5 (eq. 14–16) and grasps the goal.

    ::

                       ┌──────────────┐
        obstacles ────→│              │──→ hand_position
        rx90.state ───→│ RBFNavigator │──→ gripper.position
        goal ─────────→│              │──→ status        (NavigatorStatus)
                       │              │──→ force_field   (ForceField as built so far)
                       │              │──→ camera_wanted (bool: a sensing hold or back-off)
                       └──────────────┘

    ``goal`` (3) is the task input: the grasp goal, the tool centre point's position at the
    grasp (the report assumes the goal is known). It may change during a run (a goal refined
    by vision). At initialisation (``Simulator.Initialize``) the navigator takes the measured
    hand position ``hand_position(q)`` (forward kinematics of the measured joints) as its
    start, so after a reset it starts wherever the arm stands.

    Phases: ``sense`` (hold, then back off ``sense_step`` along −x, let the detector take
    the pair, come back), ``navigate`` (one field step of ``step_length`` every period; after
    ``sense_every`` m of path, sense again while the goal is further than ``sense_until``),
    ``approach``, ``arrive``, ``grasp`` (close the gripper to ``grip_opening``), ``lift`` and
    ``done``. Field steps are clipped into ``bounds`` (lower, upper corner), e.g. the IK
    mixture's trained box, no lower than ``floor_below_goal`` under the goal and no further
    along the approach axis than ``past_pre_goal`` beyond the pre-goal (when given). Obstacle
    points within ``goal_radius`` (horizontally) of the goal are the goal's own corners and
    are not made repellers. ``camera_wanted`` is True in
    the phases whose images make pairs (:data:`LOOK_PHASES`: the holds and back-offs of
    the sensing moves and the low look), so that a detector watching it renders no frame
    during the field steps, approach and grasp (where none would be used).

    **Pre-goal approach** (an engineering addition to §4.5, documented): a parallel-jaw hand
    can only close around the can if it arrives along its tool axis, centred on the can. The
    force field's goal is a *pre-goal* ``approach`` m in front of the goal along −x; once the
    field has brought the hand to it, the hand moves in a straight line to the goal at
    ``approach_step`` per period (slowing over the last 2 cm), then grasps. The lift is
    ramped at ``lift_step`` per period (a gentle grip tolerates no jerk).

    **Repairs of issue #14** (all off by default, the report's loop): ``guard_distance`` —
    no field step brings the hand (its segment, :meth:`ForceField.hand_distances`) nearer
    than this to a seen point; after ``max_holds`` refused steps in a row, or ``max_path``
    m of field path, the phase becomes ``stopped`` with a message; ``arrive_tolerance`` —
    the approach begins only with the *measured* hand this near the pre-goal;
    ``final_zone`` — within it the hand goes straight to the pre-goal when the guard
    allows; ``min_support`` — a point with fewer other points within ``support_radius``
    is an outlier and adds no repeller; ``sense_near`` — once, when the hand first comes
    within this distance of the goal, one more sensing move (§4.5: the goal G is seen with
    the obstacles, Fig. 26; the depth error of flow grows with the distance, so the goal is
    refined from near before the approach; 0: off); ``low_look`` — before the first look,
    a *low look*: the hand goes ``low_retreat`` back and down by ``low_look``, inside
    ``bounds`` (the camera stands 70 mm above the tool and sees ±37.5°,
    so the labels of obstacles just ahead are below its view), backs off only ``near_step``
    (the detector scales the HME's points by the back-off: obstacles 6–17 cm away fall in
    the trained range) and returns (0: off); ``reachable`` (position → bool, e.g. the IK
    mixture's ``contains``) pulls the low look towards the start where the arm cannot go;
    ``pair_ok`` ((hold, back-off) hand positions → bool: whether the camera, as the arm's
    own IK and forward kinematics predict it, backs off along its axis within the
    detector's tolerance) pulls it further where the learned IK's orientation error between
    the two poses would make the detector refuse the pair (measured: 0.0135 rad against
    0.01 allowed, for an IK mixture trained with another seed, at the workspace's edge).

    **State**: the status and the navigator's
    :class:`~kiel_drake.planning.force_field.NavigatorState` (repellers, stall window, nudge
    generator, reached) are abstract state; every update builds the :class:`Navigator` from
    the state value and stores its new state: nothing in the system object changes while it
    runs. :meth:`set_random_seed` seeds the nudge in a context.
    """

    def __init__(
        self,
        navigator: Navigator,
        hand_position: Callable[[np.ndarray], np.ndarray],
        *,
        approach: float = 0.0,
        period: float = 0.1,
        offset: float = 0.05,
        sense_step: float = 0.05,
        sense_every: float = 0.08,
        sense_until: float = 0.16,
        max_sensing: int = 2,
        goal_radius: float = 0.10,
        grip_opening: float = 0.05,
        open_width: float = 0.08,
        lift: float = 0.04,
        rest_speed: float = 0.01,
        settle: float = 0.4,
        bounds: tuple[np.ndarray, np.ndarray] | None = None,
        floor_below_goal: float | None = None,
        past_pre_goal: float | None = None,
        approach_step: float | None = None,
        lift_step: float | None = None,
        grip_time: float = 1.2,
        hold_time: float = 1.0,
        guard_distance: float = 0.0,
        max_holds: int = 40,
        max_path: float = 0.0,
        arrive_tolerance: float = 0.0,
        final_zone: float = 0.0,
        min_support: int = 0,
        support_radius: float = 0.03,
        sense_near: float = 0.0,
        low_look: float = 0.0,
        near_step: float = 0.025,
        low_retreat: float = 0.05,
        reachable: Callable[[np.ndarray], bool] | None = None,
        pair_ok: Callable[[np.ndarray, np.ndarray], bool] | None = None,
    ) -> None:
        super().__init__()
        if not isinstance(navigator, Navigator):
            raise TypeError("navigator must be a force_field.Navigator")
        if navigator.field.dim != 3:
            raise ValueError(f"the navigator's field must be 3-D, got {navigator.field.dim}-D")
        if not callable(hand_position):
            raise TypeError("hand_position must be callable q -> (3,) position")
        self._bounds = None if bounds is None else (np.asarray(bounds[0], dtype=float).copy(),
                                                    np.asarray(bounds[1], dtype=float).copy())
        # A private copy: never advanced itself, only restored from the Context's state.
        self._template = navigator.restored(navigator.state)
        self._hand = hand_position
        for name, value in (("approach", approach), ("sense_step", sense_step),
                            ("goal_radius", goal_radius)):
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        self._approach = float(approach)
        self._sense_step, self._sense_every = float(sense_step), float(sense_every)
        self._sense_until, self._max_sensing = float(sense_until), int(max_sensing)
        self._goal_radius, self._grip = float(goal_radius), float(grip_opening)
        self._lift, self._rest, self._settle = float(lift), float(rest_speed), float(settle)
        self._floor = None if floor_below_goal is None else float(floor_below_goal)
        self._past = None if past_pre_goal is None else float(past_pre_goal)
        L = navigator.step_length
        self._approach_step = L if approach_step is None else float(approach_step)
        self._lift_step = L if lift_step is None else float(lift_step)
        if not (self._approach_step > 0 and self._lift_step > 0):
            raise ValueError("approach_step and lift_step must be positive")
        self._grip_time, self._hold_time = float(grip_time), float(hold_time)
        self._period = float(period)
        for name, value in (("guard_distance", guard_distance), ("max_path", max_path),
                            ("arrive_tolerance", arrive_tolerance)):
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        self._guard, self._max_holds = float(guard_distance), int(max_holds)
        self._max_path, self._arrive = float(max_path), float(arrive_tolerance)
        if not (np.isfinite(final_zone) and final_zone >= 0):
            raise ValueError(f"final_zone must be a finite number >= 0, got {final_zone!r}")
        self._final_zone = float(final_zone)
        self._min_support, self._support_radius = int(min_support), float(support_radius)
        if not (np.isfinite(sense_near) and sense_near >= 0):
            raise ValueError(f"sense_near must be a finite number >= 0, got {sense_near!r}")
        self._sense_near = float(sense_near)
        if not (np.isfinite(low_look) and low_look >= 0):
            raise ValueError(f"low_look must be a finite number >= 0, got {low_look!r}")
        if not (np.isfinite(near_step) and near_step > 0):
            raise ValueError(f"near_step must be a positive number, got {near_step!r}")
        self._low_look, self._near_step = float(low_look), float(near_step)
        if not (np.isfinite(low_retreat) and low_retreat >= 0):
            raise ValueError(f"low_retreat must be a finite number >= 0, got {low_retreat!r}")
        self._low_retreat = float(low_retreat)
        if reachable is not None and not callable(reachable):
            raise TypeError("reachable must be callable position -> bool")
        self._reachable = reachable
        if pair_ok is not None and not callable(pair_ok):
            raise TypeError("pair_ok must be callable (hold, back-off) -> bool")
        self._pair_ok = pair_ok
        self.DeclareAbstractInputPort("obstacles", AbstractValue.Make(ObstacleObservation()))
        self.DeclareVectorInputPort("rx90.state", 12)
        self.DeclareVectorInputPort("goal", 3)
        init = NavigatorStatus(opening=float(open_width))
        self._status = self.DeclareAbstractState(AbstractValue.Make(init))
        self._nav = self.DeclareAbstractState(AbstractValue.Make(self._template.state))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialise)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, offset, self._update)
        self.DeclareVectorOutputPort("hand_position", 3, self._calc_hand,
                                     {self.all_state_ticket()})
        self.DeclareVectorOutputPort("gripper.position", 1, self._calc_gripper,
                                     {self.all_state_ticket()})
        self.DeclareStateOutputPort("status", self._status)
        self.DeclareAbstractOutputPort(
            "force_field", lambda: AbstractValue.Make(self._template.field.copy()),
            self._calc_field, {self.all_state_ticket()})
        self.DeclareAbstractOutputPort(
            "camera_wanted", lambda: AbstractValue.Make(True), self._calc_wanted,
            {self.abstract_state_ticket(self._status)})

    def set_random_seed(self, context, seed: int) -> None:
        """Seed the sideways nudge after a local minimum, in ``context`` (this system's)."""
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be an int >= 0, got {seed!r}")
        state: NavigatorState = context.get_abstract_state(self._nav).get_value()
        rng = np.random.default_rng(int(seed))
        context.get_mutable_abstract_state(self._nav).set_value(
            replace(state, rng_state=rng.bit_generator.state))

    # ------------------------------------------------------------------ helpers
    def pre_goal(self, goal: np.ndarray) -> np.ndarray:
        """The force field's goal: ``approach`` m in front of ``goal`` along −x."""
        return np.asarray(goal, dtype=float) - self._approach * APPROACH_AXIS

    def _goal_input(self, context) -> np.ndarray:
        goal = np.array(self.get_input_port(2).Eval(context), dtype=float)
        if not np.all(np.isfinite(goal)):
            raise ValueError(f"RBFNavigator: the goal input is not finite: {goal}")
        if self._bounds is not None:  # a goal seen by the camera stays where the arm can go
            goal = np.clip(goal, self._bounds[0] + [self._approach, 0.0, 0.0],
                           self._bounds[1])
        return goal

    def _navigator(self, context, goal: np.ndarray) -> Navigator:
        state: NavigatorState = context.get_abstract_state(self._nav).get_value()
        return self._template.restored(state, goal=self.pre_goal(goal))

    def _clip(self, p: np.ndarray, goal: np.ndarray) -> np.ndarray:
        if self._bounds is None:
            return p
        lo, hi = self._bounds[0].copy(), self._bounds[1].copy()
        if self._floor is not None:
            lo[2] = max(lo[2], goal[2] - self._floor)
        if self._past is not None:
            hi[0] = min(hi[0], self.pre_goal(goal)[0] + self._past)
        return np.clip(p, lo, hi)

    def _observe(self, nav: Navigator, obs: ObstacleObservation, seen: int,
                 goal: np.ndarray) -> int:
        """Repellers for the points not yet seen; returns the new count of points seen."""
        if obs.points.shape[0] <= seen:
            return seen
        pts = obs.points[seen:]
        keep = np.hypot(pts[:, 0] - goal[0], pts[:, 1] - goal[1]) > self._goal_radius
        if self._min_support > 0 and keep.any():
            # Repair: a lone point (fewer than min_support others within support_radius among
            # all points seen) is a reconstruction outlier, not an obstacle.
            tree = cKDTree(obs.points)
            counts = np.array([len(n) - 1 for n in tree.query_ball_point(
                pts[keep], self._support_radius)])
            idx = np.flatnonzero(keep)
            keep[idx[counts < self._min_support]] = False
        nav.observe(pts[keep], at=None)
        return int(obs.points.shape[0])

    def _too_close(self, nav: Navigator, here: np.ndarray, there: np.ndarray) -> bool:
        """Whether the step here → there brings the hand nearer than the guard distance to a
        seen obstacle point (and nearer than it is now)."""
        d_there = nav.field.hand_distances(there)
        if d_there.size == 0:
            return False
        d_here = nav.field.hand_distances(here)
        return bool(d_there.min() < self._guard and d_there.min() < d_here.min() - 1e-6)

    def _ramp(self, a: np.ndarray, b: np.ndarray, step: float | None = None) -> np.ndarray:
        d = b - a
        n = float(np.linalg.norm(d))
        L = self._template.step_length if step is None else step
        return b.copy() if n <= L else a + d * (L / n)

    # ------------------------------------------------------------------ events
    def _initialise(self, context, state) -> None:
        x = self.get_input_port(1).Eval(context)
        P = np.asarray(self._hand(np.asarray(x[:6])), dtype=float).copy()
        s: NavigatorStatus = context.get_abstract_state(self._status).get_value()
        goal = self._goal_input(context)
        new = replace(s, phase="start", target=P, anchor=P.copy(), goal=goal,
                      path=(P.copy(),), t_phase=0.0,
                      near_sensed=bool(np.linalg.norm(goal - P) <= self._sense_near))
        state.get_mutable_abstract_state(self._status).set_value(new)

    def _update(self, context, state) -> None:
        s: NavigatorStatus = context.get_abstract_state(self._status).get_value()
        t = context.get_time()
        x = self.get_input_port(1).Eval(context)
        at_rest = np.max(np.abs(x[6:])) < self._rest
        obs: ObstacleObservation = self.get_input_port(0).Eval(context)
        P = np.asarray(self._hand(np.asarray(x[:6])))
        goal = self._goal_input(context)
        if s.phase in ("approach", "arrive", "grasp", "lift", "done", "stopped") and np.all(
                np.isfinite(s.goal)):
            goal = s.goal.copy()  # the goal is refined up to the pre-goal, then held
        nav = self._navigator(context, goal)
        path = list(s.path)
        new = replace(s, goal=goal)
        phase = s.phase
        back = s.anchor - self._sense_step * APPROACH_AXIS
        if self._bounds is not None:  # never out of the trained workspace (pair then missed)
            back = np.maximum(back, self._bounds[0])
        low = s.anchor - [self._low_retreat, 0.0, self._low_look]
        if self._bounds is not None:  # the near pair's back-off stays inside
            low = np.maximum(low, self._bounds[0] + [self._near_step, 0.0, 0.0])
        if self._reachable is not None and phase in (  # ... where the arm's IK reaches
                "start", "low_down", "low_hold", "low_back"):
            for f in (1.0, 0.75, 0.5, 0.25, 0.0):
                p = s.anchor + f * (low - s.anchor)
                p_back = p - self._near_step * APPROACH_AXIS
                if all(self._reachable(q) for q in (p, p_back)) and (
                        self._pair_ok is None or f == 0.0 or self._pair_ok(p, p_back)):
                    low = p
                    break
        if phase == "start":
            first = "low_down" if self._low_look > 0 else "sense_hold"
            new = replace(new, phase=first, t_phase=t)
        elif phase == "low_down":
            # Repair (low look): down to where the labels of near obstacles are in view.
            new = replace(new, target=self._ramp(s.target, low))
            # Commanded there and at rest (the learned IK's error may keep the measured hand
            # a few mm off a target that is not where it started).
            if np.allclose(new.target, low) and at_rest:
                new = replace(new, phase="low_hold", t_phase=t)
        elif phase == "low_hold":
            if at_rest and t - s.t_phase >= self._settle:
                new = replace(new, phase="low_back", target=low - self._near_step * APPROACH_AXIS,
                              t_phase=t, pairs_seen=obs.n_pairs)
        elif phase == "low_back":
            there = low - self._near_step * APPROACH_AXIS
            if obs.n_pairs > s.pairs_seen or t - s.t_phase > 4.0 or (
                    at_rest and np.allclose(s.target, there) and t - s.t_phase > 1.5):
                message = s.message + ("low look missed; " if obs.n_pairs == s.pairs_seen
                                       else "")
                new = replace(new, seen=self._observe(nav, obs, s.seen, goal),
                              phase="low_return", t_phase=t, message=message)
        elif phase == "low_return":
            new = replace(new, target=self._ramp(s.target, s.anchor))
            if np.allclose(new.target, s.anchor) and at_rest:
                new = replace(new, phase="sense_hold", t_phase=t)
        elif phase == "sense_hold":
            # Rest at the anchor long enough for the detector to take the key image.
            if at_rest and t - s.t_phase >= self._settle:
                new = replace(new, phase="sense_back", target=back, t_phase=t,
                              pairs_seen=obs.n_pairs)
        elif phase == "sense_back":
            new = replace(new, target=self._ramp(s.target, back))
            # The pair comes with the first rest there; at rest 1.5 s without one it is missed
            # (a camera moved sideways or turned beyond the detector's tolerance).
            if obs.n_pairs > s.pairs_seen or t - s.t_phase > 4.0 or (
                    at_rest and np.allclose(new.target, back) and t - s.t_phase > 1.5):
                message = s.message + ("sensing pair missed; " if obs.n_pairs == s.pairs_seen
                                       else "")
                new = replace(new, seen=self._observe(nav, obs, s.seen, goal), phase="return",
                              target=s.anchor.copy(), t_phase=t, n_sensing=s.n_sensing + 1,
                              message=message)
        elif phase == "return":
            new = replace(new, target=self._ramp(s.target, s.anchor))
            if np.linalg.norm(P - s.anchor) < 0.003 and at_rest:
                new = replace(new, phase="navigate", travelled=0.0)
        elif phase == "navigate":
            seen = self._observe(nav, obs, s.seen, goal)
            pre = self.pre_goal(goal)
            straight = self._ramp(s.target, pre)
            if (self._final_zone > 0 and np.linalg.norm(s.target - pre) < self._final_zone
                    and not self._too_close(nav, s.target, straight)):
                # Repair: the last centimetres to the pre-goal in a straight line when that
                # keeps the guard distance (the field's balance near the goal slows it).
                nxt = self._clip(straight, goal)
                nav.reached = bool(np.linalg.norm(nxt - pre) <= nav.goal_tolerance)
            else:
                nxt = self._clip(nav.advance(s.target), goal)
            holds, message = 0, s.message
            if self._guard > 0 and not nav.reached and self._too_close(nav, s.target, nxt):
                # Guard (repair): never step closer to a seen obstacle point than
                # guard_distance; hold, and let the stall test place a virtual repeller.
                nxt, holds = s.target.copy(), s.holds + 1
            step = float(np.linalg.norm(nxt - s.target))
            if not np.allclose(nxt, s.target):
                path.append(nxt.copy())
            new = replace(new, seen=seen, target=nxt, holds=holds,
                          travelled=s.travelled + step, path_length=s.path_length + step)
            at_pre_goal = bool(np.linalg.norm(nxt - self.pre_goal(goal)) <= max(
                nav.goal_tolerance, 1e-9))
            if self._arrive > 0:
                # Repair: the grasp phase only begins with the measured hand at the pre-goal.
                at_pre_goal = at_pre_goal and bool(
                    np.linalg.norm(P - self.pre_goal(goal)) <= self._arrive)
                if nav.reached and not at_pre_goal:
                    nav.reached = False  # wait at the pre-goal for the measured hand
            if nav.reached and at_pre_goal:
                new = replace(new, phase="approach", t_phase=t)
            elif self._max_holds and holds >= self._max_holds:
                new = replace(new, phase="stopped", t_phase=t, message=message + (
                    f"stopped: no step keeps {1000 * self._guard:.0f} mm from the obstacles "
                    f"seen ({holds} steps held); "))
            elif self._max_path > 0 and new.path_length > self._max_path:
                new = replace(new, phase="stopped", t_phase=t, message=message + (
                    f"stopped: no way to the pre-goal found within {self._max_path:.2f} m of "
                    "path; "))
            elif (self._sense_near > 0 and not s.near_sensed
                  and np.linalg.norm(goal - nxt) <= self._sense_near):
                # Repair: one last look from near, so the goal is refined before the approach.
                new = replace(new, phase="sense_hold", anchor=nxt.copy(), t_phase=t,
                              near_sensed=True)
            elif (new.travelled >= self._sense_every and s.n_sensing < self._max_sensing
                  and np.linalg.norm(goal - nxt) > self._sense_until):
                new = replace(new, phase="sense_hold", anchor=nxt.copy(), t_phase=t)
        elif phase == "approach":
            # Straight along the tool axis to the grasp goal, slowing down over the last 2 cm.
            left = float(np.linalg.norm(goal - s.target))
            step = self._approach_step * min(1.0, max(0.25, left / 0.02))
            target = self._ramp(s.target, goal, step)
            path.append(target.copy())
            new = replace(new, target=target)
            if np.linalg.norm(target - goal) < 1e-9:
                new = replace(new, phase="arrive", t_phase=t)
        elif phase == "arrive":
            if at_rest and np.linalg.norm(P - goal) < 0.01 or t - s.t_phase > 2.0:
                new = replace(new, phase="grasp", t_phase=t, opening=self._grip)
        elif phase == "grasp":
            if t - s.t_phase > self._grip_time:
                new = replace(new, phase="lift", t_phase=t)
        elif phase == "lift":
            top = goal + np.array([0.0, 0.0, self._lift])
            new = replace(new, target=self._ramp(s.target, top, self._lift_step))
            ramp_time = self._period * np.ceil(self._lift / self._lift_step)
            if np.linalg.norm(new.target - top) < 1e-9 and (
                    t - s.t_phase > ramp_time + self._hold_time):
                new = replace(new, phase="done")
        new = replace(new, path=tuple(path))
        state.get_mutable_abstract_state(self._status).set_value(new)
        state.get_mutable_abstract_state(self._nav).set_value(nav.state)

    # ------------------------------------------------------------------ outputs
    def _calc_hand(self, context, output: BasicVector) -> None:
        s: NavigatorStatus = context.get_abstract_state(self._status).get_value()
        output.SetFromVector(s.target)

    def _calc_gripper(self, context, output: BasicVector) -> None:
        s: NavigatorStatus = context.get_abstract_state(self._status).get_value()
        output.SetFromVector([s.opening])

    def _calc_wanted(self, context, output: AbstractValue) -> None:
        s: NavigatorStatus = context.get_abstract_state(self._status).get_value()
        output.set_value(s.phase in LOOK_PHASES)

    def _calc_field(self, context, output: AbstractValue) -> None:
        s: NavigatorStatus = context.get_abstract_state(self._status).get_value()
        state: NavigatorState = context.get_abstract_state(self._nav).get_value()
        goal = s.goal if np.all(np.isfinite(s.goal)) else self._template.field.goal
        output.set_value(self._template.field.with_repellers(state.repellers,
                                                             self.pre_goal(goal)))


class GoalEstimator(LeafSystem):
    """The grasp goal from the reconstructed points (Fig. 26: the points of G), not given.

    ::

                      ┌───────────────┐
        obstacles ───→│ GoalEstimator │──→ goal  (3: the grasp position)
                      └───────────────┘

    The task names which object to fetch: the one standing nearest ``hint`` (x, y) on the
    shelf, of radius ``radius``, grasped at height ``grasp_z``; its axis comes from the
    points of the detector (:func:`~kiel_drake.planning.goal_points.estimate_goal`, points in
    ``z_band``, seen from the last sensing pose) and is refined with every new sensing pair.
    Until a group of points is found the output is the hint itself. Stateless: the output is
    a function of the observation (recomputed when it changes); the hint is a numeric
    parameter of the Context (:meth:`set_hint`).
    """

    def __init__(self, hint: np.ndarray, radius: float, grasp_z: float,
                 z_band: tuple[float, float] | None = None) -> None:
        super().__init__()
        hint = np.asarray(hint, dtype=float).reshape(-1)
        if hint.shape != (2,) or not np.all(np.isfinite(hint)):
            raise ValueError(f"hint must be a finite (x, y), got {hint}")
        if not (np.isfinite(radius) and radius > 0):
            raise ValueError(f"radius must be positive, got {radius!r}")
        self._radius, self._z = float(radius), float(grasp_z)
        self._band = None if z_band is None else (float(z_band[0]), float(z_band[1]))
        self._hint = self.DeclareNumericParameter(BasicVector(hint))
        self.DeclareAbstractInputPort("obstacles", AbstractValue.Make(ObstacleObservation()))
        self.DeclareVectorOutputPort("goal", 3, self._calc,
                                     {self.all_input_ports_ticket(),
                                      self.all_parameters_ticket()})

    def set_hint(self, context, hint: np.ndarray) -> None:
        """Use ``hint`` (x, y) in ``context`` (this system's)."""
        hint = np.asarray(hint, dtype=float).reshape(-1)
        if hint.shape != (2,) or not np.all(np.isfinite(hint)):
            raise ValueError(f"hint must be a finite (x, y), got {hint}")
        context.get_mutable_numeric_parameter(self._hint).SetFromVector(hint)

    def estimate(self, context):
        """The :class:`~kiel_drake.planning.goal_points.GoalEstimate` in ``context``."""
        obs: ObstacleObservation = self.get_input_port(0).Eval(context)
        hint = context.get_numeric_parameter(self._hint).get_value()
        views = obs.viewpoints if obs.viewpoints.shape[0] == obs.points.shape[0] else None
        return estimate_goal(obs.points, hint, self._radius, z_band=self._band,
                             viewpoints=views)

    def _calc(self, context, output: BasicVector) -> None:
        est = self.estimate(context)
        output.SetFromVector([est.xy[0], est.xy[1], self._z])
