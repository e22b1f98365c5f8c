"""The BoundaryFollower LeafSystem (§2.5) alone: its plan, and its state in the Context."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator

from kiel_drake.robot.station import load_scenario
from kiel_drake.systems.boundary import BoundaryFollower
from kiel_drake.vision.plane import fit_plane_calibration

SQUARE_M = np.array([[0.55, -0.05], [0.65, -0.05], [0.65, 0.05], [0.55, 0.05]])


@pytest.fixture(scope="module")
def calibration():
    """An exact image → table mapping of the overhead camera (1.085 m above the plane)."""
    image = np.array([[u, v] for u in (60.0, 256.0, 450.0) for v in (60.0, 256.0, 450.0)])
    scale = 1.085 / 940.0
    table = np.c_[0.6 + (image[:, 0] - 255.5) * scale, -(image[:, 1] - 255.5) * scale]
    return fit_plane_calibration(image, table)


@pytest.fixture(scope="module")
def q0():
    return np.asarray(load_scenario().q0, dtype=float)


def test_plans_a_closed_path_round_the_contour(calibration, q0):
    follower = BoundaryFollower(calibration, q0, plane_z=0.015)
    square = calibration.table_to_image(SQUARE_M)
    plan, path = follower.plan(square)
    assert np.allclose(path.min(axis=0), [0.55, -0.05], atol=1e-6)
    assert np.allclose(path.max(axis=0), [0.65, 0.05], atol=1e-6)
    assert plan.duration > 0.4 / 0.04  # 400 mm at 40 mm/s at least
    with pytest.raises(ValueError, match="at least 3"):
        follower.plan(np.zeros((2, 2)))


def _run(follower, context, square, times):
    follower.GetInputPort("contour").FixValue(context, AbstractValue.Make(square))
    follower.GetInputPort("converged").FixValue(context, [1.0])
    simulator = Simulator(follower, context)
    simulator.Initialize()
    out = []
    for t in times:
        simulator.AdvanceTo(t)
        out.append((follower.GetOutputPort("rx90.position").Eval(context).copy(),
                    follower.GetOutputPort("status").Eval(context).phase))
    return out


def test_state_lives_in_the_context(calibration, q0):
    """Two fresh contexts, and one reset with SetDefaultContext, follow the same way."""
    follower = BoundaryFollower(calibration, q0, plane_z=0.015, speed=0.2)
    square = calibration.table_to_image(SQUARE_M)
    times = [0.05, 0.5, 3.0, 6.0, 9.0, 30.0]
    first = _run(follower, follower.CreateDefaultContext(), square, times)
    context = follower.CreateDefaultContext()
    second = _run(follower, context, square, times)
    follower.SetDefaultContext(context)
    context.SetTime(0.0)
    third = _run(follower, context, square, times)
    for (qa, pa), (qb, pb), (qc, pc) in zip(first, second, third, strict=True):
        assert pa == pb == pc
        assert np.array_equal(qa, qb) and np.array_equal(qa, qc)
    phases = [p for _, p in first]
    assert phases[0] == "wait" and "follow" in phases and phases[-1] == "done"
    assert np.allclose(first[0][0], q0) and not np.allclose(first[2][0], q0)


def test_no_boundary_fails_at_once_and_the_arm_stays(calibration, q0):
    follower = BoundaryFollower(calibration, q0, plane_z=0.015)
    context = follower.CreateDefaultContext()
    out = _run(follower, context, np.zeros((0, 2)), [0.5, 2.0])
    assert [p for _, p in out] == ["failed", "failed"]
    assert "no boundary found" in follower.GetOutputPort("status").Eval(context).message
    assert all(np.allclose(q, q0) for q, _ in out)


def test_waits_until_the_snake_has_converged(calibration, q0):
    follower = BoundaryFollower(calibration, q0, plane_z=0.015)
    context = follower.CreateDefaultContext()
    follower.GetInputPort("contour").FixValue(
        context, AbstractValue.Make(calibration.table_to_image(SQUARE_M)))
    follower.GetInputPort("converged").FixValue(context, [0.0])
    Simulator(follower, context).AdvanceTo(2.0)
    assert follower.GetOutputPort("status").Eval(context).phase == "wait"
    assert np.allclose(follower.GetOutputPort("rx90.position").Eval(context), q0)
