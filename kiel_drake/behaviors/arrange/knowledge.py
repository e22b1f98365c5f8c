"""What chapter 1 learns before it can arrange: models, calibration, relations (§1.2 items
1–3), learned once and shipped to every trial.

:func:`prepare` loads the models and the calibration from a knowledge folder when they were
learned there for the same scene (same objects, station, calibration rig: a fingerprint of
those parts of the scenario is saved beside them), else learns and saves them
(:mod:`kiel_drake.store`). The demonstrations always run: their ground truth is what the
restored relations are measured against. The learned triples are saved too.
"""

from __future__ import annotations

import copy
import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed

from kiel_drake.behaviors.arrange.calibration import BLOCK, build_models, calibrate
from kiel_drake.behaviors.arrange.demonstration import Demonstration, demonstrate
from kiel_drake.behaviors.arrange.scenario import ArrangeScenario
from kiel_drake.behaviors.arrange.scene import RelationSpec
from kiel_drake.io import check_writable_dir, write_text
from kiel_drake.planning.relations import RelationSet
from kiel_drake.vision.plane import PlaneCalibration
from kiel_drake.vision.recognition import ModelLibrary

__all__ = ["RelationTruth", "ArrangeKnowledge", "Prepared", "prepare", "fingerprint",
           "ModelsAndCalibration", "models_and_calibration"]


@dataclass(frozen=True, kw_only=True)
class RelationTruth:
    """Ground truth of a demonstrated relation (for measuring only): the grasped object's
    pose in the target's frame (x, y, yaw) and how much higher it lay (m)."""

    relative: tuple[float, float, float]
    z: float
    #: The relation as the vision system measured it at the end of the demonstration (the
    #: grasped body's pose in the target body's frame): success is judged against it.
    learned_relative: tuple[float, float, float] = (float("nan"),) * 3


@dataclass(kw_only=True)
class ArrangeKnowledge:
    """What the application loop needs (picklable: shipped to the evaluation's workers)."""

    library: ModelLibrary
    calibration: PlaneCalibration
    #: The triples learned from the demonstrations (eq. 7), in the scenario's order.
    relations: RelationSet
    #: Ground truth of each demonstration, by relation name (for measuring only).
    truths: dict[str, RelationTruth]
    #: One row per calibration placement (empty when loaded).
    calibration_rows: list[dict] = field(default_factory=list)


@dataclass(kw_only=True)
class Prepared:
    """:func:`prepare`'s result: the knowledge and the demonstrations (with their images)."""

    knowledge: ArrangeKnowledge
    demonstrations: dict[str, Demonstration]
    model_images: dict[str, np.ndarray] = field(default_factory=dict)


def fingerprint(scenario: ArrangeScenario) -> str:
    """A hash of what the models and the calibration depend on: the station, the objects,
    the modelling spot, the calibration rig and the gripper."""
    part = ArrangeScenario(station=copy.deepcopy(scenario.station), objects=scenario.objects,
                  modelling_spot=scenario.modelling_spot, calibration=scenario.calibration,
                  gripper=scenario.gripper)
    return hashlib.sha256(yaml_dump_typed(part).encode()).hexdigest()[:16]


def _demonstrate_all(scenario: ArrangeScenario, relations: list[RelationSpec],
                     library: ModelLibrary, calibration: PlaneCalibration,
                     log: Callable[[str], None]) -> dict[str, Demonstration]:
    out = {}
    for spec in relations:
        demo = demonstrate(scenario, spec, library, calibration)
        r = demo.relation
        if (r.grasped, r.target) != (spec.grasped, spec.target):
            raise RuntimeError(f"demonstration '{spec.name}': the vision system learned "
                               f"({r.grasped}, {r.target}), not ({spec.grasped}, "
                               f"{spec.target})")
        log(f"demonstration {spec.name}: learned ({r.grasped}, R=(phi="
            f"{np.degrees(r.phi):.1f} deg, z={r.z * 1000:.1f} mm, v=({r.v[0]:.4f}, "
            f"{r.v[1]:.4f})), {r.target})")
        out[spec.name] = demo
    return out


@dataclass(kw_only=True)
class ModelsAndCalibration:
    """:func:`models_and_calibration`'s result."""

    library: ModelLibrary
    calibration: PlaneCalibration
    #: The modelling images by name and one row per calibration placement (both empty when
    #: loaded from a knowledge folder).
    images: dict[str, np.ndarray] = field(default_factory=dict)
    rows: list[dict] = field(default_factory=list)
    #: True when they were loaded from the folder, not learned.
    loaded: bool = False


def models_and_calibration(scenario: ArrangeScenario, knowledge_dir: Path | None, *,
                           relearn: bool = False, log: Callable[[str], None] = print
                           ) -> ModelsAndCalibration:
    """The model library and the plane calibration (§1.2 items 1-2): loaded from
    ``knowledge_dir`` when they were learned there for the same scene (its
    :func:`fingerprint`), else learned and saved there. ``knowledge_dir`` None: learned,
    nothing saved."""
    folder = None
    if knowledge_dir is not None:
        folder = check_writable_dir(Path(knowledge_dir), what="--knowledge-dir", report=log)
    stamp = fingerprint(scenario)
    reuse = folder is not None and not relearn and (folder / "scenario.sha").is_file() and (
        (folder / "scenario.sha").read_text(encoding="utf-8").strip() == stamp)
    names = sorted([o.name for o in scenario.models] + [BLOCK])
    if reuse and (folder / "models.json").is_file() and (folder / "plane_calibration.json"
                                                         ).is_file():
        library = ModelLibrary.load(folder / "models.json")
        calibration = PlaneCalibration.load(folder / "plane_calibration.json")
        if sorted(library.names) == names:
            log(f"models and calibration loaded from {folder}")
            return ModelsAndCalibration(library=library, calibration=calibration,
                                        loaded=True)
    library, images = build_models(scenario, log=log)
    calibration, rows = calibrate(scenario, library, log=log)
    if folder is not None:
        library.save(folder / "models.json")
        calibration.save(folder / "plane_calibration.json")
        write_text(folder / "scenario.sha", stamp + "\n")
        log(f"models and calibration saved to {folder}")
    return ModelsAndCalibration(library=library, calibration=calibration, images=images,
                                rows=rows)


def prepare(scenario: ArrangeScenario, knowledge_dir: Path | None, *, relearn: bool = False,
            log: Callable[[str], None] = print) -> Prepared:
    """Models, calibration (:func:`models_and_calibration`) and the demonstrations of all
    the scenario's relations (see the module docstring). ``knowledge_dir`` None: learn
    everything, save nothing."""
    learned = models_and_calibration(scenario, knowledge_dir, relearn=relearn, log=log)
    library, calibration = learned.library, learned.calibration
    folder = None if knowledge_dir is None else Path(knowledge_dir)
    demonstrations = _demonstrate_all(scenario, scenario.relations, library, calibration, log)
    relations = RelationSet([d.relation for d in demonstrations.values()])
    if folder is not None:
        relations.save(folder / "relations.json")
    truths = {name: RelationTruth(relative=tuple(float(v) for v in d.truth_relative),
                                  z=float(d.truth_z),
                                  learned_relative=tuple(float(v) for v in d.learned_relative))
              for name, d in demonstrations.items()}
    knowledge = ArrangeKnowledge(library=library, calibration=calibration, relations=relations,
                                 truths=truths, calibration_rows=learned.rows)
    return Prepared(knowledge=knowledge, demonstrations=demonstrations,
                    model_images=learned.images)
