import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from kiel_drake.robot import kinematics as kin
from kiel_drake.robot.package import add_package


@pytest.fixture(scope="module")
def plant_and_context():
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    add_package(parser)
    parser.AddModels(url="package://kiel_drake/rx90/rx90.urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base_link"))
    plant.Finalize()
    return plant, plant.CreateDefaultContext()


def test_forward_kinematics_matches_plant(plant_and_context):
    plant, context = plant_and_context
    flange = plant.GetFrameByName("link6")
    rng = np.random.default_rng(1)
    for _ in range(200):
        q = rng.uniform(kin.Q_LOWER, kin.Q_UPPER)
        plant.SetPositions(context, q)
        X_plant = flange.CalcPoseInWorld(context)
        X_ours = kin.forward_kinematics(q)
        assert np.max(np.abs(X_plant.translation() - X_ours.translation())) < 1e-9
        assert np.max(np.abs(X_plant.rotation().matrix() - X_ours.rotation().matrix())) < 1e-9
        batch = kin.forward_kinematics_batch(q[None, :])[0]
        assert np.max(np.abs(batch - X_plant.translation())) < 1e-9


def test_joint_limits_match_model(plant_and_context):
    plant, _ = plant_and_context
    assert np.allclose(plant.GetPositionLowerLimits(), kin.Q_LOWER)
    assert np.allclose(plant.GetPositionUpperLimits(), kin.Q_UPPER)
    assert np.allclose(plant.GetVelocityUpperLimits(), kin.V_LIMIT)


def test_inverse_kinematics_round_trip_and_all_solutions():
    rng = np.random.default_rng(2)
    counts = []
    for _ in range(200):
        q = rng.uniform(kin.Q_LOWER, kin.Q_UPPER)
        X = kin.forward_kinematics(q)
        solutions = kin.inverse_kinematics(X, q_near=q)
        counts.append(len(solutions))
        assert 1 <= len(solutions) <= 8
        assert np.allclose(solutions[0], q, atol=1e-6)
        distances = [np.linalg.norm(s - q) for s in solutions]
        assert distances == sorted(distances)
        for s in solutions:
            assert kin.within_limits(s)
            assert np.allclose(kin.forward_kinematics(s).GetAsMatrix4(), X.GetAsMatrix4(),
                               atol=1e-9)
    assert max(counts) == 8  # the generic case has all eight branches


def test_unreachable_pose_raises_clear_error():
    with pytest.raises(kin.UnreachablePoseError, match="out of reach"):
        kin.inverse_kinematics(RigidTransform([2.0, 0.0, 0.4]))


def test_bad_joint_vector_rejected():
    with pytest.raises(ValueError, match="6 joint angles"):
        kin.forward_kinematics(np.zeros(5))
    with pytest.raises(TypeError):
        kin.inverse_kinematics(np.eye(4))


def test_joint_positions_chain_lengths():
    q = np.array([0.3, 0.5, -0.7, 0.2, 0.4, 0.1])
    p = kin.joint_positions(q)
    assert np.isclose(np.linalg.norm(p[2] - p[1]), kin.UPPER_ARM)
    assert np.isclose(np.linalg.norm(p[3] - p[2]), kin.FOREARM)
    assert np.isclose(np.linalg.norm(p[4] - p[3]), kin.FLANGE_OFFSET)
    assert np.allclose(p[4], kin.forward_kinematics(q).translation())
