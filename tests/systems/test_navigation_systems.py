"""ObstacleDetector, RBFInverseKinematics, RBFNavigator, SeededImageNoise (report §4.2–4.5).

Small problems: a stand-in arm that follows its command exactly, fixed obstacle points,
scripted images. Each stateful system is run twice from two fresh contexts and again in one
context after ``SetDefaultContext``: the outputs must be identical (all state in the Context).
"""

import dataclasses

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from kiel_drake.behaviors.fridge import calibration as fcal
from kiel_drake.behaviors.fridge import ik as fik
from kiel_drake.behaviors.fridge import objects, scene
from kiel_drake.planning.force_field import ForceField, Navigator
from kiel_drake.robot.tool_point import tcp_position
from kiel_drake.systems.navigation import (
    LOOK_PHASES,
    ObstacleDetector,
    ObstacleObservation,
    RBFInverseKinematics,
    RBFNavigator,
    SeededImageNoise,
    detect_obstacles,
)

BOUNDS = (fik.WORKSPACE_LO + 0.005, fik.WORKSPACE_HI - 0.005)


@pytest.fixture(scope="module")
def ik(fridge_ik):
    return fridge_ik  # tests/conftest.py: fitted once for the fridge modules


def test_rbf_inverse_kinematics_matches_analytic(ik):
    system = RBFInverseKinematics(ik)
    context = system.CreateDefaultContext()
    p = np.array([0.75, 0.05, 0.40])
    system.get_input_port().FixValue(context, p)
    q = system.get_output_port().Eval(context)
    assert np.degrees(np.abs(q - fik.analytic_ik(p))).max() < 1.5
    assert np.linalg.norm(tcp_position(q) - p) < 0.006


def test_rbf_inverse_kinematics_refuses_goal_outside_workspace(ik):
    system = RBFInverseKinematics(ik)
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, [1.3, 0.0, 0.4])
    with pytest.raises(ValueError, match="outside the trained workspace"):
        system.get_output_port().Eval(context)


class _FollowingArm(LeafSystem):
    """Test stand-in for the station: the measured joints follow the command every 10 ms
    (discrete state, no direct feedthrough), at rest."""

    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("q", 6)
        self._q = self.DeclareDiscreteState(6)
        self.DeclarePeriodicDiscreteUpdateEvent(0.01, 0.0, self._follow)
        self.DeclareVectorOutputPort("state", 12, self._calc, {self.all_state_ticket()})

    def set_q(self, context, q):
        context.SetDiscreteState(0, np.asarray(q, dtype=float))

    def _follow(self, context, discrete_state):
        discrete_state.set_value(0, self.get_input_port().Eval(context))

    def _calc(self, context, output: BasicVector):
        output.SetFromVector(np.concatenate([context.get_discrete_state(0).value(), np.zeros(6)]))


def _navigation_diagram(ik, goal, observation, **kwargs):
    builder = DiagramBuilder()
    nav = Navigator(ForceField(goal, clearance=0.06), step_length=0.01, goal_tolerance=0.004,
                    seed=kwargs.pop("seed", 0))
    navigator = builder.AddSystem(RBFNavigator(nav, tcp_position, bounds=BOUNDS, **kwargs))
    ik_sys = builder.AddSystem(RBFInverseKinematics(ik))
    arm = builder.AddSystem(_FollowingArm())
    goal_source = builder.AddSystem(ConstantVectorSource(np.asarray(goal, dtype=float)))
    builder.Connect(navigator.GetOutputPort("hand_position"), ik_sys.get_input_port())
    builder.Connect(ik_sys.get_output_port(), arm.get_input_port())
    builder.Connect(arm.get_output_port(), navigator.GetInputPort("rx90.state"))
    builder.Connect(goal_source.get_output_port(), navigator.GetInputPort("goal"))
    builder.ExportInput(navigator.GetInputPort("obstacles"), "obstacles")
    diagram = builder.Build()
    return diagram, navigator, arm, observation


def _start(diagram, arm, observation, start, context=None):
    context = context if context is not None else diagram.CreateDefaultContext()
    diagram.GetInputPort("obstacles").FixValue(context, observation)
    arm.set_q(arm.GetMyMutableContextFromRoot(context), fik.analytic_ik(np.asarray(start)))
    return context


def _status(navigator, context):
    return navigator.GetOutputPort("status").Eval(navigator.GetMyContextFromRoot(context))


def test_navigator_goes_on_without_corners_and_reaches_goal(ik):
    """No corners in view (the detector never delivers a pair): navigation continues."""
    goal, start = np.array([0.80, 0.0, 0.40]), np.array([0.60, 0.05, 0.40])
    diagram, navigator, arm, obs = _navigation_diagram(ik, goal, ObstacleObservation())
    context = _start(diagram, arm, obs, start)
    Simulator(diagram, context).AdvanceTo(12.0)
    status = _status(navigator, context)
    assert "sensing pair missed" in status.message
    assert status.phase in ("arrive", "grasp", "lift", "done")
    assert np.linalg.norm(np.array(status.path[-1]) - goal) < 0.005
    # The navigator started where the arm stood (measured), not at a configured point.
    assert np.linalg.norm(status.path[0] - start) < 0.004


WALL = np.array([[0.70, y, z] for y in np.linspace(-0.03, 0.03, 4)
                 for z in np.linspace(0.37, 0.43, 3)])


def test_navigator_bypasses_known_obstacle(ik):
    goal, start = np.array([0.82, 0.0, 0.40]), np.array([0.58, 0.0, 0.40])
    diagram, navigator, arm, obs = _navigation_diagram(
        ik, goal, ObstacleObservation(points=WALL, n_pairs=0))
    context = _start(diagram, arm, obs, start)
    Simulator(diagram, context).AdvanceTo(25.0)
    status = _status(navigator, context)
    path = np.array(status.path)
    d = np.min(np.linalg.norm(path[:, None, :] - WALL[None], axis=2))
    assert d > 0.04  # kept its distance from the obstacle points
    assert np.linalg.norm(path[-1] - goal) < 0.005
    field = navigator.GetOutputPort("force_field").Eval(navigator.GetMyContextFromRoot(context))
    assert len(field.repellers) >= len(WALL)


def _run(diagram, navigator, arm, obs, start, t_end, context=None):
    context = _start(diagram, arm, obs, start, context)
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    simulator.AdvanceTo(t_end)
    status = _status(navigator, context)
    field = navigator.GetOutputPort("force_field").Eval(navigator.GetMyContextFromRoot(context))
    q = diagram.GetSubsystemContext(arm, context).get_discrete_state(0).value().copy()
    return status, field, q


def _same(a, b):
    (sa, fa, qa), (sb, fb, qb) = a, b
    assert sa.phase == sb.phase and sa.message == sb.message
    assert np.array_equal(np.array(sa.path), np.array(sb.path))
    assert np.array_equal(fa.repellers, fb.repellers)
    assert np.array_equal(fa.virtual_repellers, fb.virtual_repellers)
    assert np.array_equal(qa, qb)


def test_navigator_state_lives_in_the_context(ik):
    """Two fresh contexts and one reset context give identical runs: repellers, virtual
    repellers, the nudge's random stream, the phase and the path all start over."""
    goal, start = np.array([0.82, 0.0, 0.40]), np.array([0.58, 0.0, 0.40])
    # A wall straight across the way: stalls, virtual repellers and seeded nudges happen.
    diagram, navigator, arm, obs = _navigation_diagram(
        ik, goal, ObstacleObservation(points=WALL, n_pairs=0), max_sensing=0, seed=3)
    first = _run(diagram, navigator, arm, obs, start, 6.0)
    assert len(first[1].repellers) > len(WALL)  # the run added repellers of its own
    second = _run(diagram, navigator, arm, obs, start, 6.0)
    _same(first, second)
    context = diagram.CreateDefaultContext()
    _run(diagram, navigator, arm, obs, start + [0.0, 0.05, 0.0], 6.0, context)  # other run
    diagram.SetDefaultContext(context)
    context.SetTime(0.0)
    _same(first, _run(diagram, navigator, arm, obs, start, 6.0, context))
    # The seed of the nudge is state too: another seed in the context, another path.
    diagram.SetDefaultContext(context)
    context.SetTime(0.0)
    navigator.set_random_seed(navigator.GetMyMutableContextFromRoot(context), 11)
    other = _run(diagram, navigator, arm, obs, start, 6.0, context)
    assert len(other[0].path) == len(first[0].path)
    assert not np.array_equal(np.array(other[0].path), np.array(first[0].path))


def test_navigator_pre_goal_then_straight_approach(ik):
    """Field to a pre-goal in front of the goal, then straight in along +x, grasp, lift."""
    goal, start = np.array([0.80, 0.02, 0.40]), np.array([0.60, -0.04, 0.42])
    diagram, navigator, arm, obs = _navigation_diagram(
        ik, goal, ObstacleObservation(), approach=0.10, approach_step=0.005, lift_step=0.002,
        lift=0.02, max_sensing=0)
    context = _start(diagram, arm, obs, start)
    Simulator(diagram, context).AdvanceTo(12.0)
    status = _status(navigator, context)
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
    field = navigator.GetOutputPort("force_field").Eval(navigator.GetMyContextFromRoot(context))
    assert np.allclose(field.goal, goal - [0.10, 0.0, 0.0])  # the field's goal: the pre-goal


def test_navigator_guard_stops_with_a_message_instead_of_pushing_on(ik):
    """A wall across the way and no room (the report's field, no circulation): with the guard
    the hand never steps nearer than guard_distance to a seen point, and ends stopped with
    a message why (never in the grasp)."""
    goal, start = np.array([0.82, 0.0, 0.40]), np.array([0.58, 0.0, 0.40])
    wide = np.array([[0.70, y, z] for y in np.linspace(-0.24, 0.24, 25)
                     for z in np.linspace(0.32, 0.52, 6)])
    diagram, navigator, arm, obs = _navigation_diagram(
        ik, goal, ObstacleObservation(points=wide, n_pairs=0), max_sensing=0,
        guard_distance=0.05, max_holds=15, max_path=0.25, arrive_tolerance=0.01)
    status, field, _ = _run(diagram, navigator, arm, obs, start, 25.0)
    assert status.phase == "stopped" and "stopped:" in status.message
    path = np.array(status.path)
    assert np.min(np.linalg.norm(path[:, None, :] - wide[None], axis=2)) >= 0.05 - 1e-6
    assert status.opening == 0.08  # never closed the gripper


def test_goal_estimator_finds_the_goal_in_the_points_and_refines_it():
    from kiel_drake.systems.navigation import GoalEstimator

    rng = np.random.default_rng(1)
    centre = np.array([0.86, 0.02])
    eye = np.array([0.56, 0.0, 0.44])
    a = np.pi + rng.uniform(-1.0, 1.0, 30)
    ring = np.column_stack([centre + 0.03 * np.column_stack([np.cos(a), np.sin(a)])
                            + rng.normal(0, 0.003, (30, 2)), np.full(30, 0.36)])
    system = GoalEstimator(np.array([0.86, 0.0]), 0.03, 0.375, (0.32, 0.40))
    context = system.CreateDefaultContext()
    X = RigidTransform(eye)
    system.get_input_port().FixValue(context, ObstacleObservation(
        points=ring[:3], n_pairs=1, key_pose=X))  # three points: too few
    assert np.allclose(system.get_output_port().Eval(context), [0.86, 0.0, 0.375])  # hint
    system.get_input_port().FixValue(context, ObstacleObservation(
        points=ring, n_pairs=2, key_pose=X))
    goal = system.get_output_port().Eval(context)
    assert np.linalg.norm(goal[:2] - centre) < 0.006 and goal[2] == 0.375
    system.set_hint(context, [0.5, 0.3])  # the hint is a parameter: nothing there now
    assert np.allclose(system.get_output_port().Eval(context), [0.5, 0.3, 0.375])


def test_navigator_rejects_bad_arguments():
    nav = Navigator(ForceField(np.array([0.7, 0.0, 0.4])), step_length=0.01)
    with pytest.raises(ValueError, match="approach_step"):
        RBFNavigator(nav, tcp_position, approach_step=0.0)
    with pytest.raises(ValueError, match="approach"):
        RBFNavigator(nav, tcp_position, approach=-0.1)
    with pytest.raises(TypeError, match="Navigator"):
        RBFNavigator(object(), tcp_position)
    with pytest.raises(ValueError, match="3-D"):
        RBFNavigator(Navigator(ForceField(np.zeros(2)), step_length=0.01), tcp_position)
    system = RBFNavigator(nav, tcp_position)
    with pytest.raises(ValueError, match="seed"):
        system.set_random_seed(system.CreateDefaultContext(), -1)


def test_seeded_image_noise_is_a_function_of_seed_and_time():
    noise = SeededImageNoise(2.0, seed=5)
    image = np.full((20, 30), 100, np.uint8)

    def frame(seed, t):
        context = noise.CreateDefaultContext()
        noise.get_input_port().FixValue(context, AbstractValue.Make(image))
        noise.set_seed(context, seed)
        context.SetTime(t)
        return noise.get_output_port().Eval(context).copy()

    a = frame(5, 0.3)
    assert a.shape == image.shape and a.dtype == np.uint8 and 1.0 < np.std(a.astype(float)) < 3
    assert np.array_equal(a, frame(5, 0.3))
    assert not np.array_equal(a, frame(5, 0.4))
    assert not np.array_equal(a, frame(6, 0.3))
    clean = SeededImageNoise(0.0)
    assert np.array_equal(clean.get_output_port().Eval(_fixed(clean, image)), image)
    with pytest.raises(ValueError, match="noise_std"):
        SeededImageNoise(-1.0)


def _fixed(system, image):
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, AbstractValue.Make(image))
    return context


@pytest.fixture(scope="module")
def rendered_hme(fridge_rendered_hme):
    """The HME trained on the rendered dot-sheet calibration (tests/conftest.py: trained
    once for this module and tests/behaviors/test_fridge_loop.py)."""
    return fridge_rendered_hme


@pytest.fixture(scope="module")
def fridge_images():
    """Near and far eye-in-hand images of the default refrigerator scene (sensing pair)."""
    scenario = scene.load_fridge_scenario()
    arrangement = scene.scenario_arrangement(scenario)
    renderer = fcal.KinematicRenderer(scenario=objects.station_scenario(scenario, arrangement))
    start = np.asarray(arrangement.start)
    q_near, q_far = fik.analytic_ik(start), fik.analytic_ik(start - [0.05, 0.0, 0.0])
    return arrangement, q_near, q_far, renderer.image(q_near), renderer.image(q_far)


def test_detect_obstacles_on_rendered_fridge(rendered_hme, fridge_images):
    arrangement, _, q_far, near, far = fridge_images
    corners, cam, world = detect_obstacles(near, far, rendered_hme, fcal.camera_pose(q_far))
    assert corners.shape[0] > 20
    assert world.shape[0] > 10
    # Most points lie near the front surfaces of the three objects (or the cabinet).
    objs = np.array([[p.x, p.y] for p in (arrangement.goal, *arrangement.obstacles)])
    dxy = np.min(np.linalg.norm(world[:, None, :2] - objs[None], axis=2), axis=1)
    assert np.mean(dxy < 0.06) > 0.5
    # An empty (uniform) image has no corners: an empty result, not an error.
    blank = np.full_like(near, 128)
    c2, cam2, w2 = detect_obstacles(blank, blank, rendered_hme, fcal.camera_pose(q_far))
    assert c2.shape == (0, 2) and w2.shape == (0, 3)


class _ScriptedHandCamera(LeafSystem):
    """Test stand-in: the near image and joints until t = 0.5 s, then the far ones."""

    def __init__(self, near, far, q_near, q_far):
        super().__init__()
        self._frames = ((near, np.concatenate([q_near, np.zeros(6)])),
                        (far, np.concatenate([q_far, np.zeros(6)])))
        self.DeclareAbstractOutputPort(
            "grey_image", lambda: AbstractValue.Make(np.zeros((1, 1), np.uint8)),
            lambda c, out: out.set_value(self._frames[c.get_time() >= 0.5][0]),
            {self.time_ticket()})
        self.DeclareVectorOutputPort(
            "rx90.state", 12,
            lambda c, out: out.SetFromVector(self._frames[c.get_time() >= 0.5][1]),
            {self.time_ticket()})


def test_obstacle_detector_state_lives_in_the_context(rendered_hme, fridge_images):
    _, q_near, q_far, near, far = fridge_images
    builder = DiagramBuilder()
    source = builder.AddSystem(_ScriptedHandCamera(near, far, q_near, q_far))
    detector = builder.AddSystem(ObstacleDetector(rendered_hme, fcal.camera_pose))
    builder.Connect(source.GetOutputPort("grey_image"), detector.GetInputPort("grey_image"))
    builder.Connect(source.GetOutputPort("rx90.state"), detector.GetInputPort("rx90.state"))
    diagram = builder.Build()

    def run(context):
        simulator = Simulator(diagram, context)
        simulator.Initialize()
        simulator.AdvanceTo(1.0)
        return detector.GetOutputPort("obstacles").Eval(detector.GetMyContextFromRoot(context))

    first = run(diagram.CreateDefaultContext())
    assert first.n_pairs == 1 and first.points.shape[0] > 10 and first.first_near is not None
    second = run(diagram.CreateDefaultContext())
    context = diagram.CreateDefaultContext()
    run(context)
    diagram.SetDefaultContext(context)
    context.SetTime(0.0)
    third = run(context)
    for other in (second, third):
        assert other.n_pairs == first.n_pairs
        assert np.array_equal(other.points, first.points)
        assert np.array_equal(other.first_corners, first.first_corners)


def test_obstacle_detector_takes_a_short_back_off_scaled_and_refuses_a_sideways_one(
        rendered_hme):
    """The low look's pair (25 mm back instead of the trained 50 mm) is reconstructed with
    the HME's points scaled by the back-off (the image pair of a scene seen with back-off b'
    is that of the scene scaled by b/b' seen with b): its points lie on the objects' fronts
    as a 50 mm pair's do. A pair with the camera 1 cm sideways is no pair."""
    scenario = scene.load_fridge_scenario()
    arrangement = scene.scenario_arrangement(scenario)
    renderer = fcal.KinematicRenderer(scenario=objects.station_scenario(scenario, arrangement))
    low = np.asarray(arrangement.start) - [0.0, 0.0, 0.03]
    objs = np.array([[p.x, p.y] for p in (arrangement.goal, *arrangement.obstacles)])

    def observe(back):
        q_near, q_far = fik.analytic_ik(low), fik.analytic_ik(low - back)
        builder = DiagramBuilder()
        source = builder.AddSystem(_ScriptedHandCamera(
            renderer.image(q_near), renderer.image(q_far), q_near, q_far))
        detector = builder.AddSystem(ObstacleDetector(
            rendered_hme, fcal.camera_pose, near_step=0.025, near_max_depth=0.45))
        builder.Connect(source.GetOutputPort("grey_image"), detector.GetInputPort("grey_image"))
        builder.Connect(source.GetOutputPort("rx90.state"), detector.GetInputPort("rx90.state"))
        diagram = builder.Build()
        simulator = Simulator(diagram)
        simulator.Initialize()
        simulator.AdvanceTo(1.0)
        return detector.GetOutputPort("obstacles").Eval(
            detector.GetMyContextFromRoot(simulator.get_context()))

    for back in ([0.05, 0.0, 0.0], [0.025, 0.0, 0.0]):
        obs = observe(np.array(back))
        assert obs.n_pairs == 1 and obs.points.shape[0] > 10, back
        # Each point's distance from the nearest object's axis: the objects' radii (30-33 mm)
        # within the reconstruction's scatter, not scaled by 2 (unscaled: about twice as far).
        r = np.min(np.linalg.norm(obs.points[:, None, :2] - objs[None], axis=2), axis=1)
        assert np.median(r) < 0.05, (back, np.median(r))
    assert observe(np.array([0.05, 0.01, 0.0])).n_pairs == 0


def test_obstacle_detector_confirms_frames_of_a_faulty_camera(rendered_hme, fridge_images):
    from kiel_drake.systems.camera import CameraFaults, FaultSpec

    _, q_near, q_far, near, far = fridge_images

    def observe(spec):
        builder = DiagramBuilder()
        source = builder.AddSystem(_ScriptedHandCamera(near, far, q_near, q_far))
        # the scripted frames repeat exactly: no frozen test (a real camera has noise)
        detector = builder.AddSystem(ObstacleDetector(rendered_hme, fcal.camera_pose,
                                                      confirm_frames=True, check_frozen=False))
        image = source.GetOutputPort("grey_image")
        if spec is not None:
            faults = builder.AddSystem(CameraFaults(spec, period=0.1, seed=1))
            builder.Connect(image, faults.GetInputPort("grey_image"))
            image = faults.GetOutputPort("grey_image")
        builder.Connect(image, detector.GetInputPort("grey_image"))
        builder.Connect(source.GetOutputPort("rx90.state"), detector.GetInputPort("rx90.state"))
        simulator = Simulator(builder.Build())
        simulator.Initialize()
        simulator.AdvanceTo(1.4)
        return detector.GetOutputPort("obstacles").Eval(
            detector.GetMyContextFromRoot(simulator.get_context()))

    clean = observe(None)
    assert clean.n_pairs == 1 and clean.points.shape[0] > 10 and clean.skipped_frames == 0
    faulty = observe(FaultSpec(drop=0.3, saltpepper=0.03))
    assert faulty.n_pairs == 1 and faulty.skipped_frames >= 1
    # the points of the faulty camera lie where the clean camera's do (impulses removed,
    # no black frame used)
    gap = np.min(np.linalg.norm(faulty.points[:, None] - clean.points[None], axis=2), axis=1)
    assert faulty.points.shape[0] > 0.5 * clean.points.shape[0] and np.median(gap) < 0.005


def test_low_look_is_pulled_up_where_the_predicted_pair_would_be_refused(ik):
    """The low look goes 6 cm down, unless ``pair_ok`` (the learned IK's prediction of the
    camera's back-off) refuses that pose: then it is pulled towards the start."""
    goal, start = np.array([0.80, 0.0, 0.40]), np.array([0.60, 0.05, 0.40])

    def lowest(**kwargs):
        diagram, navigator, arm, obs = _navigation_diagram(
            ik, goal, ObstacleObservation(), low_look=0.06, low_retreat=0.05, near_step=0.025,
            reachable=lambda p: True, **kwargs)
        context = _start(diagram, arm, obs, start)
        simulator, z = Simulator(diagram, context), []
        for k in range(1, 31):
            simulator.AdvanceTo(0.1 * k)
            q = arm.GetOutputPort("state").Eval(arm.GetMyContextFromRoot(context))[:6]
            z.append(tcp_position(q)[2])
        return min(z)

    low = lowest()  # 6 cm down, or the workspace's floor
    assert low < start[2] - 0.05
    asked = []

    def pair_ok(hold, back):
        asked.append((hold.copy(), back.copy()))
        return hold[2] > start[2] - 0.035  # refuses the lowest ones

    # the fractions 1 and 0.75 of the way down refused, half way taken
    assert lowest(pair_ok=pair_ok) == pytest.approx(start[2] - 0.5 * (start[2] - low),
                                                    abs=0.002)
    hold, back = asked[0]
    np.testing.assert_allclose(back, hold - [0.025, 0.0, 0.0])
    with pytest.raises(TypeError, match="pair_ok"):
        RBFNavigator(Navigator(ForceField(goal), step_length=0.01), tcp_position, pair_ok=1)


class _CountingCamera(_ScriptedHandCamera):
    """The scripted camera, counting how often its image is evaluated (a render each)."""

    def __init__(self, *args):
        super().__init__(*args)
        self.renders = 0
        frames = self._frames

        def image(context, out):
            self.renders += 1
            out.set_value(frames[context.get_time() >= 0.5][0])

        self.DeclareAbstractOutputPort(
            "counted_image", lambda: AbstractValue.Make(np.zeros((1, 1), np.uint8)), image,
            {self.time_ticket()})


def test_an_unwatched_detector_reads_no_frame_and_keeps_its_key_image(rendered_hme,
                                                                       fridge_images):
    """watch False (no sensing move under way): no frame is evaluated (so none rendered),
    no pair is made, ``looked`` is False; watched from t = 0.3 s on, it looks at the near
    pose (once: the same pose is not looked at again) and at the far pose, and makes the
    pair it makes unwatched."""
    _, q_near, q_far, near, far = fridge_images

    def observe(watch_from):
        builder = DiagramBuilder()
        camera = builder.AddSystem(_CountingCamera(near, far, q_near, q_far))
        detector = builder.AddSystem(ObstacleDetector(rendered_hme, fcal.camera_pose))
        builder.Connect(camera.GetOutputPort("counted_image"),
                        detector.GetInputPort("grey_image"))
        builder.Connect(camera.GetOutputPort("rx90.state"), detector.GetInputPort("rx90.state"))
        looked = []
        if watch_from is not None:
            watch = builder.AddSystem(_WatchFrom(watch_from))
            builder.Connect(watch.get_output_port(), detector.GetInputPort("watch"))
        diagram = builder.Build()
        simulator = Simulator(diagram)
        simulator.Initialize()
        for t in np.arange(0.1, 1.01, 0.1):
            simulator.AdvanceTo(t)
            looked.append(bool(detector.GetOutputPort("looked").Eval(
                detector.GetMyContextFromRoot(simulator.get_context()))))
        obs = detector.GetOutputPort("obstacles").Eval(
            detector.GetMyContextFromRoot(simulator.get_context()))
        return obs, camera.renders, looked

    never, renders, looked = observe(watch_from=10.0)
    assert renders == 0 and not any(looked)
    assert never.n_pairs == 0 and never.key_image is None
    late, renders, looked = observe(watch_from=0.3)
    always, all_renders, _ = observe(watch_from=None)
    assert late.n_pairs == always.n_pairs == 1
    assert np.array_equal(late.points, always.points)
    # watched late: looked at 0.32 (near pose) and 0.52 (far pose); unwatched at 0.02 and 0.52
    assert renders == all_renders == 2
    assert looked == [False, False, False, True, False, True, False, False, False, False]


class _WatchFrom(LeafSystem):
    """True from ``t0`` on."""

    def __init__(self, t0):
        super().__init__()
        self.DeclareAbstractOutputPort("watch", lambda: AbstractValue.Make(True),
                                       lambda c, out: out.set_value(c.get_time() >= t0),
                                       {self.time_ticket()})


def test_the_navigator_wants_the_camera_only_in_its_sensing_holds_and_back_offs(ik):
    goal = np.array([0.80, 0.0, 0.40])
    diagram, navigator, arm, obs = _navigation_diagram(ik, goal, ObstacleObservation())
    context = _start(diagram, arm, obs, np.array([0.60, 0.05, 0.40]))
    sub = navigator.GetMyMutableContextFromRoot(context)
    port = navigator.GetOutputPort("camera_wanted")
    status = _status(navigator, context)
    wanted = {}
    for phase in ("start", "low_down", "low_hold", "low_back", "low_return", "sense_hold",
                  "sense_back", "return", "navigate", "approach", "arrive", "grasp", "lift",
                  "done", "stopped"):
        # the status is the navigator's first abstract state
        sub.get_mutable_abstract_state(0).set_value(dataclasses.replace(status, phase=phase))
        wanted[phase] = bool(port.Eval(sub))
    assert {p for p, w in wanted.items() if w} == set(LOOK_PHASES) == {
        "low_hold", "low_back", "sense_hold", "sense_back"}
