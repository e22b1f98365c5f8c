"""GreyCamera noise as a pure function of (seed, frame) and the CameraFaults stage (issue 18).

Both keep nothing in ``self`` that a run changes: the same diagram run from two fresh
contexts, and again in one context after ``SetDefaultContext``, gives identical frames.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantValueSource
from pydrake.systems.sensors import ImageRgba8U

from kiel_drake.systems.camera import CameraFaults, FaultSpec, GreyCamera, ImageRecorder

PERIOD = 0.1


def _rgba(h=48, w=64):
    image = ImageRgba8U(w, h)
    data = np.zeros((h, w, 4), np.uint8)
    data[..., :3] = 110
    data[..., 3] = 255
    data[10:30, 20:40, :3] = 220
    image.mutable_data[:] = data
    return image


class SteppingScene(LeafSystem):
    """A camera stand-in whose picture changes every frame (like a camera's ZOH output):
    frame k shows grey level 20 + 7 k (mod 200) with a bright square."""

    def __init__(self, period: float = PERIOD, shape=(32, 40)):
        super().__init__()
        self._shape = shape
        self._count = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._tick)
        self.DeclareAbstractOutputPort(
            "grey_image", lambda: AbstractValue.Make(np.zeros((1, 1), np.uint8)), self._calc,
            prerequisites_of_calc={self.discrete_state_ticket(self._count)})

    def _tick(self, context, state):
        state.get_mutable_vector(self._count).SetAtIndex(
            0, context.get_discrete_state(self._count).GetAtIndex(0) + 1)

    def _calc(self, context, output):
        k = int(context.get_discrete_state(self._count).GetAtIndex(0))
        image = np.full(self._shape, 20 + (7 * k) % 200, np.uint8)
        image[5:15, 5:15] = 250
        output.set_value(image)


def _camera_diagram(spec: FaultSpec | None, times, *, seed=3):
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantValueSource(AbstractValue.Make(_rgba())))
    grey = builder.AddSystem(GreyCamera(noise_std=5.0, salt_pepper=0.02, seed=seed,
                                        frame_period=PERIOD))
    builder.Connect(source.get_output_port(), grey.get_input_port())
    last = grey.get_output_port()
    if spec is not None:
        faults = builder.AddSystem(CameraFaults(spec, period=PERIOD, seed=seed))
        builder.Connect(last, faults.GetInputPort("grey_image"))
        last = faults.GetOutputPort("grey_image")
    recorder = builder.AddSystem(ImageRecorder(times, period=PERIOD, offset=PERIOD / 2))
    builder.Connect(last, recorder.get_input_port())
    return builder.Build(), recorder


def _run(diagram, recorder, context, until):
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(until)
    return [image for _, image in recorder.get_output_port().Eval(
        recorder.GetMyContextFromRoot(context))]


@pytest.mark.parametrize("spec", [None, FaultSpec(drop=0.2, freeze=0.2, brightness=-0.1,
                                                  noise=4, burst=0.2, saltpepper=0.01)],
                         ids=["grey camera", "grey camera + faults"])
def test_two_fresh_contexts_and_a_reset_context_give_identical_frames(spec):
    times = [PERIOD * k for k in range(12)]
    diagram, recorder = _camera_diagram(spec, times)
    first = _run(diagram, recorder, diagram.CreateDefaultContext(), 1.3)
    context = diagram.CreateDefaultContext()
    second = _run(diagram, recorder, context, 1.3)
    diagram.SetDefaultContext(context)
    context.SetTime(0.0)
    third = _run(diagram, recorder, context, 1.3)
    assert len(first) == len(second) == len(third) == 12
    for a, b, c in zip(first, second, third, strict=True):
        assert np.array_equal(a, b) and np.array_equal(a, c)
    # the noise is fresh in every frame (else "identical" would be trivially true)
    assert sum(not np.array_equal(first[k], first[k + 1]) for k in range(11)) >= 8


def test_grey_camera_noise_is_fixed_within_a_frame_and_new_in_the_next():
    camera = GreyCamera(noise_std=6.0, seed=1, frame_period=PERIOD)
    context = camera.CreateDefaultContext()
    camera.get_input_port().FixValue(context, AbstractValue.Make(_rgba()))
    frames = []
    for t in (0.10, 0.13, 0.199, 0.20):
        context.SetTime(t)
        frames.append(camera.get_output_port().Eval(context).copy())
    assert np.array_equal(frames[0], frames[1]) and np.array_equal(frames[0], frames[2])
    assert not np.array_equal(frames[2], frames[3])
    other = GreyCamera(noise_std=6.0, seed=2, frame_period=PERIOD)
    other_context = other.CreateDefaultContext()
    other.get_input_port().FixValue(other_context, AbstractValue.Make(_rgba()))
    other_context.SetTime(0.10)
    assert not np.array_equal(other.get_output_port().Eval(other_context), frames[0])


def test_grey_camera_convert_without_a_diagram_is_a_function_of_the_picture():
    camera = GreyCamera(noise_std=4.0, seed=0)
    rgba = np.asarray(_rgba().data).copy()
    a, b = camera.convert(rgba), camera.convert(rgba)
    assert np.array_equal(a, b)  # same picture, same noise, however often it is called
    rgba[0, 0, 0] += 1
    assert not np.array_equal(camera.convert(rgba)[20:], a[20:])  # another picture
    assert not np.array_equal(camera.convert(rgba, frame=1), camera.convert(rgba, frame=2))
    with pytest.raises(ValueError, match="seed"):
        GreyCamera(seed=-1)
    with pytest.raises(ValueError, match="frame_period"):
        GreyCamera(frame_period=0.0)


# --------------------------------------------------------------------------- CameraFaults
def _fault_frames(spec: FaultSpec, n: int, *, seed=0, shape=(32, 40)):
    """Run SteppingScene → CameraFaults for n frames; (input, output, faults) per frame,
    sampled in the middle of each frame."""
    builder = DiagramBuilder()
    scene = builder.AddSystem(SteppingScene(shape=shape))
    faults = builder.AddSystem(CameraFaults(spec, period=PERIOD, seed=seed))
    builder.Connect(scene.get_output_port(), faults.GetInputPort("grey_image"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    simulator = Simulator(diagram, context)
    fc = faults.GetMyContextFromRoot(context)
    sc = scene.GetMyContextFromRoot(context)
    rows = []
    for k in range(n):
        simulator.AdvanceTo((k + 0.5) * PERIOD)
        rows.append((scene.get_output_port().Eval(sc).copy(),
                     faults.GetOutputPort("grey_image").Eval(fc).copy(),
                     faults.GetOutputPort("faults").Eval(fc)))
    return rows


def test_no_faults_passes_frames_through():
    for image, out, info in _fault_frames(FaultSpec(), 5):
        assert np.array_equal(image, out) and info.clean


def test_dropped_frames_are_black_at_the_requested_rate():
    rows = _fault_frames(FaultSpec(drop=0.3), 120)
    dropped = [info.dropped for _, _, info in rows]
    assert 0.2 < np.mean(dropped) < 0.4
    for image, out, info in rows:
        assert np.array_equal(out, np.zeros_like(image) if info.dropped else image)


def test_frozen_frames_repeat_the_previous_output_while_the_scene_changes():
    rows = _fault_frames(FaultSpec(freeze=0.3), 80)
    frozen = [info.frozen for _, _, info in rows]
    assert 0.2 < np.mean(frozen) < 0.45 and not frozen[0]  # nothing to repeat at frame 0
    for k, (image, out, info) in enumerate(rows):
        if info.frozen:
            assert np.array_equal(out, rows[k - 1][1])
            assert not np.array_equal(out, image)  # the scene moved on: visibly stale
        else:
            assert np.array_equal(out, image)


def test_brightness_change_scales_every_grey_level():
    for image, out, _ in _fault_frames(FaultSpec(brightness=-0.25), 3):
        assert np.array_equal(out, np.rint(image * 0.75).astype(np.uint8))
    for image, out, _ in _fault_frames(FaultSpec(brightness=0.5), 3):
        assert np.array_equal(out, np.clip(np.rint(image * 1.5), 0, 255).astype(np.uint8))


def test_gaussian_noise_has_the_requested_sigma_and_changes_every_frame():
    rows = _fault_frames(FaultSpec(noise=8.0), 4, shape=(96, 96))
    residual = [out.astype(float) - image for image, out, _ in rows]
    for r in residual:
        inside = r[20:, 20:]  # away from the bright square (no clipping at 255)
        assert 7.5 < inside.std() < 8.5 and abs(inside.mean()) < 0.5
    assert not np.array_equal(residual[1], residual[2])


def test_noise_bursts_last_their_frames_and_have_their_sigma():
    spec = FaultSpec(burst=0.15, burst_noise=30.0, burst_frames=3)
    rows = _fault_frames(spec, 100, shape=(64, 64))
    flags = [info.burst for _, _, info in rows]
    assert 10 <= sum(flags) <= 60
    runs, length = [], 0
    for flag in [*flags, False]:
        if flag:
            length += 1
        elif length:
            runs.append(length)
            length = 0
    # bursts of 3 frames (back to back: 6, 9); the first and last runs may be cut by the
    # ends of the sampled frames (the sample at 0.05 s already shows frame 1)
    inner = runs[1:-1] if flags[0] else runs[:-1]
    assert len(inner) >= 3 and all(r % 3 == 0 for r in inner), runs
    for image, out, info in rows:
        spread = (out.astype(float) - image)[20:50, 20:50].std()
        assert (24 < spread < 36) if info.burst else spread == 0.0


def test_salt_and_pepper_hits_the_requested_fraction():
    rows = _fault_frames(FaultSpec(saltpepper=0.03), 3, shape=(128, 128))
    for image, out, _ in rows:
        changed = out != image
        assert 0.025 < changed.mean() < 0.035
        assert set(np.unique(out[changed])) <= {0, 255}
        assert 0.4 < (out[changed] == 0).mean() < 0.6


def test_same_seed_same_faults_other_seed_other_faults():
    spec = FaultSpec(drop=0.3, freeze=0.2, noise=3)
    a = [info for _, _, info in _fault_frames(spec, 30, seed=5)]
    b = [info for _, _, info in _fault_frames(spec, 30, seed=5)]
    c = [info for _, _, info in _fault_frames(spec, 30, seed=6)]
    assert a == b and a != c


def test_camera_faults_argument_errors():
    with pytest.raises(TypeError, match="FaultSpec"):
        CameraFaults({"drop": 0.1}, period=0.1)
    with pytest.raises(ValueError, match="period"):
        CameraFaults(FaultSpec(), period=0.0)
    with pytest.raises(ValueError, match="offset"):
        CameraFaults(FaultSpec(), period=0.1, offset=-1.0)
    with pytest.raises(ValueError, match="seed"):
        CameraFaults(FaultSpec(), period=0.1, seed=-3)


class _CountingScene(SteppingScene):
    def __init__(self):
        super().__init__()
        self.renders = 0

    def _calc(self, context, output):
        self.renders += 1
        super()._calc(context, output)


def test_frames_nobody_looked_at_are_not_kept_and_faults_stay_those_of_the_frame():
    """With ``watch`` (a FrameMonitor's ``looked``) False for a frame, CameraFaults neither
    renders nor keeps it: the next frame cannot freeze; every other fault of frame k is
    the same as without ``watch``."""
    spec = FaultSpec(freeze=0.4, drop=0.1, brightness=-0.1)
    plain = _fault_frames(spec, 40, seed=5)
    builder = DiagramBuilder()
    scene = builder.AddSystem(_CountingScene())
    faults = builder.AddSystem(CameraFaults(spec, period=PERIOD, seed=5))
    builder.Connect(scene.get_output_port(), faults.GetInputPort("grey_image"))
    builder.ExportInput(faults.GetInputPort("watch"), "watch")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    simulator = Simulator(diagram, context)
    fc = faults.GetMyContextFromRoot(context)
    looked = [k % 4 in (0, 1) for k in range(40)]  # frames 0, 1, 4, 5, ... looked at
    rows = []
    for k in range(40):
        # the update at the end of frame k-1 asks whether frame k-1 was looked at
        diagram.get_input_port(0).FixValue(context, looked[k - 1] if k else True)
        simulator.AdvanceTo((k + 0.5) * PERIOD)
        info = faults.GetOutputPort("faults").Eval(fc)
        out = faults.GetOutputPort("grey_image").Eval(fc).copy() if looked[k] else None
        rows.append((out, info))
    assert scene.renders <= sum(looked) + 1
    for k, ((out, info), (_, _, plain_info)) in enumerate(zip(rows, plain, strict=True)):
        assert (info.frame, info.dropped) == (plain_info.frame, plain_info.dropped)
        if k and not looked[k - 1]:
            assert not info.frozen  # nothing a consumer saw to repeat
        elif info.frozen and looked[k]:
            assert np.array_equal(out, rows[k - 1][0])  # the frame looked at before
    assert any(info.frozen for _, info in rows)
