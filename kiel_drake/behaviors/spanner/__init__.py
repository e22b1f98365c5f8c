"""Learning gripper trajectories from stereo images: the screw spanner (report chapter 3).

Modules: :mod:`.scene` (the typed scenario and the gripper/spanner geometry), :mod:`.checks`
(refusing bad scenarios: ranges, view, reach), :mod:`.calibration` (§3.4, the DLT from the
robot-held reference point), :mod:`.demonstration` (§3.3, §3.5: tracking, reconstruction,
the trajectory structure), :mod:`.knowledge` (what is learned, saved and loaded),
:mod:`.loop` (the closed loop of §3.5.2, built once), :mod:`.application` (the spanner turns
the screw), :mod:`.obstacle` (Fig. 22b), :mod:`.measurement` and :mod:`.reports` (ground
truth, tables), :mod:`.figures`, :mod:`.entry` (run, evaluation, bench, targets).
"""

from kiel_drake.behaviors.spanner.application import (
    ApplicationResult,
    SpannerApplications,
    grasp_plan,
)
from kiel_drake.behaviors.spanner.calibration import CalibrationResult, StopRenderer, calibrate
from kiel_drake.behaviors.spanner.demonstration import Demonstration, Learned, demonstrate, learn
from kiel_drake.behaviors.spanner.entry import BEHAVIOUR, SpannerTrials
from kiel_drake.behaviors.spanner.figures import (
    obstacle_figure,
    tracking_figure,
    trajectory_figure,
)
from kiel_drake.behaviors.spanner.knowledge import Learning, SpannerKnowledge, learn_knowledge
from kiel_drake.behaviors.spanner.loop import AttractionLoop
from kiel_drake.behaviors.spanner.measurement import circle_deviation, nodes_of, radius_deviation
from kiel_drake.behaviors.spanner.obstacle import ObstacleEpisode, ObstacleResult
from kiel_drake.behaviors.spanner.scenario import SpannerScenario, load_spanner_scenario
from kiel_drake.behaviors.spanner.scene import SpannerPose, SpannerSettings

__all__ = [
    "BEHAVIOUR",
    "ApplicationResult",
    "AttractionLoop",
    "CalibrationResult",
    "Demonstration",
    "Learned",
    "Learning",
    "ObstacleEpisode",
    "ObstacleResult",
    "SpannerApplications",
    "SpannerKnowledge",
    "SpannerPose",
    "SpannerScenario",
    "SpannerSettings",
    "SpannerTrials",
    "StopRenderer",
    "calibrate",
    "circle_deviation",
    "demonstrate",
    "grasp_plan",
    "learn",
    "learn_knowledge",
    "load_spanner_scenario",
    "nodes_of",
    "obstacle_figure",
    "radius_deviation",
    "tracking_figure",
    "trajectory_figure",
]
