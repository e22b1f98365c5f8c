"""TrajectoryAttractor / ArmCommander systems (§3.5.2, Fig. 21-22)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.trajectories import PiecewisePolynomial

from kiel_drake.planning.trajectory import TrajectoryStructure
from kiel_drake.robot.kinematics import forward_kinematics
from kiel_drake.robot.tool_point import tcp_from_flange, tcp_pose_down
from kiel_drake.systems.trajectory import (
    ArmCommander,
    ContextTrajectorySource,
    TrajectoryAttractor,
    node_yaw,
    tcp_for_reference,
)


class Follower(LeafSystem):
    """A point that jumps to the commanded position each period, but is pushed out of a
    spherical obstacle (projected onto its surface)."""

    def __init__(self, start, centre=None, radius=0.0, period=0.1):
        super().__init__()
        self._c = None if centre is None else np.asarray(centre, float)
        self._r = radius
        self.DeclareVectorInputPort("commanded_position", 3)
        self._p = self.DeclareDiscreteState(np.asarray(start, float))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.05, self._update)
        self.DeclareStateOutputPort("position", self._p)

    def _update(self, context, state):
        cmd = np.asarray(self.get_input_port(0).Eval(context), float)
        if not np.all(np.isfinite(cmd)):
            return
        if self._c is not None:
            d = cmd - self._c
            n = np.linalg.norm(d)
            if n < self._r:
                cmd = self._c + d * (self._r / n)
        state.get_mutable_vector(0).SetFromVector(cmd)


def _line_structure(n=12, spacing=0.01):
    pts = np.c_[np.arange(n) * spacing, np.zeros(n), np.zeros(n)]
    return TrajectoryStructure.from_points(pts)


def _run(structure, start, obstacle=None, horizon=8.0, stall=6):
    builder = DiagramBuilder()
    att = builder.AddSystem(TrajectoryAttractor(structure, start=start, step=0.003,
                                                stall_updates=stall))
    centre, radius = obstacle if obstacle is not None else (None, 0.0)
    fol = builder.AddSystem(Follower(start, centre, radius))
    builder.Connect(fol.get_output_port(), att.GetInputPort("position"))
    builder.Connect(att.GetOutputPort("commanded_position"), fol.get_input_port())
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(horizon)
    status = att.status(att.GetMyContextFromRoot(sim.get_context()))
    return status


def test_follows_the_line_node_by_node():
    status = _run(_line_structure(), np.zeros(3))
    assert status.done
    path = np.array([h[1] for h in status.history])
    assert np.abs(path[:, 1:]).max() < 1e-9  # stays on the line
    assert path[-1, 0] == pytest.approx(0.11, abs=1.5e-3)
    idx = [h[2] for h in status.history]
    assert idx == sorted(idx)  # node by node, never back


def test_blocked_node_next_attracts_and_gripper_returns():
    """Fig. 22b: an obstacle over node 4; the gripper goes round it and comes back."""
    s = _line_structure()
    start = np.array([0.0, 0.0, 0.0])
    centre, radius = np.array([0.04, -0.004, 0.0]), 0.012
    status = _run(s, start, (centre, radius), horizon=12.0)
    assert status.done
    path = np.array([h[1] for h in status.history])
    # never inside the obstacle, and pushed off the line near it
    assert np.min(np.linalg.norm(path - centre, axis=1)) >= radius - 1e-9
    near = (path[:, 0] > 0.03) & (path[:, 0] < 0.05)
    assert np.abs(path[near, 1]).max() > 0.004
    # back on the trajectory after the obstacle
    after = path[:, 0] > 0.075
    assert after.any() and np.abs(path[after, 1]).max() < 1e-3
    assert path[-1] == pytest.approx(s.vectors[-1], abs=1.5e-3)


def test_placing_with_rotation_and_tcp_pose():
    s = _line_structure(5)
    builder = DiagramBuilder()
    att = builder.AddSystem(TrajectoryAttractor(
        s, phi_xy=math.pi / 2, reference_in_tcp=[0.05, 0.0, -0.04], yaw_offset=math.pi,
        step=0.002))
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    start = np.array([0.6, 0.0, 0.1])
    att.GetInputPort("position").FixValue(att.GetMyContextFromRoot(ctx), start)
    sim = Simulator(diagram, ctx)
    sim.AdvanceTo(0.01)
    status = att.status(att.GetMyContextFromRoot(ctx))
    # the line turned by 90 degrees in the xy plane about the measured start
    assert status.nodes[-1] == pytest.approx(start + [0.0, 0.04, 0.0], abs=1e-9)
    assert status.commanded == pytest.approx(start + [0.0, 0.002, 0.0], abs=1e-9)
    pose = att.GetOutputPort("tcp_pose").Eval(att.GetMyContextFromRoot(ctx))
    ref = pose.multiply(np.array([0.05, 0.0, -0.04]))
    assert ref == pytest.approx(status.commanded, abs=1e-9)
    # pointing down
    assert pose.rotation().matrix()[:, 2] == pytest.approx([0, 0, -1], abs=1e-9)
    target = att.GetOutputPort("target").Eval(att.GetMyContextFromRoot(ctx))
    assert target[0] == 1 and target[1:4] == pytest.approx(status.nodes[1])


def test_tcp_for_reference_inverts():
    X = tcp_for_reference([0.5, 0.1, 0.2], 0.3, [0.05, 0.0, -0.04])
    assert X.multiply(np.array([0.05, 0.0, -0.04])) == pytest.approx([0.5, 0.1, 0.2])


def test_bad_inputs():
    with pytest.raises(ValueError):
        TrajectoryStructure.from_points(np.zeros((1, 3)))
    with pytest.raises(ValueError):
        TrajectoryStructure(np.zeros((1, 3)), np.zeros(1))
    with pytest.raises(TypeError):
        TrajectoryAttractor("not a structure")
    with pytest.raises(ValueError):
        TrajectoryAttractor(_line_structure(3), step=0.0)


def test_arm_commander_plan_then_ik_ramp():
    q0 = np.array([0.0, -0.3, 2.1, 0.0, 1.3, 0.0])
    traj = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.c_[q0, q0])
    cmd = ArmCommander(traj, handover_time=0.2, period=0.1)
    ctx = cmd.CreateDefaultContext()
    X = tcp_from_flange(forward_kinematics(q0))
    goal = tcp_pose_down(X.translation()[0] + 0.01, X.translation()[1], X.translation()[2],
                         0.0)
    cmd.get_input_port().FixValue(ctx, AbstractValue.Make(RigidTransform(goal)))
    sim = Simulator(cmd, ctx)
    sim.AdvanceTo(0.15)
    assert cmd.get_output_port().Eval(ctx) == pytest.approx(q0)
    sim.AdvanceTo(0.45)
    q = cmd.get_output_port().Eval(ctx)
    reached = tcp_from_flange(forward_kinematics(q))
    assert reached.translation() == pytest.approx(goal.translation(), abs=1e-6)
    assert isinstance(BasicVector(q), BasicVector)


def test_orientation_is_a_context_parameter():
    """φ_xy per episode: the same attractor places the structure turned in one context and
    straight in another."""
    structure = _line_structure(4)
    att = TrajectoryAttractor(structure, phi_xy=0.0, step=0.002)
    turned, straight = att.CreateDefaultContext(), att.CreateDefaultContext()
    att.set_orientation(turned, math.pi / 2)
    assert att.orientation(turned) == pytest.approx((math.pi / 2, 0.0, 0.0))
    results = []
    for ctx in (turned, straight):
        att.get_input_port().FixValue(ctx, np.zeros(3))
        Simulator(att, ctx).AdvanceTo(0.01)
        results.append(att.status(ctx).nodes[-1])
    assert results[0] == pytest.approx([0.0, 0.03, 0.0])
    assert results[1] == pytest.approx([0.03, 0.0, 0.0])
    assert att.gripper_yaw(0.3, turned) == pytest.approx(
        node_yaw(structure, 0.3, (math.pi / 2, 0.0, 0.0)))
    att.SetDefaultContext(turned)
    assert att.orientation(turned) == pytest.approx((0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="finite"):
        att.set_orientation(turned, float("nan"))


def test_prepared_trajectory_and_gripper_plan_are_context_parameters():
    q0 = np.array([0.0, -0.3, 2.1, 0.0, 1.3, 0.0])
    cmd = ArmCommander(PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.c_[q0, q0]),
                       handover_time=5.0)
    ctx = cmd.CreateDefaultContext()
    cmd.get_input_port().FixValue(ctx, AbstractValue.Make(RigidTransform()))
    other = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.c_[q0, q0 + 0.1])
    cmd.set_prepared_trajectory(ctx, other)
    ctx.SetTime(1.0)
    assert cmd.get_output_port().Eval(ctx) == pytest.approx(q0 + 0.1)
    cmd.SetDefaultContext(ctx)
    assert cmd.get_output_port().Eval(ctx) == pytest.approx(q0)
    with pytest.raises(ValueError, match="6 rows"):
        cmd.set_prepared_trajectory(ctx, PiecewisePolynomial.ZeroOrderHold([0.0, 1.0],
                                                                           np.zeros((2, 2))))
    source = ContextTrajectorySource(PiecewisePolynomial.FirstOrderHold([0.0, 1.0],
                                                                        [[0.06, 0.01]]))
    sctx = source.CreateDefaultContext()
    sctx.SetTime(0.5)
    assert source.get_output_port().Eval(sctx) == pytest.approx([0.035])
    source.set_trajectory(sctx, PiecewisePolynomial.FirstOrderHold([0.0, 2.0], [[0.0, 0.02]]))
    sctx.SetTime(5.0)  # held after the end
    assert source.get_output_port().Eval(sctx) == pytest.approx([0.02])
    with pytest.raises(TypeError, match="trajectory"):
        ContextTrajectorySource("plan")
