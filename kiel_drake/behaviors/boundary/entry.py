"""Entry points of the boundary behaviour for the registry: run, evaluate, targets."""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from kiel_drake.behaviors.boundary.calibration import calibrate_plane
from kiel_drake.behaviors.boundary.episode import BoundaryLoop, BoundaryResult
from kiel_drake.behaviors.boundary.figures import write_episode_figures
from kiel_drake.behaviors.boundary.layout import random_pool, random_scene, scene_parameters
from kiel_drake.behaviors.boundary.measure import (
    PATH_MAX_MM,
    PATH_RMS_MM,
    SNAKE_HAUSDORFF_PX,
    SNAKE_MEAN_PX,
)
from kiel_drake.behaviors.boundary.scenario import BoundaryScenario, load_boundary_scenario
from kiel_drake.behaviors.boundary.scene import BoundaryScene
from kiel_drake.behaviors.description import (
    Behaviour,
    Evaluation,
    Metric,
    Option,
    RunOutcome,
    Target,
)
from kiel_drake.vision.plane import PlaneCalibration

__all__ = ["BEHAVIOUR", "run", "run_scenes", "BoundaryTrials", "prepare", "make_runner",
           "summarise", "result_row"]


def result_row(result: BoundaryResult) -> dict[str, Any]:
    """The measured figures of one episode as a flat table row."""
    return {
        "scene": result.scene, "rule": result.rule, "found": result.found,
        "snake_mean_px": result.snake_mean_px, "snake_hausdorff_px": result.snake_hausdorff_px,
        "path_rms_mm": result.path_rms_mm, "path_max_mm": result.path_max_mm,
        "largest_gap_mm": result.largest_gap_mm, "moved_mm": result.objects_moved_mm,
        "sim_s": result.sim_time, "wall_s": result.wall_time,
        "declared_success": result.declared_success, "declared_reason": result.declared_reason,
        "frames_skipped": result.frames_skipped,
        "agreement_mean_px": result.agreement_px[0],
        "agreement_hausdorff_px": result.agreement_px[1],
    }


def _scene_target(rule: str) -> str:
    hausdorff = SNAKE_HAUSDORFF_PX[rule]
    text = f"mean<={SNAKE_MEAN_PX[rule]:g}" + (f" H<={hausdorff:g}" if hausdorff else "")
    return f"{text} px; path rms<={PATH_RMS_MM:g} max<={PATH_MAX_MM:g} mm"


def _pooled(scenes: list[BoundaryScene]) -> list[BoundaryScene]:
    """The scenes with their objects named ``<scene>_<object>`` (one pool body each)."""
    scenes = copy.deepcopy(scenes)
    for scene in scenes:
        for obj in scene.objects:
            obj.name = f"{scene.name}_{obj.name}"
    return scenes


def run_scenes(scenario: BoundaryScenario, calibration: PlaneCalibration,
               scenes: list[BoundaryScene] | None = None, *, seed: int = 0, follow: bool = True,
               meshcat=None, log: Callable[[str], None] = print) -> list[BoundaryResult]:
    """Every scene of ``scenario`` (or ``scenes``) in one loop built once. With ``meshcat``
    each scene starts where the previous one ended, so that a recording shows them one
    after the other; otherwise each starts at t = 0."""
    scenes = _pooled(list(scenario.scenes if scenes is None else scenes))
    loop = BoundaryLoop(scenario, calibration, [o for s in scenes for o in s.objects],
                        meshcat=meshcat)
    results, start = [], 0.0
    for scene in scenes:
        result = loop.run(scene, seed=seed, follow=follow, start_time=start)
        log(f"{scene.name}: {result.message}")
        results.append(result)
        if meshcat is not None:
            start = float(math.ceil(start + result.sim_time)) + 1.0
    return results


def _worst(results: list[BoundaryResult], attribute: str, rules: tuple[str, ...]) -> float | None:
    values = [getattr(r, attribute) for r in results if r.rule in rules]
    if not values:
        return None
    values = [math.inf if math.isnan(v) else v for v in values]
    return float(max(values))


def run(out: Path, *, scenario: BoundaryScenario, seed: int = 0, meshcat=None,
        log: Callable[[str], None] = print, scene: str | None = None) -> RunOutcome:
    """The scenes of ``scenario`` (default: the arch and the assembly; ``scene``: only the
    one of that name): the snake, the arm round the boundary, figures and errors."""
    scenes = list(scenario.scenes)
    if scene is not None:
        scenes = [s for s in scenes if s.name == scene]
        if not scenes:
            raise ValueError(f"--scene {scene}: no such scene (scenes: "
                             f"{', '.join(s.name for s in scenario.scenes)})")
    if not scenes:
        raise ValueError("the scenario has no scenes to run (scenes: [])")
    calibration, calibration_table = calibrate_plane(scenario, log=log)
    results = run_scenes(scenario, calibration, scenes, seed=seed, meshcat=meshcat, log=log)
    figures: list[Path] = []
    rows = []
    for result in results:
        figures += write_episode_figures(Path(out), result, threshold=scenario.snake.threshold,
                                         max_hits=scenario.snake.max_hits)
        rows.append({**result_row(result), "target": _scene_target(result.rule),
                     "ok": "yes" if result.ok else "NO"})
    values: dict[str, Any] = {
        "scenes": len(results),
        "found_fraction": float(np.mean([r.found for r in results])),
        "calibration_rms_mm": calibration.rms_error_m * 1000,
        "path_rms_mm": _worst(results, "path_rms_mm", ("combined", "length", "area")),
        "path_max_mm": _worst(results, "path_max_mm", ("combined", "length", "area")),
        "largest_gap_mm": _worst(results, "largest_gap_mm", ("combined", "length", "area")),
        "objects_moved_mm": _worst(results, "objects_moved_mm", ("combined", "length", "area")),
    }
    for rule in ("combined", "length", "area"):
        mean = _worst(results, "snake_mean_px", (rule,))
        if mean is not None:
            values[f"{rule}_snake_mean_px"] = mean
    hausdorff = _worst(results, "snake_hausdorff_px", ("combined",))
    if hausdorff is not None:
        values["combined_snake_hausdorff_px"] = hausdorff
    return RunOutcome(values=values, figures=figures,
                      tables={"per scene": rows, "plane calibration": calibration_table},
                      results=results)


# --------------------------------------------------------------------------- evaluation
def prepare(out: Path, *, scenario: BoundaryScenario, seed: int = 0,
            log: Callable[[str], None] = print) -> PlaneCalibration:
    """The knowledge of an evaluation: the plane calibration (once)."""
    calibration, _ = calibrate_plane(scenario, log=log)
    return calibration


class BoundaryTrials:
    """The loop built once with one body per random shape; a random scene per trial (the
    trial ends when the tool has gone round: the way home is not measured)."""

    def __init__(self, scenario: BoundaryScenario, knowledge: PlaneCalibration) -> None:
        self.scenario = scenario
        self.loop = BoundaryLoop(scenario, knowledge, random_pool(scenario))

    def run_trial(self, seed: int) -> dict[str, Any]:
        scene = random_scene(self.scenario, seed)
        result = self.loop.run(scene, seed=seed, home=False)
        return {"seed": int(seed), "success": result.ok, "reason": result.reason,
                **scene_parameters(scene, self.scenario), **result_row(result)}


def make_runner(scenario: BoundaryScenario, knowledge: PlaneCalibration) -> BoundaryTrials:
    return BoundaryTrials(scenario, knowledge)


def _median(rows: list[dict[str, Any]], key: str, rules: tuple[str, ...]) -> float | None:
    values = [float(r[key]) for r in rows if key in r and r.get("rule") in rules]
    if not values:
        return None
    return float(np.median([math.inf if math.isnan(v) else v for v in values]))


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Success rate and the medians (and worst) of the errors over trial rows."""
    out: dict[str, Any] = {
        "trials": len(rows),
        "success_rate": float(np.mean([bool(r["success"]) for r in rows])) if rows else 0.0,
    }
    every = ("combined", "length", "area")
    for key, value in (
        ("combined_snake_mean_px", _median(rows, "snake_mean_px", ("combined",))),
        ("combined_snake_hausdorff_px", _median(rows, "snake_hausdorff_px", ("combined",))),
        ("length_snake_mean_px", _median(rows, "snake_mean_px", ("length",))),
        ("path_rms_mm", _median(rows, "path_rms_mm", every)),
        ("path_max_mm", _median(rows, "path_max_mm", every)),
    ):
        if value is not None:
            out[key] = value
    worst = [float(r["path_max_mm"]) for r in rows if "path_max_mm" in r]
    if worst:
        out["path_max_mm_worst"] = float(max(math.inf if math.isnan(v) else v for v in worst))
    return out


_SNAKE = "Fig. 9/10 (no figure)"
_PATH = "§2.5 (no figure)"

BEHAVIOUR = Behaviour(
    name="boundary",
    title="2. Moving along object boundaries (snake)",
    section="chapter 2",
    summary="snake boundary extraction (length/area rules) and boundary following",
    load_scenario=load_boundary_scenario,
    run=run,
    metrics=(
        Metric(key="scenes", label="scenes run"),
        Metric(key="found_fraction", label="boundaries found (fraction of scenes)",
               target=Target(op=">=", bound=1.0)),
        Metric(key="calibration_rms_mm", label="plane calibration residual (rms)", unit="mm"),
        Metric(key="combined_snake_mean_px", label="combined rules: snake to true boundary "
               "(mean, worst scene)", unit="px", report=_SNAKE,
               target=Target(op="<=", bound=SNAKE_MEAN_PX["combined"]), required=False),
        Metric(key="combined_snake_hausdorff_px", label="combined rules: snake to true "
               "boundary (Hausdorff, worst scene)", unit="px", report=_SNAKE,
               target=Target(op="<=", bound=float(SNAKE_HAUSDORFF_PX["combined"])),
               required=False),
        Metric(key="length_snake_mean_px", label="length rule: snake to convex hull (mean, "
               "worst scene)", unit="px", report="Fig. 6 (no figure)",
               target=Target(op="<=", bound=SNAKE_MEAN_PX["length"]), required=False),
        Metric(key="area_snake_mean_px", label="area rule: snake to true boundary (mean, "
               "worst scene)", unit="px", report="Fig. 8 (no figure)",
               target=Target(op="<=", bound=SNAKE_MEAN_PX["area"]), required=False),
        Metric(key="path_rms_mm", label="tool path to raised true boundary (rms, worst "
               "scene)", unit="mm", report=_PATH, target=Target(op="<=", bound=PATH_RMS_MM)),
        Metric(key="path_max_mm", label="tool path to raised true boundary (max, worst "
               "scene)", unit="mm", report=_PATH, target=Target(op="<=", bound=PATH_MAX_MM)),
        Metric(key="largest_gap_mm", label="widest corner the path cuts (worst scene)",
               unit="mm"),
        Metric(key="objects_moved_mm", label="objects displaced by the arm (worst scene)",
               unit="mm"),
    ),
    options=(
        Option(name="scene", help="run only the scene of this name (boundary)",
               commands=("run",)),
    ),
    evaluation=Evaluation(
        prepare=prepare,
        make_runner=make_runner,
        summarise=summarise,
        summary_metrics=(
            Metric(key="trials", label="trials"),
            Metric(key="success_rate", label="snake within its bound and path within "
                   f"rms {PATH_RMS_MM:g} / max {PATH_MAX_MM:g} mm",
                   target=Target(op=">=", bound=0.9)),
            Metric(key="combined_snake_mean_px", label="one object, combined rules: snake "
                   "mean (median)", unit="px", target=Target(op="<=", bound=1.0),
                   required=False),
            Metric(key="combined_snake_hausdorff_px", label="one object, combined rules: "
                   "snake Hausdorff (median)", unit="px", target=Target(op="<=", bound=3.0),
                   required=False),
            Metric(key="length_snake_mean_px", label="assemblies, length rule: snake mean to "
                   "the hull (median)", unit="px", target=Target(op="<=", bound=1.5),
                   required=False),
            Metric(key="path_rms_mm", label="tool path rms (median)", unit="mm",
                   target=Target(op="<=", bound=PATH_RMS_MM)),
            Metric(key="path_max_mm", label="tool path max (median)", unit="mm",
                   target=Target(op="<=", bound=PATH_MAX_MM)),
            Metric(key="path_max_mm_worst", label="tool path max (worst trial)", unit="mm"),
        ),
        scene_columns=("objects", "shapes", "gap_mm", "nadir_mm", "selection_mm"),
        error_columns=("snake_mean_px", "snake_hausdorff_px", "path_rms_mm", "path_max_mm"),
        default_trials=20,
    ),
)
