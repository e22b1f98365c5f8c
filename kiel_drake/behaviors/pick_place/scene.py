"""The pick-and-place scenario: the station, the block and where random poses come from.

(No ``from __future__ import annotations`` here: Drake's ``yaml_load_typed`` needs the
dataclass field types as real types, not strings.)

Read with :func:`load_pick_place_scenario`: the station of ``models/scenarios/table.yaml``,
the behaviour's defaults ``models/scenarios/pick_place.yaml``, a user's file, then
``--set`` overrides (:mod:`kiel_drake.robot.scenario_files`).
"""

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from kiel_drake.robot.scenario_edit import with_objects
from kiel_drake.robot.scenario_files import load_layered
from kiel_drake.robot.station import (
    Scenario,
    ScenarioError,
    SceneObject,
    default_scenario_path,
    load_scenario,
)

__all__ = [
    "BLOCK_NAME",
    "Block",
    "PoseRange",
    "PickPlaceScenario",
    "load_pick_place_scenario",
    "random_poses",
    "station_scenario",
]

BLOCK_NAME = "block"
Pose2 = tuple[float, float, float]


@dataclass
class Block:
    """The block to move."""

    #: Outline (m) in the block's frame, counter-clockwise; grasped across its narrow side.
    outline: list[list[float]] = field(default_factory=lambda: [
        [-0.03, -0.02], [0.03, -0.02], [0.03, 0.02], [-0.03, 0.02]])
    #: Height (m).
    height: float = 0.02
    #: RGBA colour for the renderer (0..1).
    color: list[float] = field(default_factory=lambda: [0.95, 0.93, 0.88, 1.0])


@dataclass
class PoseRange:
    """Uniform random poses on the table: x, y (m) and yaw (rad) ranges as [low, high]."""

    x: list[float] = field(default_factory=lambda: [0.45, 0.75])
    y: list[float] = field(default_factory=lambda: [-0.2, 0.2])
    yaw: list[float] = field(default_factory=lambda: [-np.pi, np.pi])
    #: Smallest distance (m) between the pick and the place position.
    min_distance: float = 0.12


@dataclass
class PickPlaceScenario:
    """Everything a pick-and-place run is built from."""

    #: The station: robot, table, overhead camera (defaults: ``table.yaml``).
    station: Scenario = field(default_factory=Scenario)
    #: The block that is moved.
    block: Block = field(default_factory=Block)
    #: Where the random pick and place poses of a seed are drawn.
    poses: PoseRange = field(default_factory=PoseRange)

    def validate(self, where: str) -> None:
        """Raise :class:`ScenarioError` naming the field if a value is out of range."""
        outline = np.asarray(self.block.outline, dtype=float)
        if outline.ndim != 2 or outline.shape[1] != 2 or len(outline) < 3:
            raise ScenarioError(f"{where}: field 'block.outline': needs >= 3 (x, y) vertices")
        if not np.all(np.isfinite(outline)):
            raise ScenarioError(f"{where}: field 'block.outline': not finite")
        if not (0.005 <= self.block.height <= 0.1):
            raise ScenarioError(f"{where}: field 'block.height': must lie in [0.005, 0.1] m, "
                                f"got {self.block.height}")
        for name in ("x", "y", "yaw"):
            low_high = np.asarray(getattr(self.poses, name), dtype=float)
            if low_high.shape != (2,) or not np.all(np.isfinite(low_high)) or (
                    low_high[0] > low_high[1]):
                raise ScenarioError(f"{where}: field 'poses.{name}': expected [low, high] with "
                                    f"low <= high, got {getattr(self.poses, name)}")
        if not (0.0 <= self.poses.min_distance < 1.0):
            raise ScenarioError(f"{where}: field 'poses.min_distance': must lie in [0, 1) m")


def load_pick_place_scenario(path: str | Path | None = None,
                             overrides: Sequence[str] = ()) -> PickPlaceScenario:
    """The layered pick-and-place scenario (see the module docstring)."""
    defaults = PickPlaceScenario(station=load_scenario(default_scenario_path("table")))
    files: list[str | Path] = [default_scenario_path("pick_place")]
    if path is not None:
        files.append(path)
    return load_layered(PickPlaceScenario, defaults=defaults, files=files,
                        overrides=overrides)


def random_poses(scenario: PickPlaceScenario, seed: int) -> tuple[Pose2, Pose2]:
    """A random pick pose and place pose (x, y, yaw) of ``seed``, far enough apart."""
    rng = np.random.default_rng(seed)
    r = scenario.poses
    for _ in range(10000):
        a = (rng.uniform(*r.x), rng.uniform(*r.y), rng.uniform(*r.yaw))
        b = (rng.uniform(*r.x), rng.uniform(*r.y), rng.uniform(*r.yaw))
        if np.hypot(a[0] - b[0], a[1] - b[1]) > r.min_distance:
            return a, b
    raise ScenarioError(f"no pick and place poses {r.min_distance} m apart in the pose range")


def station_scenario(scenario: PickPlaceScenario, pick: Pose2) -> Scenario:
    """The station scenario with the block lying at ``pick``."""
    station = scenario.station
    objects = [o for o in station.objects if o.name != BLOCK_NAME] + [SceneObject(
        name=BLOCK_NAME, outline=[list(map(float, v)) for v in scenario.block.outline],
        pose=[float(v) for v in pick], height=scenario.block.height,
        color=list(scenario.block.color))]
    return with_objects(station, objects)
