"""ObjectExtractor and Recogniser LeafSystems, each built and evaluated alone."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import DiagramBuilder

from kiel_drake.benchmarks.recognition import GroundTruth, render_scene
from kiel_drake.systems.recognition import ObjectExtractor, Recogniser
from kiel_drake.vision.contours import FlatObject, extract_objects
from kiel_drake.vision.recognition import ModelLibrary, Recognition, model_from_object

TRUTHS = [
    GroundTruth("arch", (150.0, 150.0), 0.6, 1.0),
    GroundTruth("screw_nut", (380.0, 380.0), -0.4, 1.0),
    GroundTruth("l_bracket", (380.0, 140.0), 2.0, 1.0),
]


@pytest.fixture(scope="module")
def image() -> np.ndarray:
    return render_scene(TRUTHS, rng=np.random.default_rng(21))


@pytest.fixture(scope="module")
def library() -> ModelLibrary:
    rng = np.random.default_rng(22)
    lib = ModelLibrary()
    for name in ("arch", "screw_nut"):
        img = render_scene([GroundTruth(name, (256.0, 256.0), 0.0)], rng=rng)
        lib.add(model_from_object(name, extract_objects(img)[0]))
    return lib


def test_object_extractor_alone(image):
    system = ObjectExtractor(min_area=50.0)
    assert system.get_input_port(0).get_name() == "grey_image"
    assert system.get_output_port(0).get_name() == "objects"
    context = system.CreateDefaultContext()
    system.get_input_port(0).FixValue(context, AbstractValue.Make(image))
    objects = system.get_output_port(0).Eval(context)
    assert len(objects) == 3
    assert all(isinstance(o, FlatObject) for o in objects)


def test_object_extractor_empty_image_gives_empty_list():
    system = ObjectExtractor()
    context = system.CreateDefaultContext()
    system.GetInputPort("grey_image").FixValue(
        context, AbstractValue.Make(np.full((64, 64), 255, np.uint8))
    )
    assert system.GetOutputPort("objects").Eval(context) == []


def test_object_extractor_rejects_bad_image_and_parameters():
    with pytest.raises(ValueError, match="polarity"):
        ObjectExtractor(polarity="sideways")
    system = ObjectExtractor()
    context = system.CreateDefaultContext()
    system.get_input_port(0).FixValue(context, AbstractValue.Make(np.zeros((8, 8), float)))
    with pytest.raises(ValueError, match="uint8"):
        system.get_output_port(0).Eval(context)


def test_recogniser_alone(image, library):
    objects = extract_objects(image)
    system = Recogniser(library)
    assert system.get_input_port(0).get_name() == "objects"
    assert system.get_output_port(0).get_name() == "recognitions"
    context = system.CreateDefaultContext()
    system.get_input_port(0).FixValue(context, AbstractValue.Make(objects))
    recs = system.get_output_port(0).Eval(context)
    assert len(recs) == 3 and all(isinstance(r, Recognition) for r in recs)
    by_model = {r.model: r for r in recs}
    assert set(by_model) == {"arch", "screw_nut", None}
    assert abs(np.degrees(by_model["arch"].rotation - 0.6)) < 0.5
    assert np.hypot(*(by_model["arch"].centroid - TRUTHS[0].centroid)) < 0.5


def test_recogniser_with_empty_library_and_no_objects():
    system = Recogniser(ModelLibrary())
    context = system.CreateDefaultContext()
    system.get_input_port(0).FixValue(context, AbstractValue.Make([]))
    assert system.get_output_port(0).Eval(context) == []
    with pytest.raises(TypeError, match="library"):
        Recogniser("models.json")
    with pytest.raises(ValueError, match="threshold"):
        Recogniser(ModelLibrary(), threshold=0.0)


def test_extractor_and_recogniser_in_a_diagram(image, library):
    builder = DiagramBuilder()
    extractor = builder.AddSystem(ObjectExtractor())
    recogniser = builder.AddSystem(Recogniser(list(library)))
    builder.Connect(extractor.get_output_port(0), recogniser.get_input_port(0))
    builder.ExportInput(extractor.get_input_port(0), "grey_image")
    builder.ExportOutput(recogniser.get_output_port(0), "recognitions")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    diagram.get_input_port(0).FixValue(context, AbstractValue.Make(image))
    recs = diagram.get_output_port(0).Eval(context)
    assert sorted(r.model for r in recs if r.model) == ["arch", "screw_nut"]
