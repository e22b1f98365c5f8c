import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from kiel_drake.robot.station import SceneObject, build_station, station_plant

PORTS_IN = {"rx90.position", "gripper.position"}
PORTS_OUT = {"rx90.state", "gripper.state", "body_poses", "overhead.rgba"}


@pytest.fixture(scope="module")
def station_and_scenario():
    from kiel_drake.robot.station import load_scenario

    scenario = load_scenario()
    for camera in scenario.cameras:
        camera.width = camera.height = 96
        camera.focal.x = camera.focal.y = 940.0 * 96 / 512
    scenario.objects = [SceneObject(name="blk", outline=[[-0.03, -0.02], [0.03, -0.02],
                                                          [0.03, 0.02], [-0.03, 0.02]],
                                    pose=[0.6, 0.05, 0.3])]
    return build_station(scenario), scenario


def test_ports_are_named_api(station_and_scenario):
    station, _ = station_and_scenario
    inputs = {station.get_input_port(i).get_name() for i in range(station.num_input_ports())}
    outputs = {station.get_output_port(i).get_name() for i in range(station.num_output_ports())}
    assert PORTS_IN <= inputs
    assert PORTS_OUT <= outputs
    assert station.GetInputPort("rx90.position").size() == 6
    assert station.GetInputPort("gripper.position").size() == 1
    assert station.GetOutputPort("rx90.state").size() == 12
    assert station.GetOutputPort("gripper.state").size() == 2


def test_station_holds_commanded_pose_and_renders(station_and_scenario):
    station, scenario = station_and_scenario
    context = station.CreateDefaultContext()
    q_goal = np.asarray(scenario.q0) + np.array([0.2, -0.1, 0.1, 0.3, -0.2, 0.5])
    station.GetInputPort("rx90.position").FixValue(context, q_goal)
    station.GetInputPort("gripper.position").FixValue(context, [0.03])
    Simulator(station, context).AdvanceTo(1.5)
    state = station.GetOutputPort("rx90.state").Eval(context)
    assert np.max(np.abs(state[:6] - q_goal)) < 2e-3  # a step, settling under gravity
    opening = station.GetOutputPort("gripper.state").Eval(context)[0]
    assert abs(opening - 0.03) < 1e-3
    image = station.GetOutputPort("overhead.rgba").Eval(context)
    assert image.data.shape == (96, 96, 4)
    # The block lies where the scenario put it, on the table.
    plant = station_plant(station)
    X = station.GetOutputPort("body_poses").Eval(context)[int(plant.GetBodyByName("blk").index())]
    assert np.allclose(X.translation()[:2], [0.6, 0.05], atol=1e-3)
    assert abs(X.translation()[2]) < 1e-3
    # The bright block shows in the overhead image against the darker table.
    grey = image.data[..., :3].mean(axis=2)
    assert grey.max() > grey.mean() + 40
