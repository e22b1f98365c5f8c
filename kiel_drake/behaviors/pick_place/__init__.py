"""Pick and place at given poses: the station's first closed loop (report §1.3).

Modules: :mod:`.scene` (the typed scenario, random poses), :mod:`.episode` (the loop,
built once and reset per episode, and its result), :mod:`.entry` (run, evaluation and
targets for the registry).
"""

from kiel_drake.behaviors.pick_place.entry import BEHAVIOUR, PickPlaceTrials, parse_pose
from kiel_drake.behaviors.pick_place.episode import (
    PickPlaceLoop,
    PickPlaceResult,
    plan_pick_place,
    run_pick_place,
)
from kiel_drake.behaviors.pick_place.scene import (
    BLOCK_NAME,
    PickPlaceScenario,
    load_pick_place_scenario,
    random_poses,
)

__all__ = [
    "BEHAVIOUR",
    "BLOCK_NAME",
    "PickPlaceLoop",
    "PickPlaceResult",
    "PickPlaceScenario",
    "PickPlaceTrials",
    "load_pick_place_scenario",
    "parse_pose",
    "plan_pick_place",
    "random_poses",
    "run_pick_place",
]
