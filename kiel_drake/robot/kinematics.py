"""Closed-form kinematics of the Stäubli RX90 flange (report §1.3, §4.4).

The arm (``models/rx90/rx90.urdf``) has six revolute joints, the shoulder axis 0.420 m above
the base plate, upper arm and forearm of 0.450 m with no shoulder or elbow offset, a spherical
wrist and the flange 0.085 m past the wrist centre. With all joints at zero the arm points
straight up and every frame is aligned with the base frame B (z up).

    R_BF = Rz(q1) · Ry(q2 + q3) · Rz(q4) · Ry(q5) · Rz(q6)
    p_BW = (0, 0, 0.42) + Rz(q1)·[Ry(q2)·(0, 0, 0.45) + Ry(q2 + q3)·(0, 0, 0.45)]
    p_BF = p_BW + R_BF · (0, 0, 0.085)

Inverse kinematics decouples position (wrist centre → q1, q2, q3: two shoulder and two elbow
branches) from orientation (ZYZ Euler angles of the wrist → q4, q5, q6: two wrist branches),
giving up to eight solutions. Drake has a numerical IK but no closed form for this arm, so this
is written by hand; the tests check it against the MultibodyPlant's own forward kinematics.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

SHOULDER_HEIGHT = 0.420
UPPER_ARM = 0.450
FOREARM = 0.450
FLANGE_OFFSET = 0.085

#: Joint limits (rad) and velocity limits (rad/s) from the Stäubli RX90 data.
Q_LOWER = np.radians([-160.0, -137.5, -142.5, -270.0, -105.0, -270.0])
Q_UPPER = np.radians([160.0, 137.5, 142.5, 270.0, 120.0, 270.0])
V_LIMIT = np.radians([356.0, 356.0, 296.0, 409.0, 480.0, 1125.0])

__all__ = [
    "SHOULDER_HEIGHT",
    "UPPER_ARM",
    "FOREARM",
    "FLANGE_OFFSET",
    "Q_LOWER",
    "Q_UPPER",
    "V_LIMIT",
    "UnreachablePoseError",
    "forward_kinematics",
    "forward_kinematics_batch",
    "joint_positions",
    "inverse_kinematics",
    "within_limits",
]


class UnreachablePoseError(ValueError):
    """The requested flange pose has no inverse-kinematics solution within the joint limits."""


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _check_q(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape != (6,):
        raise ValueError(f"q must be 6 joint angles, got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError("q contains NaN or infinity")
    return q


def _fk_matrix(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    q1, q2, q3, q4, q5, q6 = q
    r1 = _rz(q1)
    r_upper = r1 @ _ry(q2)
    r_fore = r1 @ _ry(q2 + q3)
    p_wrist = (
        np.array([0.0, 0.0, SHOULDER_HEIGHT])
        + r_upper[:, 2] * UPPER_ARM
        + r_fore[:, 2] * FOREARM
    )
    rotation = r_fore @ _rz(q4) @ _ry(q5) @ _rz(q6)
    return rotation, p_wrist + rotation[:, 2] * FLANGE_OFFSET


def forward_kinematics(q: np.ndarray) -> RigidTransform:
    """Pose X_BF of the flange frame F in the arm's base frame B for joint angles ``q`` (rad)."""
    rotation, position = _fk_matrix(_check_q(q))
    return RigidTransform(RotationMatrix(rotation), position)


def forward_kinematics_batch(q: np.ndarray) -> np.ndarray:
    """Flange positions p_BF (N, 3) for joint angles ``q`` (N, 6), vectorised."""
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != 6:
        raise ValueError(f"q must have shape (N, 6), got {q.shape}")
    q1, q2, q3, q4, q5 = (q[:, i] for i in range(5))
    s23, c23 = np.sin(q2 + q3), np.cos(q2 + q3)
    # Planar (radial, vertical) coordinates of the wrist centre in the arm plane.
    rad = UPPER_ARM * np.sin(q2) + FOREARM * s23
    ver = SHOULDER_HEIGHT + UPPER_ARM * np.cos(q2) + FOREARM * c23
    # Flange z axis: Rz(q1) Ry(q23) Rz(q4) Ry(q5) e_z.
    zx = np.cos(q4) * np.sin(q5)
    zy = np.sin(q4) * np.sin(q5)
    zz = np.cos(q5)
    ax = c23 * zx + s23 * zz
    az = -s23 * zx + c23 * zz
    c1, s1 = np.cos(q1), np.sin(q1)
    x = c1 * (rad + FLANGE_OFFSET * ax) - s1 * FLANGE_OFFSET * zy
    y = s1 * (rad + FLANGE_OFFSET * ax) + c1 * FLANGE_OFFSET * zy
    z = ver + FLANGE_OFFSET * az
    return np.stack([x, y, z], axis=1)


def joint_positions(q: np.ndarray) -> np.ndarray:
    """Positions in B of base, shoulder, elbow, wrist centre and flange, shape (5, 3) (Fig. 28)."""
    q = _check_q(q)
    r1 = _rz(q[0])
    shoulder = np.array([0.0, 0.0, SHOULDER_HEIGHT])
    elbow = shoulder + (r1 @ _ry(q[1]))[:, 2] * UPPER_ARM
    wrist = elbow + (r1 @ _ry(q[1] + q[2]))[:, 2] * FOREARM
    _, flange = _fk_matrix(q)
    return np.stack([np.zeros(3), shoulder, elbow, wrist, flange])


def within_limits(q: np.ndarray, tolerance: float = 1e-9) -> bool:
    """True when every joint angle lies within the RX90's joint limits."""
    q = _check_q(q)
    return bool(np.all(q >= Q_LOWER - tolerance) and np.all(q <= Q_UPPER + tolerance))


def _wrap_near(angle: float, reference: float, lower: float, upper: float) -> float | None:
    """The 2π-equivalent of ``angle`` within [lower, upper] nearest ``reference`` (or None).

    (Python floats: called tens of times per IK solution, where numpy's scalar overhead
    was most of the time; ``round`` rounds half to even, as ``np.round``.)"""
    turn = 2.0 * math.pi
    base = angle + turn * round((reference - angle) / turn)
    lo, hi = lower - 1e-12, upper + 1e-12
    best = None
    for k in (-2, -1, 0, 1, 2):  # the first of equally near ones, as min() picks it
        c = base + k * turn
        if lo <= c <= hi and (best is None or abs(c - reference) < abs(best - reference)):
            best = c
    return best


def _same_solution(q: np.ndarray, u: np.ndarray) -> bool:
    """``np.allclose(q, u, atol=1e-9)`` (its default rtol 1e-5), without its overhead."""
    return all(abs(a - b) <= 1e-9 + 1e-5 * abs(b) for a, b in zip(q.tolist(), u.tolist(),
                                                                   strict=True))


def inverse_kinematics(
    X_BF: RigidTransform, q_near: np.ndarray | None = None
) -> list[np.ndarray]:
    """Every joint solution (up to eight) placing the flange at ``X_BF``, nearest ``q_near`` first.

    Solutions outside the joint limits are dropped; q4 and q6 (±270°) take the 2π-equivalent
    nearest ``q_near``. At the wrist singularity (q5 = 0) q4 is taken from ``q_near``.

    Raises
    ------
    UnreachablePoseError
        When the pose is outside the arm's reach or no solution respects the joint limits.
    """
    if not isinstance(X_BF, RigidTransform):
        raise TypeError(f"X_BF must be a pydrake RigidTransform, got {type(X_BF).__name__}")
    q_ref = np.zeros(6) if q_near is None else _check_q(q_near)
    R = X_BF.rotation().matrix()
    p = X_BF.translation()
    wrist = p - R[:, 2] * FLANGE_OFFSET
    wx, wy = wrist[0], wrist[1]
    height = wrist[2] - SHOULDER_HEIGHT
    radial = float(np.hypot(wx, wy))
    cos_q3 = (radial**2 + height**2 - UPPER_ARM**2 - FOREARM**2) / (2.0 * UPPER_ARM * FOREARM)
    if cos_q3 > 1.0 + 1e-9 or cos_q3 < -1.0 - 1e-9:
        distance = np.hypot(radial, height)
        raise UnreachablePoseError(
            f"flange pose out of reach: wrist centre {distance:.3f} m from the shoulder, "
            f"reach is {UPPER_ARM + FOREARM:.3f} m"
        )
    cos_q3 = float(np.clip(cos_q3, -1.0, 1.0))
    if radial < 1e-9:
        q1_choices = [(q_ref[0], 1.0), (q_ref[0] + np.pi, -1.0)]
    else:
        base_q1 = float(np.arctan2(wy, wx))
        q1_choices = [(base_q1, 1.0), (base_q1 + np.pi, -1.0)]
    solutions: list[np.ndarray] = []
    for q1_raw, sign in q1_choices:
        q1 = _wrap_near(q1_raw, q_ref[0], Q_LOWER[0], Q_UPPER[0])
        if q1 is None:
            continue
        r = sign * radial
        for elbow in (1.0, -1.0):
            q3 = elbow * float(np.arccos(cos_q3))
            q2 = float(
                np.arctan2(r, height)
                - np.arctan2(FOREARM * np.sin(q3), UPPER_ARM + FOREARM * np.cos(q3))
            )
            q2 = _wrap_near(q2, q_ref[1], Q_LOWER[1], Q_UPPER[1])
            if q2 is None or not (Q_LOWER[2] <= q3 <= Q_UPPER[2]):
                continue
            R03 = _rz(q1) @ _ry(q2 + q3)
            R36 = R03.T @ R
            s5 = float(np.hypot(R36[0, 2], R36[1, 2]))
            q5_base = float(np.arctan2(s5, R36[2, 2]))
            for flip in (1.0, -1.0):
                q5 = flip * q5_base
                if s5 < 1e-9:
                    q4 = float(q_ref[3])
                    q46 = float(np.arctan2(R36[1, 0], R36[0, 0]))
                    q6 = q46 - q4 if R36[2, 2] > 0 else q4 - q46
                    if flip < 0:
                        continue
                else:
                    q4 = float(np.arctan2(flip * R36[1, 2], flip * R36[0, 2]))
                    q6 = float(np.arctan2(flip * R36[2, 1], -flip * R36[2, 0]))
                q4w = _wrap_near(q4, q_ref[3], Q_LOWER[3], Q_UPPER[3])
                q6w = _wrap_near(q6, q_ref[5], Q_LOWER[5], Q_UPPER[5])
                if q4w is None or q6w is None or not (Q_LOWER[4] <= q5 <= Q_UPPER[4]):
                    continue
                solutions.append(np.array([q1, q2, q3, q4w, q5, q6w]))
    unique: list[np.ndarray] = []
    for q in solutions:
        if not any(_same_solution(q, u) for u in unique):
            unique.append(q)
    if not unique:
        raise UnreachablePoseError("flange pose reachable only outside the RX90's joint limits")
    unique.sort(key=lambda q: float(np.linalg.norm(q - q_ref)))
    return unique
