"""Layered scenario files and the station's value checks: every bad value is refused in one
line naming the file and the field, before anything is built."""


from dataclasses import dataclass, field

import numpy as np
import pytest

from kiel_drake.robot.scenario_checks import check_simple_polygon
from kiel_drake.robot.scenario_files import apply_override, load_layered, parse_override
from kiel_drake.robot.station import Scenario, ScenarioError, default_scenario_path, load_scenario


@dataclass
class Item:
    name: str = ""
    pose: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])


@dataclass
class Example:
    station: Scenario = field(default_factory=Scenario)
    items: list[Item] = field(default_factory=list)
    count: int = 3
    gain: float = 1.0
    flag: bool = False

    def validate(self, where: str) -> None:
        if self.count < 1:
            raise ScenarioError(f"{where}: field 'count': must be >= 1")


@pytest.fixture(scope="module")
def defaults():
    return Example(station=load_scenario(default_scenario_path("table")),
                   items=[Item("a"), Item("b")])


def test_layers_merge_field_by_field(tmp_path, defaults):
    user = tmp_path / "mine.yaml"
    user.write_text("count: 5\nitems:\n- {name: c, pose: [1, 2, 3]}\nstation:\n"
                    "  time_step: 0.001\n")
    s = load_layered(Example, defaults=defaults, files=[user],
                     overrides=["gain=1e-3", "items[0].pose=[0.5, 0.5, 0]", "flag=true",
                                "station.cameras[0].fps=5"])
    assert s.count == 5 and s.gain == pytest.approx(1e-3) and s.flag is True
    assert [i.name for i in s.items] == ["c"] and s.items[0].pose == [0.5, 0.5, 0.0]
    assert s.station.time_step == 0.001 and len(s.station.directives) == 3
    assert s.station.cameras[0].fps == 5.0
    assert defaults.count == 3  # the defaults are not touched


BAD_FILES = [
    ("count: abc", "field 'count': expected an integer"),
    ("items: [{name: 1}]", "field 'items[0].name': expected a string"),
    ("items: [{nme: c}]", "field 'items[0].nme' is unknown"),
    ("station: {time_stp: 1}", "field 'station.time_stp' is unknown"),
    ("station: {cameras: [{name: x, width: abc}]}", "field 'station.cameras[0].width'"),
    ("station: {directives: [{add_modl: {}}]}", "field 'station.directives[0].add_modl'"),
    ("gain: [1, 2", "malformed YAML"),
    ("count: 0", "field 'count': must be >= 1"),
    ("flag: 3", "field 'flag': expected true or false"),
    ("station: {q0: [0, 0, .nan, 0, 0, 0]}", "field 'station.q0': must be finite"),
    ("station: {q0: [0, 0, 0]}", "field 'station.q0': expected 6 numbers"),
    ("station: {q0: [0, 0, 9, 0, 0, 0]}", "outside the RX90's joint limits"),
    ("station: {gripper_opening0: .nan}", "field 'station.gripper_opening0'"),
    ("station: {table_height: .inf}", "field 'station.table_height': must be a finite"),
    ("station: {time_step: 0.5}", "field 'station.time_step': must be <= 0.01"),
    ("station: {cameras: [{name: c, width: 0, height: 10}]}", "positive number of pixels"),
    ("station: {cameras: [{name: c, width: 100000, height: 64}]}", "limit of 4096 px"),
    ("station: {cameras: [{name: c, focal: !FocalLength {x: -5.0}}]}", "focal.x': must be > 0"),
    ("station: {cameras: [{name: c, X_PB: {translation: [.nan, 0, 1]}}]}",
     "X_PB.translation': must be finite"),
    ("station: {objects: [{name: o, shape: arch, pose: [0.6, .nan, 0]}]}",
     "field 'station.objects[0].pose': must be finite"),
    ("station: {objects: [{name: o, shape: arch, height: -1}]}", "objects[0].height"),
]


@pytest.mark.parametrize("text, message", BAD_FILES, ids=[b[0][:30] for b in BAD_FILES])
def test_bad_files_are_one_line_naming_the_field(tmp_path, defaults, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text + "\n")
    with pytest.raises(ScenarioError) as err:
        load_layered(Example, defaults=defaults, files=[path])
    assert message in str(err.value) and str(path) in str(err.value)
    assert "\n" not in str(err.value)


BAD_OVERRIDES = [
    ("items[5].pose=[1,1,1]", "out of range"),
    ("nothing=1", "field 'nothing' is unknown"),
    ("count=abc", "expected an integer"),
    ("items[0].pose=abc", "expected a list"),
    ("no_equals_sign", "expected key=value"),
    ("gain=[1, 2", "not valid YAML"),
]


@pytest.mark.parametrize("text, message", BAD_OVERRIDES)
def test_bad_overrides(defaults, text, message):
    with pytest.raises(ScenarioError, match=message.replace("[", r"\[")):
        load_layered(Example, defaults=defaults, overrides=[text])


def test_files_that_are_not_scenarios(tmp_path, defaults):
    with pytest.raises(ScenarioError, match="is a directory"):
        load_layered(Example, defaults=defaults, files=[tmp_path])
    with pytest.raises(ScenarioError, match="not found"):
        load_layered(Example, defaults=defaults, files=[tmp_path / "missing.yaml"])
    empty = tmp_path / "empty.yaml"
    empty.write_text("  \n")
    with pytest.raises(ScenarioError, match="empty"):
        load_layered(Example, defaults=defaults, files=[empty])


def test_parse_and_apply_override(defaults):
    assert parse_override("items[1].pose=[0.6, 0, 0]") == (["items", 1, "pose"], [0.6, 0, 0])
    changed = apply_override(defaults, "items[1].name=z")
    assert changed.items[1].name == "z" and defaults.items[1].name == "b"


def test_simple_polygon_check():
    square = [[0, 0], [1, 0], [1, 1], [0, 1]]
    assert check_simple_polygon(square, "f", "outline").shape == (4, 2)
    with pytest.raises(ScenarioError, match="not a simple polygon"):
        check_simple_polygon([[0, 0], [2, 2], [2, 0], [0, 1]], "f", "outline")
    with pytest.raises(ScenarioError, match="no area"):
        check_simple_polygon([[0, 0], [1, 0], [2, 0]], "f", "outline")
    with pytest.raises(ScenarioError, match="finite"):
        check_simple_polygon([[0, 0], [1, np.nan], [1, 1]], "f", "outline")
