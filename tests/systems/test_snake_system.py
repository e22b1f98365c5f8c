"""The Snake LeafSystem (§2.3–2.4) built alone and in a diagram, advanced by a Simulator."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource

from kiel_drake.benchmarks.snake import arch_scene, draw_polygons
from kiel_drake.systems.snake import Snake
from kiel_drake.vision.metrics import mean_distance
from kiel_drake.vision.snake import combined_snake, initial_points_border, polygon_length
from kiel_drake.vision.snake import snake as snake_function


@pytest.fixture(scope="module")
def scene():
    return arch_scene(seed=0)


def _contour(system, context):
    return system.GetOutputPort("contour").Eval(context)


def _converged(system, context):
    return float(system.GetOutputPort("converged").Eval(context)[0])


def test_ports(scene):
    system = Snake(scene.initial_points)
    assert system.num_input_ports() == 1 and system.num_output_ports() == 2
    assert system.get_input_port(0).get_name() == "grey_image"
    assert system.GetOutputPort("contour") is not None
    assert system.GetOutputPort("converged").size() == 1
    assert system.rule == "combined" and system.period == pytest.approx(0.1)


def test_contour_shrinks_update_by_update(scene):
    system = Snake(scene.initial_points, rule="length", iterations_per_update=10, period=0.05)
    context = system.CreateDefaultContext()
    system.get_input_port(0).FixValue(context, scene.image)
    # before the first update the contour is the initial polygon
    assert np.allclose(_contour(system, context), scene.initial_points)
    assert _converged(system, context) == 0.0
    simulator = Simulator(system, context)
    lengths = []
    for k in range(1, 6):
        simulator.AdvanceTo(0.05 * k + 1e-9)
        lengths.append(polygon_length(_contour(system, context)))
    assert all(b < a for a, b in zip(lengths, lengths[1:], strict=False))
    assert lengths[-1] < 0.8 * polygon_length(scene.initial_points)
    state = system.get_snake_state(context)
    assert state.stepper is not None and state.stepper.iteration == 10 * 6


def test_runs_to_convergence_and_matches_the_function(scene):
    system = Snake(scene.initial_points, rule="combined", iterations_per_update=40, period=0.1)
    context = system.CreateDefaultContext()
    system.get_input_port(0).FixValue(context, scene.image)
    simulator = Simulator(system, context)
    simulator.AdvanceTo(1.5)
    assert _converged(system, context) == 1.0
    contour = _contour(system, context)
    assert mean_distance(contour, scene.truth) <= 1.0
    reference = combined_snake(scene.image, scene.initial_points)
    assert np.allclose(contour, reference.points)
    # further updates change nothing
    simulator.AdvanceTo(2.0)
    assert np.allclose(_contour(system, context), contour)


def test_in_a_diagram_fed_by_a_source(scene):
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantValueSource(AbstractValue.Make(scene.image)))
    snake = builder.AddSystem(Snake(scene.initial_points, rule="length", iterations_per_update=25))
    builder.Connect(source.get_output_port(0), snake.get_input_port(0))
    builder.ExportOutput(snake.GetOutputPort("contour"), "contour")
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.35)
    contour = diagram.GetOutputPort("contour").Eval(simulator.get_context())
    assert contour.shape[1] == 2
    assert polygon_length(contour) < 0.7 * polygon_length(scene.initial_points)


def test_no_object_gives_empty_contour():
    image = draw_polygons([], fluctuation=5.0)
    system = Snake(initial_points_border(image.shape, 20, 5), rule="length")
    context = system.CreateDefaultContext()
    system.get_input_port(0).FixValue(context, image)
    Simulator(system, context).AdvanceTo(0.25)
    assert _contour(system, context).shape == (0, 2)
    assert _converged(system, context) == 0.0
    assert not system.get_snake_state(context).result.found


def test_unconnected_input_waits(scene):
    system = Snake(scene.initial_points)
    context = system.CreateDefaultContext()
    Simulator(system, context).AdvanceTo(0.3)
    assert system.get_snake_state(context).stepper is None
    assert np.allclose(_contour(system, context), scene.initial_points)


def test_bad_image_at_update_raises(scene):
    system = Snake(scene.initial_points)
    context = system.CreateDefaultContext()
    system.get_input_port(0).FixValue(context, np.zeros((512, 512, 3), np.uint8))
    with pytest.raises(ValueError, match="grey"):
        Simulator(system, context).AdvanceTo(0.15)


def test_bad_parameters(scene):
    pts = scene.initial_points
    with pytest.raises(ValueError, match="at least 3"):
        Snake(pts[:2])
    with pytest.raises(ValueError, match="rule"):
        Snake(pts, rule="kass")
    with pytest.raises(ValueError, match="iterations_per_update"):
        Snake(pts, iterations_per_update=0)
    with pytest.raises(ValueError, match="period"):
        Snake(pts, period=-1.0)
    with pytest.raises(TypeError, match="unexpected"):
        Snake(pts, rule="length", spacing=5.0)
    with pytest.raises(ValueError, match="threshold"):
        Snake(pts, threshold=-3)


def _run_diagram(diagram, context, until):
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    outputs = []
    for t in np.linspace(0.1, until, 6):
        simulator.AdvanceTo(t)
        outputs.append(diagram.GetOutputPort("contour").Eval(context).copy())
    return outputs


def _snake_diagram(scene, **kwargs):
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantValueSource(AbstractValue.Make(scene.image)))
    snake = builder.AddNamedSystem("snake", Snake(scene.initial_points, **kwargs))
    builder.Connect(source.get_output_port(0), snake.get_input_port(0))
    builder.ExportOutput(snake.GetOutputPort("contour"), "contour")
    return builder.Build(), snake


def test_state_lives_in_the_context(scene):
    """Two fresh contexts, and one context reset with SetDefaultContext, give the same
    contours update after update: nothing the updates change is kept in the system."""
    diagram, _ = _snake_diagram(scene, rule="combined", iterations_per_update=60)
    first = _run_diagram(diagram, diagram.CreateDefaultContext(), 1.2)
    context = diagram.CreateDefaultContext()
    second = _run_diagram(diagram, context, 1.2)
    diagram.SetDefaultContext(context)
    context.SetTime(0.0)
    third = _run_diagram(diagram, context, 1.2)
    for a, b, c in zip(first, second, third, strict=True):
        assert np.array_equal(a, b) and np.array_equal(a, c)
    assert not np.array_equal(first[0], first[-1])  # it did move


def test_set_start_changes_only_that_context(scene):
    diagram, snake = _snake_diagram(scene, rule="combined", iterations_per_update=40)
    default = diagram.CreateDefaultContext()
    moved = diagram.CreateDefaultContext()
    # a start 10 px further out, with the length rule
    centre = scene.initial_points.mean(axis=0)
    wider = centre + 1.1 * (scene.initial_points - centre)
    snake_context = snake.GetMyMutableContextFromRoot(moved)
    snake.set_start(snake_context, wider, "length")
    assert snake.get_start(snake_context).rule == "length"
    assert np.allclose(diagram.GetOutputPort("contour").Eval(moved), wider)
    assert np.allclose(diagram.GetOutputPort("contour").Eval(default), scene.initial_points)
    Simulator(diagram, moved).AdvanceTo(3.0)
    state = snake.get_snake_state(snake_context)
    assert state.result is not None and state.result.rule == "length"
    assert np.array_equal(state.image, scene.image)  # the frame it worked on
    reference = snake_function(scene.image, wider, rule="length")
    assert np.allclose(diagram.GetOutputPort("contour").Eval(moved), reference.points)
    diagram.SetDefaultContext(moved)  # back to the constructor's start
    assert snake.get_start(snake_context).rule == "combined"
    assert np.allclose(diagram.GetOutputPort("contour").Eval(moved), scene.initial_points)


def test_set_start_checks_its_arguments(scene):
    system = Snake(scene.initial_points, rule="combined", spacing=4.0)
    context = system.CreateDefaultContext()
    with pytest.raises(ValueError, match="rule"):
        system.set_start(context, scene.initial_points, "kass")
    with pytest.raises(ValueError, match="at least 3"):
        system.set_start(context, scene.initial_points[:2])
    # the combined rule's own parameters are left out for a single rule
    system.set_start(context, scene.initial_points, "area")
    system.get_input_port(0).FixValue(context, scene.image)
    Simulator(system, context).AdvanceTo(0.25)
    assert system.get_snake_state(context).stepper is not None
