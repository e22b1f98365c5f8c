"""Behaviour 3, Fig. 22b: the trajectory past a fixed obstacle, in the Drake scene (§3.5.2)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from kiel_drake.behaviors import spanner as sp
from kiel_drake.behaviors import spanner_obstacle as so
from kiel_drake.planning.trajectory import TrajectoryStructure
from kiel_drake.systems.trajectory import TrajectoryAttractor
from kiel_drake.vision.stereo import StereoCalibration


@pytest.fixture(scope="module")
def knowledge():
    """Stand-ins for the learned knowledge, to keep the test short (both are learned from
    images and tested in test_spanner.py): the DLT from ideal projections of a grid of
    points, the structure of the demonstrated quarter circle from forward kinematics."""
    scenario = sp.spanner_scenario(None)
    grid = np.array(list(itertools.product(np.linspace(0.5, 0.75, 4), np.linspace(-0.1, 0.2, 4),
                                           np.linspace(0.06, 0.16, 3))))
    uv = np.array([sp.true_projection(scenario, p) for p in grid])
    calibration = StereoCalibration.from_correspondences(grid, uv[:, 0], uv[:, 1])
    qs, _ = sp.demo_stops(sp.DEMO_POSE, np.asarray(scenario.q0, float))
    structure = TrajectoryStructure.from_points(np.array([sp.reference_point_world(q)
                                                          for q in qs]))
    return structure, calibration


def test_obstacle_blocks_the_node_and_the_gripper_returns(knowledge, tmp_path):
    structure, calibration = knowledge
    run = so.apply_with_obstacle(structure, calibration, first_node=10, last_node=21)
    assert run.ok, run.message
    assert run.tracking_found == 1.0
    # the gripper body could not be at the blocked node: the node is not reached
    assert run.body_overlap[so.BLOCKED_NODE - 10] == pytest.approx(so.OBSTACLE_OVERLAP,
                                                                    abs=1e-4)
    lo, hi = run.span
    assert lo < so.BLOCKED_NODE < hi <= 19
    assert run.blocked_clearance > 3e-3
    assert run.region_max("at") > 3e-3
    # ... and the next nodes drew it back onto the trajectory
    assert run.region_max("before") < 2e-3
    assert run.region_max("after") < 2e-3
    after = run.after_nodes()
    assert len(after) >= 2 and after.mean() < 2e-3
    # the attractor was fed by the stereo cameras, which kept seeing the reference point
    assert np.median(run.stereo_error) < 2e-3
    so.obstacle_figure(tmp_path / "obstacle.png", run)
    assert (tmp_path / "obstacle.png").stat().st_size > 10_000
    rows = so.obstacle_rows(run)
    assert all(r.get("ok", True) for r in rows)


def test_obstacle_geometry_and_bad_inputs(knowledge):
    structure, calibration = knowledge
    q0 = np.asarray(sp.spanner_scenario(None).q0, float)
    nodes, phi = so.placed_nodes(structure, sp.APPLICATION_POSE, q0)
    X_b = so.node_tcp(structure, nodes, phi, so.BLOCKED_NODE)
    assert X_b.multiply(sp.REFERENCE_IN_TCP) == pytest.approx(nodes[so.BLOCKED_NODE])
    X_WO = so.obstacle_pose(X_b, 0.005)
    box = so.obstacle_corners(X_WO)
    assert so.overlap_depth(so.body_footprint(X_b), box) == pytest.approx(0.005, abs=1e-9)
    far = so.node_tcp(structure, nodes, phi, 0)
    assert so.overlap_depth(so.body_footprint(far), box) < 0
    # the box hangs above the finger top faces (the reference point's height)
    assert X_WO.translation()[2] - so.OBSTACLE_SIZE[2] / 2 > nodes[so.BLOCKED_NODE][2] + 0.01
    names = [d.add_model.name for d in so.obstacle_scenario(X_WO).directives if d.add_model]
    assert "obstacle" in names and "spanner" not in names
    with pytest.raises(ValueError, match="blocked_node"):
        so.apply_with_obstacle(structure, calibration, first_node=14, last_node=20)
    with pytest.raises(ValueError, match="first_node"):
        so.apply_with_obstacle(structure, calibration, first_node=20, last_node=10)
    with pytest.raises(TypeError):
        so.apply_with_obstacle("structure", calibration)
    with pytest.raises(ValueError, match="overlap"):
        so.obstacle_pose(X_b, 0.05)


def test_attractor_first_node_places_that_node_at_the_start():
    pts = np.c_[np.arange(8) * 0.01, np.zeros(8), np.zeros(8)]
    s = TrajectoryStructure.from_points(pts)
    builder = DiagramBuilder()
    att = builder.AddSystem(TrajectoryAttractor(s, first_node=3, node_count=4, step=0.002))
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    start = np.array([0.5, 0.1, 0.2])
    att.GetInputPort("position").FixValue(att.GetMyContextFromRoot(ctx), start)
    Simulator(diagram, ctx).AdvanceTo(0.01)
    status = att.status(att.GetMyContextFromRoot(ctx))
    assert len(status.nodes) == 4
    assert status.nodes[0] == pytest.approx(start)
    assert status.nodes[-1] == pytest.approx(start + [0.03, 0.0, 0.0])
    assert status.commanded == pytest.approx(start + [0.002, 0.0, 0.0])
    with pytest.raises(ValueError, match="first_node"):
        TrajectoryAttractor(s, first_node=7)
