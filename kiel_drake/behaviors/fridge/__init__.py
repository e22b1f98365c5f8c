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

**Repairs of issue #14** (``navigation.repairs``, default on; off runs the field as
printed). Each keeps the report's structure — attractor of constant length α (eq. 14),
repellers from the gradient of negated RBFs at the reconstructed points (eq. 15–16),
repellers at null vectors — and adds what the report's text leaves open:

* *Repellers on the hand, not on a point* (§4.4: "describing the occupied space of the
  manipulator"): a second repeller term acts on the nearest point of the hand's segment
  ``hand_length`` behind the tool centre (clearance ``hand_clearance``), so the hand's
  body, not only its tip, keeps away from a passed obstacle.
* *Obstacle points are columns* (the objects stand on the shelf; §4.5's field is drawn in
  the plane, Fig. 29): repellers act horizontally (``ForceField(planar=True)``); a point
  does not lift the hand over an obstacle it cannot pass over.
* *Circulation* ("the manipulator will be pushed off and thus bypasses the obstacle"):
  each repeller's push turned by 90° about the vertical (gain ``circulation``), weighted by
  how much it stands between the hand and the goal; without it a repeller straight ahead
  only balances the attractor (a null vector).
* *Side from the free space seen*: the obstacle points are grouped into obstacles; each is
  passed on the side needing less deviation from the line start → pre-goal that has room
  (inside the trained workspace, clear of the other obstacles seen)
  (:func:`~kiel_drake.planning.force_field.choose_senses`).
* *Merged points* (``merge_distance``): points within 2 cm of a repeller add none; the sum
  of dozens of repellers on one object would push far beyond σ's clearance.
* *Outliers are not obstacles*: a point with fewer than ``min_support`` others within
  ``support_radius`` among all points seen adds no repeller (the reconstruction scatters
  lone points; one 3.5 cm from the pre-goal kept the hand from it).
* *The last centimetres*: within ``final_zone`` of the pre-goal no virtual repellers, and a
  straight step to it when the guard allows.
* *Sensing before the first move* and after every ``sense_every`` m (``max_sensing``), and
  *a last look from near* (``sense_near``, 0.19 m from the goal) before the approach.
* *Grasp only at the pre-goal*: the approach begins only with the measured hand within
  ``arrive_tolerance`` of the pre-goal.
* *The goal from the camera* (``goal.source: camera``; Fig. 26 reconstructs the points of
  G): the task names the object (the one nearest ``goal.hint``), its axis comes from the
  reconstructed points (:class:`~kiel_drake.systems.navigation.GoalEstimator`), refined
  with every sensing pair — from the nearest view's points only, since the flow's depth
  error grows with the distance — and held from the straight approach on. ``given`` feeds
  the true position (the report's known goal).
* *A low look first* (``low_look``, ``low_retreat``, ``near_step``): the camera stands about
  70 mm above the tool and its HME is trained for points 0.17–0.72 m from the far camera,
  so an obstacle 10–16 cm ahead of the start was seen by its top rim only, or not at all
  (blocked layouts: 4/10 reached). Before the first look the hand goes 5 cm back and 6 cm
  down and backs off only 25 mm; the detector scales that pair's points by the back-off
  (:func:`~kiel_drake.systems.navigation.detect_obstacles`).
* *The goal's own face only*: the goal's points no deeper than its front plus its radius
  (an object behind it chained its points to the goal's in clutter).
* *A guard and a clear stop*: no field step brings the hand nearer than ``guard_distance``
  to a seen point; after ``max_holds`` refused steps or ``max_path`` m of path the hand
  stops (phase ``stopped``) with a message, instead of pushing on into an obstacle.
"""

from kiel_drake.behaviors.fridge.entry import BEHAVIOUR, FridgeTrials, run, summarise, trial_row
from kiel_drake.behaviors.fridge.episode import FridgeLoop, run_episode
from kiel_drake.behaviors.fridge.figures import (
    corners_figure,
    exploration_figure,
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
    "exploration_figure",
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
