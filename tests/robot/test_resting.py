"""RestingBodies: objects at rest held still until the robot or a moving object comes near."""

import numpy as np
import pytest
from pydrake.all import ConstantVectorSource, DiagramBuilder, Simulator
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity

from kiel_drake.behaviors import arrange
from kiel_drake.behaviors.arrange.scene import scene_object
from kiel_drake.robot.resting import REST_TIME, RestingBodies
from kiel_drake.robot.scenario_edit import with_objects
from kiel_drake.robot.station import build_station, station_plant


@pytest.fixture(scope="module")
def table():
    """Two parts on the table, 0.2 m apart, the arm at home high above them."""
    scenario = arrange.load_arrange_scenario(None, [])
    objects = {o.name: o for o in scenario.objects}
    parts = [scene_object(objects["triangle_block"], [0.55, -0.1, 0.0]),
             scene_object(objects["half_circle_block"], [0.55, 0.1, 0.0])]
    station_scenario = with_objects(scenario.station, parts)
    builder = DiagramBuilder()
    station = builder.AddSystem(build_station(station_scenario))
    home = builder.AddSystem(ConstantVectorSource(np.asarray(station_scenario.q0, float)))
    builder.Connect(home.get_output_port(), station.GetInputPort("rx90.position"))
    grip = builder.AddSystem(ConstantVectorSource([0.05]))
    builder.Connect(grip.get_output_port(), station.GetInputPort("gripper.position"))
    diagram = builder.Build()
    plant = station_plant(station)
    names = [plant.GetModelInstanceName(plant.GetBodyByName(p.name).model_instance())
             for p in parts]
    return diagram, station, plant, names, [p.name for p in parts]


def test_held_objects_wake_when_something_moves_near_and_sleep_again_at_rest(table):
    diagram, station, plant, models, bodies = table
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    resting = RestingBodies(station, plant, models)
    resting.hold(context, models)
    simulator.Initialize()
    assert resting.held(context) == models
    # the arm at home is far from both: they stay held, and do not move
    assert resting.update(context, models)
    pc = plant.GetMyMutableContextFromRoot(context)
    before = [plant.GetFreeBodyPose(pc, plant.GetBodyByName(b)).translation() for b in bodies]
    simulator.AdvanceTo(0.2)
    assert resting.update(context, models) and resting.held(context) == models
    after = [plant.GetFreeBodyPose(pc, plant.GetBodyByName(b)).translation() for b in bodies]
    assert all(np.array_equal(a, b) for a, b in zip(before, after, strict=True))
    # the first part released and slid towards the second at 0.5 m/s, 6 cm away: the
    # second wakes (0.03 m + 3 x 0.05 s x 0.5 m/s = 0.105 m), the first stays awake
    first = plant.GetBodyByName(bodies[0])
    for joint in resting._joints[models[0]]:
        joint.Unlock(pc)
    plant.SetFreeBodyPose(pc, first, RigidTransform([0.55, 0.04, 0.0005]))
    plant.SetFreeBodySpatialVelocity(pc, first, SpatialVelocity(np.zeros(3), [0.0, 0.5, 0.0]))
    assert resting.wake_distance(context, models[:1]) == pytest.approx(0.105, abs=1e-6)
    assert not resting.update(context, models) and resting.held(context) == []
    # at rest again with nothing moving near: held again after REST_TIME at rest
    plant.SetFreeBodySpatialVelocity(pc, first, SpatialVelocity(np.zeros(3), np.zeros(3)))
    t0 = context.get_time()
    for dt in (0.0, 0.1, REST_TIME - 0.05):
        context.SetTime(t0 + dt)
        assert not resting.update(context, models)  # not yet: at rest for less than that
    context.SetTime(t0 + REST_TIME)
    assert resting.update(context, models) and resting.held(context) == models


def test_objects_put_down_are_held_once_they_have_settled(table):
    diagram, station, plant, models, bodies = table
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    resting = RestingBodies(station, plant, models)
    resting.start()
    simulator.Initialize()
    assert not resting.update(context, models)  # just put down: no speed yet, not held
    resting.advance(simulator, models, 0.1)
    assert resting.held(context) == []
    resting.advance(simulator, models, 1.0)  # settled on their feet, far from the arm
    assert resting.held(context) == models


def test_the_robot_near_wakes_an_object(table):
    diagram, station, plant, models, bodies = table
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    resting = RestingBodies(station, plant, models)
    resting.hold(context, models)
    pc = plant.GetMyMutableContextFromRoot(context)
    # the second part put right under the gripper, 1 cm below its fingertips' reach
    gripper = plant.GetBodyByName("gripper_body")
    below = plant.EvalBodyPoseInWorld(pc, gripper).translation() - [0.0, 0.0, 0.12]
    plant.SetFreeBodyPose(pc, plant.GetBodyByName(bodies[1]), RigidTransform(below))
    assert resting.update(context, models)
    assert resting.held(context) == models[:1]
    with pytest.raises(ValueError, match="margin"):
        RestingBodies(station, plant, models, margin=0.0)
