"""What the spanner behaviour learns, learned once and shipped to workers (picklable).

:class:`SpannerKnowledge` is the stereo calibration (§3.4), the smoothed trajectory
structure (§3.5) and the pose the structure was demonstrated at (its handle angle is the
zero of φ_xy). :func:`learn_knowledge` runs calibration, demonstration and learning;
:meth:`SpannerKnowledge.save` / :meth:`SpannerKnowledge.load` keep it in a folder (the two
versioned knowledge files of :mod:`kiel_drake.store` and a small JSON of the pose).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from kiel_drake.behaviors.spanner.calibration import CalibrationResult, calibrate
from kiel_drake.behaviors.spanner.demonstration import Demonstration, Learned, demonstrate, learn
from kiel_drake.behaviors.spanner.scene import SpannerPose, SpannerSettings
from kiel_drake.io import write_json
from kiel_drake.planning.trajectory import TrajectoryStructure
from kiel_drake.robot.station import Scenario
from kiel_drake.vision.stereo import StereoCalibration

__all__ = ["SpannerKnowledge", "Learning", "learn_knowledge", "CALIBRATION_FILE",
           "STRUCTURE_FILE", "DEMONSTRATION_FILE"]

CALIBRATION_FILE = "stereo_calibration.kd"
STRUCTURE_FILE = "trajectory_structure.kd"
DEMONSTRATION_FILE = "demonstration_pose.json"


@dataclass(frozen=True, kw_only=True)
class SpannerKnowledge:
    """The learned calibration and trajectory structure."""

    calibration: StereoCalibration
    structure: TrajectoryStructure
    demonstration_pose: SpannerPose

    def save(self, folder: Path) -> list[Path]:
        """Write the knowledge into ``folder`` (atomic writes)."""
        folder = Path(folder)
        p = self.demonstration_pose
        return [self.calibration.save(folder / CALIBRATION_FILE),
                self.structure.save(folder / STRUCTURE_FILE),
                write_json(folder / DEMONSTRATION_FILE,
                           {"x": p.x, "y": p.y, "angle_deg": p.angle_deg})]

    @classmethod
    def load(cls, folder: Path) -> SpannerKnowledge:
        """Read knowledge written by :meth:`save`; ``ValueError`` naming the missing or bad
        file."""
        folder = Path(folder)
        for name in (CALIBRATION_FILE, STRUCTURE_FILE, DEMONSTRATION_FILE):
            if not (folder / name).is_file():
                raise ValueError(f"--knowledge {folder}: no {name} there (written by "
                                 "'kiel-drake run spanner')")
        try:
            pose = json.loads((folder / DEMONSTRATION_FILE).read_text(encoding="utf-8"))
            demo_pose = SpannerPose(x=float(pose["x"]), y=float(pose["y"]),
                                    angle_deg=float(pose["angle_deg"]))
        except (ValueError, KeyError, TypeError) as err:
            raise ValueError(f"{folder / DEMONSTRATION_FILE}: not a demonstration pose "
                             f"({err})") from None
        return cls(calibration=StereoCalibration.load(folder / CALIBRATION_FILE),
                   structure=TrajectoryStructure.load(folder / STRUCTURE_FILE),
                   demonstration_pose=demo_pose)


@dataclass(frozen=True, kw_only=True)
class Learning:
    """Everything the learning phases produced (for figures and measuring)."""

    calibration: CalibrationResult
    demonstration: Demonstration
    learned: Learned
    #: The station scenario the cameras came from (for measuring against ideal images).
    station: Scenario

    @property
    def knowledge(self) -> SpannerKnowledge:
        return SpannerKnowledge(calibration=self.calibration.calibration,
                                structure=self.learned.smoothed,
                                demonstration_pose=self.demonstration.pose)


def learn_knowledge(scenario: SpannerSettings, *, extra: Sequence[SpannerPose] = (),
                    log=None) -> Learning:
    """Calibrate over the volume of the scenario's poses (and ``extra``), demonstrate,
    learn (§3.4, §3.6, §3.5)."""
    if log is not None:
        log("calibrating the stereo cameras (robot-held reference point, §3.4) ...")
    calibration = calibrate(scenario, extra, log=log)
    d = scenario.demonstration
    if log is not None:
        log(f"demonstration at {d.pose.text()}: {d.steps} steps of {d.step_deg:g} degrees, "
            "tracking, triangulation, smoothing ...")
    demo = demonstrate(scenario, calibration.calibration)
    learned = learn(demo, smoothing=d.smoothing, passes=d.smoothing_passes)
    return Learning(calibration=calibration, demonstration=demo, learned=learned,
                    station=scenario.station)
