"""FrameMonitor: dropped, frozen and brightness-jump frames are flagged, in the Context."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from kiel_drake.systems.frames import FrameMonitor


def _frame(level: int = 0, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    image = np.full((64, 64), 90, np.uint8)
    image[20:40, 20:40] = 220
    noise = rng.integers(-2, 3, image.shape)
    return np.clip(image.astype(int) + noise + level, 0, 255).astype(np.uint8)


def _verdicts(frames, check_frozen=False):
    monitor = FrameMonitor(period=0.1, offset=0.03, check_frozen=check_frozen)
    context = monitor.CreateDefaultContext()
    simulator = Simulator(monitor, context)
    out = []
    for k, frame in enumerate(frames):
        monitor.get_input_port(0).FixValue(context, frame)
        simulator.AdvanceTo(0.1 * k + 0.05)
        out.append(bool(monitor.GetOutputPort("frame_ok").Eval(context)))
    return out, monitor, context


def test_black_frozen_and_brightness_jump_are_flagged():
    good = _frame(seed=1)
    frames = [good, np.zeros_like(good), _frame(seed=2), _frame(seed=2),
              (_frame(seed=3) * 0.6).astype(np.uint8), _frame(seed=4)]
    verdicts, monitor, context = _verdicts(frames, check_frozen=True)
    assert verdicts == [True, False, True, False, False, True]
    check = monitor.GetOutputPort("frame_check").Eval(context)
    assert check.plausible


def test_a_noise_free_camera_may_repeat_a_frame_and_a_reset_context_starts_afresh():
    good = _frame(seed=1)
    verdicts, monitor, context = _verdicts([good, good, good])
    assert verdicts == [True, True, True]
    monitor.SetDefaultContext(context)
    assert monitor.state_of(context).last_good is None
    assert not monitor.GetOutputPort("frame_ok").Eval(context)


class _CountingCamera(LeafSystem):
    """A camera whose frames change with the clock and that counts its renderings."""

    def __init__(self) -> None:
        super().__init__()
        self.renders = 0
        self.DeclareAbstractOutputPort("grey_image",
                                       lambda: AbstractValue.Make(np.zeros((1, 1), np.uint8)),
                                       self._calc, prerequisites_of_calc={self.time_ticket()})

    def _calc(self, context, output) -> None:
        self.renders += 1
        output.set_value(_frame(seed=int(round(10 * context.get_time()))))


def test_unwatched_frames_are_not_looked_at_and_not_plausible():
    builder = DiagramBuilder()
    camera = builder.AddSystem(_CountingCamera())
    monitor = builder.AddSystem(FrameMonitor(period=0.1, offset=0.03))
    builder.Connect(camera.get_output_port(), monitor.get_input_port(0))
    builder.ExportInput(monitor.GetInputPort("watch"), "watch")
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    monitor_context = monitor.GetMyContextFromRoot(context)
    verdicts, lasts, looked = [], [], []
    assert not monitor.GetOutputPort("looked").Eval(monitor_context)  # nothing yet
    for k, watch in enumerate([True, False, False, True, False]):
        diagram.get_input_port(0).FixValue(context, watch)
        simulator.AdvanceTo(0.1 * k + 0.05)
        verdicts.append(bool(monitor.GetOutputPort("frame_ok").Eval(monitor_context)))
        looked.append(bool(monitor.GetOutputPort("looked").Eval(monitor_context)))
        lasts.append(monitor.state_of(monitor_context).last_good)
    assert verdicts == [True, False, False, True, False]
    assert looked == [True, False, False, True, False]
    assert camera.renders == 2  # the two watched frames only
    assert monitor.state_of(monitor_context).check.reason == "not watched"
    # the last good frame is kept
    assert np.array_equal(lasts[1], lasts[0]) and np.array_equal(lasts[4], lasts[3])
    assert not np.array_equal(lasts[0], lasts[3])
