"""The operator's demonstration and what is learned from it (report §3.3, §3.5, §3.6).

Demonstration: a scripted operator steers the gripper, holding the spanner's handle, in
``steps`` steps of ``step_deg`` about the screw axis (default 30 × 3°, a quarter circle);
at each stop a stereo pair is taken (rendered with the arm and the screw at rest there, see
:class:`~kiel_drake.behaviors.spanner.calibration.StopRenderer`).

Learning: the reference point is tracked through both sequences (§3.3), starting from its
position predicted by the calibration and the arm's joint angles; the stereo points are
reconstructed (§3.4), the trajectory structure built (§3.5.1) and smoothed — by default
with a smoothing spline (SciPy), which unlike the report's neighbour rule (§3.5.3, also
offered) neither shrinks the circle nor leaves the end nodes' errors in place. A stop
is used only where the reference point was found in both images and the two image points
agree with one 3-D point (the reprojection residual of the §3.4 least squares is at most
:data:`MAX_STEREO_RESIDUAL`): a wrong corner in one image is not learned as a bump of the
trajectory (not in the report).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kiel_drake.behaviors.spanner.calibration import StopRenderer, track_sequence
from kiel_drake.behaviors.spanner.checks import demonstration_angles
from kiel_drake.behaviors.spanner.scene import (
    HANDLE_WIDTH,
    SpannerPose,
    SpannerSettings,
    grasp_tcp,
    ik,
    reference_point_world,
    station_with,
)
from kiel_drake.planning.trajectory import TrajectoryStructure
from kiel_drake.vision.stereo import StereoCalibration, project

__all__ = ["MAX_STEREO_RESIDUAL", "SMOOTHINGS", "Demonstration", "Learned", "demo_stops",
           "demonstrate", "learn", "predicted_image_points", "stereo_residual"]

#: Largest reprojection residual (px) of a stereo point the learning accepts.
MAX_STEREO_RESIDUAL = 0.6


@dataclass(frozen=True, kw_only=True)
class Demonstration:
    """The recorded and tracked demonstration."""

    pose: SpannerPose
    #: Stereo pairs (left, right grey images) at the stops.
    pairs: list[tuple[np.ndarray, np.ndarray]]
    #: Tracked image points (N, 2, 2), found mask (N, 2) and the tracker results.
    image_points: np.ndarray
    found: np.ndarray
    results: list
    #: Reconstructed reference points (N, 3) and their reprojection residual (N,) (px).
    points3d: np.ndarray
    residual: np.ndarray
    #: Forward-kinematics reference points (N, 3), for measuring only.
    truth3d: np.ndarray
    #: Screw angles (N,) of the stops (rad).
    screw_angles: np.ndarray


@dataclass(frozen=True, kw_only=True)
class Learned:
    """The learned trajectory structure, raw and smoothed, and the stops it was built of."""

    raw: TrajectoryStructure
    smoothed: TrajectoryStructure
    #: Which demonstration stops were used (N,).
    used: np.ndarray


def demo_stops(pose: SpannerPose, angles: np.ndarray, q_start: np.ndarray
               ) -> list[np.ndarray]:
    """Joint angles of the operator's stops: the handle at the screw ``angles`` (rad), the
    gripper holding it (§3.6)."""
    qs, q = [], np.asarray(q_start, float)
    for a in angles:
        q = ik(grasp_tcp(pose, float(a)), q)
        qs.append(q)
    return qs


def predicted_image_points(calibration: StereoCalibration, q: np.ndarray) -> np.ndarray:
    """Where the reference point of joint angles ``q`` should appear (P1, P2 and forward
    kinematics: proprioception and learned knowledge only)."""
    X = reference_point_world(q)[None]
    return np.array([project(calibration.P1, X)[0], project(calibration.P2, X)[0]])


def stereo_residual(calibration: StereoCalibration, image_points: np.ndarray,
                    points3d: np.ndarray) -> np.ndarray:
    """Largest reprojection error (px) of each reconstructed point in either image (inf
    where the point could not be reconstructed)."""
    out = np.full(len(points3d), np.inf)
    ok = np.all(np.isfinite(points3d), axis=1)
    if ok.any():
        out[ok] = np.maximum(
            np.linalg.norm(project(calibration.P1, points3d[ok]) - image_points[ok, 0], axis=1),
            np.linalg.norm(project(calibration.P2, points3d[ok]) - image_points[ok, 1], axis=1))
    return out


def demonstrate(scenario: SpannerSettings, calibration: StereoCalibration, *,
                pose: SpannerPose | None = None) -> Demonstration:
    """Record and track the operator's demonstration at ``pose`` (default: the scenario's
    demonstration pose)."""
    pose = scenario.demonstration.pose if pose is None else pose
    angles = demonstration_angles(scenario)
    renderer = StopRenderer(station_with(scenario.station, spanner=pose))
    qs = demo_stops(pose, angles, np.asarray(scenario.station.q0, float))
    pairs = [renderer.render(q, HANDLE_WIDTH, float(a)) for q, a in zip(qs, angles, strict=True)]
    points, found, results = track_sequence(
        pairs, predicted_image_points(calibration, qs[0]), grasped=True)
    X = calibration.triangulate(points[:, 0], points[:, 1])
    return Demonstration(
        pose=pose, pairs=pairs, image_points=points, found=found, results=results,
        points3d=X, residual=stereo_residual(calibration, points, X),
        truth3d=np.array([reference_point_world(q) for q in qs]), screw_angles=angles)


#: The smoothings :func:`learn` offers.
SMOOTHINGS = ("spline", "taubin", "report")


def learn(demo: Demonstration, *, smoothing: str = "spline", passes: int = 5) -> Learned:
    """Trajectory structure (§3.5.1) of the stops seen consistently in both images,
    smoothed: ``"spline"`` — a smoothing spline per coordinate over the stop numbers
    (:meth:`~kiel_drake.planning.trajectory.TrajectoryStructure.smooth_spline`, also
    smooths the end nodes), ``"taubin"`` — λ|μ with ``passes`` passes (keeps the circle's
    size, the end nodes fixed), ``"report"`` — §3.5.3 with ε₁ = 0, ε₂ = 0.5 and ``passes``
    passes (shrinks a circle)."""
    if smoothing not in SMOOTHINGS:
        raise ValueError(f"smoothing must be one of {', '.join(SMOOTHINGS)}, got "
                         f"{smoothing!r}")
    used = (demo.found.all(axis=1) & np.all(np.isfinite(demo.points3d), axis=1)
            & (demo.residual <= MAX_STEREO_RESIDUAL))
    if used.sum() < 5:
        raise ValueError(f"the reference point was seen consistently in both images at only "
                         f"{int(used.sum())} of {len(used)} demonstration stops (5 needed)")
    raw = TrajectoryStructure.from_points(demo.points3d[used])
    if smoothing == "spline":
        smoothed = raw.smooth_spline(np.flatnonzero(used))
    elif smoothing == "taubin":
        smoothed = raw.smooth_taubin(iterations=passes)
    else:
        smoothed = raw.smooth(0.0, 0.5, passes)
    return Learned(raw=raw, smoothed=smoothed, used=used)
