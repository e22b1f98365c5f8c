"""Entry points of the spanner behaviour for the registry: run, evaluate, bench, targets."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from kiel_drake.behaviors.description import (
    Behaviour,
    Evaluation,
    Metric,
    Option,
    RunOutcome,
    Target,
)
from kiel_drake.behaviors.spanner.application import ApplicationResult, SpannerApplications
from kiel_drake.behaviors.spanner.checks import demonstration_angles, in_view_problem, reach_problem
from kiel_drake.behaviors.spanner.figures import (
    obstacle_figure,
    tracking_figure,
    trajectory_figure,
)
from kiel_drake.behaviors.spanner.knowledge import SpannerKnowledge, learn_knowledge
from kiel_drake.behaviors.spanner.obstacle import ObstacleEpisode
from kiel_drake.behaviors.spanner.reports import (
    application_rows,
    budget_rows,
    learning_values,
    obstacle_values,
    tracking_benchmark,
)
from kiel_drake.behaviors.spanner.scenario import (
    SpannerScenario,
    load_spanner_scenario,
    random_pose,
)
from kiel_drake.behaviors.spanner.scene import SpannerPose, arc_points
from kiel_drake.io import write_figure, write_png

__all__ = ["BEHAVIOUR", "run", "bench", "prepare", "make_runner", "summarise", "SpannerTrials",
           "jittered"]


def jittered(pose: SpannerPose, scenario: SpannerScenario, seed: int) -> SpannerPose:
    """``pose`` for ``run --seed N``: as given for N = 0, else moved and turned by up to
    the scenario's ``application.seed_jitter`` / ``seed_jitter_deg``."""
    if seed == 0:
        return pose
    rng = np.random.default_rng(seed)
    a = scenario.application
    dx, dy = rng.uniform(-a.seed_jitter, a.seed_jitter, 2)
    return SpannerPose(x=pose.x + float(dx), y=pose.y + float(dy),
                       angle_deg=pose.angle_deg + float(rng.uniform(-1, 1) * a.seed_jitter_deg))


def _knowledge_option(knowledge: str | None) -> SpannerKnowledge | None:
    return None if knowledge is None else SpannerKnowledge.load(Path(knowledge))


def run(out: Path, *, scenario: SpannerScenario, seed: int = 0, meshcat=None, log=print,
        knowledge: str | None = None, max_nodes: int | None = None) -> RunOutcome:
    """Calibrate, demonstrate, learn (or load ``knowledge``), apply at every application
    pose, then past the obstacle (Fig. 22b); figures under ``out``."""
    out = Path(out)
    t0 = time.perf_counter()
    poses = [jittered(p, scenario, seed) for p in scenario.application.poses]
    angles = demonstration_angles(scenario)
    for k, pose in enumerate(poses):
        problem = in_view_problem(scenario.station, arc_points(pose, angles)) or reach_problem(
            pose, angles, np.asarray(scenario.station.q0, float))
        if problem:
            raise ValueError(f"--seed {seed} moves application.poses[{k}] to {pose.text()}: "
                             f"{problem}")
    loaded = _knowledge_option(knowledge)
    values: dict[str, Any] = {}
    figures: list[Path] = []
    learning = None
    if loaded is None:
        learning = learn_knowledge(scenario, log=log)
        known = learning.knowledge
        known.save(out)
        values.update(learning_values(learning))
        figures.append(write_png(out / "spanner_tracking.png",
                                 tracking_figure(learning.demonstration, [0, 15, 30])))
    else:
        known = loaded
        log(f"knowledge loaded from {knowledge}")
    applications = SpannerApplications(scenario, known, max_nodes=max_nodes, meshcat=meshcat)
    results: list[ApplicationResult] = []
    for pose in poses:
        log(f"application: spanner at {pose.text()} ...")
        results.append(applications.run(pose, log=log))
    done = [r.done for r in results]
    turns = np.degrees([r.screw_turn for r in results])
    worst_turn = float(turns[np.argmax(np.abs(turns - 90.0))])
    values.update({
        "applications_done": float(np.mean(done)),
        "path_deviation_max_mm": max(1e3 * float(r.path_deviation.max()) if len(r.path)
                                     else float("nan") for r in results),
        "placed_node_deviation_max_mm": max(1e3 * float(r.node_deviation.max())
                                            if len(r.nodes) else float("nan")
                                            for r in results),
        "screw_turn_deg": worst_turn,
        "nodes_given_up": sum(len(r.skipped) for r in results),
        "application_time": " / ".join(f"{r.sim_time:.1f}/{r.wall_time:.1f}"
                                       for r in results),
    })
    if learning is not None:
        figures.append(write_figure(out / "spanner_trajectory.png", trajectory_figure(
            learning.demonstration, learning.learned, results), dpi=110))
    obstacle = None
    if scenario.obstacle.enabled and max_nodes is None:
        log(f"obstacle (Fig. 22b): free gripper, box at node {scenario.obstacle.blocked_node}"
            " ...")
        obstacle = ObstacleEpisode(scenario, known).run(log=log)
        figures.append(write_figure(out / "spanner_obstacle.png", obstacle_figure(obstacle),
                                    dpi=110))
        values.update(obstacle_values(obstacle, "learned above" if loaded is None
                                      else "loaded"))
    values["total_wall_s"] = round(time.perf_counter() - t0, 1)
    tables = {"applications": application_rows(results)}
    if learning is not None:
        tables["error sources"] = budget_rows(learning, results)
    return RunOutcome(values=values, figures=figures, tables=tables,
                      results=[r for r in (learning, *results, obstacle) if r is not None])


# --------------------------------------------------------------------------- evaluation
def _range_corners(scenario: SpannerScenario) -> list[SpannerPose]:
    r = scenario.evaluation
    return [SpannerPose(x=x, y=y, angle_deg=a) for x in r.x for y in r.y for a in r.angle_deg]


def prepare(out: Path, *, scenario: SpannerScenario, seed: int = 0, log=print,
            knowledge: str | None = None, max_nodes: int | None = None) -> SpannerKnowledge:
    """The knowledge, learned once (the calibration volume also covering the evaluation's
    pose range) or loaded from ``knowledge``."""
    loaded = _knowledge_option(knowledge)
    if loaded is not None:
        return loaded
    known = learn_knowledge(scenario, extra=_range_corners(scenario), log=log).knowledge
    known.save(Path(out))
    return known


class SpannerTrials:
    """The application loop built once; one random spanner pose per trial."""

    def __init__(self, scenario: SpannerScenario, knowledge: SpannerKnowledge, *,
                 max_nodes: int | None = None) -> None:
        self.scenario = scenario
        self.demo = knowledge.demonstration_pose
        self.applications = SpannerApplications(scenario, knowledge, max_nodes=max_nodes)

    def run_trial(self, seed: int) -> dict[str, Any]:
        pose = random_pose(self.scenario, seed)
        r = self.applications.run(pose, seed=seed)
        dev = 1e3 * float(r.path_deviation.max()) if len(r.path) else float("nan")
        turn = math.degrees(r.screw_turn)
        reasons = [] if r.done else [r.message]
        if not dev <= 2.0:
            reasons.append(f"path {dev:.2f} mm > 2")
        if not abs(turn - 90.0) <= 2.0:
            reasons.append(f"screw {turn:.1f} deg")
        return {
            "seed": int(seed), "success": not reasons, "reason": "; ".join(reasons),
            "x": pose.x, "y": pose.y, "angle_deg": pose.angle_deg,
            "from_demo_mm": 1e3 * math.hypot(pose.x - self.demo.x, pose.y - self.demo.y),
            "turn_from_demo_deg": pose.angle_deg - self.demo.angle_deg,
            "path_dev_max_mm": dev,
            "nodes_dev_max_mm": 1e3 * float(r.node_deviation.max()) if len(r.nodes)
            else float("nan"),
            "start_error_mm": 1e3 * r.start_error,
            "screw_deg": turn, "skipped": len(r.skipped),
            "declared_success": r.declared_success, "declared_reason": r.declared_reason,
            "measured_dev_max_mm": 1e3 * r.measured_deviation,
            "frames_skipped": r.frames_skipped,
            "sim_s": r.sim_time, "wall_s": r.wall_time,
        }


def make_runner(scenario: SpannerScenario, knowledge: SpannerKnowledge, *,
                max_nodes: int | None = None, **_: Any) -> SpannerTrials:
    return SpannerTrials(scenario, knowledge, max_nodes=max_nodes)


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Success rate and the worst figures over trial rows."""
    dev = np.array([r["path_dev_max_mm"] for r in rows], float)
    screw = np.array([abs(r["screw_deg"] - 90.0) for r in rows], float)
    nodes = np.array([r["nodes_dev_max_mm"] for r in rows], float)
    return {
        "trials": len(rows),
        "success_rate": float(np.mean([bool(r["success"]) for r in rows])) if rows else 0.0,
        "path_deviation_mean_mm": float(np.nanmean(dev)) if rows else float("nan"),
        "path_deviation_max_mm": float(np.max(dev)) if rows else float("nan"),
        "placed_nodes_max_mm": float(np.max(nodes)) if rows else float("nan"),
        "screw_error_max_deg": float(np.max(screw)) if rows else float("nan"),
    }


def bench(*, seed: int = 0, trials: int = 1, log=print) -> list[dict[str, Any]]:
    """Stereo tracking rate and accuracy on rendered 512×512 demonstration pairs."""
    return tracking_benchmark(load_spanner_scenario(), seed=seed, repeats=max(3, trials),
                              log=log)


_MM1 = Target(op="<=", bound=1.0)
_MM2 = Target(op="<=", bound=2.0)

def _m(key: str, label: str, unit: str = "", target: Target | None = None,
       required: bool = True, report: str = "-") -> Metric:
    return Metric(key=key, label=label, unit=unit, target=target, required=required,
                  report=report)


_OPT = False  # absent when the knowledge was loaded or the obstacle is off

METRICS = (
    _m("calibration_stops", "calibration stops used / tracked", required=_OPT),
    _m("dlt_rms_px", "DLT reprojection error (rms)", "px", Target(op="<=", bound=0.5), _OPT),
    _m("dlt_max_px", "DLT reprojection error (max)", "px", required=_OPT),
    _m("triangulation_held_out_mm", "triangulation error, held-out calibration stops (mean)",
       "mm", required=_OPT),
    _m("triangulation_demo_mm", "triangulation error, demonstration stops (mean)", "mm",
       required=_OPT),
    _m("triangulation_mean_mm", "triangulation error over the workspace (mean)", "mm", _MM1,
       _OPT),
    _m("triangulation_max_mm", "triangulation error over the workspace (max)", "mm",
       required=_OPT),
    _m("stereo_rejected", "stereo points refused (held-out / demonstration)", required=_OPT),
    _m("demo_found", "demonstration: stops used (found in both, consistent)", required=_OPT),
    _m("learned_raw_radius_mm", "learned, raw: max radius deviation", "mm", required=_OPT),
    _m("learned_radius_mm", "learned, smoothed: max radius deviation", "mm", _MM1, _OPT,
       report="3 mm"),
    _m("learned_circle_mm", "learned, smoothed: max 3-D distance from the circle", "mm",
       _MM1, _OPT),
    _m("applications_done", "applications finished (fraction)", "",
       Target(op=">=", bound=1.0)),
    _m("path_deviation_max_mm", "application: true path from the ideal circle (max)", "mm",
       _MM2),
    _m("placed_node_deviation_max_mm", "application: placed nodes from the circle (max)",
       "mm"),
    _m("screw_turn_deg", "application: screw turned (farthest from 90)", "deg",
       Target(op="within", bound=(88.0, 92.0))),
    _m("nodes_given_up", "application: nodes given up (Fig. 22b)"),
    _m("application_time", "application: simulated / wall time", "s"),
    _m("obstacle_knowledge", "obstacle: knowledge (calibration, trajectory)", required=_OPT),
    _m("obstacle_done", "obstacle: finished", "", Target(op="==", bound="done"), _OPT),
    _m("obstacle_nodes", "obstacle: blocked / body-blocked / given-up nodes", required=_OPT),
    _m("obstacle_depth_mm", "obstacle: body depth in the box at the blocked node", "mm",
       required=_OPT),
    _m("obstacle_clearance_mm", "obstacle: closest approach to the blocked node", "mm",
       Target(op=">=", bound=3.0), _OPT),
    _m("obstacle_before_mm", "obstacle: path deviation before the box (max)", "mm",
       required=_OPT),
    _m("obstacle_at_mm", "obstacle: path deviation at the box (max)", "mm", required=_OPT),
    _m("obstacle_after_mm", "obstacle: path deviation after the box (max)", "mm",
       required=_OPT),
    _m("obstacle_after_nodes_mm", "obstacle: node deviation after the box (mean)", "mm",
       _MM2, _OPT),
    _m("obstacle_after_nodes_max_mm", "obstacle: node deviation after the box (max)", "mm",
       required=_OPT),
    _m("obstacle_returned_mm", "obstacle: node deviation after returning (mean / max)", "mm",
       required=_OPT),
    _m("obstacle_ideal_mm", "obstacle: same, nodes placed at the true start", "mm",
       required=_OPT),
    _m("obstacle_stereo_mm", "obstacle: stereo error of the input (mean / max)", "mm",
       required=_OPT),
    _m("obstacle_found", "obstacle: updates with the point found in both", "fraction",
       required=_OPT),
    _m("obstacle_time", "obstacle: simulated / wall time", "s", required=_OPT),
    _m("total_wall_s", "total wall time", "s"),
)

BEHAVIOUR = Behaviour(
    name="spanner",
    title="3. Learning gripper trajectories (screw spanner)",
    section="chapter 3",
    summary="learn a spanner trajectory from stereo images and turn the screw with it",
    load_scenario=load_spanner_scenario,
    run=run,
    metrics=METRICS,
    options=(
        Option(name="knowledge", help="spanner: folder with a saved stereo calibration and "
               "trajectory structure (from 'run spanner') instead of learning them"),
        Option(name="max-nodes", help="spanner: execute only the first N nodes (short runs)",
               type=int),
    ),
    evaluation=Evaluation(
        prepare=prepare,
        make_runner=make_runner,
        summarise=summarise,
        summary_metrics=(
            Metric(key="trials", label="trials"),
            Metric(key="success_rate", label="done, path within 2 mm, screw 90 +- 2 deg",
                   target=Target(op=">=", bound=0.95)),
            Metric(key="path_deviation_mean_mm", label="path deviation, per trial max (mean)",
                   unit="mm"),
            Metric(key="path_deviation_max_mm", label="path deviation (max)", unit="mm"),
            Metric(key="placed_nodes_max_mm", label="placed nodes' deviation (max)", unit="mm"),
            Metric(key="screw_error_max_deg", label="screw turn error (max)", unit="deg"),
        ),
        scene_columns=("x", "y", "angle_deg", "from_demo_mm"),
        error_columns=("path_dev_max_mm", "screw_deg"),
    ),
    bench=bench,
    bench_summary="stereo gripper tracking rate and accuracy on rendered 512x512 pairs",
)
