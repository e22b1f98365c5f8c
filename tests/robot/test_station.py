import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from kiel_drake.robot.station import Renderers, SceneObject, build_station, station_plant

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


def test_renderers_taken_out_while_simulating_give_the_same_image_when_put_back(
        station_and_scenario):
    station, scenario = station_and_scenario
    q_goal = np.asarray(scenario.q0) + np.array([0.3, 0.1, 0.0, 0.0, 0.2, 0.0])
    images, states = [], []
    for take_out in (False, True):
        context = station.CreateDefaultContext()
        station.GetInputPort("rx90.position").FixValue(context, q_goal)
        station.GetInputPort("gripper.position").FixValue(context, [0.03])
        renderers = Renderers(station, scenario.cameras)
        assert renderers.are_on(context)
        if take_out:
            renderers.off(context)
            assert not renderers.are_on(context)
            with pytest.raises(RuntimeError):  # no engine: the camera cannot render
                station.GetOutputPort("overhead.rgba").Eval(context)
        Simulator(station, context).AdvanceTo(0.5)
        # a geometry query after the last step (as the loops' resting checks make) brings
        # the pose cache up to date before the engine comes back
        station.GetOutputPort("query_object").Eval(context).ComputePointPairPenetration()
        renderers.on(context)
        assert renderers.are_on(context)
        states.append(station.GetOutputPort("rx90.state").Eval(context).copy())
        images.append(station.GetOutputPort("overhead.rgba").Eval(context).data.copy())
    assert np.array_equal(states[0], states[1])  # the physics never reads an engine
    # a new engine shows the arm and block where they are, not where they were registered
    assert np.array_equal(images[0], images[1])


def test_objects_stand_on_feet_on_the_table_and_on_prisms_on_each_other():
    """A block on the table touches it only through its point-contact feet; a block put on
    it touches it through the hydroelastic prisms (a patch), its feet filtered off."""
    from kiel_drake.robot.station import load_scenario

    scenario = load_scenario()
    for camera in scenario.cameras:
        camera.width = camera.height = 32
        camera.focal.x = camera.focal.y = 940.0 * 32 / 512
    square = [[-0.03, -0.03], [0.03, -0.03], [0.03, 0.03], [-0.03, 0.03]]
    scenario.objects = [
        SceneObject(name="low", outline=square, pose=[0.6, 0.0, 0.0], height=0.02),
        SceneObject(name="high", outline=[[-0.02, -0.015], [0.02, -0.015], [0.02, 0.015],
                                           [-0.02, 0.015]], pose=[0.6, 0.0, 0.3],
                    height=0.015, z=0.02)]
    station = build_station(scenario)
    context = station.CreateDefaultContext()
    station.GetInputPort("rx90.position").FixValue(context, np.asarray(scenario.q0))
    station.GetInputPort("gripper.position").FixValue(context, [0.05])
    Simulator(station, context).AdvanceTo(0.5)
    contacts = station.GetOutputPort("contact_results").Eval(context)
    plant = station_plant(station)
    point_bodies = set()
    for i in range(contacts.num_point_pair_contacts()):
        info = contacts.point_pair_contact_info(i)
        point_bodies.add(frozenset((plant.get_body(info.bodyA_index()).name(),
                                    plant.get_body(info.bodyB_index()).name())))
    hydro_bodies = set()
    for i in range(contacts.num_hydroelastic_contacts()):
        surface = contacts.hydroelastic_contact_info(i).contact_surface()
        hydro_bodies.add(surface.num_faces() > 0)
    assert point_bodies == {frozenset(("low", "table_top"))}
    assert contacts.num_hydroelastic_contacts() == 1 and hydro_bodies == {True}
    poses = station.GetOutputPort("body_poses").Eval(context)
    low = poses[int(plant.GetBodyByName("low").index())].translation()
    high = poses[int(plant.GetBodyByName("high").index())].translation()
    assert abs(low[2]) < 3e-4 and abs(high[2] - 0.02) < 5e-4


def test_finger_contact_rigid_or_as_the_urdf_declares_it():
    """``finger_contact: rigid`` makes the finger plates rigid hydroelastic with the
    URDF's friction and dissipation; "compliant" keeps the URDF's compliant plates."""
    import dataclasses

    from kiel_drake.robot.station import load_scenario

    def finger_properties(kind):
        station = build_station(dataclasses.replace(load_scenario(), finger_contact=kind,
                                                    cameras=[]))
        plant = station_plant(station)
        inspector = station.GetSubsystemByName("scene_graph").model_inspector()
        gripper = plant.GetModelInstanceByName("gripper")
        found = []
        for name in ("left_finger", "right_finger"):
            for gid in plant.GetCollisionGeometriesForBody(plant.GetBodyByName(name, gripper)):
                p = inspector.GetProximityProperties(gid)
                friction = p.GetProperty("material", "coulomb_friction")
                found.append((sorted(p.GetPropertiesInGroup("hydroelastic")),
                              p.GetProperty("material", "hunt_crossley_dissipation"),
                              friction.static_friction(), friction.dynamic_friction()))
        return found

    compliant, rigid = finger_properties("compliant"), finger_properties("rigid")
    assert len(compliant) == len(rigid) == 2
    for (c_keys, *c_material), (r_keys, *r_material) in zip(compliant, rigid, strict=True):
        assert "hydroelastic_modulus" in c_keys and "hydroelastic_modulus" not in r_keys
        assert r_keys == ["compliance_type"]
        assert c_material == r_material == [3.0, 1.0, 1.0]
