"""Tool-point kinematics agree with the closed-form kinematics and the gripper model."""

import numpy as np
import pytest

from kiel_drake.robot.kinematics import forward_kinematics, inverse_kinematics
from kiel_drake.robot.tool_point import (
    TCP_OFFSET,
    arm_segments,
    flange_from_tcp,
    flange_pose_for_tcp,
    tcp_from_flange,
    tcp_pose_down,
    tcp_position,
    tcp_positions,
)

Q = np.array([0.1, 0.4, 1.5, 0.0, -0.35, 0.2])


def test_tcp_is_offset_along_the_flange_axis():
    X = forward_kinematics(Q)
    assert np.allclose(tcp_position(Q), X.translation() + TCP_OFFSET * X.rotation().matrix()[:, 2])
    assert np.allclose(tcp_positions(np.array([Q, Q])), [tcp_position(Q)] * 2)
    assert np.allclose(tcp_from_flange(X).translation(), tcp_position(Q))
    assert np.allclose(flange_from_tcp(tcp_from_flange(X)).GetAsMatrix4(), X.GetAsMatrix4())


def test_horizontal_flange_pose_round_trip():
    p = np.array([0.7, 0.05, 0.4])
    X_WF = flange_pose_for_tcp(p)
    q = inverse_kinematics(X_WF, q_near=Q)[0]
    assert np.allclose(tcp_position(q), p, atol=1e-9)
    assert np.allclose(X_WF.rotation().matrix()[:, 2], [1.0, 0.0, 0.0], atol=1e-12)
    with pytest.raises(ValueError):
        flange_pose_for_tcp(np.array([0.7, np.nan, 0.4]))


def test_tcp_pose_down_points_down_and_segments_chain():
    X = tcp_pose_down(0.6, 0.0, 0.1, 0.3)
    assert np.allclose(X.rotation().matrix()[:, 2], [0.0, 0.0, -1.0])
    seg = arm_segments(Q)
    assert seg.shape == (4, 2, 3)
    assert np.allclose(seg[:-1, 1], seg[1:, 0])  # each link starts where the last ended
    assert np.allclose(seg[-1, 1], tcp_position(Q))
    with pytest.raises(ValueError):
        tcp_positions(np.zeros((3, 5)))
