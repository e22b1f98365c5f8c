"""Entry points of the refrigerator behaviour for the registry: run, evaluate, bench, targets."""

from __future__ import annotations

import time
from dataclasses import replace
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
from kiel_drake.behaviors.fridge import calibration, ik, scene
from kiel_drake.behaviors.fridge.episode import FridgeLoop
from kiel_drake.behaviors.fridge.feasibility import PlannedPath, TrueGeometry, check_feasible
from kiel_drake.behaviors.fridge.figures import write_figures
from kiel_drake.behaviors.fridge.knowledge import FridgeKnowledge, prepare
from kiel_drake.behaviors.fridge.measurement import FridgeResult
from kiel_drake.behaviors.fridge.scene import load_fridge_scenario
from kiel_drake.behaviors.fridge.schema import FridgeScenario

__all__ = ["BEHAVIOUR", "run", "bench", "FridgeTrials", "trial_row", "summarise",
           "prepare_knowledge", "make_runner", "comparison_rows", "navigation_step_rows",
           "feasible_arrangement", "with_layouts", "FEASIBILITY_PADDING"]

#: Offsets (m) along y of the extra starts of the Fig. 29 paths, beside the run's start.
FIGURE_START_OFFSETS = (-0.15, -0.08, 0.08, 0.15)


def _knowledge_folder(out: Path, knowledge_dir: str | None) -> Path:
    return Path(knowledge_dir) if knowledge_dir else Path(out) / "knowledge"


def prepare_knowledge(out: Path, *, scenario: FridgeScenario, seed: int = 0, log=print,
                      knowledge_dir: str | None = None, relearn: bool = False,
                      map_fn=None, **_options: Any) -> FridgeKnowledge:
    """The HME and the IK mixture, loaded from ``knowledge_dir`` (default ``OUT/knowledge``)
    or learned and saved there (their networks fitted through ``map_fn`` when given)."""
    return prepare(_knowledge_folder(out, knowledge_dir), seed=seed, relearn=relearn, log=log,
                   map_fn=map_fn)


def _episode_row(result: FridgeResult) -> dict[str, Any]:
    return {
        "reached_1cm": result.reached,
        "goal_err_mm": result.goal_error_mm,
        "min_clearance_mm": result.min_clearance_mm,
        "clearance_pair": result.clearance_pair,
        "object_clearance_mm": result.object_clearance_mm,
        "path_ratio": result.path_ratio,
        "lifted": result.lifted,
        "goal_rise_mm": result.goal_rise_mm,
        "obstacle_points": result.obstacle_points,
        "skipped_frames": int(result.observation.skipped_frames),
        "repellers": result.repellers,
        "virtual": result.virtual_repellers,
        "occupied_conflict": result.occupied_conflict,
        "phase": result.phase,
        "sim_s": result.sim_time,
        "wall_s": result.wall_time,
        "reset_s": result.reset_time,
    }


def run(out: Path, *, scenario: FridgeScenario, seed: int = 0, meshcat=None, log=print,
        knowledge_dir: str | None = None, relearn: bool = False) -> RunOutcome:
    """Learn (or load), run the scenario's refrigerator scene once, write the figures."""
    out = Path(out)
    arrangement = scene.scenario_arrangement(scenario)
    knowledge = prepare_knowledge(out, scenario=scenario, seed=seed, log=log,
                                  knowledge_dir=knowledge_dir, relearn=relearn)
    loop = FridgeLoop(scenario, knowledge, meshcat=meshcat)
    result = loop.run(arrangement, seed=seed)  # checks the arrangement against the IK first
    log(f"episode: {result.phase} after {result.sim_time:.1f} s simulated, "
        f"{result.wall_time:.1f} s wall (loop built in {loop.build_time:.2f} s, reset "
        f"{result.reset_time:.2f} s)" + (f"; {result.message}" if result.message else ""))
    start = np.asarray(arrangement.start, dtype=float)
    starts = [start + [0.0, dy, 0.0] for dy in FIGURE_START_OFFSETS]
    figures = write_figures(out, scenario, result, starts)
    values = {
        "reached": result.reached,
        "collision_free": not result.collided,
        "goal_error_mm": result.goal_error_mm,
        "min_clearance_mm": result.min_clearance_mm,
        "object_clearance_mm": result.object_clearance_mm,
        "path_ratio": result.path_ratio,
        "lifted": result.lifted,
        "obstacle_points": result.obstacle_points,
        "repellers": result.repellers,
        "wall_s": result.wall_time,
    }
    objects = [{"model": p.model, "role": p.role, "kind": p.kind, "x": p.x, "y": p.y, "z": p.z,
                "tilt_deg": p.tilt_deg, "shift_mm": p.shift_mm} for p in result.final_poses]
    return RunOutcome(values=values, figures=figures,
                      tables={"episode": [_episode_row(result)],
                              "objects at the end (ground truth)": objects},
                      results=[result])


# --------------------------------------------------------------------------- evaluation
def trial_row(scenario: FridgeScenario, result: FridgeResult) -> dict[str, Any]:
    """The flat row of one trial: seed, success, reason, the scene, the errors."""
    a = result.arrangement
    row: dict[str, Any] = {"seed": result.seed, "success": result.success,
                           "reason": result.reason, "goal_x": a.goal.x, "goal_y": a.goal.y,
                           "start_y": a.start[1], "start_z": a.start[2]}
    for k, offset in enumerate(scene.line_offsets(scenario, a), start=1):
        row[f"o{k}_offset_mm"] = 1000.0 * offset
    row.update({
        # what the robot says of itself: it grasped where it saw the goal and lifted it
        "declared_success": result.phase == "done",
        "reached": result.reached,
        "collided": result.collided,
        "goal_err_mm": result.goal_error_mm,
        "goal_vision_err_mm": result.goal_vision_error_mm,
        "min_clearance_mm": result.min_clearance_mm,
        "object_clearance_mm": result.object_clearance_mm,
        "path_m": result.path_length,
        "path_ratio": result.path_ratio,
        "lifted": result.lifted,
        "obstacle_points": result.obstacle_points,
        "skipped_frames": int(result.observation.skipped_frames),
        "repellers": result.repellers,
        "virtual": result.virtual_repellers,
        "phase": result.phase,
        "message": result.message.strip("; "),
        "max_shift_mm": max((p.shift_mm for p in result.final_poses if p.role != "goal"),
                            default=0.0),
        "sim_s": result.sim_time,
        "wall_s": result.wall_time,
        "reset_s": result.reset_time,
    })
    return row


#: A layout is used only if the arm can reach the goal keeping this much room from the
#: cabinet and the obstacles on the true geometry (m; twice the 10 mm clearance target).
FEASIBILITY_PADDING = 0.02


def with_layouts(scenario: FridgeScenario, layouts: str | None) -> FridgeScenario:
    """The scenario with the layout generator ``layouts`` (None: its own)."""
    if not layouts:
        return scenario
    if layouts not in scene.LAYOUT_GENERATORS:
        raise ValueError(f"--layouts: unknown layout generator '{layouts}' (known: "
                         f"{', '.join(scene.LAYOUT_GENERATORS)})")
    return replace(scenario, layouts=replace(scenario.layouts, generator=layouts))


def feasible_arrangement(scenario: FridgeScenario, seed: int
                         ) -> tuple[scene.Arrangement, int, PlannedPath]:
    """The first draw of ``seed``'s scenes on which a collision-free path for the arm exists
    on the true geometry (OMPL RRT-Connect with Drake's collision checker, padding
    :data:`FEASIBILITY_PADDING`); the draw and the plan (the full-knowledge baseline)."""
    plan = None
    for draw in range(max(1, int(scenario.layouts.max_draws))):
        arrangement = scene.random_arrangement(scenario, seed, draw)
        try:
            scene.check_arrangement(scenario, arrangement, "layout", "")
        except Exception:
            continue
        plan = check_feasible(scenario, arrangement, padding=FEASIBILITY_PADDING, seed=seed)
        if plan.found:
            return arrangement, draw, plan
    raise ValueError(f"layouts '{scenario.layouts.generator}', seed {seed}: no feasible scene "
                     f"in {scenario.layouts.max_draws} draws"
                     + (f" (last: {plan.message})" if plan is not None else ""))


class FridgeTrials:
    """The loop built once; trial after trial over the scenario's random layouts, each
    checked feasible on the true geometry first (:func:`feasible_arrangement`)."""

    def __init__(self, scenario: FridgeScenario, knowledge: FridgeKnowledge,
                 layouts: str | None = None) -> None:
        self.scenario = with_layouts(scenario, layouts)
        self.loop = FridgeLoop(self.scenario, knowledge)

    def run_trial(self, seed: int) -> dict[str, Any]:
        arrangement, draw, plan = feasible_arrangement(self.scenario, seed)
        row = trial_row(self.scenario, self.loop.run(arrangement, seed=seed))
        # The planning geometry's clearances are true signed distances (its padding added back).
        geometry = plan.geometry or TrueGeometry(self.scenario, arrangement)
        row.update({"layout": self.scenario.layouts.generator, "draw": draw,
                    "rrt_length": plan.length,
                    "rrt_clearance_mm": 1000.0 * geometry.path_clearance(plan.path, 0.01),
                    "rrt_s": plan.plan_time})
        return row


def make_runner(scenario: FridgeScenario, knowledge: FridgeKnowledge,
                **options: Any) -> FridgeTrials:
    """Build the loop once (``layouts``: the layout generator; the other options concern
    the knowledge, used by ``prepare``)."""
    return FridgeTrials(scenario, knowledge, layouts=options.get("layouts"))


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Reached, collisions, clearance, goal error, path ratio and times over trial rows."""
    def values(key: str) -> np.ndarray:
        return np.array([r[key] for r in rows if key in r], dtype=float)

    def stat(fn, key: str) -> float:
        v = values(key)
        v = v[np.isfinite(v)]
        return float(fn(v)) if v.size else float("nan")

    n = len(rows)
    return {
        "trials": n,
        "reached_fraction": float(np.mean([bool(r.get("reached")) for r in rows])) if n else 0.0,
        "collisions": int(sum(bool(r.get("collided")) for r in rows)),
        "success_fraction": float(np.mean([bool(r["success"]) for r in rows])) if n else 0.0,
        "min_clearance_mm": stat(np.min, "min_clearance_mm"),
        "min_object_clearance_mm": stat(np.min, "object_clearance_mm"),
        "goal_error_mean_mm": stat(np.mean, "goal_err_mm"),
        "goal_vision_error_mean_mm": stat(np.mean, "goal_vision_err_mm"),
        "goal_vision_error_max_mm": stat(np.max, "goal_vision_err_mm"),
        "path_ratio_mean": stat(np.mean, "path_ratio"),
        "path_m_mean": stat(np.mean, "path_m"),
        "rrt_length_mean": stat(np.mean, "rrt_length"),
        "rrt_clearance_mm_min": stat(np.min, "rrt_clearance_mm"),
        # stopped by the navigator, or by the episode's time limit (its phase is where it was)
        "stopped": int(sum(r.get("phase") == "stopped"
                           or str(r.get("message", "")).find("stopped: ") >= 0 for r in rows)),
        "path_ratio_max": stat(np.max, "path_ratio"),
        "lifted": int(sum(bool(r.get("lifted")) for r in rows)),
        "wall_s_mean": stat(np.mean, "wall_s"),
        "reset_s_mean": stat(np.mean, "reset_s"),
    }


def navigation_step_rows(scenario: FridgeScenario, mixture, seed: int = 0,
                         n_points: int = 80, n_steps: int = 300) -> list[dict[str, Any]]:
    """Wall time of one navigation step — the field update (new obstacle points, side
    choice, one field step with the guard's distances) plus one IK-mixture query — with the
    repairs and with the report's plain field; ``n_points`` obstacle points seen in three
    sensing pairs (as the loop senses), the steps in between only stepping."""
    from kiel_drake.planning.force_field import ForceField, Navigator

    nav = scenario.navigation
    rng = np.random.default_rng(seed)
    start, goal = np.array([0.56, 0.15, 0.38]), np.array([0.74, 0.0, 0.375])
    centres = np.array([[0.68, 0.08], [0.80, -0.17], [0.80, 0.17]])
    pts = np.column_stack([centres[rng.integers(0, 3, n_points)]
                           + rng.normal(0, 0.015, (n_points, 2)),
                           rng.uniform(0.33, 0.42, n_points)])
    room = (ik.WORKSPACE_LO + scene.WORKSPACE_MARGIN, ik.WORKSPACE_HI - scene.WORKSPACE_MARGIN)
    rows = []
    for label, repairs in (("navigation step, repairs", True), ("navigation step, plain "
                                                                  "field", False)):
        ff = ForceField(goal, clearance=nav.clearance, inaccuracy=nav.inaccuracy,
                        circulation=nav.circulation if repairs else 0.0,
                        hand_length=nav.hand_length if repairs else 0.0,
                        hand_clearance=nav.hand_clearance if repairs else None,
                        planar=repairs)
        navigator = Navigator(ff, step_length=nav.step_length, choose_sides=repairs,
                              room=room, merge_distance=nav.merge_distance if repairs else None)
        P = start.copy()
        times = []
        for k in range(n_steps):
            batch = k // (n_steps // 3) if k % (n_steps // 3) == 0 else None
            seen = None if batch is None else pts[batch * n_points // 3:
                                                  (batch + 1) * n_points // 3]
            t0 = time.perf_counter()
            nxt = navigator.advance(P, seen)
            if repairs:
                ff.hand_distances(nxt)
            mixture.query(np.clip(nxt, *room))
            times.append(time.perf_counter() - t0)
            P = np.clip(nxt, *room)
            if navigator.reached:
                navigator.reached = False
                P = start.copy()
        t = 1000.0 * np.array(times)
        # Judged on the median: on a shared machine the tail is other processes' time.
        rows.append({"stage": label, "repellers": len(ff.repellers),
                     "median_ms": float(np.median(t)), "mean_ms": float(t.mean()),
                     "p95_ms": float(np.percentile(t, 95)), "target_ms": 2.0,
                     "ok": bool(np.median(t) <= 2.0)})
    return rows


def comparison_rows(runs: dict[tuple[str, str], list[dict[str, Any]]]
                    ) -> list[dict[str, Any]]:
    """One table of planners on the same layouts (issue #14): ``runs`` maps (planner,
    layouts) to the trial rows of an evaluation; the full-knowledge baseline (OMPL
    RRT-Connect on the true geometry, shortened) is read from the ``rrt_*`` columns of the
    same rows (one plan per trial's scene)."""
    out: list[dict[str, Any]] = []

    def finite(values) -> np.ndarray:
        v = np.array([float(x) for x in values], dtype=float)
        return v[np.isfinite(v)]

    rrt_done: set[str] = set()
    for (planner, layouts), rows in runs.items():
        if not rows:
            continue
        reached = [r for r in rows if str(r.get("reached")) == "True"]
        clear = finite(r.get("min_clearance_mm", "nan") for r in rows)
        length = finite(r.get("path_m", "nan") for r in reached)
        out.append({"planner": planner, "layouts": layouts, "trials": len(rows),
                    "reached": len(reached),
                    "collisions": sum(str(r.get("collided")) == "True" for r in rows),
                    "stopped_msg": sum("stopped" in str(r.get("message", "")) for r in rows),
                    "path_m_mean": float(length.mean()) if length.size else float("nan"),
                    "min_clearance_mm": float(clear.min()) if clear.size else float("nan")})
        if layouts not in rrt_done and all("rrt_length" in r for r in rows):
            rrt_done.add(layouts)
            rl = finite(r["rrt_length"] for r in rows)
            rc = finite(r.get("rrt_clearance_mm", "nan") for r in rows)
            out.append({"planner": "RRT-Connect (OMPL, true geometry)", "layouts": layouts,
                        "trials": len(rows), "reached": int(rl.size), "collisions": 0,
                        "stopped_msg": 0,
                        "path_m_mean": float(rl.mean()) if rl.size else float("nan"),
                        "min_clearance_mm": float(rc.min()) if rc.size else float("nan")})
    return out


def bench(*, seed: int = 0, trials: int = 1, log=print) -> list[dict[str, Any]]:
    """IK mixture vs Drake IK on the RX90 (§4.4), reconstruction on rendered images (§4.3)
    and the navigation step (§4.5: field update + one IK query)."""
    log("IK mixture vs Drake InverseKinematics ...")
    rows = ik.ik_benchmark_rows(seed)
    log("navigation step (field update + one IK-mixture query) ...")
    nav_rows = navigation_step_rows(load_fridge_scenario(), ik.train_ik(seed=seed), seed)
    log("HME on rendered dot-sheet images (held-out sequence) ...")
    rec, _ = calibration.reconstruction_rows(seed)
    return rows + nav_rows + rec


_KNOWLEDGE_OPTIONS = (
    Option(name="layouts", help="fridge: layout generator of the trials (flanking: an "
           "obstacle on each side; blocked: one within 3 cm of the start-goal line; "
           "cluttered: three or more); default the scenario's layouts.generator",
           choices=tuple(scene.LAYOUT_GENERATORS), commands=("evaluate",)),
    Option(name="knowledge-dir", help="fridge: folder of the HME and IK mixture files (loaded "
           "if both are there, else learned and saved there; default OUT/knowledge)"),
    Option(name="relearn", help="fridge: calibrate and train again even if the knowledge "
           "files exist", flag=True),
)

BEHAVIOUR = Behaviour(
    name="fridge",
    title="4. Navigating with RBF networks (refrigerator)",
    section="chapter 4",
    summary="eye-in-hand camera, HME reconstruction, IK mixture, force field into a "
            "refrigerator",
    load_scenario=load_fridge_scenario,
    run=run,
    metrics=(
        Metric(key="reached", label="goal reached within 1 cm (grasp position)",
               report="the goal can is approached (Fig. 25)", target=Target(op="==", bound=True)),
        Metric(key="collision_free", label="no collision (min clearance > 0)",
               report="obstacles bypassed", target=Target(op="==", bound=True)),
        Metric(key="goal_error_mm", label="goal error at the grasp", unit="mm",
               report="IK mixture: about 3 mm mean positioning error (§4.4)"),
        Metric(key="min_clearance_mm", label="min clearance arm/hand (cabinet, obstacles)",
               unit="mm"),
        Metric(key="object_clearance_mm", label="min clearance from the obstacles", unit="mm"),
        Metric(key="path_ratio", label="hand path / straight distance"),
        Metric(key="lifted", label="goal grasped and lifted"),
        Metric(key="obstacle_points", label="reconstructed obstacle points (Fig. 26)",
               report="points on G, H1 and H2 (Fig. 26)"),
        Metric(key="repellers", label="repellers in the field (Fig. 29)"),
        Metric(key="wall_s", label="wall time of the episode", unit="s"),
    ),
    options=_KNOWLEDGE_OPTIONS,
    evaluation=Evaluation(
        prepare=prepare_knowledge,
        trains_in_parallel=True,
        make_runner=make_runner,
        summarise=summarise,
        summary_metrics=(
            Metric(key="trials", label="trials"),
            Metric(key="reached_fraction", label="goal reached within 1 cm",
                   target=Target(op=">=", bound=0.95)),
            Metric(key="collisions", label="trials with a collision",
                   target=Target(op="==", bound=0)),
            Metric(key="success_fraction", label="reached without collision"),
            Metric(key="min_clearance_mm", label="min clearance (all trials)", unit="mm"),
            Metric(key="min_object_clearance_mm", label="min clearance from obstacles",
                   unit="mm"),
            Metric(key="goal_error_mean_mm", label="goal error (mean)", unit="mm"),
            Metric(key="goal_vision_error_mean_mm", label="goal from the camera: error "
                   "(mean, horizontal)", unit="mm"),
            Metric(key="goal_vision_error_max_mm", label="goal from the camera: error (max)",
                   unit="mm"),
            Metric(key="path_ratio_mean", label="path ratio (mean)"),
            Metric(key="path_ratio_max", label="path ratio (max)"),
            Metric(key="path_m_mean", label="hand path start to grasp (mean)", unit="m"),
            Metric(key="rrt_length_mean", label="baseline: RRT-Connect path, shortened "
                   "(mean, full knowledge)", unit="m"),
            Metric(key="rrt_clearance_mm_min", label="baseline: RRT-Connect min clearance",
                   unit="mm"),
            Metric(key="stopped", label="trials stopped with a message"),
            Metric(key="lifted", label="goals lifted"),
            Metric(key="wall_s_mean", label="wall time per trial (mean)", unit="s"),
            Metric(key="reset_s_mean", label="reset of the built loop per trial (mean)",
                   unit="s"),
        ),
        scene_columns=("goal_x", "goal_y", "start_y", "start_z", "o1_offset_mm",
                       "o2_offset_mm"),
        error_columns=("goal_err_mm", "min_clearance_mm", "object_clearance_mm"),
        default_trials=20,
    ),
    bench=bench,
    bench_summary="IK mixture vs Drake IK on the RX90; HME reconstruction on rendered images",
)
