"""GraspedObjectDetector on a scripted gripper signal (no rendering)."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from kiel_drake.systems.arrange import GraspedObjectDetector


def _run(samples: list[tuple[float, float, float]], until: float):
    """Feed (time, opening, rate) knots as gripper.state; arm joints = time in joint 0."""
    times = np.array([s[0] for s in samples])
    values = np.array([[s[1], s[2]] for s in samples]).T
    builder = DiagramBuilder()
    detector = builder.AddSystem(GraspedObjectDetector())
    gripper = builder.AddSystem(TrajectorySource(
        PiecewisePolynomial.ZeroOrderHold(times, values)))
    clock = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(
        [0.0, 100.0], np.vstack([[0.0, 100.0], np.zeros((11, 2))]))))
    builder.Connect(gripper.get_output_port(), detector.GetInputPort("gripper.state"))
    builder.Connect(clock.get_output_port(), detector.GetInputPort("rx90.state"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    image = np.zeros((64, 64), np.uint8)
    detector.GetInputPort("grey_image").FixValue(detector.GetMyContextFromRoot(context), image)
    Simulator(diagram, context).AdvanceTo(until)
    return detector.GetOutputPort("grasp_record").Eval(detector.GetMyContextFromRoot(context))


def test_grasp_and_slow_release_are_noted_and_a_rebound_is_not_a_new_grasp():
    record = _run([
        (0.0, 0.075, 0.0),
        (1.0, 0.070, -0.05),   # closing for 0.8 s
        (1.8, 0.030, 0.0),     # holding
        (3.0, 0.031, 0.004),   # the release opens slowly (width + 10 mm in 1 s)
        (3.5, 0.040, 0.0),
        (4.0, 0.060, 0.1),     # opens fully once lifted ...
        (4.3, 0.075, -0.02),   # ... and rebounds at the stop for one update
        (4.4, 0.075, 0.0),
        (9.0, 0.075, 0.0),
    ], until=5.0)
    assert len(record.images) == 2
    assert 1.0 < record.times[0] < 1.3  # the closing was seen (two updates below -speed)
    assert record.q_grasp is not None and 1.0 < record.q_grasp[0] < 1.3
    assert record.q_release is not None and 3.0 < record.q_release[0] < 3.3
    assert not record.closing


def test_no_closing_no_record():
    record = _run([(0.0, 0.075, 0.0), (0.5, 0.075, -0.02), (0.6, 0.075, 0.0),
                   (9.0, 0.075, 0.0)], until=2.0)
    assert record.images == [] and record.q_grasp is None


def _sequencer_check(record):
    from kiel_drake.robot.station import load_scenario
    from kiel_drake.systems.arrange import Arrangement, TaskSequencer

    q0 = np.asarray(load_scenario().q0)
    sequencer = TaskSequencer(q0, grasp_height=0.013, opening=0.075)
    context = sequencer.CreateDefaultContext()
    arrangement = Arrangement(True, "restoring", pick=(0.6, 0.1, 0.0), place=(0.6, -0.1, 0.0),
                              grasp_width=0.030, grasped_index=0)
    sequencer.GetInputPort("arrangement").FixValue(context, arrangement)
    sequencer.GetInputPort("grasp_record").FixValue(context, record)
    simulator = Simulator(sequencer, context)
    simulator.AdvanceTo(0.5)
    status = sequencer.GetOutputPort("status").Eval(context)
    assert status.phase == "execute"
    simulator.AdvanceTo(status.t0 + status.plan.marks["closing"] + 1.3)
    return sequencer.GetOutputPort("status").Eval(context)


def test_hidden_gripper_grasp_is_checked_by_the_finger_opening():
    from kiel_drake.systems.arrange import GraspRecord

    seen = [np.zeros((8, 8), np.uint8)] * 2  # two closing images, no motion in them
    held = _sequencer_check(GraspRecord(closing=True, opening=0.0293, images=seen))
    assert held.grasp_checked and held.grasp_ok and held.grasp_checked_by == "fingers"
    assert "confirms the 30.0 mm wide object" in held.message
    empty = _sequencer_check(GraspRecord(closing=True, opening=0.0201, images=seen))
    assert empty.grasp_checked and not empty.grasp_ok
    assert "did not stop on an object of the planned width (20.1 mm)" in empty.message


def _sequencer(frame_ok=None):
    from kiel_drake.robot.station import load_scenario
    from kiel_drake.systems.arrange import Arrangement, GraspRecord, TaskSequencer

    q0 = np.asarray(load_scenario().q0)
    sequencer = TaskSequencer(q0, grasp_height=0.013, opening=0.075)
    context = sequencer.CreateDefaultContext()
    arrangement = Arrangement(True, "restoring", pick=(0.6, 0.1, 0.0), place=(0.6, -0.1, 0.0),
                              grasp_width=0.030, grasped_index=0)
    sequencer.GetInputPort("arrangement").FixValue(context, arrangement)
    seen = [np.zeros((8, 8), np.uint8)] * 2  # two closing images, no motion in them
    sequencer.GetInputPort("grasp_record").FixValue(
        context, GraspRecord(closing=True, opening=0.020, images=seen))
    if frame_ok is not None:
        sequencer.GetInputPort("frame_ok").FixValue(context, frame_ok)
    return sequencer, context, Simulator(sequencer, context)


def test_the_look_waits_for_a_plausible_frame():
    sequencer, context, simulator = _sequencer(frame_ok=False)
    simulator.AdvanceTo(1.0)
    status = sequencer.GetOutputPort("status").Eval(context)
    assert status.phase == "settle" and status.skipped_frames >= 5
    sequencer.GetInputPort("frame_ok").FixValue(context, True)
    simulator.AdvanceTo(1.2)
    assert sequencer.GetOutputPort("status").Eval(context).phase == "execute"
    # no good frame for longer than the limit: nothing is done
    sequencer, context, simulator = _sequencer(frame_ok=False)
    simulator.AdvanceTo(4.0)
    status = sequencer.GetOutputPort("status").Eval(context)
    assert status.phase == "idle" and "no plausible camera frame" in status.message
    assert not status.declared_success


def test_a_declared_failure_stops_the_arm():
    sequencer, context, simulator = _sequencer()
    simulator.AdvanceTo(0.5)
    status = sequencer.GetOutputPort("status").Eval(context)
    simulator.AdvanceTo(status.t0 + status.plan.marks["closing"] + 1.3)
    status = sequencer.GetOutputPort("status").Eval(context)
    # the fingers closed to 20 mm on a 30 mm object: nothing held
    assert status.grasp_checked and status.grasp_ok is False
    assert status.phase == "stopped" and "declared failure" in status.message
    held = sequencer.GetOutputPort("rx90.position").Eval(context).copy()
    simulator.AdvanceTo(status.t0 + status.plan.duration + 1.0)
    assert np.allclose(sequencer.GetOutputPort("rx90.position").Eval(context), held)
    assert not status.declared_success


def test_model_symmetry_from_the_seen_polygon():
    from kiel_drake.systems.arrange import model_symmetry

    rng = np.random.default_rng(0)
    angles = np.arange(6) * np.pi / 3 + 0.2
    hexagon = 30 * np.c_[np.cos(angles), np.sin(angles)] + [200, 150]
    assert model_symmetry(hexagon + rng.normal(0, 0.3, hexagon.shape)) == 6
    rectangle = np.array([[0, 0], [60, 0], [60, 20], [0, 20]], float)
    assert model_symmetry(rectangle) == 2
    triangle = np.array([[0, 0], [80, 0], [0, 60]], float)
    assert model_symmetry(triangle) == 1


@pytest.mark.parametrize("seed", range(6))
def test_a_small_nut_is_six_fold_though_its_corners_scatter_by_a_pixel(seed):
    """A 15 px hexagon whose fitted corners are off by up to ~1 px (a modelled nut's came
    out 0.076 of its radius from 6-fold, and was taken for 2-fold)."""
    from kiel_drake.systems.arrange import model_symmetry

    rng = np.random.default_rng(seed)
    angles = np.arange(6) * np.pi / 3 + rng.uniform(0, np.pi)
    hexagon = 15 * np.c_[np.cos(angles), np.sin(angles)] + [255, 255]
    noisy = hexagon + rng.uniform(-0.55, 0.55, hexagon.shape)
    assert model_symmetry(noisy) == 6
    # A part as small whose corners are 3 px off the hexagon's is not taken for 6-fold.
    bent = hexagon.copy()
    bent[0] += 3.0 * (hexagon[0] - [255, 255]) / 15
    assert model_symmetry(bent) == 1


def test_the_camera_is_wanted_at_the_look_the_grasp_check_and_the_look_afterwards():
    from kiel_drake.systems.arrange import GraspRecord

    sequencer, context, simulator = _sequencer()
    record = sequencer.GetInputPort("grasp_record")
    record.FixValue(context, GraspRecord())  # the detector has seen nothing yet

    def wanted():
        return sequencer.GetOutputPort("camera_wanted").Eval(context)

    assert wanted()  # settling, before the look
    simulator.AdvanceTo(0.5)
    status = sequencer.GetOutputPort("status").Eval(context)
    assert status.phase == "execute" and not wanted()  # on the way to the object
    closing = status.t0 + status.plan.marks["closing"]
    simulator.AdvanceTo(closing - 0.35)
    assert not wanted()
    simulator.AdvanceTo(closing - 0.25)
    assert wanted()  # for the detector's two images
    simulator.AdvanceTo(closing + 0.5)
    assert wanted()
    seen = [np.zeros((8, 8), np.uint8)] * 2
    record.FixValue(context, GraspRecord(closing=True, opening=0.020, images=seen))
    assert not wanted()  # it holds them: nothing to look at until the grasp check
    simulator.AdvanceTo(closing + 1.15)
    assert not sequencer.GetOutputPort("status").Eval(context).grasp_checked
    simulator.AdvanceTo(closing + 1.3)
    status = sequencer.GetOutputPort("status").Eval(context)
    assert status.phase == "stopped" and not wanted()  # a declared failure: nothing to see


def test_after_a_good_grasp_check_the_camera_is_not_wanted_until_the_look_afterwards():
    from kiel_drake.systems.arrange import GraspRecord

    sequencer, context, simulator = _sequencer()
    seen = [np.zeros((8, 8), np.uint8)] * 2
    sequencer.GetInputPort("grasp_record").FixValue(
        context, GraspRecord(closing=True, opening=0.0293, images=seen))
    simulator.AdvanceTo(0.5)
    status = sequencer.GetOutputPort("status").Eval(context)
    simulator.AdvanceTo(status.t0 + status.plan.marks["closing"] + 1.3)
    status = sequencer.GetOutputPort("status").Eval(context)
    assert status.phase == "execute" and status.grasp_ok
    assert not sequencer.GetOutputPort("camera_wanted").Eval(context)


def test_camera_wanted_within_looks_ahead_to_the_grasp_and_the_plan_end():
    """What the arrangement loop asks between its 50 ms steps to keep the render engine:
    the window of ``camera_wanted`` a horizon ahead, and the end of the plan (entering
    ``verify`` evaluates the relation check, which reads a frame)."""
    from kiel_drake.systems.arrange import GraspRecord

    sequencer, context, simulator = _sequencer()
    record = sequencer.GetInputPort("grasp_record")
    record.FixValue(context, GraspRecord())
    assert sequencer.camera_wanted_within(context, 0.07)  # settling
    simulator.AdvanceTo(0.5)
    status = sequencer.GetOutputPort("status").Eval(context)
    closing = status.t0 + status.plan.marks["closing"]
    simulator.AdvanceTo(closing - 0.4)
    assert not sequencer.camera_wanted_within(context, 0.07)
    assert sequencer.camera_wanted_within(context, 0.12)  # wanted from closing - 0.3
    assert not sequencer.GetOutputPort("camera_wanted").Eval(context)  # not yet now
    seen = [np.zeros((8, 8), np.uint8)] * 2
    record.FixValue(context, GraspRecord(closing=True, opening=0.0293, images=seen))
    simulator.AdvanceTo(closing + 1.3)  # the grasp checked good: nothing to see
    assert not sequencer.camera_wanted_within(context, 0.07)
    end = status.t0 + status.plan.duration
    simulator.AdvanceTo(end - 0.1)
    assert sequencer.GetOutputPort("status").Eval(context).phase == "execute"
    assert not sequencer.GetOutputPort("camera_wanted").Eval(context)
    assert not sequencer.camera_wanted_within(context, 0.07)
    assert sequencer.camera_wanted_within(context, 0.12)  # the plan's end within it
