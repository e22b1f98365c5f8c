"""LeafSystems of the arrangement behaviour (report §1.5–1.6).

- :class:`GraspedObjectDetector` (§1.5, Fig. 3): takes two images while the gripper closes
  (it sees the closing in ``gripper.state``), computes the gripper hull from their difference,
  and notes the arm's joint angles at grasp and at release (for the relation's z offset).
- :class:`RelationPlanner` (§1.6, eq. 7–9): recognised objects + learned relations → where to
  pick the grasped object and where to place it so the relation is restored.
- :class:`TaskSequencer`: looks (evaluates its ``arrangement`` input once the arm is out of the
  camera's view, on a plausible frame), turns the answer into a pick-and-place motion plan,
  executes it, checks during the closing that the gripper hull holds the intended object
  (stops the arm when not), looks again at the result and reports.
- :class:`RelationChecker`: how far each learned relation is from restored, as the camera
  sees it (:func:`relation_residuals`; hand-written on top of the vision functions).

The systems are thin: the geometry is in :mod:`kiel_drake.vision` and
:mod:`kiel_drake.planning`.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from kiel_drake.planning.geometry import angle_error_modulo, symmetry_order
from kiel_drake.planning.grasp import FingerPlates, GraspError, plan_clear_grasp
from kiel_drake.planning.relations import (
    PlanarPose,
    Relation,
    RelationSet,
    match_pairs,
    restore_pose,
)
from kiel_drake.robot.kinematics import UnreachablePoseError
from kiel_drake.robot.motion import MotionPlan, plan_pick_and_place
from kiel_drake.vision.grasped import GripperHull, grasped_object_index, gripper_hull
from kiel_drake.vision.impulse import suppress_impulses
from kiel_drake.vision.plane import PlaneCalibration, rigid_transform_2d
from kiel_drake.vision.recognition import (
    ModelLibrary,
    Recognition,
    object_distance,
    recognise,
)
from kiel_drake.vision.stacked import extract_stacked_objects

__all__ = [
    "GraspRecord",
    "SequencerStatus",
    "RelationSeen",
    "RelationChecker",
    "relation_residuals",
    "model_symmetry",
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
    their difference is computed. An optional ``frame_ok`` input (a
    :class:`~kiel_drake.systems.frames.FrameMonitor`'s) holds an image back while the
    camera's frame is implausible (dropped, frozen, brightness jump): it waits for the next
    good frame. Impulse noise is median-filtered
    out of both images first (:func:`~kiel_drake.vision.impulse.suppress_impulses`). The
    arm joints are noted at closing and at the next opening (rate above +``open_speed``:
    the release opens only a little, slowly).
    """

    def __init__(self, period: float = 0.1, offset: float = 0.05, gap: int = 2,
                 speed: float = 0.01, threshold: float = 25.0, open_speed: float = 0.003):
        super().__init__()
        self._gap, self._speed, self._threshold = gap, speed, threshold
        self._open_speed = open_speed
        self.DeclareAbstractInputPort("grey_image", AbstractValue.Make(_EMPTY))
        self.DeclareVectorInputPort("gripper.state", 2)
        self.DeclareVectorInputPort("rx90.state", 12)
        self._frame_ok = self.DeclareAbstractInputPort("frame_ok", AbstractValue.Make(True))
        self._record = self.DeclareAbstractState(AbstractValue.Make(GraspRecord()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, offset, self._update)
        self.DeclareStateOutputPort("grasp_record", self._record)

    def _update(self, context, state) -> None:
        old: GraspRecord = context.get_abstract_state(self._record).get_value()
        rate = float(self.get_input_port(1).Eval(context)[1])
        record = GraspRecord(list(old.images), list(old.times), old.hull, old.q_grasp,
                             old.q_release, old.closing, rate, old.opening)
        good = self._good_frame(context)
        if rate < -self._speed and old.last_rate < -self._speed and not record.closing:
            record = GraspRecord(closing=True, last_rate=rate)
            record.q_grasp = self.get_input_port(2).Eval(context)[:6].copy()
        if record.closing and not record.images and good:
            record.images = [self.get_input_port(0).Eval(context).copy()]
            record.times = [context.get_time()]
        elif record.closing and len(record.images) == 1 and good:
            image = self.get_input_port(0).Eval(context)
            if context.get_time() >= record.times[0] + self._gap * 0.1 - 1e-9:
                record.images.append(image.copy())
                record.times.append(context.get_time())
                record.hull = gripper_hull(suppress_impulses(record.images[0]),
                                           suppress_impulses(record.images[1]),
                                           threshold=self._threshold)
        if record.closing:
            record.opening = float(self.get_input_port(1).Eval(context)[0])
        if rate > self._open_speed and record.closing and len(record.images) == 2:
            record.closing = False
            record.q_release = self.get_input_port(2).Eval(context)[:6].copy()
        state.get_mutable_abstract_state(self._record).set_value(record)

    def _good_frame(self, context) -> bool:
        """The camera's frame may be used (``frame_ok``; True when not connected)."""
        return not self._frame_ok.HasValue(context) or bool(self._frame_ok.Eval(context))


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

    The centre is the object's own centre of area in this image; the size (area ``F_O`` and
    contour length ``l_O``, §1.4.3) is the recognised *model's*, in table units: the model
    was seen lying on the table, and a rigid part keeps its size. Eq. 7 normalises the
    relation by these sizes, and as measured on every new image they scatter by 2–3 %
    (the contour length of an arch 432–443 mm over three placements), which moved a restored
    part by up to 2.3 mm while the look afterwards, normalising the same way, saw it
    restored; with the model's sizes learning, restoring and checking agree with the
    parts' true positions (not in the report, whose eq. 7 does not say where the sizes
    come from).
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
        area, length = _model_size(model, calibration)
        poses.append(PlanarPose(centre, theta, area, length))
    return poses


def _model_size(model, calibration: PlaneCalibration) -> tuple[float, float]:
    """Area (m², of the model's boundary) and contour length (m, of its polygon) of a model
    seen lying on the table, in table units."""
    outline = calibration.image_to_table(model.boundary)
    x, y = outline[:, 0], outline[:, 1]
    area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
    polygon = calibration.image_to_table(model.polygon)
    length = float(np.linalg.norm(np.roll(polygon, -1, axis=0) - polygon, axis=1).sum())
    return area, length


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
    relation: Relation | None = None  # the stored triple being restored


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

    The grasp (:func:`~kiel_drake.planning.grasp.plan_clear_grasp`): among the grasp axes
    of the grasped object's model polygon (mapped onto the object), the best one whose
    finger ``plates`` keep ``clearance`` from every other object seen in the image, where
    the object lies and where it will be put (put on top of another, z > 0, the plates'
    tips are above the objects' common top plane: only the pick is checked). None fits:
    the answer says so and the arm does not move.
    """

    def __init__(self, library: ModelLibrary, relations: RelationSet,
                 calibration: PlaneCalibration, *, threshold: float | None = None,
                 omega: float = 0.1, max_grasp_width: float = 0.07,
                 plates: FingerPlates | None = None, clearance: float = 0.003):
        super().__init__()
        self._library, self._relations, self._calibration = library, relations, calibration
        self._threshold, self._omega, self._max_width = threshold, omega, max_grasp_width
        self._plates = plates if plates is not None else FingerPlates(opening=0.075)
        if not (np.isfinite(clearance) and clearance >= 0):
            raise ValueError(f"clearance must be a length >= 0 in m, got {clearance!r}")
        self._clearance = float(clearance)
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
        # The grasp on the model's polygon, whose straight sides are lines fitted to the
        # boundary (vision.contours): a plate laid along one short hull edge of the sampled
        # boundary was up to 0.5 deg off the side it closes on, and closing the jaws turned
        # the part by that much (a triangle placed beside 0.3-0.6 deg off, every trial).
        outline = self._calibration.image_to_table(recognitions[gi].model_to_image(model.polygon))
        d_theta = theta - pose_g.theta
        c, s = np.cos(d_theta), np.sin(d_theta)
        turn = np.array([[c, -s], [s, c]])
        neighbours = [self._calibration.image_to_table(r.object.polygon)
                      for k, r in enumerate(recognitions) if k != gi]
        try:
            grasp = plan_clear_grasp(
                outline, self._plates, pick_obstacles=neighbours,
                place_obstacles=neighbours if best.relation.z <= 0.005 else (),
                place_turn=d_theta, place_shift=centre - turn @ pose_g.center,
                clearance=self._clearance, max_width=self._max_width, name=model.name)
        except GraspError as err:
            return Arrangement(False, str(err), recognitions=recognitions, poses=poses)
        place_xy = centre + turn @ (grasp.center - pose_g.center)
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
            recognitions=recognitions, poses=poses, place_pose=(centre, theta),
            relation=best.relation)

    def _calc(self, context, output: AbstractValue) -> None:
        output.set_value(self.plan(self.get_input_port(0).Eval(context)))


@dataclass(frozen=True)
class RelationSeen:
    """A learned relation's two objects seen in an image, and how far the grasped one is
    from where the relation puts it (the camera's own measure of a restored relation)."""

    grasped: str
    target: str
    position_mm: float
    rotation_deg: float


def model_symmetry(polygon: np.ndarray, tolerance: float = 0.06, pixels: float = 1.5) -> int:
    """Largest n <= 12 such that turning the model's polygon (its vertices in image px)
    about its centre of area by 2π/n maps every vertex within ``tolerance`` × its radius,
    or ``pixels`` px if that is more, of a vertex
    (:func:`~kiel_drake.planning.geometry.symmetry_order`): 6 for the hexagonal nut seen by
    the camera, 2 for a rectangle, 1 for most shapes. (On the vertices, not the dense
    contour: a hexagon's contour is nearly as close to itself turned by 45°.) The floor in
    pixels: the fitted corners of a small part scatter by about a pixel (the 30 mm nut,
    15 px in radius, came out at 0.057 and at 0.076 of its radius from two modelling
    images, so 0.06 alone made it 6-fold once and 2-fold the other time)."""
    p = np.asarray(polygon, dtype=float)
    x, y = p[:, 0], p[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    area = 0.5 * cross.sum()
    if len(p) < 3 or abs(area) < 1e-9:
        return 1
    centre = np.array([((x + np.roll(x, -1)) * cross).sum(), ((y + np.roll(y, -1)) * cross
                                                               ).sum()]) / (6 * area)
    q = p - centre
    radius = float(np.linalg.norm(q, axis=1).max())
    return symmetry_order(q, tolerance=max(tolerance * radius, pixels))


def relation_residuals(image: np.ndarray, library: ModelLibrary, relations: RelationSet,
                       calibration: PlaneCalibration) -> list[RelationSeen]:
    """For each learned relation whose two objects are in view (the grasped one lying on the
    target for a relation with a z offset), the pair that fits it best and its residual:
    the grasped object's centre and rotation against those the relation restores from the
    target's pose (eq. 7 inverted, :func:`~kiel_drake.planning.relations.restore_pose`),
    rotation modulo the model's symmetry. Impulse noise is filtered out first."""
    stacked = extract_stacked_objects(suppress_impulses(image))
    recognitions = recognise([s.object for s in stacked], library)
    seen = []
    for relation in relations.relations:
        on_top = relation.z > 0.005
        heights = [0.0 if s.support is None else relation.z for s in stacked]
        poses = table_poses(recognitions, library, calibration, heights)
        best = None
        for gi, rg in enumerate(recognitions):
            if rg.model != relation.grasped or poses[gi] is None:
                continue
            if (stacked[gi].support is not None) != on_top:
                continue
            targets = [stacked[gi].support] if on_top else range(len(recognitions))
            for ti in targets:
                if (ti == gi or recognitions[ti].model != relation.target or poses[ti] is None
                        or stacked[ti].support is not None):
                    continue
                centre, theta = restore_pose(relation, poses[ti], poses[gi].area)
                order = model_symmetry(library[relation.grasped].polygon)
                position = float(np.linalg.norm(poses[gi].center - centre)) * 1000
                rotation = float(np.degrees(angle_error_modulo(poses[gi].theta, theta, order)))
                if best is None or position < best.position_mm:
                    best = RelationSeen(relation.grasped, relation.target, position, rotation)
        if best is not None:
            seen.append(best)
    return seen


class RelationChecker(LeafSystem):
    """How well the learned relations are restored, as the camera sees it.

    ::

                     ┌─────────────────┐
        grey_image ─→│ RelationChecker │──→ relation_check   (list of RelationSeen)
                     └─────────────────┘

    A pure function of the image (:func:`relation_residuals`), computed only when read:
    the TaskSequencer reads it once, on a good frame with the arm back home.
    """

    def __init__(self, library: ModelLibrary, relations: RelationSet,
                 calibration: PlaneCalibration) -> None:
        super().__init__()
        self._library, self._relations, self._calibration = library, relations, calibration
        self.DeclareAbstractInputPort("grey_image", AbstractValue.Make(_EMPTY))
        self.DeclareAbstractOutputPort("relation_check", lambda: AbstractValue.Make([]),
                                       self._calc)

    def _calc(self, context, output: AbstractValue) -> None:
        output.set_value(relation_residuals(self.get_input_port(0).Eval(context),
                                            self._library, self._relations,
                                            self._calibration))


@dataclass
class SequencerStatus:
    """Where the TaskSequencer is and what it found."""

    #: settle → execute → [verify →] done; idle (nothing to do, refused), stopped (declared
    #: a failure: the arm holds where it was).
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
    start: float = 0.0  # when the episode began (the look is ``look_time`` after it)
    stop_local: float | None = None  # plan time at which the arm was stopped
    verified: bool | None = None  # the camera saw the relation restored within tolerance
    seen_position_mm: float = float("nan")
    seen_rotation_deg: float = float("nan")
    skipped_frames: int = 0  # implausible frames a decision waited through

    @property
    def declared_success(self) -> bool:
        """What the sequencer says of itself: done, grasp confirmed, and (when it verified)
        the relation seen restored."""
        return bool(self.phase == "done" and self.grasp_ok and self.verified is not False)

    def __deepcopy__(self, memo) -> SequencerStatus:
        """A new status sharing the plan, trajectories and arrangement, which are replaced,
        never changed in place. Drake clones the abstract state on every update; a deep
        copy of the trajectories cost 1.3 ms each time (0.4 s of a 16 s trial)."""
        return copy.copy(self)


class TaskSequencer(LeafSystem):
    """Look, plan, pick, check the grasp, place, go home, look again (§1.6 application).

    ::

                        ┌───────────────┐
        arrangement ───→│               │──→ rx90.position
        grasp_record ──→│               │──→ gripper.position
        frame_ok ──────→│ TaskSequencer │──→ status
        relation_check →│               │──→ camera_wanted
                        └───────────────┘

    The ``arrangement`` input is evaluated only once, at ``look_time``, with the arm at its
    home pose out of the camera's view, on a plausible frame (optional ``frame_ok``, from
    a :class:`~kiel_drake.systems.frames.FrameMonitor`: an implausible one is skipped and
    the next one waited for, at most ``wait_limit`` s). The grasp is checked with the
    gripper hull (§1.5), waiting up to ``wait_limit`` for the detector's second image when
    bad frames delayed it; when the camera saw no gripper motion (the arm reaching far
    hides the fingers), with the fingers' opening: it must be within ``width_tolerance``
    of the planned object's width (closing on nothing ends 10 mm below). A failed check is
    a declared failure: the arm stops where it is (phase ``stopped``) and does nothing
    more. With the optional ``relation_check`` input (a :class:`RelationChecker`), the arm
    back home, the next good frame is looked at and the relation must be seen restored
    within ``position_tolerance`` mm and ``rotation_tolerance`` degrees.

    ``camera_wanted`` (bool) is True while a decision may need the camera's frame: before
    and at the look, from 0.3 s before the fingers close until the GraspedObjectDetector
    holds its two images (at the latest until the grasp check, ``wait_limit`` after its
    time), and in the look afterwards (a FrameMonitor's ``watch``).
    """

    def __init__(self, q_home: np.ndarray, *, grasp_height: float, opening: float = 0.065,
                 look_time: float = 0.25, period: float = 0.1, offset: float = 0.07,
                 speed: float = 1.0, width_tolerance: float = 0.004,
                 wait_limit: float = 3.0, position_tolerance: float = 2.0,
                 rotation_tolerance: float = 1.0):
        super().__init__()
        self._width_tolerance = width_tolerance
        self._q_home = np.asarray(q_home, dtype=float)
        self._grasp_height, self._opening = grasp_height, opening
        self._look_time, self._speed = look_time, speed
        self._wait_limit = float(wait_limit)
        self._tolerances = (float(position_tolerance), float(rotation_tolerance))
        self.DeclareAbstractInputPort("arrangement", AbstractValue.Make(Arrangement(False, "")))
        self._record = self.DeclareAbstractInputPort("grasp_record",
                                                     AbstractValue.Make(GraspRecord()))
        self._frame_ok = self.DeclareAbstractInputPort("frame_ok", AbstractValue.Make(True))
        self._check = self.DeclareAbstractInputPort("relation_check", AbstractValue.Make([]))
        self._status = self.DeclareAbstractState(AbstractValue.Make(SequencerStatus()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, offset, self._update)
        # The commands depend on the clock and the status only: computed once per plant step,
        # not again when the plant's state changes within the step.
        tickets = {self.time_ticket(), self.abstract_state_ticket(self._status)}
        self.DeclareVectorOutputPort("rx90.position", 6, self._calc_q, tickets)
        self.DeclareVectorOutputPort("gripper.position", 1, self._calc_gripper, tickets)
        self.DeclareStateOutputPort("status", self._status)
        self.DeclareAbstractOutputPort(
            "camera_wanted", lambda: AbstractValue.Make(True), self._calc_wanted,
            tickets | {self.input_port_ticket(self._record.get_index())})

    def set_start_time(self, context, start: float) -> None:
        """Begin the episode at time ``start`` (the look comes ``look_time`` after it)."""
        status = SequencerStatus(**self._status_of(context).__dict__)
        status.start = float(start)
        context.get_mutable_abstract_state(self._status).set_value(status)

    def _status_of(self, context) -> SequencerStatus:
        return context.get_abstract_state(self._status).get_value()

    def _good_frame(self, context) -> bool:
        return not self._frame_ok.HasValue(context) or bool(self._frame_ok.Eval(context))

    def _look(self, context, new: SequencerStatus, t: float) -> None:
        arrangement: Arrangement = self.get_input_port(0).Eval(context)
        new.arrangement = arrangement
        new.message = arrangement.message
        if not arrangement.ok:
            new.phase, new.done_time = "idle", t
            return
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

    def _check_grasp(self, record: GraspRecord, s: SequencerStatus,
                     new: SequencerStatus) -> None:
        new.grasp_checked = True
        index = None
        if record.hull is not None and record.hull.found:
            polygons = [r.object.polygon for r in s.arrangement.recognitions]
            index = grasped_object_index(record.hull.hull, polygons, record.images[0].shape)
            new.grasp_checked_by = "hull"
            new.grasp_ok = index == s.arrangement.grasped_index
            if not new.grasp_ok:
                new.message += ("; grasped object not found in the gripper's range"
                                if index is None else
                                f"; the gripper holds object {index}, not the planned one")
            return
        # The arm, reaching far, hides the closing fingers from the camera: the fingers'
        # own opening tells whether they stopped on an object that wide.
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

    def _verify(self, context, s: SequencerStatus, new: SequencerStatus, t: float) -> None:
        relation = s.arrangement.relation
        seen = [c for c in self._check.Eval(context)
                if relation is not None and (c.grasped, c.target) == (relation.grasped,
                                                                      relation.target)]
        new.phase, new.done_time = "done", t
        if not seen:
            new.verified = False
            new.message += "; afterwards the camera does not see the relation's two objects"
            return
        c = seen[0]
        new.seen_position_mm, new.seen_rotation_deg = c.position_mm, c.rotation_deg
        new.verified = bool(c.position_mm <= self._tolerances[0]
                            and c.rotation_deg <= self._tolerances[1])
        new.message += (f"; seen restored to {c.position_mm:.2f} mm, {c.rotation_deg:.2f} deg"
                        + ("" if new.verified else " (outside the tolerance: failed)"))

    def _update(self, context, state) -> None:
        s = self._status_of(context)
        t = context.get_time()
        new = SequencerStatus(**s.__dict__)
        good = self._good_frame(context)
        if s.phase == "settle" and t >= s.start + self._look_time:
            if good:
                self._look(context, new, t)
            elif t > s.start + self._look_time + self._wait_limit:
                new.phase, new.done_time = "idle", t
                new.message = (f"no plausible camera frame for {self._wait_limit:g} s: "
                               "nothing done")
            else:
                new.skipped_frames += 1
        elif s.phase == "execute":
            local = t - s.t0
            # after the closing (1 s) has ended on the object, before the lift (at 1.3 s)
            check_at = s.plan.marks["closing"] + 1.2
            if not s.grasp_checked and local >= check_at:
                record: GraspRecord = self.get_input_port(1).Eval(context)
                pending = record.closing and len(record.images) < 2
                if pending and local < check_at + self._wait_limit:
                    new.skipped_frames += 1  # the detector waits for a good frame
                else:
                    self._check_grasp(record, s, new)
                    if not new.grasp_ok:
                        new.phase, new.done_time, new.stop_local = "stopped", t, local
                        new.message += "; declared failure: the arm stops"
            if new.phase == "execute" and local >= s.plan.duration:
                if self._check.HasValue(context):
                    new.phase = "verify"
                else:
                    new.phase, new.done_time = "done", t
        elif s.phase == "verify":
            if good:
                self._verify(context, s, new, t)
            elif t > s.t0 + s.plan.duration + self._wait_limit:
                new.phase, new.done_time, new.verified = "done", t, False
                new.message += "; no plausible frame to verify the result"
            else:
                new.skipped_frames += 1
        state.get_mutable_abstract_state(self._status).set_value(new)

    def _wanted(self, context, s: SequencerStatus, t: float, horizon: float = 0.0) -> bool:
        if s.phase in ("settle", "verify"):
            return True
        if s.phase == "execute" and s.plan is not None:
            local = t - s.t0
            closing = s.plan.marks["closing"]
            # the detector's two images until it holds them (then nothing is looked at
            # until the grasp check reads its record), waiting for them at most wait_limit
            record = self._record.Eval(context) if self._record.HasValue(context) else None
            if record is not None and record.closing and len(record.images) >= 2:
                return False
            return (not s.grasp_checked
                    and closing - 0.3 <= local + horizon and local <= closing + 1.2
                    + self._wait_limit)
        return False

    def _calc_wanted(self, context, output: AbstractValue) -> None:
        output.set_value(self._wanted(context, self._status_of(context), context.get_time()))

    def camera_wanted_within(self, context, horizon: float) -> bool:
        """Whether ``camera_wanted`` is True now or within ``horizon`` s of simulated time,
        the status staying as it is: a loop that keeps the render engine only while frames
        may be read asks this between its steps (the status changes only at this system's
        updates, and a phase that reads frames is entered one update before it reads).
        The end of the plan counts too: the update that enters ``verify`` asks whether a
        RelationChecker is connected, and that evaluates it."""
        s = self._status_of(context)
        t = context.get_time()
        if s.phase == "execute" and s.plan is not None and (
                t - s.t0 + horizon >= s.plan.duration):
            return True
        return self._wanted(context, s, t, float(horizon))

    def _local(self, context, s: SequencerStatus) -> float:
        local = min(context.get_time() - s.t0, s.plan.duration)
        if s.stop_local is not None:
            local = min(local, s.stop_local)
        return max(local, 0.0)

    def _calc_q(self, context, output: BasicVector) -> None:
        s = self._status_of(context)
        if s.plan is None:
            output.SetFromVector(self._q_home)
            return
        output.SetFromVector(s.q_trajectory.value(self._local(context, s)).ravel())

    def _calc_gripper(self, context, output: BasicVector) -> None:
        s = self._status_of(context)
        if s.plan is None:
            output.SetFromVector([self._opening])
            return
        output.SetFromVector(s.gripper_trajectory.value(self._local(context, s)).ravel())
