"""The arrange scenario: everything a run or an evaluation is built from (report chapter 1).

(No ``from __future__ import annotations`` here: Drake's ``yaml_load_typed`` needs the
dataclass field types as real types, not strings.)

Read with :func:`load_arrange_scenario`: the station of ``models/scenarios/table.yaml``,
the behaviour's defaults ``models/scenarios/arrange.yaml``, a user's file, then ``--set``
overrides (:mod:`kiel_drake.robot.scenario_files`). :meth:`ArrangeScenario.validate`
(:mod:`.checks`) refuses bad values in one line before any simulation. Every field is
documented in its dataclass (here and in :mod:`.scene`). Lengths in m, angles in rad.
"""

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from kiel_drake.behaviors.arrange.checks import check_scenario
from kiel_drake.behaviors.arrange.scene import (
    ArrangeScene,
    CalibrationRig,
    GripperSettings,
    RandomScenes,
    RelationSpec,
    TableObject,
)
from kiel_drake.robot.faults_config import CameraFaultsConfig
from kiel_drake.robot.scenario_files import load_layered
from kiel_drake.robot.station import Scenario, default_scenario_path, load_scenario

__all__ = ["ArrangeScenario", "load_arrange_scenario"]


@dataclass
class ArrangeScenario:
    """Everything an arrange run or evaluation is built from."""

    #: The station: robot, table, overhead camera (defaults: ``table.yaml``).
    station: Scenario = field(default_factory=Scenario)
    #: Every object that may lie on the table (models and distractors).
    objects: list[TableObject] = field(default_factory=list)
    #: Where each model is modelled, lying alone on the table (x, y, yaw).
    modelling_spot: list[float] = field(default_factory=lambda: [0.6, 0.0, 0.0])
    #: The relations to demonstrate, in order.
    relations: list[RelationSpec] = field(default_factory=list)
    #: Fixed scenes for ``run`` (empty: the random scene of the seed for each relation).
    scenes: list[ArrangeScene] = field(default_factory=list)
    #: The random scenes.
    random: RandomScenes = field(default_factory=RandomScenes)
    #: The calibration rig.
    calibration: CalibrationRig = field(default_factory=CalibrationRig)
    #: The gripper.
    gripper: GripperSettings = field(default_factory=GripperSettings)
    #: Faults of the overhead camera in the application loop (issue 18; all zero: none).
    camera_faults: CameraFaultsConfig = field(default_factory=CameraFaultsConfig)
    #: The overhead camera is rendered this many times larger (focal length too) and
    #: averaged down to its size (1, 2, 3 or 4; 1: not at all). The renderer does not
    #: anti-alias: at 1 a part's edge pixels are either in or out, and the rotation of the
    #: small nut, 26 px across, seen in one image scatters by up to 2.7 deg.
    camera_supersample: int = 2

    def object(self, name: str) -> TableObject:
        """The object called ``name`` (``KeyError`` naming the known ones)."""
        for obj in self.objects:
            if obj.name == name:
                return obj
        raise KeyError(f"no object '{name}' (objects: {', '.join(o.name for o in self.objects)})")

    def relation(self, name: str) -> RelationSpec:
        """The relation called ``name`` (``ValueError`` naming the known ones)."""
        for rel in self.relations:
            if rel.name == name:
                return rel
        raise ValueError(f"no relation '{name}' (relations: "
                         f"{', '.join(r.name for r in self.relations)})")

    @property
    def models(self) -> list[TableObject]:
        return [o for o in self.objects if o.role == "model"]

    def validate(self, where: str) -> None:
        """Raise :class:`~kiel_drake.robot.station.ScenarioError` naming the field and the
        reason if a value is bad (see :mod:`kiel_drake.behaviors.arrange.checks`)."""
        check_scenario(self, where)


def load_arrange_scenario(path: str | Path | None = None,
                          overrides: Sequence[str] = ()) -> ArrangeScenario:
    """The layered arrange scenario (see the module docstring)."""
    defaults = ArrangeScenario(station=load_scenario(default_scenario_path("table")))
    files: list[str | Path] = [default_scenario_path("arrange")]
    if path is not None:
        files.append(path)
    return load_layered(ArrangeScenario, defaults=defaults, files=files, overrides=overrides)
