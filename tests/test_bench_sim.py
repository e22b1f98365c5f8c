"""The profile breakdown of ``kiel-drake bench sim`` on a small closed loop."""

import cProfile
import pstats

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from kiel_drake.benchmarks.sim import profile_breakdown, run
from kiel_drake.robot.station import build_station
from kiel_drake.systems.camera import GreyCamera


class ImageReader(LeafSystem):
    """Looks at the grey image every 0.1 s (as the vision systems do) and keeps its mean."""

    def __init__(self):
        super().__init__()
        self.DeclareAbstractInputPort("grey_image", AbstractValue.Make(np.zeros((1, 1), np.uint8)))
        self._mean = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(0.1, 0.05, self._update)

    def _update(self, context, state) -> None:
        state.get_mutable_vector(self._mean).SetAtIndex(
            0, float(self.get_input_port(0).Eval(context).mean()))


def test_breakdown_counts_every_render_and_adds_up(small_table_scenario):
    builder = DiagramBuilder()
    station = builder.AddSystem(build_station(small_table_scenario))
    grey = builder.AddSystem(GreyCamera())
    reader = builder.AddSystem(ImageReader())
    builder.Connect(station.GetOutputPort("overhead.rgba"), grey.get_input_port())
    builder.Connect(grey.get_output_port(), reader.get_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    q0 = np.asarray(small_table_scenario.q0)
    station.GetInputPort("rx90.position").FixValue(station.GetMyContextFromRoot(context), q0)
    station.GetInputPort("gripper.position").FixValue(station.GetMyContextFromRoot(context),
                                                      [0.05])
    simulator = Simulator(diagram, context)
    profiler = cProfile.Profile()
    profiler.enable()
    simulator.AdvanceTo(0.5)
    profiler.disable()
    parts = profile_breakdown(pstats.Stats(profiler))
    # reads at 0.05, 0.15, ..., 0.45 s; nothing else renders (no LCM publisher)
    assert parts["frames"] == 5
    assert parts["render_s"] > 0 and parts["sim_wall_s"] > 0
    total = parts["physics_s"] + parts["render_s"] + parts["vision_s"] + parts["python_s"]
    assert abs(total - parts["sim_wall_s"]) < 1e-6 * max(1.0, parts["sim_wall_s"])
    names = [name for name, _, _ in parts["callbacks"]]
    assert "test_bench_sim.ImageReader._update" in names
    reads = dict((name, calls) for name, calls, _ in parts["callbacks"])
    assert reads["test_bench_sim.ImageReader._update"] == 5


def test_unknown_scene_is_a_clear_error():
    import pytest

    with pytest.raises(ValueError, match=r"unknown scene.*known: pick_place, .*fridge"):
        run(["nowhere"])
