"""Scenario editing on typed directives: the station builds from every edited scenario."""

import numpy as np
import pytest

from kiel_drake.robot.scenario_edit import (
    model_names,
    scaled_cameras,
    with_free_body_pose,
    with_model,
    with_objects,
    with_weld_pose,
    without_model,
)
from kiel_drake.robot.station import (
    SceneObject,
    build_station,
    default_scenario_path,
    load_scenario,
    station_plant,
)


@pytest.fixture(scope="module")
def spanner():
    """The chapter-3 station (no spanner since the spanner package places it) with the
    spanner welded where the scenario used to have it."""
    station = load_scenario(default_scenario_path("spanner"))
    return with_model(station, "spanner", "package://kiel_drake/scenes/spanner.sdf",
                      weld_frame="post", translation=[0.55, 0.0, 0.0], rpy_deg=[0, 0, -45])


def test_scaled_cameras_keep_the_view_and_leave_the_original(spanner):
    small = scaled_cameras(spanner, 128)
    assert [c.width for c in small.cameras] == [128, 128]
    assert small.cameras[0].focal.x == pytest.approx(spanner.cameras[0].focal.x / 4)
    assert spanner.cameras[0].width == 512
    only_left = scaled_cameras(spanner, 64, names=["left"])
    assert [c.width for c in only_left.cameras] == [64, 512]
    with pytest.raises(ValueError, match="no camera"):
        scaled_cameras(spanner, 64, names=["middle"])
    with pytest.raises(ValueError, match="positive"):
        scaled_cameras(spanner, 0)


def test_move_remove_and_add_models(spanner):
    assert model_names(spanner) == ["table", "spanner"]
    empty = without_model(spanner, "spanner")
    assert model_names(empty) == ["table"]
    assert not any(d.add_weld is not None and d.add_weld.child.startswith("spanner::")
                   for d in empty.directives)
    moved = with_model(empty, "spanner", "package://kiel_drake/scenes/spanner.sdf",
                       weld_frame="post", translation=[0.5, 0.05, 0.0], rpy_deg=[0, 0, -30])
    weld = [d.add_weld for d in moved.directives if d.add_weld is not None][-1]
    assert weld.child == "spanner::post" and np.allclose(weld.X_PC.translation, [0.5, 0.05, 0])
    box = with_model(moved, "box", "package://kiel_drake/scenes/obstacle_box.sdf",
                     free_body="box", translation=[0.6, 0.0, 0.2])
    station = build_station(scaled_cameras(box, 32))
    plant = station_plant(station)
    assert plant.GetBodyByName("box").is_floating_base_body()
    with pytest.raises(ValueError, match="no model 'nothing'"):
        without_model(spanner, "nothing")
    with pytest.raises(ValueError, match="exactly one"):
        with_model(spanner, "x", "package://kiel_drake/scenes/obstacle_box.sdf")
    with pytest.raises(ValueError, match="finite"):
        with_model(spanner, "x", "package://kiel_drake/scenes/obstacle_box.sdf",
                   weld_frame="box", translation=[np.nan, 0, 0])


def test_weld_and_free_body_poses():
    box = "package://kiel_drake/scenes/obstacle_box.sdf"
    fridge = with_model(load_scenario(default_scenario_path("refrigerator")), "block", box,
                        weld_frame="box", translation=[0.80, 0.15, 0.32])
    moved = with_weld_pose(fridge, "block::box", [0.81, 0.12, 0.32])
    weld = [d.add_weld for d in moved.directives
            if d.add_weld is not None and d.add_weld.child == "block::box"][0]
    assert np.allclose(weld.X_PC.translation, [0.81, 0.12, 0.32])
    loose = with_model(moved, "loose", box, free_body="box", translation=[0.9, 0.0, 0.32])
    goal = with_free_body_pose(loose, "loose", "box", [0.85, 0.02, 0.3165])
    pose = [d.add_model.default_free_body_pose["box"] for d in goal.directives
            if d.add_model is not None and d.add_model.name == "loose"][0]
    assert np.allclose(pose.translation, [0.85, 0.02, 0.3165]) and pose.base_frame == "world"
    with pytest.raises(ValueError, match="no weld"):
        with_weld_pose(fridge, "nothing::body", [0, 0, 0])


def test_with_objects_replaces_the_table_objects():
    table = load_scenario()
    block = SceneObject(name="block", shape="triangle_block", pose=[0.6, 0.0, 0.0])
    edited = with_objects(table, [block])
    assert [o.name for o in edited.objects] == ["block"] and table.objects == []
