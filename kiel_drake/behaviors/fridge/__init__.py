"""Behaviour 4: vision-based navigation into a refrigerator with RBF networks (report ch. 4).

Report Fig. 25: two drink cans and a beer bottle stand in a refrigerator; the hand, with a
wide-angle camera fastened onto it, must approach and grasp the middle can, bypassing the
other two. Modules:

* :mod:`.schema` — the typed scenario (shelf, object kinds and their pools, goal, obstacles,
  start, navigation parameters, layout distribution) and its field checks;
  :mod:`.scene` — reading it, concrete scenes (:class:`Arrangement`), the layout generators,
  the geometric checks; :mod:`.objects` — the objects as Drake models (labelled cylinders
  and boxes).
* :mod:`.calibration` — §4.3: rendered dot-sheet calibration, the HME of RBF networks;
  :mod:`.ik` — §4.4: the IK mixture for the horizontal approach, the Drake-IK baseline;
  :mod:`.knowledge` — both learned once, saved with the store, picklable.
* :mod:`.episode` — §4.2–4.5: the closed loop (GreyCamera → ObstacleDetector →
  RBFNavigator → RBFInverseKinematics → station), built once, reset per episode.
* :mod:`.measurement` — ground truth after the fact (ClearanceMonitor, the result);
  :mod:`.figures` — Fig. 25, 26, 29 and the hand path; :mod:`.entry` — the registry's
  entry points and targets.

**Engineering additions to §4.5** (documented; the field itself is the report's): the hand
is not a point (the tool centre point keeps ``navigation.clearance``, the hand's half-width
plus margin); the field leads to a pre-goal ``navigation.approach`` in front of the goal,
from where the hand moves straight in along its tool axis and grasps; the goal's own corners
(within ``navigation.goal_radius``) are neither repellers nor counted by the occupied-space
check; a slow lift (5 mm/s) so the can does not slip. See
:class:`~kiel_drake.systems.navigation.RBFNavigator`.
"""

from kiel_drake.behaviors.fridge.entry import BEHAVIOUR, FridgeTrials, run, summarise, trial_row
from kiel_drake.behaviors.fridge.episode import FridgeLoop, run_episode
from kiel_drake.behaviors.fridge.figures import (
    corners_figure,
    force_field_figure,
    hand_path_figure,
    reconstruction_figure,
    write_figures,
)
from kiel_drake.behaviors.fridge.knowledge import (
    FridgeKnowledge,
    check_network_file,
    load_knowledge,
    prepare,
)
from kiel_drake.behaviors.fridge.measurement import (
    ClearanceMonitor,
    FridgeResult,
    ObjectPose,
    occupied_space_check,
)
from kiel_drake.behaviors.fridge.scene import (
    LAYOUT_GENERATORS,
    Arrangement,
    Placement,
    check_arrangement,
    load_fridge_scenario,
    random_arrangement,
    scenario_arrangement,
)
from kiel_drake.behaviors.fridge.schema import (
    FridgeScenario,
    Goal,
    Layouts,
    Navigation,
    ObjectKind,
    PlacedObject,
    Shelf,
)

__all__ = [
    "BEHAVIOUR",
    "Arrangement",
    "ClearanceMonitor",
    "FridgeKnowledge",
    "FridgeLoop",
    "FridgeResult",
    "FridgeScenario",
    "FridgeTrials",
    "Goal",
    "LAYOUT_GENERATORS",
    "Layouts",
    "Navigation",
    "ObjectKind",
    "ObjectPose",
    "PlacedObject",
    "Placement",
    "Shelf",
    "check_arrangement",
    "check_network_file",
    "corners_figure",
    "force_field_figure",
    "hand_path_figure",
    "load_fridge_scenario",
    "load_knowledge",
    "occupied_space_check",
    "prepare",
    "random_arrangement",
    "reconstruction_figure",
    "run",
    "run_episode",
    "scenario_arrangement",
    "summarise",
    "trial_row",
    "write_figures",
]
