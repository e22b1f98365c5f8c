"""The measuring-only ClearanceMonitor on a minimal scene: a hand sphere and a wall."""

import numpy as np
import pytest
from pydrake.geometry import Box, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from kiel_drake.behaviors.fridge.measurement import ClearanceMonitor

RADIUS = 0.02


def _closest_after(x: float, *, near: float = 0.05, far_every: int = 10) -> dict:
    """The monitor's record after 0.2 s with the hand's sphere centred ``x`` from the wall's
    face (the wall spans x <= 0)."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.01)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    hand = plant.AddRigidBody("finger", plant.AddModelInstance("gripper"),
                              SpatialInertia.SolidSphereWithMass(0.1, RADIUS))
    plant.RegisterCollisionGeometry(hand, RigidTransform(), Sphere(RADIUS), "finger",
                                    CoulombFriction(0.5, 0.5))
    wall = plant.AddRigidBody("cabinet", plant.AddModelInstance("fridge"),
                              SpatialInertia.SolidBoxWithMass(1.0, 0.1, 0.4, 0.4))
    plant.RegisterCollisionGeometry(wall, RigidTransform(), Box(0.1, 0.4, 0.4), "cabinet",
                                    CoulombFriction(0.5, 0.5))
    plant.WeldFrames(plant.world_frame(), wall.body_frame(), RigidTransform([-0.05, 0, 0]))
    plant.Finalize()
    monitor = builder.AddSystem(ClearanceMonitor(plant, period=0.01, near=near,
                                                 far_every=far_every))
    builder.Connect(scene_graph.get_query_output_port(), monitor.get_input_port(0))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant.SetFreeBodyPose(plant.GetMyMutableContextFromRoot(context), hand,
                          RigidTransform([x, 0.0, 0.0]))
    simulator.AdvanceTo(0.2)
    return monitor.GetOutputPort("closest").Eval(monitor.GetMyContextFromRoot(context))


@pytest.mark.parametrize("gap", [0.01, 0.2])
def test_the_closest_approach_near_and_far(gap):
    closest = _closest_after(RADIUS + gap)
    assert set(closest) == {"fridge"}
    assert closest["fridge"].distance == pytest.approx(gap, abs=1e-9)
    assert closest["fridge"].pair == "gripper:finger / fridge:cabinet" or (
        closest["fridge"].pair == "fridge:cabinet / gripper:finger")


def test_a_penetration_is_a_negative_distance_and_beyond_reach_is_absent():
    # (the contact pushes the sphere out; the deepest reading is recorded)
    assert -0.0045 < _closest_after(RADIUS - 0.004)["fridge"].distance < -0.003
    assert _closest_after(RADIUS + 0.5) == {}


def test_bad_reach_is_refused():
    with pytest.raises(ValueError, match="near"):
        _closest_after(0.1, near=0.5)
    assert np.isfinite(_closest_after(0.1, far_every=1)["fridge"].distance)
