"""The boundary scenario: everything a run or an evaluation is built from.

(No ``from __future__ import annotations`` here: Drake's ``yaml_load_typed`` needs the
dataclass field types as real types, not strings.)

Read with :func:`load_boundary_scenario`: the station of ``models/scenarios/table.yaml``,
the behaviour's defaults ``models/scenarios/boundary.yaml``, a user's file, then ``--set``
overrides (:mod:`kiel_drake.robot.scenario_files`). :meth:`BoundaryScenario.validate`
(:mod:`.checks`) refuses bad values in one line before any simulation.
"""

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from kiel_drake.behaviors.boundary.checks import check_scenario
from kiel_drake.behaviors.boundary.scene import (
    BoundaryScene,
    CalibrationSettings,
    CameraNoise,
    FollowerSettings,
    RandomScenes,
    SnakeSettings,
)
from kiel_drake.robot.faults_config import CameraFaultsConfig
from kiel_drake.robot.scenario_files import load_layered
from kiel_drake.robot.station import Scenario, default_scenario_path, load_scenario

__all__ = ["BoundaryScenario", "load_boundary_scenario"]


@dataclass
class BoundaryScenario:
    """Everything a boundary run or evaluation is built from."""

    #: The station: robot, table, overhead camera (defaults: ``table.yaml``).
    station: Scenario = field(default_factory=Scenario)
    #: The scenes ``run`` goes through, in order.
    scenes: list[BoundaryScene] = field(default_factory=list)
    #: Noise of the grey camera.
    camera: CameraNoise = field(default_factory=CameraNoise)
    #: The snake.
    snake: SnakeSettings = field(default_factory=SnakeSettings)
    #: The boundary follower.
    follower: FollowerSettings = field(default_factory=FollowerSettings)
    #: The plane calibration.
    calibration: CalibrationSettings = field(default_factory=CalibrationSettings)
    #: The random scenes of ``evaluate``.
    random: RandomScenes = field(default_factory=RandomScenes)
    #: Faults of the overhead camera (issue 18; ``--faults`` sets them): seeded per trial.
    camera_faults: CameraFaultsConfig = field(default_factory=CameraFaultsConfig)

    def validate(self, where: str) -> None:
        """Raise :class:`~kiel_drake.robot.station.ScenarioError` naming the field and the
        reason if a value is bad (see :mod:`kiel_drake.behaviors.boundary.checks`)."""
        check_scenario(where, station=self.station, scenes=self.scenes, camera=self.camera,
                       snake=self.snake, follower=self.follower,
                       calibration=self.calibration, random=self.random)
        self.camera_faults.validate(where, "camera_faults.")


def load_boundary_scenario(path: str | Path | None = None,
                           overrides: Sequence[str] = ()) -> BoundaryScenario:
    """The layered boundary scenario (see the module docstring)."""
    defaults = BoundaryScenario(station=load_scenario(default_scenario_path("table")))
    files: list[str | Path] = [default_scenario_path("boundary")]
    if path is not None:
        files.append(path)
    return load_layered(BoundaryScenario, defaults=defaults, files=files, overrides=overrides)
