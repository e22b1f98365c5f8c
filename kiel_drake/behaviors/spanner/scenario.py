"""The spanner scenario as read from files: layered and checked before anything runs.

(No ``from __future__ import annotations`` here: Drake's ``yaml_load_typed`` needs the
dataclass field types as real types, not strings.)

Read with :func:`load_spanner_scenario`: the station of ``models/scenarios/spanner.yaml``
(the RX90, the table and the fixed stereo pair; no spanner), the behaviour's defaults
``models/scenarios/spanner_task.yaml``, a user's file, then ``--set`` overrides
(:mod:`kiel_drake.robot.scenario_files`). :meth:`SpannerScenario.validate` refuses bad
values, poses out of the cameras' view or out of the arm's reach in one line naming the
field (:mod:`kiel_drake.behaviors.spanner.checks`). The fields are documented in
:class:`~kiel_drake.behaviors.spanner.scene.SpannerSettings`.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kiel_drake.behaviors.spanner.checks import check_scenario
from kiel_drake.behaviors.spanner.scene import SpannerPose, SpannerSettings
from kiel_drake.robot.scenario_files import load_layered
from kiel_drake.robot.station import default_scenario_path, load_scenario

__all__ = ["SpannerScenario", "load_spanner_scenario", "random_pose"]


@dataclass
class SpannerScenario(SpannerSettings):
    """Everything a spanner run is built from (fields: :class:`SpannerSettings`)."""

    def validate(self, where: str) -> None:
        """Raise :class:`~kiel_drake.robot.station.ScenarioError` naming the field if a
        value is out of range, a pose out of the cameras' view or out of reach.

        Poses that a ``--set`` gave as mappings (``application.poses=[{x: .., y: ..,
        angle_deg: ..}]``, their keys already checked) become :class:`SpannerPose` first."""
        self.application.poses = [_pose(p) for p in self.application.poses]
        self.demonstration.pose = _pose(self.demonstration.pose)
        if self.obstacle.pose is not None:
            self.obstacle.pose = _pose(self.obstacle.pose)
        check_scenario(self, where)


def _pose(value) -> SpannerPose:
    if isinstance(value, dict):
        return SpannerPose(**{k: float(v) for k, v in value.items()})
    return value


def load_spanner_scenario(path: str | Path | None = None,
                          overrides: Sequence[str] = ()) -> SpannerScenario:
    """The layered spanner scenario (see the module docstring)."""
    defaults = SpannerScenario(station=load_scenario(default_scenario_path("spanner")))
    files: list[str | Path] = [default_scenario_path("spanner_task")]
    if path is not None:
        files.append(path)
    return load_layered(SpannerScenario, defaults=defaults, files=files, overrides=overrides)


def random_pose(scenario: SpannerSettings, seed: int) -> SpannerPose:
    """A uniform random pose of ``scenario.evaluation`` for ``seed``."""
    rng = np.random.default_rng(int(seed))
    r = scenario.evaluation
    return SpannerPose(x=float(rng.uniform(*r.x)), y=float(rng.uniform(*r.y)),
                       angle_deg=float(rng.uniform(*r.angle_deg)))
