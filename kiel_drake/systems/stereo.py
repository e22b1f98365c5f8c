"""Stereo gripper tracking and reconstruction as Drake systems (report §3.3–3.4, Fig. 11–12).

Thin LeafSystems over the pure modules :mod:`kiel_drake.vision.gripper_tracker` (§3.3: SSD
search of the gripper patch, reference point from the middle and end straight lines) and
:mod:`kiel_drake.vision.stereo` (§3.4: ``a = (PᵀP)⁻¹ Pᵀ b``). No algorithm lives here.

* :class:`GripperTracker` — one pure tracker per camera, run on a periodic update;
* :class:`StereoReconstructor` — the stereo image point (u1, v1, u2, v2) → 3-D point in
  robot coordinates with a learned :class:`~kiel_drake.vision.stereo.StereoCalibration`.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from kiel_drake.vision import gripper_tracker as gt
from kiel_drake.vision.plausibility import FrameGate, gate_frame
from kiel_drake.vision.stereo import StereoCalibration

__all__ = ["StereoTrackState", "GripperTracker", "StereoReconstructor"]


@dataclass
class StereoTrackState:
    """What :class:`GripperTracker` holds between updates.

    Attributes
    ----------
    trackers : list of pure GripperTracker or None
        One per camera (left, right); None before the first update.
    results : list of TrackResult or None
        The latest result per camera.
    points : (2, 2) ndarray
        Latest (u, v) per camera (the last good position when lost).
    found, lost : (2,) bool ndarray
        Per camera: reference point determined geometrically / gripper lost.
    updates : int
        Number of updates run.
    gates : tuple of FrameGate
        Per camera, the frame gate's memory (with ``frame_gate``).
    fresh : (2,) bool ndarray
        Per camera: this update's frame was accepted and tracked.
    skipped : (2,) int ndarray
        Per camera: frames the gate refused so far.
    """

    trackers: list | None = None
    results: list = field(default_factory=lambda: [None, None])
    points: np.ndarray = field(default_factory=lambda: np.full((2, 2), np.nan))
    found: np.ndarray = field(default_factory=lambda: np.zeros(2, bool))
    lost: np.ndarray = field(default_factory=lambda: np.zeros(2, bool))
    updates: int = 0
    gates: tuple = (FrameGate(), FrameGate())
    fresh: np.ndarray = field(default_factory=lambda: np.ones(2, bool))
    skipped: np.ndarray = field(default_factory=lambda: np.zeros(2, int))


class GripperTracker(LeafSystem):
    """Track the gripper reference point in the left and right camera (§3.3, Fig. 12).

    ::

                        ┌────────────────┐
        left_image ────→│                │──→ image_points  (4: u1, v1, u2, v2)
        right_image ───→│ GripperTracker │──→ found         (2: left, right; 1.0 = found)
                        │                │──→ lost          (2: left, right; 1.0 = lost)
                        │                │──→ track_state   (abstract StereoTrackState)
                        │                │──→ look_at       (4: u1, v1, u2, v2; from the state)
                        └────────────────┘

    Images are abstract ``(H, W)`` uint8 arrays (e.g. from
    :class:`~kiel_drake.systems.camera.GreyCamera`). Both sequences are analysed the same
    way and independently (§3.3). At the first update at or after ``start_time`` each
    camera's tracker is started from ``initial_points`` (the approximate reference point in
    the first image — marked by the operator, or predicted from a calibration and the arm's
    joint angles; a Context parameter, see :meth:`set_initial_points`) with the patch cut
    around it; every later update searches outwards from
    the previous position. Before that the outputs hold ``initial_points`` with
    found = lost = 0. When a camera loses the gripper (left the view, occluded) its
    ``lost`` flag is 1 and its point is the last good position.

    Parameters
    ----------
    initial_points : (2, 2) array_like
        Approximate reference point (u, v) in the left and right first image.
    period, offset : float
        Update period and phase (s); match the cameras' frame rate.
    start_time : float
        Time of the first tracked image pair.
    patch_size : int
        Side n of the n×n gripper patch.
    grasped : bool
        An object is held between the fingers (top-face heuristic of Fig. 16).
    tracker_options : dict, optional
        Further keyword arguments of the pure tracker (search radii, scores).
    frame_gate : dict or None
        None: every frame is tracked. A dict (``{}``: the defaults; issue 18): each frame
        first passes :func:`~kiel_drake.vision.plausibility.gate_frame` with these keyword
        arguments (its memory primed one period before ``start_time``); a camera whose
        frame is refused (blank, frozen, a brightness jump, a noise burst) is not updated
        and ``image_points`` is NaN for that update, so that nothing downstream decides on
        it (the attractor holds its command); impulse noise is removed from accepted
        frames.
    """

    def __init__(
        self,
        initial_points: np.ndarray,
        *,
        period: float = 0.1,
        offset: float = 0.0,
        start_time: float = 0.0,
        patch_size: int = 49,
        grasped: bool = False,
        tracker_options: dict | None = None,
        frame_gate: dict | None = None,
    ) -> None:
        super().__init__()
        if frame_gate is not None and not isinstance(frame_gate, dict):
            raise TypeError(f"frame_gate must be a dict of gate_frame options or None, got "
                            f"{type(frame_gate).__name__}")
        self._gate = None if frame_gate is None else dict(frame_gate)
        if self._gate is not None:  # the options checked now, not at the first frame
            gate_frame(FrameGate(), np.full((8, 8), 100, np.uint8), **self._gate)
        self._period = float(period)
        self._prime_time = 0.0 if self._gate is None else \
            (self._gate.get("max_frozen", 2) + 1) * self._period
        pts = np.asarray(initial_points, dtype=float)
        if pts.shape != (2, 2) or not np.all(np.isfinite(pts)):
            raise ValueError(
                f"initial_points must be a finite (2, 2) array of (u, v) rows, got {pts.shape}"
            )
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period}")
        if isinstance(patch_size, bool) or not isinstance(patch_size, (int, np.integer)):
            raise TypeError(f"patch_size must be an int, got {type(patch_size).__name__}")
        self._start = float(start_time)
        self._patch = int(patch_size)
        self._grasped = bool(grasped)
        self._options = dict(tracker_options or {})
        blank = AbstractValue.Make(np.zeros((1, 1), np.uint8))
        self.DeclareAbstractInputPort("left_image", blank)
        self.DeclareAbstractInputPort("right_image", blank)
        # the approximate first reference points: a parameter, set per episode
        self._initial = self.DeclareNumericParameter(BasicVector(pts.ravel()))
        init = StereoTrackState(points=pts.copy())
        self._state = self.DeclareAbstractState(AbstractValue.Make(init))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, offset, self._update)
        self.DeclareVectorOutputPort("image_points", 4, self._calc_points)
        self.DeclareVectorOutputPort("found", 2, self._calc_found)
        self.DeclareVectorOutputPort("lost", 2, self._calc_lost)
        self.DeclareStateOutputPort("track_state", self._state)
        # where the next update searches (the last position): read from the state only, so
        # that a WindowedCamera may render its images around it without an algebraic loop
        self.DeclareVectorOutputPort(
            "look_at", 4, self._calc_look_at,
            prerequisites_of_calc={self.abstract_state_ticket(self._state)})

    def set_initial_points(self, context, initial_points: np.ndarray) -> None:
        """Set the approximate reference points (u, v) of the first left and right image in
        this system's ``context``; the state before the first update shows them too."""
        pts = np.asarray(initial_points, dtype=float)
        if pts.shape != (2, 2) or not np.all(np.isfinite(pts)):
            raise ValueError(
                f"initial_points must be a finite (2, 2) array of (u, v) rows, got {pts.shape}"
            )
        context.get_mutable_numeric_parameter(self._initial).SetFromVector(pts.ravel())
        context.get_mutable_abstract_state(self._state).set_value(
            StereoTrackState(points=pts.copy()))

    def _get(self, context) -> StereoTrackState:
        return context.get_abstract_state(self._state).get_value()

    def _prime(self, context, state) -> None:
        """The frames before the start: the gates see frames to check the first against
        (and, for a still scene, enough identical ones that the first is accepted)."""
        old = self._get(context)
        gates = tuple(gate_frame(g, self.get_input_port(k).Eval(context), **self._gate).gate
                      for k, g in enumerate(old.gates))
        state.get_mutable_abstract_state(self._state).set_value(
            StereoTrackState(points=old.points.copy(), gates=gates))

    def _update(self, context, state) -> None:
        t = context.get_time()
        if t < self._start - 1e-9:
            if self._gate is not None and t >= self._start - self._prime_time - 1e-9:
                self._prime(context, state)
            return
        old = self._get(context)
        images = [self.get_input_port(k).Eval(context) for k in (0, 1)]
        new = StereoTrackState(
            trackers=[None, None] if old.trackers is None else copy.deepcopy(old.trackers),
            results=[None, None],
            points=old.points.copy(),
            found=np.zeros(2, bool),
            lost=np.zeros(2, bool),
            updates=old.updates + 1,
            gates=old.gates,
            fresh=np.ones(2, bool),
            skipped=old.skipped.copy(),
        )
        gates = list(old.gates)
        for k, image in enumerate(images):
            if not isinstance(image, np.ndarray) or image.ndim != 2 or min(image.shape) < 16:
                raise ValueError(
                    f"{self.get_input_port(k).get_name()} must carry an (H, W) uint8 image, "
                    f"got {getattr(image, 'shape', type(image).__name__)}"
                )
            if self._gate is not None:
                verdict = gate_frame(gates[k], image, **self._gate)
                gates[k] = verdict.gate
                if not verdict:  # not used: wait for the next frame
                    new.fresh[k] = False
                    new.skipped[k] += 1
                    if old.results[k] is not None:  # a refused frame is no tracking verdict
                        new.found[k] = old.found[k]
                        new.lost[k] = old.lost[k]
                    continue
                image = verdict.image
            if new.trackers[k] is None:
                initial = context.get_numeric_parameter(self._initial).get_value()
                new.trackers[k] = gt.GripperTracker.from_image(
                    image, initial.reshape(2, 2)[k], self._patch, grasped=self._grasped,
                    **self._options,
                )
                res = new.trackers[k].update(image)
            else:
                res = new.trackers[k].update(image)
            new.results[k] = res
            new.points[k] = res.point
            new.found[k] = res.found
            new.lost[k] = res.lost
        new.gates = tuple(gates)
        state.get_mutable_abstract_state(self._state).set_value(new)

    def _calc_points(self, context, output: BasicVector) -> None:
        s = self._get(context)
        if s.fresh.all():
            output.SetFromVector(s.points.ravel())
        else:  # a refused frame: no measurement this update
            output.SetFromVector(np.full(4, np.nan))

    def _calc_look_at(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._get(context).points.ravel())

    def _calc_found(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._get(context).found.astype(float))

    def _calc_lost(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._get(context).lost.astype(float))


class StereoReconstructor(LeafSystem):
    """Reconstruct the reference point in robot coordinates (§3.4, ``a = (PᵀP)⁻¹ Pᵀ b``).

    ::

                         ┌─────────────────────┐
        image_points ───→│ StereoReconstructor │──→ position  (3: x, y, z in metres)
                         └─────────────────────┘

    ``image_points`` is ``(u1, v1, u2, v2)``; ``position`` is NaN when the two rays are
    (numerically) parallel.
    """

    def __init__(self, calibration: StereoCalibration) -> None:
        super().__init__()
        if not isinstance(calibration, StereoCalibration):
            raise TypeError(
                f"calibration must be a StereoCalibration, got {type(calibration).__name__}"
            )
        self._calibration = calibration
        self.DeclareVectorInputPort("image_points", 4)
        self.DeclareVectorOutputPort("position", 3, self._calc)

    def _calc(self, context, output: BasicVector) -> None:
        x = np.asarray(self.get_input_port(0).Eval(context), dtype=float)
        if not np.all(np.isfinite(x)):
            output.SetFromVector(np.full(3, np.nan))
            return
        X = self._calibration.triangulate(x[None, :2], x[None, 2:], undetermined="nan")
        output.SetFromVector(X[0])
