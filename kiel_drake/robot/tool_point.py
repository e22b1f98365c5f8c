"""Tool-point kinematics of the RX90 with its parallel-jaw gripper (report §1.3, §4.4).

The tool centre point (TCP) lies :data:`TCP_OFFSET` in front of the flange along the flange's
z axis, between the finger tips (``models/rx90/gripper.urdf``, frame ``tcp``). This module
turns joint angles into TCP positions and link segments (for the occupied-space check of
Fig. 28) and tool poses into flange poses, on top of the closed-form kinematics of
:mod:`kiel_drake.robot.kinematics`.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from kiel_drake.robot.kinematics import forward_kinematics, joint_positions

__all__ = [
    "TCP_OFFSET",
    "R_WF_HORIZONTAL",
    "tcp_pose_down",
    "flange_from_tcp",
    "tcp_from_flange",
    "tcp_position",
    "tcp_positions",
    "arm_segments",
    "flange_pose_for_tcp",
]

#: Distance of the tool centre point from the flange along F's z axis (gripper.urdf "tcp").
TCP_OFFSET = 0.09
#: Flange rotation of a horizontal approach, tool axis along world +x (F z = world x,
#: F y = world y, F x = world −z): the finger plates stand vertical and close horizontally.
R_WF_HORIZONTAL = RotationMatrix.MakeYRotation(np.pi / 2.0)

_X_FT = RigidTransform([0.0, 0.0, TCP_OFFSET])


def tcp_pose_down(x: float, y: float, z: float, yaw: float) -> RigidTransform:
    """TCP pose pointing straight down (tool z = −world z), rotated by ``yaw`` about vertical."""
    rotation = RotationMatrix.MakeZRotation(yaw) @ RotationMatrix.MakeXRotation(np.pi)
    return RigidTransform(rotation, [x, y, z])


def flange_from_tcp(X_BT: RigidTransform) -> RigidTransform:
    """Flange pose X_BF that puts the TCP at X_BT."""
    return X_BT @ _X_FT.inverse()


def tcp_from_flange(X_BF: RigidTransform) -> RigidTransform:
    """TCP pose X_BT of a flange pose X_BF."""
    return X_BF @ _X_FT


def tcp_position(q: np.ndarray) -> np.ndarray:
    """TCP position p_WT (3,) of joint vector ``q`` (forward kinematics)."""
    X = forward_kinematics(q)
    return X.translation() + TCP_OFFSET * X.rotation().matrix()[:, 2]


def tcp_positions(Q: np.ndarray) -> np.ndarray:
    """TCP positions (N, 3) of joint vectors (N, 6)."""
    Q = np.asarray(Q, dtype=float)
    if Q.ndim != 2 or Q.shape[1] != 6:
        raise ValueError(f"Q must have shape (N, 6), got {Q.shape}")
    return np.array([tcp_position(q) for q in Q]).reshape(-1, 3)


def arm_segments(q: np.ndarray) -> np.ndarray:
    """Link segments (4, 2, 3) for the occupied space V_m (§4.4, Fig. 28): shoulder→elbow,
    elbow→wrist, wrist→flange, flange→finger tips."""
    J = joint_positions(q)
    tip = tcp_position(q)
    return np.array([[J[1], J[2]], [J[2], J[3]], [J[3], J[4]], [J[4], tip]])


def flange_pose_for_tcp(p_tcp: np.ndarray, R_WF: RotationMatrix = R_WF_HORIZONTAL
                        ) -> RigidTransform:
    """Flange pose X_WF with rotation ``R_WF`` (default: the horizontal approach) that puts
    the TCP at ``p_tcp``."""
    p = np.asarray(p_tcp, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"p_tcp must be a finite 3-vector, got {np.shape(p_tcp)}")
    return RigidTransform(R_WF, p - TCP_OFFSET * R_WF.matrix()[:, 2])
