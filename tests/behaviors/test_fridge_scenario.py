"""Refrigerator scenarios from files (issue #13): layering, the example, bad scenarios refused
in one line naming the field and the reason, before anything is built."""

from pathlib import Path

import pytest

from kiel_drake.behaviors import fridge
from kiel_drake.behaviors.fridge import scene
from kiel_drake.cli import main
from kiel_drake.robot.station import ScenarioError

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "fridge_three_obstacles.yaml"


def test_layering_and_overrides(tmp_path):
    mine = tmp_path / "mine.yaml"
    mine.write_text("goal: {position: [0.85, 0.02]}\nstart: [0.56, 0.05, 0.38]\n")
    scenario = fridge.load_fridge_scenario(mine, ["obstacles[1].position=[0.78, -0.17]",
                                                  "navigation.clearance=0.075"])
    a = fridge.scenario_arrangement(scenario)
    assert (a.goal.x, a.goal.y, a.goal.kind) == (0.85, 0.02, "goal_can")  # kind kept
    assert (a.obstacles[1].x, a.obstacles[1].y) == (0.78, -0.17)
    assert a.start == (0.56, 0.05, 0.38) and scenario.navigation.clearance == 0.075
    assert scenario.station.cameras[0].name == "hand"  # the station from refrigerator.yaml


@pytest.mark.parametrize("name", ["fridge_blocked_near", "fridge_blocked_far"])
def test_blocked_examples_put_an_obstacle_near_the_way_in(name):
    scenario = fridge.load_fridge_scenario(EXAMPLE.parent / f"{name}.yaml")
    a = fridge.scenario_arrangement(scenario)
    assert min(abs(o) for o in scene.line_offsets(scenario, a)) < 0.06
    # ... and the arm can get there at all (checked on the true geometry, as the layouts).
    from kiel_drake.behaviors.fridge.entry import FEASIBILITY_PADDING
    from kiel_drake.behaviors.fridge.feasibility import check_feasible

    plan = check_feasible(scenario, a, padding=FEASIBILITY_PADDING)
    assert plan.found, plan.message


def test_example_has_three_obstacles_of_three_kinds():
    scenario = fridge.load_fridge_scenario(EXAMPLE)
    a = fridge.scenario_arrangement(scenario)
    assert [o.kind for o in a.obstacles] == ["can", "bottle", "carton"]
    assert a != fridge.scenario_arrangement(fridge.load_fridge_scenario())


BAD = [
    # (file text or None, overrides, words the one-line message must contain)
    ("goal: {kind: goal_can, colour: red}\n", [], ["goal.colour", "unknown"]),
    ("start: somewhere\n", [], ["start", "expected a list"]),
    ("navigation: {clearance: wide}\n", [], ["navigation.clearance", "expected a number"]),
    (None, ["obstacles[1].position=[0.80, 0.17]"], ["obstacles[1].position", "overlaps "
                                                    "obstacles[0]"]),
    (None, ["obstacles[0].position=[0.85, 0.05]"], ["obstacles[0].position", "overlaps goal"]),
    (None, ["obstacles[0].position=[0.80, 0.33]"], ["obstacles[0].position", "left wall"]),
    (None, ["obstacles[1].position=[1.04, -0.1]"], ["obstacles[1].position", "back wall"]),
    (None, ["goal.position=[1.20, 0.0]"], ["goal.position", "outside the shelf"]),
    (None, ["goal.position=[0.64, 0.0]"], ["goal.position", "front edge"]),
    (None, ["navigation.approach=0.4"], ["goal.position", "pre-goal", "IK"]),
    (None, ["obstacles[0].position=[0.86, 0.02]"], ["obstacles[0].position", "overlaps goal"]),
    (None, ["start=[0.40, 0.0, 0.375]"], ["start", "outside the IK mixture's trained workspace"]),
    (None, ["start=[0.80, 0.15, 0.375]"], ["start", "inside obstacles[0]"]),
    (None, ["goal.mass=.nan"], ["goal.mass", "not a finite number"]),
    (None, ["kinds[1].radius=.inf"], ["kinds[1].radius", "not a finite number"]),
    (None, ["obstacles[0].kind=fork"], ["obstacles[0].kind", "unknown kind 'fork'"]),
    (None, ["kinds[2].shape=sphere"], ["kinds[2].shape", "'cylinder' or 'box'"]),
    (None, ["kinds[1].pool=0"], ["kinds[1].pool", "needs 1 'can'"]),
    (None, ["kinds[0].height=0.5"], ["kinds[0].height", "ceiling"]),
    (None, ["goal.grasp_height=0.2"], ["goal.grasp_height"]),
    (None, ["layouts.side=[0.05, 0.07]"], ["layouts (seed", "overlaps goal"]),
    (None, ["layouts.front=[0.08, 0.02]"], ["layouts.front", "low <= high"]),
    (None, ["layouts.generator=zigzag"], ["layouts.generator", "unknown generator"]),
    (None, ["layouts.left_kind=carton", "kinds[3].pool=0"], ["layouts", "pool"]),
    (None, ["navigation.grip_opening=0.1"], ["navigation.grip_opening", "0.08"]),
    (None, ["camera_supersample=5"], ["camera_supersample"]),
]


@pytest.mark.parametrize("text, overrides, words", BAD)
def test_bad_scenarios_are_refused_in_one_line(tmp_path, text, overrides, words):
    path = None
    if text is not None:
        path = tmp_path / "bad.yaml"
        path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        fridge.load_fridge_scenario(path, overrides)
    message = str(info.value)
    assert "\n" not in message
    for word in words:
        assert word in message, message


def test_cli_refuses_a_bad_scenario_before_any_work(tmp_path, capsys):
    code = main(["run", "fridge", "--out", str(tmp_path), "--set",
                 "obstacles[0].position=[0.86, 0.02]"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.count("\n") == 0
    assert "obstacles[0].position" in err and "overlaps goal" in err
    assert not (tmp_path / "fridge").exists()  # nothing learned, nothing written
    code = main(["evaluate", "fridge", "--out", str(tmp_path), "--scenario",
                 str(tmp_path / "missing.yaml")])
    assert code == 2 and "not found" in capsys.readouterr().err


def test_cli_reports_a_corrupt_knowledge_file_and_keeps_it(tmp_path, capsys):
    knowledge = tmp_path / "knowledge"
    knowledge.mkdir()
    (knowledge / "hme.json").write_text('{"kind": "hme_reconstructor", "vers')
    (knowledge / "ik_mixture.json").write_text("{}")
    code = main(["run", "fridge", "--out", str(tmp_path / "o"), "--knowledge-dir",
                 str(knowledge)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.count("\n") == 0 and "hme.json" in err
    assert (knowledge / "hme.json").read_text() == '{"kind": "hme_reconstructor", "vers'


@pytest.mark.parametrize("layouts", ["blocked", "cluttered", "flanking"])
def test_layouts_are_what_they_say_and_feasible_on_the_true_geometry(layouts):
    """blocked: an obstacle within 3 cm of the line start → goal; cluttered: three or more
    obstacles; each used scene has a collision-free path for the arm on the true geometry
    (RRT-Connect on Drake's collision checker) keeping 20 mm of room."""
    import numpy as np

    from kiel_drake.behaviors.fridge import entry
    from kiel_drake.behaviors.fridge.feasibility import TrueGeometry

    scenario = entry.with_layouts(fridge.load_fridge_scenario(), layouts)
    for seed in (0, 1):
        arrangement, draw, plan = entry.feasible_arrangement(scenario, seed)
        assert plan.found and draw >= 0
        assert entry.feasible_arrangement(scenario, seed)[0] == arrangement  # seeded
        offsets = np.abs(scene.line_offsets(scenario, arrangement))
        if layouts == "blocked":
            assert offsets.min() <= scenario.layouts.blocked_offset + 1e-9
        if layouts == "cluttered":
            assert len(arrangement.obstacles) >= 3
        geometry = TrueGeometry(scenario, arrangement)
        assert geometry.path_clearance(plan.path, 0.01) >= entry.FEASIBILITY_PADDING - 1e-3
        assert np.allclose(plan.path[0], arrangement.start)
        assert np.allclose(plan.path[-1], scene.goal_position(scenario, arrangement))


def test_feasibility_refuses_a_layout_with_the_approach_blocked():
    """An obstacle standing right in front of the goal: no path (the straight approach hits
    it) — such a scene is never used."""
    from kiel_drake.behaviors.fridge.feasibility import check_feasible

    scenario = fridge.load_fridge_scenario()
    a = fridge.scenario_arrangement(scenario)
    blocked = fridge.Arrangement(goal=a.goal, obstacles=(fridge.Placement(
        kind="can", x=a.goal.x - 0.07, y=a.goal.y),), start=a.start)
    plan = check_feasible(scenario, blocked)
    assert not plan.found and "not free" in plan.message


def test_unknown_layouts_option_is_refused():
    from kiel_drake.behaviors.fridge import entry

    with pytest.raises(ValueError, match="--layouts: unknown layout generator 'zigzag'"):
        entry.with_layouts(fridge.load_fridge_scenario(), "zigzag")
