"""The refrigerator's closed loop on short horizons: built once, reset per episode.

Two episodes in a row in one built loop give the same result as each alone (all state in
the Context: repellers, observations, noise, physics), the example with three obstacles runs
closed loop, and the trial rows carry the scene. Short horizons (3 s simulated: one
sensing pair and the first navigation steps) and a 1x-rendered camera keep this fast; how well
the navigation does over whole episodes is measured by ``kiel-drake run|evaluate fridge``.
"""

from pathlib import Path

import numpy as np
import pytest

from kiel_drake.behaviors import fridge
from kiel_drake.behaviors.fridge import entry, ik, scene
from kiel_drake.behaviors.fridge.figures import FIGURE_FILES

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "fridge_three_obstacles.yaml"
SHORT = ["navigation.max_time=5.0", "camera_supersample=1"]


@pytest.fixture(scope="module")
def knowledge(fridge_rendered_hme, fridge_ik):
    # the HME and the IK mixture of tests/conftest.py, shared with the other fridge modules
    return fridge.FridgeKnowledge(hme=fridge_rendered_hme, ik=fridge_ik)


@pytest.fixture(scope="module")
def scenario():
    return fridge.load_fridge_scenario(EXAMPLE, SHORT)


def _comparable(row):
    return {k: v for k, v in row.items() if k not in ("wall_s", "reset_s")}


def _equal_rows(a, b):
    assert a.keys() == b.keys()
    for key in a:
        x, y = a[key], b[key]
        if isinstance(x, float) and np.isnan(x):
            assert isinstance(y, float) and np.isnan(y), key
        else:
            assert x == y, (key, x, y)


def test_episodes_in_a_row_equal_each_alone_and_the_example_runs(scenario, knowledge,
                                                                   tmp_path):
    loop = fridge.FridgeLoop(scenario, knowledge)
    example = fridge.scenario_arrangement(scenario)
    first = loop.run(example, seed=1)
    # The example: three obstacles of three kinds stand on the shelf where the file puts
    # them; the detector saw them (a sensing pair) and the field has repellers.
    poses = {p.role: p for p in first.final_poses}
    assert [poses[f"obstacles[{i}]"].kind for i in range(3)] == ["can", "bottle", "carton"]
    for i in range(len(example.obstacles)):
        pose = poses[f"obstacles[{i}]"]
        assert pose.shift_mm < 1.0 and pose.tilt_deg < 1.0
        assert abs(pose.z - scenario.shelf.top) < 0.002
    assert first.observation.n_pairs >= 1 and first.obstacle_points > 20
    assert first.repellers > 10 and first.phase == "navigate" and first.sim_time == 5.0
    assert first.min_clearance_mm > 0
    # The figures are drawn from what ran: Fig. 26 outlines the four objects placed.
    files = fridge.write_figures(tmp_path, scenario, first)
    assert [f.name for f in files] == list(FIGURE_FILES) and all(f.stat().st_size for f in files)
    assert len(fridge.reconstruction_figure(scenario, first).axes[0].patches) == 4
    # A flanking layout of seed 5 (two obstacles: the carton's body parked) after it ...
    seed = 5
    arrangement, _, _ = entry.feasible_arrangement(scenario, seed)
    after = loop.run(arrangement, seed=seed)
    assert len(after.arrangement.obstacles) == 2
    # ... is the same as that trial alone, in a new loop (as an evaluation worker runs it).
    alone = fridge.FridgeTrials(scenario, knowledge).run_trial(seed)
    assert alone["rrt_length"] > 0 and alone["layout"] == "flanking"  # the baseline's plan
    alone = {k: v for k, v in alone.items() if k not in ("layout", "draw", "rrt_length",
                                                         "rrt_clearance_mm", "rrt_s")}
    _equal_rows(_comparable(fridge.trial_row(scenario, after)), _comparable(alone))
    assert after.repellers > 10 and len(after.path) > 3  # field steps were taken
    # A scene the loop cannot run is refused before anything moves.
    outside = fridge.Arrangement(goal=example.goal, obstacles=(), start=(0.40, 0.0, 0.375))
    with pytest.raises(ValueError, match="start"):
        loop.run(outside, seed=0)


def test_trial_row_has_the_scene_and_the_errors(scenario, knowledge):
    result_row = fridge.trial_row(scenario, _fake_result(scenario))
    for key in ("seed", "success", "reason", "goal_x", "goal_y", "start_y", "o1_offset_mm",
                "o2_offset_mm", "o3_offset_mm", "goal_err_mm", "min_clearance_mm",
                "path_ratio", "wall_s", "reset_s"):
        assert key in result_row
    assert not result_row["success"] and "goal not reached" in result_row["reason"]
    summary = fridge.summarise([result_row, {**result_row, "success": True, "reached": True,
                                             "goal_err_mm": 0.5}])
    assert summary["trials"] == 2 and summary["reached_fraction"] == 0.5
    assert summary["goal_error_mean_mm"] == 0.5 and summary["collisions"] == 0
    # a trial the time limit stopped counts as stopped (its phase is where it was)
    timed_out = {**result_row, "phase": "approach",
                 "message": "approaching stopped: time limit 40 s (simulated) in phase approach"}
    assert fridge.summarise([result_row, timed_out])["stopped"] == 1
    measured, ok = fridge.BEHAVIOUR.judge_summary(summary)
    assert not ok and any(m.metric.key == "reached_fraction" and m.ok is False
                          for m in measured)


def _fake_result(scenario):
    """A result as an unfinished episode leaves it (no grasp), for the row's columns."""
    from kiel_drake.behaviors.fridge.measurement import FridgeResult
    from kiel_drake.planning.force_field import ForceField
    from kiel_drake.systems.navigation import ObstacleObservation

    return FridgeResult(
        seed=3, arrangement=fridge.scenario_arrangement(scenario), reached=False,
        goal_error_mm=float("nan"), min_clearance_mm=30.0, clearance_pair="a / b",
        object_clearance_mm=40.0, path_length=0.1, straight_length=0.3, lifted=False,
        goal_rise_mm=0.0, goal_tilt_deg=0.0, obstacle_points=0, repellers=0,
        virtual_repellers=0, occupied_conflict=False, phase="navigate", message="",
        sim_time=3.0, wall_time=9.0, reset_time=0.5, final_poses=(),
        path=np.zeros((1, 3)), observation=ObstacleObservation(),
        field=ForceField(np.zeros(3)))


def test_closed_loop_reaches_the_goal_past_an_obstacle_on_the_way_in(knowledge):
    """A blocked layout (``evaluate fridge --layouts blocked``, seed 102: a can 1.6 cm
    beside the straight line from the start to the goal, checked feasible on the true
    geometry): the loop — the obstacles *and the goal* from the camera only — reaches the
    goal within 1 cm without touching anything (signed distances every plant step).
    Small camera; the lift is cut short (the grasp is what is asserted)."""
    scenario = entry.with_layouts(fridge.load_fridge_scenario(None, [
        "camera_supersample=1", "navigation.max_time=22.0", "navigation.lift_step=0.003"]),
        "blocked")
    assert scenario.goal.source == "camera"
    arrangement, _, plan = entry.feasible_arrangement(scenario, 102)
    assert plan.found
    assert np.abs(scene.line_offsets(scenario, arrangement)).min() <= 0.03
    result = fridge.FridgeLoop(scenario, knowledge).run(arrangement, seed=102)
    assert result.reached, result.reason
    assert not result.collided and result.min_clearance_mm > 0.0, result.reason
    assert result.phase in ("grasp", "lift", "done")
    assert result.repellers > 0  # the can on the way was seen


def test_a_faulty_camera_is_a_stage_of_the_loop_and_its_frames_are_confirmed(knowledge):
    from kiel_drake.robot.faults_config import with_faults

    faulty = with_faults(fridge.load_fridge_scenario(EXAMPLE, SHORT),
                         "drop=0.1,saltpepper=0.03")
    loop = fridge.FridgeLoop(faulty, knowledge)
    names = [s.get_name() for s in loop.diagram.GetSystems()]
    assert "camera_faults" in names
    result = loop.run(fridge.scenario_arrangement(faulty), seed=3)
    # the start's sensing pairs were made from confirmed frames despite the faults
    assert result.observation.n_pairs >= 1 and result.obstacle_points > 10
    with pytest.raises(ValueError, match="camera_faults.drop"):
        fridge.load_fridge_scenario(EXAMPLE, ["camera_faults.drop=2"])


def test_the_predicted_pair_check_reads_the_learned_ik(knowledge):
    from kiel_drake.behaviors.fridge.episode import predicted_pair_check

    hold = np.array([0.60, 0.0, 0.40])
    back = hold - [0.025, 0.0, 0.0]
    assert predicted_pair_check(knowledge)(hold, back)  # the middle of the workspace
    assert not predicted_pair_check(knowledge, lateral=0.0)(hold, back)
    assert not predicted_pair_check(knowledge)(hold, hold + [0.0, 0.01, 0.0])  # sideways


def test_objects_are_held_until_the_robot_comes_near_them(scenario, knowledge):
    """Placed objects stand locked (no contact solved) while the robot is further than the
    wake distance from them; the arm brought in front of the goal releases the goal and
    only what is that near; a released object is free again."""
    loop = fridge.FridgeLoop(scenario, knowledge)
    arrangement = fridge.scenario_arrangement(scenario)
    placed = loop._reset(arrangement, 0)
    context = loop._simulator.get_mutable_context()
    resting = loop._resting
    assert len(placed) == 1 + len(arrangement.obstacles)
    assert resting.held(context, placed) == []  # just put down: they settle first
    plant = loop._plant
    pc = plant.GetMyMutableContextFromRoot(context)
    q_start = plant.GetPositions(pc, plant.GetModelInstanceByName("rx90"))
    resting.advance(loop._simulator, placed, 0.6)  # the arm at the start, far from all
    assert sorted(resting.held(context, placed)) == sorted(placed)
    goal_model = next(m for m, (role, _) in placed.items() if role == "goal")
    plant.SetPositions(pc, plant.GetModelInstanceByName("rx90"), q_start)
    plant.SetVelocities(pc, plant.GetModelInstanceByName("rx90"), np.zeros(6))
    reach = resting.wake_distance(context, [])
    assert reach == pytest.approx(0.03, abs=1e-4)  # the margin: nothing moves
    goal = scene.goal_position(scenario, arrangement)
    in_front = goal - [0.01, 0.0, 0.0]  # the hand 1 cm before its grasp
    plant.SetPositions(pc, plant.GetModelInstanceByName("rx90"), ik.analytic_ik(in_front))
    assert resting.update(context, placed)  # some stay held ...
    held = resting.held(context, placed)
    assert goal_model not in held  # ... but not the goal
    far = [m for m, (_, p) in placed.items()
           if np.hypot(p.x - in_front[0], p.y - in_front[1]) > 0.15]
    assert far and set(far) <= set(held)
    z = loop._pose(goal_model).translation()[2]
    loop._simulator.AdvanceTo(0.9)  # released: it moves on by itself (still settling)
    assert loop._pose(goal_model).translation()[2] != z
