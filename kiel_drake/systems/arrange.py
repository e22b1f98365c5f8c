"""LeafSystems of the arrangement behaviour (report §1.5–1.6).

- :class:`GraspedObjectDetector` (§1.5, Fig. 3): takes two images while the gripper closes
  (it sees the closing in ``gripper.state``), computes the gripper hull from their difference,
  and notes the arm's joint angles at grasp and at release (for the relation's z offset).
- :class:`RelationPlanner` (§1.6, eq. 7–9): recognised objects + learned relations → where to
  pick the grasped object and where to place it so the relation is restored.
- :class:`TaskSequencer`: looks (evaluates its ``arrangement`` input once the arm is out of the
  camera's view), turns the answer into a pick-and-place motion plan, executes it, checks
  during the closing that the gripper hull holds the intended object, and reports.

The systems are thin: the geometry is in :mod:`kiel_drake.vision` and
:mod:`kiel_drake.planning`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from kiel_drake.planning.grasp import plan_parallel_grasp
from kiel_drake.planning.relations import (
    PlanarPose,
    RelationSet,
    match_pairs,
    restore_pose,
)
from kiel_drake.robot.kinematics import UnreachablePoseError
from kiel_drake.robot.motion import MotionPlan, plan_pick_and_place
from kiel_drake.vision.grasped import GripperHull, grasped_object_index, gripper_hull
from kiel_drake.vision.plane import PlaneCalibration, rigid_transform_2d
from kiel_drake.vision.recognition import (
    ModelLibrary,
    Recognition,
    object_distance,
)

__all__ = [
    "GraspedObjectDetector",
    "RelationPlanner",
    "Arrangement",
    "TaskSequencer",
    "table_poses",
    "SQUEEZE",
]

_EMPTY = np.zeros((1, 1), np.uint8)
#: Commanded closing below the object's width (m): with the finger drive's 600 N/m that is a
#: gentle 3 N per finger, which holds 0.2 kg and releases without kicking the object.
SQUEEZE = 0.010


@dataclass
class GraspRecord:
    """What the GraspedObjectDetector saw: two closing images, the hull, arm joints."""

    images: list[np.ndarray] = field(default_factory=list)
    times: list[float] = field(default_factory=list)
    hull: GripperHull | None = None
    q_grasp: np.ndarray | None = None
    q_release: np.ndarray | None = None
    closing: bool = False
    last_rate: float = 0.0  # the finger rate at the previous update
    opening: float | None = None  # finger opening at the latest update of this grasp (m)


class GraspedObjectDetector(LeafSystem):
    """Gripper hull from two images taken while the gripper closes (§1.5).

    ::

                        ┌───────────────────────┐
        grey_image ────→│                       │
        gripper.state ─→│ GraspedObjectDetector │──→ grasp_record
        rx90.state ────→│                       │
                        └───────────────────────┘

    Every ``period`` s it reads ``gripper.state`` (opening, rate). When the rate stays below
    −``speed`` for two updates (a closing, not the fingers' rebound at their stop) the first
    image is kept, ``gap`` updates later the second, and the hull of
    their difference is computed. The arm joints are noted at closing and at the next
    opening (rate above +``open_speed``: the release opens only a little, slowly).
    """

    def __init__(self, period: float = 0.1, offset: float = 0.05, gap: int = 2,
                 speed: float = 0.01, threshold: float = 25.0, open_speed: float = 0.003):
        super().__init__()
        self._gap, self._speed, self._threshold = gap, speed, threshold
        self._open_speed = open_speed
        self.DeclareAbstractInputPort("grey_image", AbstractValue.Make(_EMPTY))
        self.DeclareVectorInputPort("gripper.state", 2)
        self.DeclareVectorInputPort("rx90.state", 12)
        self._record = self.DeclareAbstractState(AbstractValue.Make(GraspRecord()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, offset, self._update)
        self.DeclareStateOutputPort("grasp_record", self._record)

    def _update(self, context, state) -> None:
        old: GraspRecord = context.get_abstract_state(self._record).get_value()
        rate = float(self.get_input_port(1).Eval(context)[1])
        record = GraspRecord(list(old.images), list(old.times), old.hull, old.q_grasp,
                             old.q_release, old.closing, rate, old.opening)
        if rate < -self._speed and old.last_rate < -self._speed and not record.closing:
            record = GraspRecord(closing=True, last_rate=rate)
            record.images = [self.get_input_port(0).Eval(context).copy()]
            record.times = [context.get_time()]
            record.q_grasp = self.get_input_port(2).Eval(context)[:6].copy()
        elif record.closing and len(record.images) == 1:
            if context.get_time() >= record.times[0] + self._gap * 0.1 - 1e-9:
                record.images.append(self.get_input_port(0).Eval(context).copy())
                record.times.append(context.get_time())
                record.hull = gripper_hull(record.images[0], record.images[1],
                                           threshold=self._threshold)
        if record.closing:
            record.opening = float(self.get_input_port(1).Eval(context)[0])
        if rate > self._open_speed and record.closing and len(record.images) == 2:
            record.closing = False
            record.q_release = self.get_input_port(2).Eval(context)[:6].copy()
        state.get_mutable_abstract_state(self._record).set_value(record)


def table_poses(
    recognitions: list[Recognition], library: ModelLibrary, calibration: PlaneCalibration,
    heights: list[float] | None = None,
) -> list[PlanarPose | None]:
    """Table-frame pose of every accepted recognition (None for the others).

    The model's polygon is mapped onto the object in the image, both polygons go through the
    image → table homography, and the rotation between them is fitted (so the image's mirror
    and perspective are handled by the calibration, not by assumptions). ``heights`` (m,
    one per recognition, default 0): how much higher than the calibrated plane an object's
    top face lies (an object lying on another one), mapped with the height model.
    """
    if heights is not None and len(heights) != len(recognitions):
        raise ValueError(f"{len(heights)} heights for {len(recognitions)} recognitions")
    poses: list[PlanarPose | None] = []
    for k, r in enumerate(recognitions):
        if not r.accepted:
            poses.append(None)
            continue
        h = 0.0 if heights is None else float(heights[k])
        model = library[r.model]
        model_table = calibration.image_to_table(model.boundary)
        scene_table = calibration.image_to_table(r.model_to_image(model.boundary), h)
        model_centre = calibration.image_to_table(model.centroid[None, :])[0]
        theta, _ = rigid_transform_2d(model_table - model_centre, scene_table)
        centre = calibration.image_to_table(np.asarray(r.centroid)[None, :], h)[0]
        outline = calibration.image_to_table(r.object.boundary, h)
        x, y = outline[:, 0], outline[:, 1]
        area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
        length = float(np.linalg.norm(np.diff(np.vstack([outline, outline[:1]]), axis=0),
                                      axis=1).sum())
        poses.append(PlanarPose(centre, theta, area, length))
    return poses


@dataclass
class Arrangement:
    """The RelationPlanner's answer: what to pick, where to put it, and why."""

    ok: bool
    message: str
    pick: tuple[float, float, float] | None = None  # TCP x, y, gripper yaw
    place: tuple[float, float, float] | None = None
    z: float = 0.0
    grasp_width: float = 0.0
    grasped_index: int | None = None
    target_index: int | None = None
    distance: float = float("nan")
    recognitions: list[Recognition] = field(default_factory=list)
    poses: list[PlanarPose | None] = field(default_factory=list)
    place_pose: tuple[np.ndarray, float] | None = None


class RelationPlanner(LeafSystem):
    """Recognised objects + learned relations → pick and place poses (§1.6, eq. 7–9).

    ::

                       ┌─────────────────┐
        recognitions ─→│ RelationPlanner │──→ arrangement
                       └─────────────────┘

    Candidate pairs of accepted objects are matched against the stored triples (eq. 8–9):
    by default a pair matches when each object's d_O to the triple's model is within that
    model's acceptance in the library — the per-model threshold by which the recogniser
    accepts it (:meth:`~kiel_drake.vision.recognition.ModelLibrary.threshold`: half the
    distance to the nearest other model or mirror image, at most 0.33) — so a pair
    matches when both its objects would be recognised as the triple's models. A number
    ``threshold`` instead requires d_R below it. The best (smallest d_R) pair wins (ties:
    lower grasped index, then lower target index — deterministic, and stated in the
    message).
    """

    def __init__(self, library: ModelLibrary, relations: RelationSet,
                 calibration: PlaneCalibration, *, threshold: float | None = None,
                 omega: float = 0.1, max_grasp_width: float = 0.07):
        super().__init__()
        self._library, self._relations, self._calibration = library, relations, calibration
        self._threshold, self._omega, self._max_width = threshold, omega, max_grasp_width
        self.DeclareAbstractInputPort("recognitions", AbstractValue.Make([]))
        self.DeclareAbstractOutputPort(
            "arrangement", lambda: AbstractValue.Make(Arrangement(False, "")), self._calc)

    def plan(self, recognitions: list[Recognition]) -> Arrangement:
        """The pure computation behind the output port."""
        poses = table_poses(recognitions, self._library, self._calibration)
        usable = [i for i, p in enumerate(poses) if p is not None]
        if not self._relations.relations:
            return Arrangement(False, "no relation has been learned", recognitions=recognitions,
                               poses=poses)

        def distance(k: int, name: str) -> float:
            if name not in self._library:
                return float("inf")
            return object_distance(recognitions[usable[k]].object, self._library[name],
                                   self._omega)

        def acceptance(name: str) -> float:
            return self._library.threshold(name) if name in self._library else -1.0

        limit = acceptance if self._threshold is None else self._threshold
        matches = match_pairs(len(usable), self._relations, distance, limit)
        if not matches:
            return Arrangement(False, "no known relation in view", recognitions=recognitions,
                               poses=poses)
        best = matches[0]
        tie = [m for m in matches[1:] if abs(m.distance - best.distance) < 1e-9]
        gi, ti = usable[best.grasped_index], usable[best.target_index]
        pose_g, pose_t = poses[gi], poses[ti]
        centre, theta = restore_pose(best.relation, pose_t, pose_g.area)
        model = self._library[best.relation.grasped]
        outline = self._calibration.image_to_table(recognitions[gi].model_to_image(model.boundary))
        try:
            grasp = plan_parallel_grasp(outline, max_width=self._max_width)
        except ValueError as err:
            return Arrangement(False, f"cannot grasp the {model.name}: {err}",
                               recognitions=recognitions, poses=poses)
        d_theta = theta - pose_g.theta
        c, s = np.cos(d_theta), np.sin(d_theta)
        place_xy = centre + np.array([[c, -s], [s, c]]) @ (grasp.center - pose_g.center)
        place_yaw = float(np.arctan2(np.sin(grasp.yaw + d_theta), np.cos(grasp.yaw + d_theta)))
        message = (f"restoring ({best.relation.grasped}, R, {best.relation.target}) with "
                   f"d_R = {best.distance:.3f}")
        if tie:
            message += (f"; {len(tie)} equally good pair(s), chose the lowest object indices "
                        f"({gi}, {ti})")
        return Arrangement(
            True, message, pick=(float(grasp.center[0]), float(grasp.center[1]), grasp.yaw),
            place=(float(place_xy[0]), float(place_xy[1]), place_yaw), z=best.relation.z,
            grasp_width=grasp.width, grasped_index=gi, target_index=ti, distance=best.distance,
            recognitions=recognitions, poses=poses, place_pose=(centre, theta))

    def _calc(self, context, output: AbstractValue) -> None:
        output.set_value(self.plan(self.get_input_port(0).Eval(context)))


@dataclass
class SequencerStatus:
    """Where the TaskSequencer is and what it found."""

    phase: str = "settle"
    message: str = ""
    arrangement: Arrangement | None = None
    plan: MotionPlan | None = None
    q_trajectory: object = None
    gripper_trajectory: object = None
    t0: float = 0.0
    grasp_checked: bool = False
    grasp_ok: bool | None = None
    grasp_checked_by: str | None = None  # "hull" (the camera, §1.5) or "fingers" (opening)
    done_time: float | None = None


class TaskSequencer(LeafSystem):
    """Look, plan, pick, check the grasp, place, go home (§1.6 application phase).

    ::

                        ┌───────────────┐
        arrangement ───→│               │──→ rx90.position
        grasp_record ──→│ TaskSequencer │──→ gripper.position
                        │               │──→ status
                        └───────────────┘

    The ``arrangement`` input is evaluated only once, at ``look_time``, with the arm at its
    home pose out of the camera's view; nothing else in the loop sees the scene. The grasp
    is checked with the gripper hull (§1.5); when the camera saw no gripper motion (the arm
    reaching far hides the fingers), with the fingers' opening: it must be within
    ``width_tolerance`` of the planned object's width (closing on nothing ends 10 mm below).
    """

    def __init__(self, q_home: np.ndarray, *, grasp_height: float, opening: float = 0.065,
                 look_time: float = 0.25, period: float = 0.1, offset: float = 0.07,
                 speed: float = 1.0, width_tolerance: float = 0.004):
        super().__init__()
        self._width_tolerance = width_tolerance
        self._q_home = np.asarray(q_home, dtype=float)
        self._grasp_height, self._opening = grasp_height, opening
        self._look_time, self._speed = look_time, speed
        self.DeclareAbstractInputPort("arrangement", AbstractValue.Make(Arrangement(False, "")))
        self.DeclareAbstractInputPort("grasp_record", AbstractValue.Make(GraspRecord()))
        self._status = self.DeclareAbstractState(AbstractValue.Make(SequencerStatus()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, offset, self._update)
        # The commands depend on the clock and the status only: computed once per plant step,
        # not again when the plant's state changes within the step.
        tickets = {self.time_ticket(), self.abstract_state_ticket(self._status)}
        self.DeclareVectorOutputPort("rx90.position", 6, self._calc_q, tickets)
        self.DeclareVectorOutputPort("gripper.position", 1, self._calc_gripper, tickets)
        self.DeclareStateOutputPort("status", self._status)

    def _status_of(self, context) -> SequencerStatus:
        return context.get_abstract_state(self._status).get_value()

    def _update(self, context, state) -> None:
        s = self._status_of(context)
        t = context.get_time()
        new = SequencerStatus(**s.__dict__)
        if s.phase == "settle" and t >= self._look_time:
            arrangement: Arrangement = self.get_input_port(0).Eval(context)
            new.arrangement = arrangement
            new.message = arrangement.message
            if not arrangement.ok:
                new.phase, new.done_time = "idle", t
            else:
                try:
                    place_height = self._grasp_height + arrangement.z
                    new.plan = plan_pick_and_place(
                        self._q_home, arrangement.pick, arrangement.place,
                        grasp_height=self._grasp_height, place_height=place_height,
                        opening=self._opening, speed=self._speed,
                        close_to=max(arrangement.grasp_width - SQUEEZE, 0.0),
                        release_to=arrangement.grasp_width + SQUEEZE)
                    new.q_trajectory = new.plan.q_trajectory()
                    new.gripper_trajectory = new.plan.gripper_trajectory()
                    new.phase, new.t0 = "execute", t
                except UnreachablePoseError as err:
                    new.phase, new.done_time = "idle", t
                    new.message = f"{arrangement.message}; not reachable: {err}"
        elif s.phase == "execute":
            local = t - s.t0
            # after the closing (1 s) has ended on the object, before the lift (at 1.3 s)
            if not s.grasp_checked and local >= s.plan.marks["closing"] + 1.2:
                record: GraspRecord = self.get_input_port(1).Eval(context)
                new.grasp_checked = True
                index = None
                if record.hull is not None and record.hull.found:
                    polygons = [r.object.polygon for r in s.arrangement.recognitions]
                    index = grasped_object_index(record.hull.hull, polygons,
                                                 record.images[0].shape)
                if record.hull is not None and record.hull.found:
                    new.grasp_checked_by = "hull"
                    new.grasp_ok = index == s.arrangement.grasped_index
                    if not new.grasp_ok:
                        new.message += ("; grasped object not found in the gripper's range"
                                        if index is None else
                                        f"; the gripper holds object {index}, not the planned "
                                        "one")
                else:
                    # The arm, reaching far, hides the closing fingers from the camera: the
                    # fingers' own opening tells whether they stopped on an object that wide.
                    new.grasp_checked_by = "fingers"
                    width = s.arrangement.grasp_width
                    held = record.opening
                    new.grasp_ok = held is not None and abs(held - width) < self._width_tolerance
                    new.message += (
                        "; the arm hid the closing gripper from the camera, "
                        + (f"the finger opening {held * 1000:.1f} mm confirms the "
                           f"{width * 1000:.1f} mm wide object" if new.grasp_ok else
                           "and the fingers did not stop on an object of the planned width"
                           + ("" if held is None else f" ({held * 1000:.1f} mm)")))
            if local >= s.plan.duration:
                new.phase, new.done_time = "done", t
        state.get_mutable_abstract_state(self._status).set_value(new)

    def _calc_q(self, context, output: BasicVector) -> None:
        s = self._status_of(context)
        if s.plan is None:
            output.SetFromVector(self._q_home)
            return
        local = min(context.get_time() - s.t0, s.plan.duration)
        output.SetFromVector(s.q_trajectory.value(max(local, 0.0)).ravel())

    def _calc_gripper(self, context, output: BasicVector) -> None:
        s = self._status_of(context)
        if s.plan is None:
            output.SetFromVector([self._opening])
            return
        local = min(context.get_time() - s.t0, s.plan.duration)
        output.SetFromVector(s.gripper_trajectory.value(max(local, 0.0)).ravel())
