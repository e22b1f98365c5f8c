"""Moving along object boundaries found by a snake (report chapter 2).

Modules: :mod:`.scene` (the typed scenario) and :mod:`.checks` (its validation),
:mod:`.layout` (the snake's start, random scenes), :mod:`.calibration` (the plane
calibration), :mod:`.episode` (the closed loop, built once and reset per episode, and its
result), :mod:`.measure` (errors from ground truth, the bounds), :mod:`.figures`,
:mod:`.entry` (run, evaluation and targets for the registry).
"""

from kiel_drake.behaviors.boundary.calibration import calibrate_plane
from kiel_drake.behaviors.boundary.checks import scene_problem
from kiel_drake.behaviors.boundary.entry import (
    BEHAVIOUR,
    BoundaryTrials,
    result_row,
    run,
    run_scenes,
)
from kiel_drake.behaviors.boundary.episode import BoundaryLoop, BoundaryResult
from kiel_drake.behaviors.boundary.figures import (
    draw_contours,
    path_figure,
    snake_snapshots,
    snapshot_sheet,
    write_episode_figures,
)
from kiel_drake.behaviors.boundary.layout import (
    initial_points,
    random_pool,
    random_scene,
    scene_parameters,
)
from kiel_drake.behaviors.boundary.scenario import BoundaryScenario, load_boundary_scenario
from kiel_drake.behaviors.boundary.scene import RULES, BoundaryObject, BoundaryScene, Rectangle

__all__ = [
    "BEHAVIOUR",
    "RULES",
    "BoundaryLoop",
    "BoundaryObject",
    "BoundaryResult",
    "BoundaryScenario",
    "BoundaryScene",
    "BoundaryTrials",
    "Rectangle",
    "calibrate_plane",
    "draw_contours",
    "initial_points",
    "load_boundary_scenario",
    "path_figure",
    "random_pool",
    "random_scene",
    "result_row",
    "run",
    "run_scenes",
    "scene_parameters",
    "scene_problem",
    "snake_snapshots",
    "snapshot_sheet",
    "write_episode_figures",
]
