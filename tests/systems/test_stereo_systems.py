"""GripperTracker / StereoReconstructor systems on rendered stereo images (§3.3-3.4)."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator

from kiel_drake.behaviors.spanner import StopRenderer, load_spanner_scenario
from kiel_drake.behaviors.spanner.checks import true_projection
from kiel_drake.behaviors.spanner.demonstration import demo_stops
from kiel_drake.behaviors.spanner.scene import HANDLE_WIDTH, reference_point_world, station_with
from kiel_drake.systems.stereo import GripperTracker, StereoReconstructor
from kiel_drake.vision.stereo import StereoCalibration, calibrate_dlt


@pytest.fixture(scope="module")
def rendered():
    scenario = load_spanner_scenario()
    pose = scenario.demonstration.pose
    station = station_with(scenario.station, spanner=pose)
    renderer = StopRenderer(station)
    angles = np.radians([0.0, 3.0, 6.0])
    qs = demo_stops(pose, angles, np.asarray(station.q0, float))
    pairs = [renderer.render(q, HANDLE_WIDTH, float(a)) for q, a in zip(qs, angles, strict=True)]
    truth = [true_projection(station, reference_point_world(q))[0, :2] for q in qs]
    away = renderer.render(np.asarray(station.q0, float), 0.06, 0.0)  # out of view
    return station, pairs, truth, away


def _fix(system, context, pair):
    for k, name in enumerate(("left_image", "right_image")):
        system.GetInputPort(name).FixValue(context, AbstractValue.Make(pair[k]))


def test_tracker_system_follows_the_rendered_gripper_and_reports_lost(rendered):
    _, pairs, truth, away = rendered
    initial = np.rint(truth[0]) + 1.0  # a rough mark
    tracker = GripperTracker(initial, period=0.1, grasped=True)
    ctx = tracker.CreateDefaultContext()
    sim = Simulator(tracker, ctx)
    for k, pair in enumerate(pairs):
        _fix(tracker, ctx, pair)
        sim.AdvanceTo(0.1 * k + 0.01)
        pts = tracker.GetOutputPort("image_points").Eval(ctx).reshape(2, 2)
        assert tracker.GetOutputPort("found").Eval(ctx) == pytest.approx([1.0, 1.0])
        assert tracker.GetOutputPort("lost").Eval(ctx) == pytest.approx([0.0, 0.0])
        assert np.linalg.norm(pts - truth[k], axis=1).max() < 2.0
    last = pts.copy()
    _fix(tracker, ctx, away)
    sim.AdvanceTo(0.1 * len(pairs) + 0.01)
    assert tracker.GetOutputPort("lost").Eval(ctx) == pytest.approx([1.0, 1.0])
    assert tracker.GetOutputPort("found").Eval(ctx) == pytest.approx([0.0, 0.0])
    # the last good position, not a wrong point
    assert tracker.GetOutputPort("image_points").Eval(ctx).reshape(2, 2) == pytest.approx(last)


def test_tracker_starts_where_the_context_says(rendered):
    """The initial points are a Context parameter: one system, two episodes."""
    _, pairs, truth, _ = rendered
    tracker = GripperTracker(np.full((2, 2), 30.0), period=0.1, grasped=True)
    ctx = tracker.CreateDefaultContext()
    tracker.set_initial_points(ctx, np.rint(truth[0]))
    assert tracker.GetOutputPort("image_points").Eval(ctx) == pytest.approx(
        np.rint(truth[0]).ravel())
    sim = Simulator(tracker, ctx)
    _fix(tracker, ctx, pairs[0])
    sim.AdvanceTo(0.01)
    found = tracker.GetOutputPort("image_points").Eval(ctx).reshape(2, 2)
    assert np.linalg.norm(found - truth[0], axis=1).max() < 1.0
    tracker.SetDefaultContext(ctx)  # back to the constructor's start, no tracker state
    assert tracker.GetOutputPort("image_points").Eval(ctx) == pytest.approx(np.full(4, 30.0))
    with pytest.raises(ValueError, match="initial_points"):
        tracker.set_initial_points(ctx, [1.0, 2.0])


def test_tracker_rejects_bad_arguments():
    with pytest.raises(ValueError):
        GripperTracker(np.zeros(4))
    with pytest.raises(ValueError):
        GripperTracker(np.zeros((2, 2)), period=0.0)


def _true_cameras(scenario, n=20, seed=0):
    rng = np.random.default_rng(seed)
    world = rng.uniform([0.55, -0.12, 0.06], [0.75, 0.2, 0.16], (n, 3))
    img = true_projection(scenario, world)[:, :2]
    return world, img


def test_reconstructor_triangulates(rendered):
    scenario = rendered[0]
    world, img = _true_cameras(scenario)
    cal = StereoCalibration.from_correspondences(world, img[:, 0], img[:, 1])
    assert cal.reprojection_rms < 1e-6
    rec = StereoReconstructor(cal)
    ctx = rec.CreateDefaultContext()
    target = np.array([0.66, 0.03, 0.1])
    x = true_projection(scenario, target)[0, :2]
    rec.get_input_port().FixValue(ctx, x.ravel())
    assert rec.get_output_port().Eval(ctx) == pytest.approx(target, abs=1e-6)
    rec.get_input_port().FixValue(ctx, np.full(4, np.nan))
    assert np.all(np.isnan(rec.get_output_port().Eval(ctx)))
    with pytest.raises(TypeError):
        StereoReconstructor("P1 P2")


def test_calibration_bad_input(rendered):
    scenario = rendered[0]
    world, img = _true_cameras(scenario)
    with pytest.raises(ValueError, match="6"):
        StereoCalibration.from_correspondences(world[:5], img[:5, 0], img[:5, 1])
    flat = world.copy()
    flat[:, 2] = 0.1  # coplanar
    img_flat = true_projection(scenario, flat)[:, :2]
    with pytest.raises(ValueError, match="coplanar|degenerate"):
        calibrate_dlt(flat, img_flat[:, 0])


def test_tracker_gate_gives_no_measurement_for_a_refused_frame(rendered):
    """With a frame gate a black or frozen frame is not tracked: image_points is NaN (the
    attractor holds), the tracker keeps its state, the next good pair is tracked again."""
    _, pairs, truth, _ = rendered
    initial = np.rint(truth[0]) + 1.0
    tracker = GripperTracker(initial, period=0.1, grasped=True, start_time=0.3,
                             frame_gate={})
    ctx = tracker.CreateDefaultContext()
    sim = Simulator(tracker, ctx)
    # primed before the start on the first pair (the reference of the gate)
    _fix(tracker, ctx, pairs[0])
    sim.AdvanceTo(0.25)
    assert tracker.GetOutputPort("track_state").Eval(ctx).gates[0].reference is not None
    sequence = [pairs[1], tuple(np.zeros_like(p) for p in pairs[1]), pairs[1], pairs[2]]
    points, fresh = [], []
    for k, pair in enumerate(sequence):
        _fix(tracker, ctx, tuple(p.copy() for p in pair))
        sim.AdvanceTo(0.3 + 0.1 * k + 0.01)
        points.append(tracker.GetOutputPort("image_points").Eval(ctx).copy())
        fresh.append(tracker.GetOutputPort("track_state").Eval(ctx).fresh.copy())
    assert np.all(np.isfinite(points[0])) and fresh[0].all()
    assert np.all(np.isnan(points[1])) and not fresh[1].any()  # black: refused
    assert np.all(np.isnan(points[2])) and not fresh[2].any()  # same as before: frozen
    assert np.linalg.norm(points[3].reshape(2, 2) - truth[2], axis=1).max() < 2.0
    assert list(tracker.GetOutputPort("track_state").Eval(ctx).skipped) == [2, 2]
