"""Arranging flat objects by demonstration (report chapter 1, §1.2 items 1–4).

Modules: :mod:`.scene` (the typed scenario) and :mod:`.checks` (its validation),
:mod:`.snapshots` (overhead images of still scenes), :mod:`.calibration` (modelling and
the plane calibration with its height model), :mod:`.demonstration` (the scripted operator
and learning the triple from images), :mod:`.knowledge` (learned once, shipped to the
trials), :mod:`.layout` (random and fixed scenes), :mod:`.episode` (the closed loop, built
once and reset per trial, and its result), :mod:`.measurement` (errors from ground truth,
the bounds), :mod:`.figures`, :mod:`.entry` (run, evaluation and targets for the registry).
"""

from kiel_drake.behaviors.arrange.calibration import (
    BLOCK,
    build_models,
    calibrate,
    calibrate_by_robot,
    calibrate_from_snapshots,
    recognise_image,
    recognise_stacked_image,
)
from kiel_drake.behaviors.arrange.demonstration import (
    Demonstration,
    DemonstrationError,
    demonstrate,
    learn_from_images,
)
from kiel_drake.behaviors.arrange.entry import (
    BEHAVIOUR,
    ArrangeTrials,
    chosen_relations,
    result_row,
    run,
)
from kiel_drake.behaviors.arrange.episode import ArrangeLoop, ArrangeResult
from kiel_drake.behaviors.arrange.figures import (
    demonstration_figures,
    draw_scene,
    result_figures,
)
from kiel_drake.behaviors.arrange.knowledge import (
    ArrangeKnowledge,
    ModelsAndCalibration,
    Prepared,
    RelationTruth,
    models_and_calibration,
    prepare,
)
from kiel_drake.behaviors.arrange.layout import fixed_scenes, random_scene, scene_parameters
from kiel_drake.behaviors.arrange.scenario import ArrangeScenario, load_arrange_scenario
from kiel_drake.behaviors.arrange.scene import ArrangeScene, RelationSpec, TableObject, scene_object
from kiel_drake.behaviors.arrange.snapshots import (
    Snapshotter,
    overhead_scenario,
    overhead_snapshot,
)

__all__ = [
    "BEHAVIOUR",
    "BLOCK",
    "ArrangeKnowledge",
    "ArrangeLoop",
    "ArrangeResult",
    "ArrangeScenario",
    "ArrangeScene",
    "ArrangeTrials",
    "Demonstration",
    "DemonstrationError",
    "ModelsAndCalibration",
    "Prepared",
    "RelationSpec",
    "RelationTruth",
    "Snapshotter",
    "TableObject",
    "build_models",
    "calibrate",
    "calibrate_by_robot",
    "calibrate_from_snapshots",
    "chosen_relations",
    "demonstrate",
    "demonstration_figures",
    "draw_scene",
    "fixed_scenes",
    "learn_from_images",
    "load_arrange_scenario",
    "models_and_calibration",
    "overhead_scenario",
    "overhead_snapshot",
    "prepare",
    "random_scene",
    "recognise_image",
    "recognise_stacked_image",
    "result_figures",
    "result_row",
    "run",
    "scene_object",
    "scene_parameters",
]
