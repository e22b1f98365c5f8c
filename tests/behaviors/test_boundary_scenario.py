"""The boundary scenario: defaults, layering, an example file, random scenes, and bad
scenarios refused in one line naming the field, before any simulation."""

from pathlib import Path

import numpy as np
import pytest

from kiel_drake.behaviors.boundary import (
    load_boundary_scenario,
    random_scene,
    scene_parameters,
    scene_problem,
)
from kiel_drake.behaviors.boundary.layout import smallest_gap
from kiel_drake.cli import main
from kiel_drake.planning.polygons import points_in_polygon
from kiel_drake.robot.station import ScenarioError

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "boundary_bracket.yaml"


@pytest.fixture(scope="module")
def scenario():
    return load_boundary_scenario()


def test_defaults_hold_the_old_scenes(scenario):
    assert [s.name for s in scenario.scenes] == ["arch", "assembly"]
    arch, assembly = scenario.scenes
    assert arch.rule == "combined" and assembly.rule == "length"
    assert arch.objects[0].pose == [0.60, 0.0, 0.25]
    assert len(assembly.objects) == 3
    # the truth: the arch's own outline (8 vertices, not convex); the assembly's hull
    assert arch.truth().shape == (8, 2)
    hull = assembly.truth()
    assert len(hull) > 3
    for obj in assembly.objects:  # every object inside (or on) the hull
        assert np.all(points_in_polygon(obj.placed() * 0.999 + 0.001 * obj.placed().mean(0),
                                        hull))
    assert smallest_gap(assembly.objects) == pytest.approx(0.022, abs=0.001)
    assert scenario.follower.height == 0.010 and scenario.camera.noise_std == 2.0
    assert len(scenario.calibration.positions) == 9


def test_overrides_and_an_example_file_layer_over_the_defaults():
    scenario = load_boundary_scenario(overrides=["follower.height=0.02",
                                                 "scenes[0].objects[0].pose=[0.58, 0.01, 0.3]"])
    assert scenario.follower.height == 0.02
    assert scenario.scenes[0].objects[0].pose == [0.58, 0.01, 0.3]
    example = load_boundary_scenario(EXAMPLE)
    assert [s.name for s in example.scenes] == ["bracket", "disc_and_bar"]
    assert example.scenes[0].objects[0].shape == "l_bracket"
    assert example.scenes[1].objects[1].outline  # given by its vertices
    assert example.snake.threshold == 20.0  # the rest from the defaults


def _bad_file(tmp_path, text):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    return path


_ONE = ("scenes:\n- name: s\n  rule: {rule}\n  selection: {{x: [0.48, 0.72], y: [-0.12, 0.12]}}"
        "\n  objects:\n{objects}\n")


@pytest.mark.parametrize("text, field, reason", [
    ("scenes:\n- name: s\n  colour: red\n", "scenes[0].colour", "unknown"),
    ("follower: {height: high}\n", "follower.height", "expected a number"),
    (_ONE.format(rule="combined", objects="  - {name: z, outline: [[0, 0], [0.05, 0.05], "
                 "[0.05, 0], [0, 0.05]], pose: [0.6, 0, 0]}"),
     "scenes[0].objects[0].outline", "not a simple polygon"),
    (_ONE.format(rule="length", objects="  - {name: a, shape: arch, pose: [0.6, 0, 0]}\n"
                 "  - {name: b, shape: screw_nut, pose: [0.62, 0.0, 0]}"),
     "scenes[0].objects[1].pose", "overlaps"),
    (_ONE.format(rule="combined", objects="  - {name: a, shape: arch, pose: [0.88, 0, 0]}"),
     "scenes[0].objects[0].pose", "out of the overhead camera's view"),
    (_ONE.format(rule="combined", objects="  - {name: a, shape: arch, pose: [0.45, 0, 0]}"),
     "scenes[0].selection", "does not contain 'a'"),
    (_ONE.format(rule="combined", objects="  - {name: a, shape: arch, pose: [0.6, 0, 0]}\n"
                 "  - {name: b, shape: screw_nut, pose: [0.6, 0.09, 0]}"),
     "scenes[0].rule", "needs 'length'"),
    (_ONE.format(rule="combined", objects="  - {name: a, shape: arch, height: 0.03, "
                 "pose: [0.6, 0, 0]}"), "scenes[0].objects[0].height", "calibrated plane"),
    (_ONE.format(rule="combined", objects="  - {name: a, shape: hexagon, pose: [0.6, 0, 0]}"),
     "scenes[0].objects[0].shape", "unknown shape"),
    ("random: {count: [2, 1]}\n", "random.count", "low <= high"),
    ("camera: {salt_pepper: 0.7}\n", "camera.salt_pepper", "[0, 0.5)"),
])
def test_bad_scenarios_are_refused_in_one_line(tmp_path, text, field, reason):
    with pytest.raises(ScenarioError) as err:
        load_boundary_scenario(_bad_file(tmp_path, text))
    message = str(err.value)
    assert f"field '{field}'" in message and reason in message, message
    assert "bad.yaml" in message and len(message.splitlines()) == 1


def test_a_selection_out_of_reach_is_refused(tmp_path):
    # the camera and the scene moved 1.35 m out: in view, but beyond the arm's reach
    far = ("station:\n  cameras:\n  - name: overhead\n    width: 512\n    height: 512\n"
           "    focal: !FocalLength {x: 940.0, y: 940.0}\n    renderer_name: vtk\n"
           "    X_PB:\n      translation: [1.35, 0.0, 1.1]\n"
           "      rotation: !Rpy {deg: [180.0, 0.0, 0.0]}\n"
           "calibration:\n  positions: [[1.25, -0.1, 0], [1.45, -0.1, 0], [1.45, 0.1, 0], "
           "[1.25, 0.1, 0]]\n"
           "scenes:\n- name: far\n  selection: {x: [1.23, 1.47], y: [-0.12, 0.12]}\n"
           "  objects:\n  - {name: a, shape: arch, pose: [1.35, 0, 0]}\n")
    with pytest.raises(ScenarioError, match=r"field 'scenes\[0\].selection': out of reach"):
        load_boundary_scenario(_bad_file(tmp_path, far))


def test_the_command_line_refuses_a_bad_scenario_before_any_work(tmp_path, capsys):
    # the command line's main in this process (the installed command runs as a process in
    # tests/test_cli.py and tests/evaluation/test_evaluation_ray.py)
    bad = _bad_file(tmp_path, _ONE.format(rule="combined", objects="  - {name: a, shape: arch, "
                                          "pose: [0.88, 0, 0]}"))
    out = tmp_path / "out"
    code = main(["run", "boundary", "--scenario", str(bad), "--out", str(out)])
    stderr = capsys.readouterr().err
    assert code == 2, stderr
    assert "field 'scenes[0].objects[0].pose'" in stderr
    assert "Traceback" not in stderr and len(stderr.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("seed", [100, 101, 102, 103, 104, 105])
def test_random_scenes_are_valid_and_a_function_of_the_seed(scenario, seed):
    scene = random_scene(scenario, seed)
    again = random_scene(scenario, seed)
    assert [o.pose for o in scene.objects] == [o.pose for o in again.objects]
    assert scene_problem(scene, station=scenario.station, calibration=scenario.calibration,
                         follower=scenario.follower) is None
    r = scenario.random
    assert r.count[0] <= len(scene.objects) <= r.count[1]
    assert scene.rule == (r.rule if len(scene.objects) == 1 else "length")
    params = scene_parameters(scene, scenario)
    if len(scene.objects) > 1:
        assert r.gap[0] - 1e-3 <= params["gap_mm"] / 1000 <= r.gap[1] + 1e-3
    else:
        assert np.isnan(params["gap_mm"])
    assert 0 <= params["nadir_mm"] < 300


def test_random_ranges_without_a_valid_scene_are_refused(scenario):
    import copy

    tight = copy.deepcopy(scenario)
    tight.random.shapes, tight.random.count = ["arch"], [1, 1]
    tight.random.x = [0.86, 0.87]  # the centre in view, the arch (and its margin) not
    with pytest.raises(ScenarioError, match="no valid scene"):
        random_scene(tight, 1)


def test_evaluate_refuses_a_bad_override_before_any_work(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["evaluate", "boundary", "--set", "random.shapes=[arch, teapot]", "--out",
                 str(out)])
    stderr = capsys.readouterr().err
    assert code == 2, stderr
    assert "field 'random.shapes[1]': unknown shape 'teapot'" in stderr
    assert len(stderr.strip().splitlines()) == 1 and not out.exists()
