"""Behaviour 3, Fig. 22b: the trajectory past a fixed obstacle, in the Drake scene (§3.5.2);
and the loop's Context: two fresh contexts, and one reused after SetDefaultContext."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from kiel_drake.behaviors.spanner import SpannerKnowledge, load_spanner_scenario, obstacle_figure
from kiel_drake.behaviors.spanner.checks import demonstration_angles, true_projection
from kiel_drake.behaviors.spanner.demonstration import demo_stops
from kiel_drake.behaviors.spanner.obstacle import (
    BODY_HALF,
    OBSTACLE_HEIGHT,
    OBSTACLE_SIZE,
    ObstacleEpisode,
    footprint,
    node_tcp,
    obstacle_pose,
    overlap_depth,
    placed_nodes,
)
from kiel_drake.behaviors.spanner.reports import obstacle_values
from kiel_drake.behaviors.spanner.scene import REFERENCE_IN_TCP, reference_point_world
from kiel_drake.planning.trajectory import TrajectoryStructure
from kiel_drake.vision.stereo import StereoCalibration


@pytest.fixture(scope="module")
def stand_in():
    """Stand-ins for the learned knowledge, to keep the test short (both are learned from
    images and tested in test_spanner.py): the DLT from ideal projections of a grid of
    points, the structure of the demonstrated quarter circle from forward kinematics."""
    scenario = load_spanner_scenario(None, ["application.grasp_durations=[1.0, 0.5, 0.3, 0.2]",
                                             "application.handover_time=2.2"])
    grid = np.array(list(itertools.product(np.linspace(0.5, 0.75, 4), np.linspace(-0.1, 0.2, 4),
                                           np.linspace(0.06, 0.16, 3))))
    uv = true_projection(scenario.station, grid)
    calibration = StereoCalibration.from_correspondences(grid, uv[:, 0], uv[:, 1])
    pose = scenario.demonstration.pose
    qs = demo_stops(pose, demonstration_angles(scenario), np.asarray(scenario.station.q0))
    structure = TrajectoryStructure.from_points(np.array([reference_point_world(q)
                                                          for q in qs]))
    return scenario, SpannerKnowledge(calibration=calibration, structure=structure,
                                      demonstration_pose=pose)


def test_obstacle_blocks_the_node_and_the_gripper_returns(stand_in):
    scenario, knowledge = stand_in
    run = ObstacleEpisode(scenario, knowledge, nodes=(10, 21)).run()
    blocked = scenario.obstacle.blocked_node
    assert run.done, run.message
    assert run.tracking_found == 1.0
    # the gripper body could not be at the blocked node: the node is not reached
    assert run.body_overlap[run.local(blocked)] == pytest.approx(scenario.obstacle.overlap,
                                                                 abs=1e-4)
    lo, hi = run.span
    assert lo < blocked < hi <= 19
    assert run.blocked_clearance > 3e-3
    assert run.region_max("at") > 3e-3
    # ... and the next nodes drew it back onto the trajectory
    assert run.region_max("before") < 2e-3
    assert run.region_max("after") < 2e-3
    after = run.after_nodes()
    assert len(after) >= 2 and after.mean() < 2e-3
    # the attractor was fed by the stereo cameras, which kept seeing the reference point
    assert np.median(run.stereo_error) < 2e-3
    values = obstacle_values(run, "stand-in")
    assert values["obstacle_done"] == "done" and values["obstacle_clearance_mm"] > 3.0
    assert len(obstacle_figure(run).axes) == 2


def test_obstacle_geometry_and_bad_inputs(stand_in):
    scenario, knowledge = stand_in
    structure = knowledge.structure
    q0 = np.asarray(scenario.station.q0, float)
    nodes, phi = placed_nodes(knowledge, q0, scenario.obstacle_pose())
    X_b = node_tcp(structure, nodes, phi, 15)
    assert X_b.multiply(REFERENCE_IN_TCP) == pytest.approx(nodes[15])
    X_box = obstacle_pose(X_b, 0.005)
    box = footprint(X_box, (OBSTACLE_SIZE[0] / 2, OBSTACLE_SIZE[1] / 2))
    assert overlap_depth(footprint(X_b, BODY_HALF), box) == pytest.approx(0.005, abs=1e-9)
    assert overlap_depth(footprint(node_tcp(structure, nodes, phi, 0), BODY_HALF), box) < 0
    # the box hangs above the finger top faces (the reference point's height)
    assert OBSTACLE_HEIGHT - OBSTACLE_SIZE[2] / 2 > nodes[15][2] + 0.01
    with pytest.raises(ValueError, match="blocked_node"):
        ObstacleEpisode(scenario, knowledge, nodes=(14, 20)).run()
    with pytest.raises(ValueError, match="first"):
        ObstacleEpisode(scenario, knowledge, nodes=(20, 10))
    with pytest.raises(ValueError, match="overlap"):
        obstacle_pose(X_b, 0.05)


def test_the_loop_state_lives_in_the_context(stand_in):
    """Every system of the loop that keeps state (tracker, attractor, arm commander) keeps
    it in the Context: an episode gives the same result from two fresh contexts of one
    diagram, and twice in one context reset by SetDefaultContext."""
    scenario, knowledge = stand_in
    episode = ObstacleEpisode(scenario, knowledge, nodes=(13, 17))
    # the cameras render the tracker's windows (WindowedCamera, stateless) around its
    # last position, an output of its state
    assert episode.loop.windowed
    diagram = episode.loop.diagram
    first = diagram.CreateDefaultContext()
    runs = [episode.run(context=first), episode.run(context=diagram.CreateDefaultContext()),
            episode.run(context=first)]  # the used context, reset by SetDefaultContext
    for other in runs[1:]:
        for name in ("path", "measured", "nodes", "times"):
            assert np.array_equal(getattr(runs[0], name), getattr(other, name)), name
        assert other.done == runs[0].done and other.skipped == runs[0].skipped
    assert runs[0].done and len(runs[0].nodes) == 5
