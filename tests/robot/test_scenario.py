import pytest

from kiel_drake.robot.station import ScenarioError, load_scenario


def test_default_scenario_loads():
    scenario = load_scenario()
    assert scenario.cameras[0].name == "overhead"
    assert scenario.cameras[0].width == 512 and scenario.cameras[0].height == 512
    assert len(scenario.q0) == 6
    assert scenario.directives


def test_missing_scenario_file(tmp_path):
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "nope.yaml")


@pytest.mark.parametrize("text, message", [
    ("", "empty"),
    ("directives: [\n", "malformed"),
    ("no_such_field: 3\ndirectives: []\n", "malformed"),
    ("directives: []\n", "no model directives"),
])
def test_malformed_scenarios(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=message):
        load_scenario(path)


def test_bad_object_pose_rejected():
    base = (load_scenario.__globals__["default_scenario_path"]()).read_text()
    text = base.replace("objects: []", "objects:\n- {name: a, shape: x, pose: [0.5, 0.0]}")
    with pytest.raises(ScenarioError, match="pose"):
        load_scenario(text=text)


def test_bad_finger_contact_rejected():
    base = (load_scenario.__globals__["default_scenario_path"]()).read_text()
    assert "finger_contact: rigid" in base  # the table scenes' plates
    text = base.replace("finger_contact: rigid", "finger_contact: rubber")
    with pytest.raises(ScenarioError, match="finger_contact.*rubber"):
        load_scenario(text=text)
