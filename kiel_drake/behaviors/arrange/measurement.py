"""Measuring an arrangement against ground truth (for measuring only, never fed back).

Two measures of a restored relation, both from the plant's body poses after the trial:

* against the **demonstration** (:func:`relation_errors`): the grasped object's pose in the
  target's frame compared with the one demonstrated (also from ground truth): position
  error (mm), rotation error modulo the grasped object's symmetry (a hexagonal nut is known
  only modulo 60°, :func:`kiel_drake.planning.geometry.symmetry_order`) and, on top, the
  height error. This includes what the vision system got wrong when it learned the triple.
* against the **learned relation**: the same comparison with the relative pose the vision
  system measured at the end of the demonstration (:func:`learned_relative_pose`; the
  triple of eq. 7 is computed from exactly those two poses, so restoring the triple
  restores this relative pose). This leaves out what the vision system got wrong in the
  demonstration itself; a trial succeeds when it is within :data:`POSITION_MM` /
  :data:`ROTATION_DEG`, and it is the quantity the robot's own look afterwards estimates
  from its camera.

An object counts as moved when its centre left its place by more than 1 cm.

The bounds a trial is held to (the behaviour's targets) are here as data.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from kiel_drake.planning.geometry import angle_error_modulo, relative_pose, symmetry_order
from kiel_drake.planning.relations import PlanarPose
from kiel_drake.robot.motion import yaw_of
from kiel_drake.robot.station import station_plant

__all__ = [
    "POSITION_MM",
    "ROTATION_DEG",
    "HEIGHT_MM",
    "MOVED_M",
    "body_poses",
    "relative_truth",
    "height_above",
    "relation_errors",
    "outline_centroid",
    "body_pose_of",
    "learned_relative_pose",
    "moved_objects",
]

#: A restored relation counts as a success within these bounds (per trial).
POSITION_MM = 2.0
ROTATION_DEG = 1.0
#: On top: the grasped object lies on the target within this height error (mm).
HEIGHT_MM = 3.0
#: An object whose centre moved more than this (m) was moved.
MOVED_M = 0.01

Pose2 = tuple[float, float, float]


def body_poses(station, station_context, names: Sequence[str]) -> dict[str, tuple[Pose2, float]]:
    """Ground truth: (x, y, yaw) and height z (m) of the bodies ``names``."""
    plant = station_plant(station)
    poses = station.GetOutputPort("body_poses").Eval(station_context)
    out = {}
    for name in names:
        X = poses[int(plant.GetBodyByName(name).index())]
        t = X.translation()
        out[name] = ((float(t[0]), float(t[1]), yaw_of(X)), float(t[2]))
    return out


def relative_truth(station, station_context, grasped: str, target: str) -> Pose2:
    """Ground truth: the pose of ``grasped`` in ``target``'s frame (x, y, yaw)."""
    poses = body_poses(station, station_context, [grasped, target])
    return relative_pose(poses[target][0], poses[grasped][0])


def height_above(station, station_context, upper: str, lower: str) -> float:
    """Ground truth: how much higher ``upper`` lies than ``lower`` (m)."""
    poses = body_poses(station, station_context, [upper, lower])
    return poses[upper][1] - poses[lower][1]


def relation_errors(relative: Sequence[float], wanted: Sequence[float], outline: np.ndarray,
                    height: float | None = None, wanted_height: float = 0.0
                    ) -> tuple[float, float, float]:
    """(position mm, rotation deg modulo the symmetry of ``outline``, height mm or NaN)."""
    position = float(np.hypot(relative[0] - wanted[0], relative[1] - wanted[1])) * 1000
    rotation = float(np.degrees(angle_error_modulo(relative[2], wanted[2],
                                                   symmetry_order(outline))))
    h = float("nan") if height is None else abs(height - wanted_height) * 1000
    return position, rotation, h


def outline_centroid(outline: np.ndarray) -> np.ndarray:
    """Centre of area (m) of ``outline`` in its own frame."""
    p = np.asarray(outline, dtype=float)
    x, y = p[:, 0], p[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    area = 0.5 * float(cross.sum())
    return np.array([((x + np.roll(x, -1)) * cross).sum(),
                     ((y + np.roll(y, -1)) * cross).sum()]) / (6.0 * area)


def body_pose_of(pose: PlanarPose, outline: np.ndarray, model_yaw: float) -> Pose2:
    """The body frame's pose (x, y, yaw) of an object the vision system saw at ``pose``
    (centre of area, rotation against its model, which was seen lying at ``model_yaw``)."""
    yaw = float(pose.theta) + float(model_yaw)
    c, s = np.cos(yaw), np.sin(yaw)
    origin = np.asarray(pose.center, float) - np.array([[c, -s], [s, c]]) @ outline_centroid(
        outline)
    return float(origin[0]), float(origin[1]), float(np.arctan2(s, c))


def learned_relative_pose(grasped: PlanarPose, target: PlanarPose, grasped_outline: np.ndarray,
                          target_outline: np.ndarray, model_yaw: float) -> Pose2:
    """The learned relation as a pose of the grasped body in the target body's frame: what
    the vision system measured at the end of the demonstration (the triple of eq. 7 is
    computed from these two poses, so restoring it restores this relative pose)."""
    return relative_pose(body_pose_of(target, target_outline, model_yaw),
                         body_pose_of(grasped, grasped_outline, model_yaw))


def moved_objects(start: Mapping[str, Sequence[float]],
                  final: Mapping[str, tuple[Pose2, float]]) -> set[str]:
    """Names of the objects whose centre moved more than :data:`MOVED_M`."""
    return {name for name, pose in start.items()
            if np.hypot(final[name][0][0] - pose[0], final[name][0][1] - pose[1]) > MOVED_M}
