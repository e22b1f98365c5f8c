"""Stereo calibration with the robot-held reference point (report §3.4).

The robot, gripper empty and no spanner in the scene, stops at a grid of positions of its
reference point (:func:`~kiel_drake.behaviors.spanner.checks.calibration_stop_points`: the
volume around the arcs the scenario's poses will use, the fingers turned as along them). At
every stop the reference point is known from forward kinematics and tracked in both images
(§3.3); ``StereoCalibration.from_correspondences`` (the DLT of §3.4) gives P1, P2. Every
n-th stop is held out and used only to measure the triangulation error.

Calibration and demonstration stops are rendered with the arm *at rest* at each stop (the
joint angles set in the plant context), which is what the cameras see when the robot stands
at a stop; no dynamics is simulated for them (:class:`StopRenderer`). The cameras also
record the moves between the stops (every 20 mm and 5° of the gripper), so that the
tracker follows the gripper from stop to stop, until a preliminary DLT exists. From then
on the robot, which knows where it stands, looks only at the stops: each camera's tracker
is started again at every stop where that DLT predicts the reference point, and kept if it
finds it there (§3.4 detects the point at the stops; following it in between is ours).
Measured on the default scenario (73 stops): 148 stereo pairs rendered instead of 304,
16.3 → 9.0 s, the same fit (reprojection rms 0.109 → 0.107 px, held-out error mean
0.289 → 0.294 mm, image points 0.085 → 0.086 px from the ideal projections, median).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from kiel_drake.behaviors.spanner.checks import calibration_stop_points, true_projection
from kiel_drake.behaviors.spanner.scene import (
    PATCH,
    REFERENCE_IN_TCP,
    SpannerPose,
    SpannerSettings,
    ik,
    reference_point_world,
    station_with,
)
from kiel_drake.robot.station import Scenario, build_station, station_plant
from kiel_drake.systems.camera import rgba_to_grey
from kiel_drake.systems.trajectory import tcp_for_reference
from kiel_drake.vision import gripper_tracker as gt
from kiel_drake.vision.stereo import StereoCalibration, project, reprojection_error

__all__ = ["StopRenderer", "track_sequence", "CalibrationResult", "calibrate",
           "calibration_joints"]


class StopRenderer:
    """Stereo images of a station with the arm at rest at given joint angles."""

    def __init__(self, station: Scenario) -> None:
        self.scenario = station
        self.station = build_station(station)
        self.context = self.station.CreateDefaultContext()
        self.plant = station_plant(self.station)
        self.plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        self._rx90 = self.plant.GetModelInstanceByName("rx90")
        self._gripper = self.plant.GetModelInstanceByName("gripper")
        self._screw = (self.plant.GetJointByName("screw_joint")
                       if self.plant.HasJointNamed("screw_joint") else None)
        self.names = [camera.name for camera in station.cameras[:2]]
        #: Stereo pairs rendered so far.
        self.rendered = 0

    def render(self, q: np.ndarray, opening: float = 0.03,
               screw_angle: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Left and right grey images with the arm at ``q``, the fingers ``opening`` apart
        and the screw turned by ``screw_angle`` (rad)."""
        self.plant.SetPositions(self.plant_context, self._rx90, np.asarray(q, float))
        self.plant.SetPositions(self.plant_context, self._gripper, [0.5 * opening] * 2)
        if self._screw is not None:
            self._screw.set_angle(self.plant_context, float(screw_angle))
        images = [rgba_to_grey(self.station.GetOutputPort(f"{name}.rgba").Eval(self.context).data)
                  for name in self.names]
        self.rendered += 1
        return images[0], images[1]


def track_sequence(pairs: Sequence[tuple[np.ndarray, np.ndarray]], initial: np.ndarray, *,
                   grasped: bool) -> tuple[np.ndarray, np.ndarray, list]:
    """Track the reference point through a stereo sequence (§3.3, both cameras apart).

    Returns the (N, 2, 2) image points, an (N, 2) found mask and the per-camera results."""
    trackers: list[gt.GripperTracker] = []
    points, found, results = [], [], []
    for k, pair in enumerate(pairs):
        row = []
        for c in (0, 1):
            if k == 0:
                trackers.append(gt.GripperTracker.from_image(pair[c], initial[c], PATCH,
                                                             grasped=grasped))
            row.append(trackers[c].update(pair[c]))
        points.append([r.point for r in row])
        found.append([r.found for r in row])
        results.append(row)
    return np.array(points), np.array(found), results


@dataclass(frozen=True, kw_only=True)
class CalibrationResult:
    """The learned stereo calibration and how well it fits."""

    calibration: StereoCalibration
    #: Reference points (N, 3) at the stops, from forward kinematics.
    world: np.ndarray
    #: Tracked image points (N, 2, 2) and whether the reference point was found (N, 2).
    image_points: np.ndarray
    found: np.ndarray
    #: Stops used for the DLT (N,) and the held-out stops that measured it (N,).
    used: np.ndarray
    held_out: np.ndarray
    #: Reprojection error (px) per used stop and camera (M, 2).
    reprojection_px: np.ndarray
    #: Triangulation error (m) at the held-out stops found in both images.
    validation_error: np.ndarray
    #: Ideal projections (N, 2, 2) of the reference points, for measuring only.
    true_image_points: np.ndarray
    #: Lower and upper corner (m) of the stops' bounding box.
    volume: tuple[np.ndarray, np.ndarray]
    #: Stereo pairs rendered (the stops, and the moves between them until a preliminary
    #: DLT predicted the reference point) and the pairs of the whole recorded course.
    rendered_pairs: int = 0
    course_pairs: int = 0


def calibration_joints(scenario: SpannerSettings, extra: Sequence[SpannerPose] = ()
                       ) -> tuple[np.ndarray, list[np.ndarray]]:
    """Reference points (N, 3) and joint angles of the calibration stops (analytic IK)."""
    points, yaws = calibration_stop_points(scenario, extra)
    q = np.asarray(scenario.station.q0, float)
    stops = []
    for p, yaw in zip(points, yaws, strict=True):
        q = ik(tcp_for_reference(p, float(yaw), REFERENCE_IN_TCP), q)
        stops.append(q)
    return np.array([reference_point_world(q) for q in stops]), stops


def _frames_between(stops: list[np.ndarray], world: np.ndarray) -> tuple[list, np.ndarray]:
    """Joint angles of every recorded frame (stops and moves between them) and which are
    stops: one frame every 20 mm of the reference point and every 5° of the wrist."""
    frames, is_stop = [], []
    for k, q in enumerate(stops):
        if k > 0:
            gap = float(np.linalg.norm(world[k] - world[k - 1]))
            turn = float(np.max(np.abs(q - stops[k - 1])))
            n = max(int(math.ceil(gap / 0.02)), int(math.ceil(turn / math.radians(5.0))), 1)
            for j in range(1, n):
                frames.append(stops[k - 1] + (q - stops[k - 1]) * (j / n))
                is_stop.append(False)
        frames.append(q)
        is_stop.append(True)
    return frames, np.array(is_stop)


#: A tracked point farther than this (px) from where the preliminary calibration puts it
#: is taken as lost, and the tracker started again there.
REACQUIRE_PX = 3.0


def _track_stops(renderer: StopRenderer, frames: list[np.ndarray], is_stop: np.ndarray,
                 world: np.ndarray, mark: np.ndarray, opening: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Track the reference point through the calibration frames; its image points (N, 2,
    2) and found flags (N, 2) at the stops.

    Once the stops seen in both images span the volume, a preliminary DLT from them
    predicts the reference point at every further stop (the robot knows where it stands):
    the frames between the stops are then skipped (not rendered), and at a stop reached
    over skipped frames a fresh tracker is started at the prediction. Where a camera's
    tracker has lost the gripper or follows something else, a fresh one is started at the
    prediction too and kept if it finds the gripper there; otherwise the stop is not used
    for that camera (not in the report: keeps one occlusion from spoiling the rest of the
    calibration)."""
    trackers: list[gt.GripperTracker] = []
    points, found, seen = [], [], []
    stop = -1
    prelim: _Prelim | None = None
    jumped = False  # frames skipped since the last rendered one
    for q, at_stop in zip(frames, is_stop, strict=True):
        if prelim is not None and not at_stop:
            jumped = True  # the preliminary DLT says where to look: no need to follow
            continue
        pair = renderer.render(q, opening)
        if not trackers:
            trackers = [gt.GripperTracker.from_image(pair[c], mark[c], PATCH) for c in (0, 1)]
        if not at_stop:
            for c in (0, 1):
                trackers[c].update(pair[c])
            continue
        stop += 1
        if jumped:  # the trackers last saw the previous stop: both are started again below
            results = [None, None]
        else:
            results = [trackers[c].update(pair[c]) for c in (0, 1)]
        ok = [r is not None and r.found for r in results]
        if prelim is not None:
            predicted = prelim.project(world[stop])
            for c in (0, 1):
                if results[c] is not None and results[c].found and \
                        np.linalg.norm(results[c].point - predicted[c]) <= REACQUIRE_PX:
                    continue
                # a fresh tracker where the gripper must be; kept only if it finds it there
                fresh = gt.GripperTracker.from_image(pair[c], predicted[c], PATCH)
                result = fresh.update(pair[c])
                ok[c] = bool(result.found and np.linalg.norm(result.point - predicted[c])
                             <= REACQUIRE_PX)
                if ok[c] or results[c] is None:
                    trackers[c], results[c] = fresh, result
        jumped = False
        points.append([r.point for r in results])
        found.append(ok)
        if all(found[-1]):
            seen.append(stop)
        prelim = _preliminary(world[seen], np.array(points)[seen] if seen else None)
    return np.array(points), np.array(found)


@dataclass(frozen=True)
class _Prelim:
    calibration: StereoCalibration

    def project(self, X: np.ndarray) -> np.ndarray:
        return np.array([project(self.calibration.P1, X[None])[0],
                         project(self.calibration.P2, X[None])[0]])


def _preliminary(world: np.ndarray, points: np.ndarray | None) -> _Prelim | None:
    """A DLT from the stops seen so far once they span the volume well (>= 12 stops, a
    spread of >= 20 mm (rms) in the thinnest direction) and fit it (rms <= 0.5 px); else
    None: a DLT of nearly coplanar points predicts badly away from them."""
    if points is None or len(world) < 12:
        return None
    spread = np.linalg.svd(world - world.mean(axis=0), compute_uv=False)[-1]
    if spread / np.sqrt(len(world)) < 0.02:
        return None
    try:
        calibration = StereoCalibration.from_correspondences(world, points[:, 0],
                                                             points[:, 1])
    except ValueError:
        return None
    return _Prelim(calibration) if calibration.reprojection_rms <= 0.5 else None


def calibrate(scenario: SpannerSettings, extra: Sequence[SpannerPose] = (),
              log=None) -> CalibrationResult:
    """Stereo calibration of §3.4 over the volume of the scenario's poses (and ``extra``).

    The operator marks the gripper in the first image pair (to about a pixel: the rounded
    ideal projection stands in for the mark). Outlier rejection (not in the report): stops
    whose reprojection error is far above the others are dropped and the DLT solved again
    (up to three rounds)."""
    settings = scenario.calibration
    station = station_with(scenario.station)
    world, stops = calibration_joints(scenario, extra)
    frames, is_stop = _frames_between(stops, world)
    if log is not None:
        log(f"  {len(stops)} calibration stops, {len(frames)} stereo pairs")
    renderer = StopRenderer(station)
    truth = true_projection(station, world)[:, :2]
    points, found = _track_stops(renderer, frames, is_stop, world, np.rint(truth[0]),
                                 settings.opening)
    if log is not None:
        log(f"  {renderer.rendered} of them rendered (the moves between the stops are "
            f"skipped once a preliminary DLT predicts the reference point)")
    both = found.all(axis=1)
    held_out = np.zeros(len(stops), bool)
    held_out[settings.hold_out_every - 1::settings.hold_out_every] = True
    train = both & ~held_out
    if train.sum() < 6:
        raise ValueError(f"the reference point was found in both images at only "
                         f"{int(train.sum())} calibration stops; the DLT needs at least 6")
    calib = StereoCalibration.from_correspondences(world[train], points[train, 0],
                                                   points[train, 1])
    candidates = train.copy()
    for _ in range(3):  # drop stops far off the fit, solve again, until none is dropped
        err = np.maximum(reprojection_error(calib.P1, world, points[:, 0]),
                         reprojection_error(calib.P2, world, points[:, 1]))
        inlier = candidates & (err <= max(0.6, 3.0 * float(np.median(err[train]))))
        if inlier.sum() < 12 or np.array_equal(inlier, train):
            break
        train = inlier
        calib = StereoCalibration.from_correspondences(world[train], points[train, 0],
                                                       points[train, 1])
    reprojection = np.c_[reprojection_error(calib.P1, world[train], points[train, 0]),
                         reprojection_error(calib.P2, world[train], points[train, 1])]
    val = both & held_out
    rec = calib.triangulate(points[val, 0], points[val, 1])
    return CalibrationResult(
        calibration=calib, world=world, image_points=points, found=found, used=train,
        held_out=held_out, reprojection_px=reprojection,
        validation_error=np.linalg.norm(rec - world[val], axis=1), true_image_points=truth,
        volume=(world.min(axis=0), world.max(axis=0)), rendered_pairs=renderer.rendered,
        course_pairs=len(frames))
