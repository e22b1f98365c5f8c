"""WindowedCamera: only the tracker's window rendered, with the camera's own pixels there."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from kiel_drake.behaviors.spanner import load_spanner_scenario
from kiel_drake.behaviors.spanner.checks import true_projection
from kiel_drake.behaviors.spanner.demonstration import demo_stops
from kiel_drake.behaviors.spanner.loop import WINDOW
from kiel_drake.behaviors.spanner.scene import (
    HANDLE_WIDTH,
    PATCH,
    reference_point_world,
    station_with,
)
from kiel_drake.robot.station import build_station, station_plant
from kiel_drake.systems.camera import rgba_to_grey
from kiel_drake.systems.window_camera import WindowedCamera, window_rectangle
from kiel_drake.vision import gripper_tracker as gt

FILL = (26, 26, 26, 255)


def test_the_rectangle_holds_the_window_and_the_principal_point():
    centre = (255.5, 255.5)
    # a window around the principal point: just the window
    assert window_rectangle(250.2, 260.7, 10, 512, 512, centre) == (240, 250, 261, 271)
    # far from it: grown to hold the principal point (Drake's CameraInfo needs it inside)
    assert window_rectangle(450.0, 60.0, 10, 512, 512, centre) == (255, 50, 461, 256)
    # clipped to the image, and the whole image without a point
    assert window_rectangle(505.0, 3.0, 10, 512, 512, centre) == (255, 0, 512, 256)
    assert window_rectangle(float("nan"), 3.0, 10, 512, 512, centre) == (0, 0, 512, 512)


@pytest.fixture(scope="module")
def windowed():
    """The spanner's station with the gripper on the handle in the left camera's view and
    a WindowedCamera on that camera."""
    scenario = load_spanner_scenario()
    pose = scenario.demonstration.pose
    station_scenario = station_with(scenario.station, spanner=pose)
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", build_station(station_scenario))
    window = builder.AddNamedSystem("window", WindowedCamera(
        station.GetSubsystemByName("rgbd_sensor_left"), half_size=WINDOW,
        background_rgba=FILL))
    builder.Connect(station.GetOutputPort("query_object"), window.GetInputPort("query_object"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant = station_plant(station)
    plant_context = plant.GetMyMutableContextFromRoot(context)
    q = demo_stops(pose, np.radians([4.0]), np.asarray(station_scenario.q0, float))[0]
    plant.SetPositions(plant_context, plant.GetModelInstanceByName("rx90"), q)
    plant.SetPositions(plant_context, plant.GetModelInstanceByName("gripper"),
                       [0.5 * HANDLE_WIDTH] * 2)
    truth = true_projection(station_scenario, reference_point_world(q))[0, 0]  # left
    full = station.GetOutputPort("left.rgba").Eval(
        station.GetMyContextFromRoot(context)).data.copy()
    return diagram, context, window, full, truth


def _render(diagram, context, window, look_at):
    window.GetInputPort("look_at").FixValue(window.GetMyMutableContextFromRoot(context),
                                            np.asarray(look_at, float))
    return window.get_output_port().Eval(window.GetMyContextFromRoot(context)).data.copy()


def test_the_window_has_the_cameras_pixels_and_the_background_elsewhere(windowed):
    diagram, context, window, full, truth = windowed
    image = _render(diagram, context, window, truth)
    u0, v0, u1, v1 = window.rectangle(truth)
    assert u0 <= truth[0] - WINDOW and truth[0] + WINDOW < u1
    assert (u1 - u0) * (v1 - v0) < 0.25 * full.shape[0] * full.shape[1]
    inside = np.abs(image[v0:v1, u0:u1].astype(int) - full[v0:v1, u0:u1].astype(int)).max(2)
    # the camera's own pixels, but for a few where a triangle's edge crosses a pixel centre
    # (the shifted projection differs in its last bits; measured 12-20 of 45,000 a window)
    assert (inside > 0).mean() < 1e-3
    outside = np.ones(full.shape[:2], bool)
    outside[v0:v1, u0:u1] = False
    assert (image[outside] == FILL).all()
    # without a point: the whole image, as the RgbdSensor renders it
    assert np.array_equal(_render(diagram, context, window, [np.nan, np.nan]), full)


def test_the_tracker_finds_the_same_point_in_the_window(windowed):
    diagram, context, window, full, truth = windowed
    image = _render(diagram, context, window, truth)
    points = []
    for rgba in (full, image):
        grey = rgba_to_grey(rgba)
        tracker = gt.GripperTracker.from_image(grey, np.rint(truth) + 1.0, PATCH, grasped=True)
        result = tracker.update(grey)
        assert result.found and not result.lost
        points.append(result.point)
    assert np.linalg.norm(points[0] - truth) < 1.0
    assert np.linalg.norm(points[1] - points[0]) < 0.01


def test_bad_arguments_are_refused(windowed):
    diagram, *_ = windowed
    with pytest.raises(TypeError, match="RgbdSensor"):
        WindowedCamera(diagram, half_size=10, background_rgba=FILL)
    sensor = diagram.GetSubsystemByName("station").GetSubsystemByName("rgbd_sensor_left")
    with pytest.raises(ValueError, match="half_size"):
        WindowedCamera(sensor, half_size=0, background_rgba=FILL)
    with pytest.raises(ValueError, match="background_rgba"):
        WindowedCamera(sensor, half_size=10, background_rgba=(0, 0, 300, 0))
