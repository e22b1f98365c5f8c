"""The arrange scenario: layered loading, --set overrides, and every bad value refused in one
line naming the field, before any simulation (issue 13 item 5)."""

from pathlib import Path

import pytest

from kiel_drake.behaviors.arrange import load_arrange_scenario, random_scene
from kiel_drake.robot.station import ScenarioError

EXAMPLE = Path(__file__).parents[2] / "examples" / "arrange_triangle_beside_arch.yaml"


def test_defaults_and_overrides():
    s = load_arrange_scenario()
    assert [r.name for r in s.relations] == ["beside", "on_top"]
    assert {o.name for o in s.models} == {"triangle_block", "half_circle_block", "arch",
                                          "screw_nut"}
    s = load_arrange_scenario(None, ["gripper.clearance=0.005", "random.count=[1, 2]"])
    assert s.gripper.clearance == 0.005 and s.random.count == [1, 2]


def test_the_example_holds_another_relation_and_its_random_scenes_are_valid():
    s = load_arrange_scenario(EXAMPLE)
    (rel,) = s.relations
    assert (rel.grasped, rel.target) == ("triangle_block", "arch")
    for seed in range(5):
        placed = dict(random_scene(s, rel, seed))
        assert {"triangle_block", "arch"} <= set(placed)
        assert 2 <= len(placed) - 2 <= 3


BAD = [
    (["nonsense=1"], "field 'nonsense' is unknown"),
    (["gripper.opening=wide"], "gripper.opening"),
    (["objects[0].shape=", "objects[0].outline=[[0,0],[0.05,0.05],[0.05,0],[0,0.05]]"],
     "field 'objects[0].outline'"),
    (["objects[1].role=helper"], "field 'objects[1].role'"),
    (["objects[0].height=0.02"], "calibration.height"),
    (["objects[0].grey=1.5"], "field 'objects[0].grey'"),
    (["relations[0].target=triangle_block"], "its own target"),
    (["relations[0].grasped=disc_distractor"], "not a model"),
    (["relations[0].relative=[0.0, 0.0, 0.0]"], "into the half_circle_block"),
    (["relations[0].placement=under"], "field 'relations[0].placement'"),
    (["relations[1].relative=[0.08, 0.0, 0.0]"], "partly off the half_circle_block"),
    (["relations[0].demonstration.target=[1.6, 0.0, 0.0]"], "out of the overhead camera"),
    (["relations[0].demonstration.grasped_start=[0.62, 0.08, 0.0]"], "overlap"),
    (["relations[0].demonstration.relative=[0, 0, 0]"], "unknown"),
    (["random.count=[2, 1]"], "field 'random.count'"),
    (["random.distractors=[arch]"], "is a model, not a distractor"),
    (["random.x=[0.2, 1.2]"], "leaves the overhead camera's view"),
    (["calibration.positions=[[0.6, 0.0, 0.0]]"], "at least 4"),
    (["gripper.max_width=0.2"], "field 'gripper.max_width'"),
    (["relations[0].relative=[.nan, 0, 0]"], "finite"),
    (["camera_supersample=5"], "field 'camera_supersample': 1, 2, 3 or 4"),
]


@pytest.mark.parametrize("overrides, message", BAD, ids=[" ".join(o) for o, _ in BAD])
def test_bad_values_are_refused_in_one_line(overrides, message):
    with pytest.raises(ScenarioError) as err:
        load_arrange_scenario(None, overrides)
    text = str(err.value)
    assert message in text, text
    assert "\n" not in text


def test_a_missing_file_is_refused():
    with pytest.raises(ScenarioError, match="not found"):
        load_arrange_scenario(Path("/nonexistent/arrange.yaml"))


SCENES = [
    ("[{name: s, relation: beside, objects: [{name: triangle_block, pose: [0.6, 0.0, 0.0]}, "
     "{name: half_circle_block, pose: [0.61, 0.0, 0.0]}]}]", "overlap"),
    ("[{name: s, relation: beside, objects: [{name: triangle_block, pose: [0.2, 0.0, 0.0]}, "
     "{name: half_circle_block, pose: [0.6, 0.1, 0.0]}]}]", "out of"),
    ("[{name: s, relation: nothing, objects: []}]", "no relation 'nothing'"),
    ("[{name: s, relation: beside, objects: [{name: triangle_block}]}]", "lacks"),
]


@pytest.mark.parametrize("scenes, message", SCENES, ids=[m for _, m in SCENES])
def test_bad_fixed_scenes_are_refused(tmp_path, scenes, message):
    path = tmp_path / "mine.yaml"
    path.write_text(f"scenes: {scenes}\n")
    with pytest.raises(ScenarioError) as err:
        load_arrange_scenario(path)
    assert message in str(err.value) and "scenes[0]" in str(err.value), str(err.value)


def test_a_good_fixed_scene_loads(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text("scenes: [{name: s, relation: beside, objects: [{name: triangle_block, "
                    "pose: [0.5, -0.1, 0.3]}, {name: half_circle_block, pose: [0.65, 0.08, "
                    "0.0]}]}]\n")
    s = load_arrange_scenario(path)
    assert s.scenes[0].objects[1].pose == [0.65, 0.08, 0.0]
