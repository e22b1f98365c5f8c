"""ObstacleDetector, RBFInverseKinematics, RBFNavigator (report §4.2–4.5) on small problems."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from kiel_drake.behaviors import fridge_calibration as fcal
from kiel_drake.behaviors import fridge_ik as fik
from kiel_drake.learning.ik_mixture import IKMixture
from kiel_drake.planning.force_field import ForceField, Navigator
from kiel_drake.systems.navigation import (
    ObstacleObservation,
    RBFInverseKinematics,
    RBFNavigator,
    detect_obstacles,
)


@pytest.fixture(scope="module")
def ik():
    P, Q = fik.ik_samples(3000, seed=0)
    return IKMixture.fit(P, Q, n_slices=8, n_centres=30)


def test_rbf_inverse_kinematics_matches_analytic(ik):
    system = RBFInverseKinematics(ik)
    context = system.CreateDefaultContext()
    p = np.array([0.75, 0.05, 0.40])
    system.get_input_port().FixValue(context, p)
    q = system.get_output_port().Eval(context)
    assert np.degrees(np.abs(q - fik.analytic_ik(p))).max() < 1.5
    assert np.linalg.norm(fik.tcp_position(q) - p) < 0.006


def test_rbf_inverse_kinematics_refuses_goal_outside_workspace(ik):
    system = RBFInverseKinematics(ik)
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, [1.3, 0.0, 0.4])
    with pytest.raises(ValueError, match="outside the trained workspace"):
        system.get_output_port().Eval(context)


class _PerfectArm(LeafSystem):
    """Test stand-in for the station: the measured state is the commanded joints, at rest."""

    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("q", 6)
        self.DeclareVectorOutputPort("state", 12, self._calc, {self.all_input_ports_ticket()})

    def _calc(self, context, output: BasicVector):
        output.SetFromVector(np.concatenate([self.get_input_port().Eval(context), np.zeros(6)]))


def _navigation_diagram(ik, goal, start, observation):
    builder = DiagramBuilder()
    nav = Navigator(ForceField(goal, clearance=0.06), step_length=0.01, goal_tolerance=0.004)
    navigator = builder.AddSystem(RBFNavigator(
        nav, fik.tcp_position, start=start,
        bounds=(fik.WORKSPACE_LO + 0.005, fik.WORKSPACE_HI - 0.005)))
    ik_sys = builder.AddSystem(RBFInverseKinematics(ik))
    arm = builder.AddSystem(_PerfectArm())
    builder.Connect(navigator.GetOutputPort("hand_position"), ik_sys.get_input_port())
    builder.Connect(ik_sys.get_output_port(), arm.get_input_port())
    builder.Connect(arm.get_output_port(), navigator.GetInputPort("rx90.state"))
    builder.ExportInput(navigator.GetInputPort("obstacles"), "obstacles")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    diagram.GetInputPort("obstacles").FixValue(context, observation)
    return diagram, context, navigator


def test_navigator_goes_on_without_corners_and_reaches_goal(ik):
    """No corners in view (the detector never delivers a pair): navigation continues."""
    goal, start = np.array([0.80, 0.0, 0.40]), np.array([0.60, 0.05, 0.40])
    diagram, context, navigator = _navigation_diagram(ik, goal, start, ObstacleObservation())
    sim = Simulator(diagram, context)
    sim.AdvanceTo(12.0)
    status = navigator.GetOutputPort("status").Eval(navigator.GetMyContextFromRoot(context))
    assert "sensing pair missed" in status.message
    assert status.phase in ("arrive", "grasp", "lift", "done")
    assert np.linalg.norm(np.array(status.path[-1]) - goal) < 0.005


def test_navigator_bypasses_known_obstacle(ik):
    goal, start = np.array([0.82, 0.0, 0.40]), np.array([0.58, 0.0, 0.40])
    wall = np.array([[0.70, y, z] for y in np.linspace(-0.03, 0.03, 4)
                     for z in np.linspace(0.37, 0.43, 3)])
    obs = ObstacleObservation(points=wall, n_pairs=0)
    diagram, context, navigator = _navigation_diagram(ik, goal, start, obs)
    sim = Simulator(diagram, context)
    sim.AdvanceTo(25.0)
    status = navigator.GetOutputPort("status").Eval(navigator.GetMyContextFromRoot(context))
    path = np.array(status.path)
    d = np.min(np.linalg.norm(path[:, None, :] - wall[None], axis=2))
    assert d > 0.04  # kept its distance from the obstacle points
    assert np.linalg.norm(path[-1] - goal) < 0.005


@pytest.fixture(scope="module")
def rendered_hme():
    seq = fcal.record_calibration(n_steps=10)
    return fcal.train_reconstructor(seq)


def test_detect_obstacles_on_rendered_fridge(rendered_hme):
    from kiel_drake.behaviors.fridge import default_layout, fridge_scenario

    layout = default_layout()
    renderer = fcal.KinematicRenderer(scenario=fridge_scenario(layout))
    start = np.asarray(layout.start)
    q_near = fik.analytic_ik(start)
    q_far = fik.analytic_ik(start - [0.05, 0.0, 0.0])
    near, far = renderer.image(q_near), renderer.image(q_far)
    corners, cam, world = detect_obstacles(near, far, rendered_hme, fcal.camera_pose(q_far))
    assert corners.shape[0] > 20
    assert world.shape[0] > 10
    # Most points lie near the front surfaces of the three objects (or the cabinet).
    objs = np.array([layout.goal, layout.can_left, layout.bottle])
    dxy = np.min(np.linalg.norm(world[:, None, :2] - objs[None], axis=2), axis=1)
    assert np.mean(dxy < 0.06) > 0.5
    # An empty (uniform) image has no corners: an empty result, not an error.
    blank = np.full_like(near, 128)
    c2, cam2, w2 = detect_obstacles(blank, blank, rendered_hme, fcal.camera_pose(q_far))
    assert c2.shape == (0, 2) and w2.shape == (0, 3)


def test_navigator_pre_goal_then_straight_approach(ik):
    """Field to a pre-goal in front of the goal, then straight in along +x, grasp, lift."""
    goal, start = np.array([0.80, 0.02, 0.40]), np.array([0.60, -0.04, 0.42])
    pre = goal - np.array([0.10, 0.0, 0.0])
    builder = DiagramBuilder()
    nav = Navigator(ForceField(pre, clearance=0.06), step_length=0.01, goal_tolerance=0.004)
    navigator = builder.AddSystem(RBFNavigator(
        nav, fik.tcp_position, start=start, grasp_goal=goal, approach_step=0.005,
        lift_step=0.002, lift=0.02, max_sensing=0,
        bounds=(fik.WORKSPACE_LO + 0.005, fik.WORKSPACE_HI - 0.005)))
    ik_sys = builder.AddSystem(RBFInverseKinematics(ik))
    arm = builder.AddSystem(_PerfectArm())
    builder.Connect(navigator.GetOutputPort("hand_position"), ik_sys.get_input_port())
    builder.Connect(ik_sys.get_output_port(), arm.get_input_port())
    builder.Connect(arm.get_output_port(), navigator.GetInputPort("rx90.state"))
    builder.ExportInput(navigator.GetInputPort("obstacles"), "obstacles")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    diagram.GetInputPort("obstacles").FixValue(context, ObstacleObservation())
    Simulator(diagram, context).AdvanceTo(12.0)
    status = navigator.GetOutputPort("status").Eval(navigator.GetMyContextFromRoot(context))
    assert status.phase == "done"
    path = np.array(status.path)
    assert np.linalg.norm(path[-1] - goal) < 1e-9  # the approach ends exactly at the goal
    # The last 8 cm are a straight move along +x at the goal's y and z.
    tail = path[path[:, 0] > goal[0] - 0.08]
    assert len(tail) > 5
    assert np.max(np.abs(tail[:, 1:] - goal[1:])) < 0.009
    assert np.all(np.diff(tail[:, 0]) > 0)
    assert status.opening < 0.08  # closed for the grasp
    assert np.allclose(status.target, goal + [0.0, 0.0, 0.02])  # lifted


def test_navigator_rejects_bad_grasp_goal():
    nav = Navigator(ForceField(np.array([0.7, 0.0, 0.4])), step_length=0.01)
    with pytest.raises(ValueError, match="grasp_goal"):
        RBFNavigator(nav, fik.tcp_position, start=np.array([0.6, 0.0, 0.4]),
                     grasp_goal=np.array([0.8, 0.0]))
    with pytest.raises(ValueError, match="approach_step"):
        RBFNavigator(nav, fik.tcp_position, start=np.array([0.6, 0.0, 0.4]),
                     approach_step=0.0)
