"""The chapter-2 loop's systems under camera faults (issue 18): the Snake waits for a good
frame, survives salt and pepper, a refused contour never moves the arm; CameraFaults keeps
its seed in the Context."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from kiel_drake.benchmarks.snake import arch_scene
from kiel_drake.robot.station import load_scenario
from kiel_drake.systems.boundary import BoundaryFollower
from kiel_drake.systems.camera import CameraFaults, FaultSpec
from kiel_drake.systems.snake import Snake
from kiel_drake.vision.metrics import hausdorff, mean_distance
from kiel_drake.vision.plane import fit_plane_calibration

PERIOD = 0.1


class Frames(LeafSystem):
    """Frame k = floor(t / PERIOD): the scene with fresh sensor noise (σ 2), or black for
    the frames in ``black``."""

    def __init__(self, image: np.ndarray, black: tuple[int, ...] = ()) -> None:
        super().__init__()
        self._image, self._black = image, set(black)
        self.DeclareAbstractOutputPort(
            "grey_image", lambda: AbstractValue.Make(np.zeros((1, 1), np.uint8)), self._calc)

    def frame(self, k: int) -> np.ndarray:
        if k in self._black:
            return np.zeros_like(self._image)
        noise = np.random.default_rng(k).normal(0.0, 2.0, self._image.shape)
        return np.clip(np.rint(self._image + noise), 0, 255).astype(np.uint8)

    def _calc(self, context, output) -> None:
        output.set_value(self.frame(int(np.floor(context.get_time() / PERIOD + 1e-9))))


@pytest.fixture(scope="module")
def scene():
    return arch_scene(seed=0)


def _snake_loop(scene, *, black=(), faults: FaultSpec | None = None, **snake_options):
    builder = DiagramBuilder()
    frames = builder.AddSystem(Frames(scene.image, black))
    image = frames.get_output_port()
    stage = None
    if faults is not None:
        stage = builder.AddSystem(CameraFaults(faults, period=PERIOD))
        builder.Connect(image, stage.GetInputPort("grey_image"))
        image = stage.GetOutputPort("grey_image")
    snake = builder.AddNamedSystem("snake", Snake(
        scene.initial_points, rule="combined", iterations_per_update=60, period=PERIOD,
        **snake_options))
    builder.Connect(image, snake.get_input_port(0))
    return builder, frames, stage, snake


def test_the_snake_waits_for_a_good_frame(scene):
    """Frame 0 only becomes the reference, frame 1 is black: the snake starts on frame 2."""
    builder, frames, _, snake = _snake_loop(scene, black=(1,), frame_gate={})
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    Simulator(diagram, context).AdvanceTo(0.25)
    state = snake.get_snake_state(snake.GetMyContextFromRoot(context))
    assert len(state.skipped) == 2
    assert state.skipped[0].startswith("first frame") and state.skipped[1].startswith("blank")
    assert np.array_equal(state.image, frames.frame(2))
    # without the gate the snake would have worked on frame 0
    builder, frames, _, plain = _snake_loop(scene, black=(1,))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    Simulator(diagram, context).AdvanceTo(0.05)
    assert np.array_equal(plain.get_snake_state(plain.GetMyContextFromRoot(context)).image,
                          frames.frame(0))


def test_the_snake_under_faults_finds_the_arch(scene):
    """Dropped frames and 3 % salt and pepper on every frame: the boundary within the
    bounds of the clean image."""
    spec = FaultSpec(drop=0.3, saltpepper=0.03)
    builder, _, stage, snake = _snake_loop(scene, faults=spec, frame_gate={})
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    stage.set_seed(stage.GetMyMutableContextFromRoot(context), 4)
    Simulator(diagram, context).AdvanceTo(8.0)
    state = snake.get_snake_state(snake.GetMyContextFromRoot(context))
    assert state.result is not None and state.result.found and state.result.converged
    assert mean_distance(state.result.points, scene.truth) < 1.0
    assert hausdorff(state.result.points, scene.truth) < 3.0
    # the same faults without the gate: the snake starts on the raw first frame
    builder, _, stage, raw = _snake_loop(scene, faults=spec)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    stage.set_seed(stage.GetMyMutableContextFromRoot(context), 4)
    Simulator(diagram, context).AdvanceTo(0.05)
    image = raw.get_snake_state(raw.GetMyContextFromRoot(context)).image
    assert np.mean((image == 0) | (image == 255)) > 0.02  # it would work on the impulses


def test_camera_faults_seed_lives_in_the_context():
    image = np.full((40, 40), 120, np.uint8)
    image[10:30, 10:30] = 220
    spec = FaultSpec(drop=0.5)

    def dropped(seed):
        builder = DiagramBuilder()
        frames = builder.AddSystem(Frames(image))
        stage = builder.AddSystem(CameraFaults(spec, period=PERIOD))
        builder.Connect(frames.get_output_port(), stage.GetInputPort("grey_image"))
        diagram = builder.Build()
        context = diagram.CreateDefaultContext()
        if seed is not None:
            stage.set_seed(stage.GetMyMutableContextFromRoot(context), seed)
        simulator = Simulator(diagram, context)
        out = []
        for k in range(16):
            simulator.AdvanceTo(k * PERIOD + 0.05)
            frame = stage.GetOutputPort("grey_image").Eval(stage.GetMyContextFromRoot(context))
            out.append(bool(frame.max() == 0))
        return out

    assert dropped(None) == dropped(0)  # the constructor's seed is the default
    assert dropped(7) == dropped(7) and dropped(7) != dropped(8)
    with pytest.raises(ValueError, match="seed"):
        CameraFaults(spec, period=PERIOD).set_seed(
            CameraFaults(spec, period=PERIOD).CreateDefaultContext(), -1)


def test_a_refused_contour_never_moves_the_arm(scene):
    """The loop's own check refuses the snake's contour: the follower declares failure at
    once and the arm stays home for the whole run."""
    image = np.array([[u, v] for u in (60.0, 256.0, 450.0) for v in (60.0, 256.0, 450.0)])
    table = np.c_[0.6 + (image[:, 0] - 255.5) * 1e-3, -(image[:, 1] - 255.5) * 1e-3]
    calibration = fit_plane_calibration(image, table)
    q0 = np.asarray(load_scenario().q0, float)
    calls = []

    def refuse(image, result, rule, start):
        calls.append(rule)
        return (9.0, 9.0), "the contour disagrees with the segmented object (test)"

    builder, _, _, snake = _snake_loop(scene, frame_gate={}, verify=refuse)
    follower = builder.AddSystem(BoundaryFollower(calibration, q0, plane_z=0.015))
    builder.Connect(snake.GetOutputPort("contour"), follower.GetInputPort("contour"))
    builder.Connect(snake.GetOutputPort("converged"), follower.GetInputPort("converged"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    simulator = Simulator(diagram, context)
    follower_context = follower.GetMyContextFromRoot(context)
    commands = []
    for t in np.arange(0.5, 10.0, 0.5):
        simulator.AdvanceTo(t)
        commands.append(follower.GetOutputPort("rx90.position").Eval(follower_context).copy())
    state = snake.get_snake_state(snake.GetMyContextFromRoot(context))
    assert calls == ["combined"] and state.result.found  # found, then refused by the check
    assert state.refused.startswith("the contour disagrees")
    assert snake.GetOutputPort("converged").Eval(snake.GetMyContextFromRoot(context))[0] == 0
    assert follower.GetOutputPort("status").Eval(follower_context).phase == "failed"
    assert all(np.array_equal(q, q0) for q in commands)
