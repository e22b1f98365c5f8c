"""Entry points of the arrange behaviour for the registry: run, evaluate, targets."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from kiel_drake.behaviors.arrange.episode import ArrangeLoop, ArrangeResult
from kiel_drake.behaviors.arrange.figures import demonstration_figures, result_figures
from kiel_drake.behaviors.arrange.knowledge import ArrangeKnowledge
from kiel_drake.behaviors.arrange.knowledge import prepare as learn
from kiel_drake.behaviors.arrange.layout import fixed_scenes, random_scene, scene_parameters
from kiel_drake.behaviors.arrange.measurement import POSITION_MM, ROTATION_DEG
from kiel_drake.behaviors.arrange.scenario import ArrangeScenario, load_arrange_scenario
from kiel_drake.behaviors.arrange.scene import RelationSpec
from kiel_drake.behaviors.description import (
    Behaviour,
    Evaluation,
    Metric,
    Option,
    RunOutcome,
    Target,
)

__all__ = ["BEHAVIOUR", "run", "prepare", "make_runner", "summarise", "result_row",
           "ArrangeTrials", "chosen_relations", "knowledge_folder"]


def chosen_relations(scenario: ArrangeScenario, relation: str | None) -> list[RelationSpec]:
    """The relations ``--relation`` names: one of the scenario's (``on-top`` is
    ``on_top``), or ``both`` / ``all`` for all of them; ``ValueError`` otherwise."""
    if relation is None or relation in ("both", "all"):
        return list(scenario.relations)
    name = str(relation).replace("-", "_")
    known = [r.name for r in scenario.relations]
    if name not in known:
        raise ValueError(f"--relation {relation}: no such relation in the scenario (relations: "
                         f"{', '.join(known)}, or both/all)")
    return [scenario.relation(name)]


def knowledge_folder(out: Path, knowledge_dir: str | None) -> Path:
    """``--knowledge-dir`` or, by default, ``arrange_knowledge`` beside ``out`` (shared by
    ``run`` and ``evaluate``)."""
    return Path(knowledge_dir) if knowledge_dir else Path(out).parent / "arrange_knowledge"


def result_row(result: ArrangeResult) -> dict[str, Any]:
    """The measured figures of one trial as a flat table row."""
    return {
        "relation": result.relation, "seed": result.seed, "success": result.ok,
        "declared_success": result.declared_success, "reason": result.reason,
        "picked": result.picked or "-", "distractor_picked": result.distractor_picked,
        "position_error_mm": result.position_error_mm,
        "rotation_error_deg": result.rotation_error_deg,
        "height_error_mm": result.height_error_mm,
        "placed_mm": result.placement_error_mm, "placed_deg": result.placement_rotation_deg,
        "grasp_check": result.grasp_ok, "checked_by": result.grasp_checked_by or "-",
        "seen_mm": result.seen_position_mm, "seen_deg": result.seen_rotation_deg,
        "skipped": result.skipped_frames, "sim_s": result.sim_time, "wall_s": result.wall_time,
        "message": result.message,
    }


def _finite(values: list[float]) -> np.ndarray:
    a = np.asarray([v for v in values if isinstance(v, (int, float)) and math.isfinite(v)],
                   float)
    return a if a.size else np.array([np.nan])


def _statistics(rows: list[dict[str, Any]]) -> dict[str, Any]:
    acted = [r for r in rows if r.get("picked", "-") != "-"]
    pos = _finite([r["position_error_mm"] for r in acted])
    rot = _finite([r["rotation_error_deg"] for r in acted])
    on_top = [r for r in acted if math.isfinite(r.get("height_error_mm", math.nan))
              and r["height_error_mm"] > 0.0]
    return {
        "position_error_mean_mm": float(np.mean(pos)),
        "position_error_max_mm": float(np.max(pos)),
        "rotation_error_mean_deg": float(np.mean(rot)),
        "rotation_error_max_deg": float(np.max(rot)),
        "height_error_max_mm": float(np.max(_finite([r["height_error_mm"] for r in on_top]))),
        "distractor_picks": int(sum(bool(r["distractor_picked"]) for r in rows)),
        "checked_by_fingers": int(sum(r.get("checked_by") == "fingers" for r in rows)),
    }


def _per_relation(rows: list[dict[str, Any]]) -> str:
    parts = []
    for name in dict.fromkeys(r["relation"] for r in rows):
        mine = [r for r in rows if r["relation"] == name]
        s = _statistics(mine)
        parts.append(f"{name} {sum(bool(r['success']) for r in mine)}/{len(mine)} "
                     f"{s['position_error_mean_mm']:.2f}/{s['position_error_max_mm']:.2f} mm "
                     f"{s['rotation_error_mean_deg']:.2f} deg")
    return "; ".join(parts)


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Success rate, error statistics (over the trials in which the robot acted) and one
    line per relation (succeeded, position mean/max, rotation mean)."""
    out: dict[str, Any] = {
        "trials": len(rows),
        "success_rate": float(np.mean([bool(r["success"]) for r in rows])) if rows else 0.0,
        **_statistics(rows),
    }
    if rows:
        out["per_relation"] = _per_relation(rows)
    return out


# --------------------------------------------------------------------------- run
def run(out: Path, *, scenario: ArrangeScenario, seed: int = 0, meshcat=None,
        log: Callable[[str], None] = print, relation: str | None = None, trials: int = 1,
        knowledge_dir: str | None = None, relearn: bool = False) -> RunOutcome:
    """Learn (or load) models and calibration, demonstrate every relation, then restore the
    chosen relations on the scenario's fixed scenes or on ``trials`` random scenes each
    (seeds ``seed``, ``seed + 1``, ...); figures of the demonstrations and the trials."""
    chosen = chosen_relations(scenario, relation)
    if int(trials) < 1:
        raise ValueError(f"--trials must be at least 1, got {trials}")
    out = Path(out)
    prepared = learn(scenario, knowledge_folder(out, knowledge_dir), relearn=relearn, log=log)
    k = prepared.knowledge
    figures: list[Path] = []
    for demo in prepared.demonstrations.values():
        figures += demonstration_figures(out, demo, k.library)
    loop = ArrangeLoop(scenario, k, meshcat=meshcat)
    names = {r.name for r in chosen}
    episodes = [(name, rel, placed) for name, rel, placed in fixed_scenes(scenario)
                if rel.name in names]
    if not scenario.scenes:
        episodes = [(f"seed{seed + j}", rel, random_scene(scenario, rel, seed + j))
                    for rel in chosen for j in range(int(trials))]
    results, start = [], 0.0
    for name, rel, placed in episodes:
        trial_seed = int(name[4:]) if name.startswith("seed") and name[4:].isdigit() else seed
        result = loop.run(placed, rel, seed=trial_seed, scene=name, start_time=start)
        results.append(result)
        log(f"  {rel.name}, {name}: {result.message}; restored to "
            f"{result.position_error_mm:.2f} mm, {result.rotation_error_deg:.2f} deg"
            + ("" if result.ok else f" -- FAILED: {result.reason}"))
        figures += result_figures(out, result, k.library)
        if meshcat is not None:
            start = float(math.ceil(start + result.sim_time)) + 1.0
    rows = [result_row(r) for r in results]
    cal = k.calibration
    values: dict[str, Any] = {
        "trials": len(rows),
        "success_fraction": float(np.mean([r["success"] for r in rows])),
        "declared_agrees": bool(all(r["declared_success"] == r["success"] for r in rows)),
        **_statistics(rows),
        "calibration_rms_mm": cal.rms_error_m * 1000,
    }
    if cal.camera is not None:
        values["height_model_rms_mm"] = cal.height_rms_error_m * 1000
    if not any(r.on_top for r in chosen):
        values.pop("height_error_max_mm")
    tables = {"per trial": rows}
    if k.calibration_rows:
        tables["calibration"] = k.calibration_rows
    return RunOutcome(values=values, figures=figures, tables=tables, results=results)


# --------------------------------------------------------------------------- evaluation
def prepare(out: Path, *, scenario: ArrangeScenario, seed: int = 0,
            log: Callable[[str], None] = print, relation: str | None = None,
            knowledge_dir: str | None = None, relearn: bool = False) -> ArrangeKnowledge:
    """The knowledge of an evaluation (models, calibration, demonstrations), once."""
    chosen_relations(scenario, relation)  # refuse a bad --relation before any work
    return learn(scenario, knowledge_folder(out, knowledge_dir), relearn=relearn,
                 log=log).knowledge


class ArrangeTrials:
    """The loop built once; trial after trial from a reset Context. With several relations
    chosen, seed ``s`` restores relation ``s mod n`` (in the scenario's order)."""

    def __init__(self, scenario: ArrangeScenario, knowledge: ArrangeKnowledge, *,
                 relation: str | None = None) -> None:
        self.scenario = scenario
        self.relations = chosen_relations(scenario, relation)
        self.loop = ArrangeLoop(scenario, knowledge)

    def run_trial(self, seed: int) -> dict[str, Any]:
        rel = self.relations[int(seed) % len(self.relations)]
        placed = random_scene(self.scenario, rel, int(seed))
        result = self.loop.run(placed, rel, seed=int(seed), scene=f"seed{seed}")
        return {**scene_parameters(self.scenario, rel, placed), **result_row(result)}


def make_runner(scenario: ArrangeScenario, knowledge: ArrangeKnowledge, *,
                relation: str | None = None, knowledge_dir: str | None = None,
                **_: Any) -> ArrangeTrials:
    """The trial runner (``knowledge``/``relearn`` options were used by :func:`prepare`)."""
    return ArrangeTrials(scenario, knowledge, relation=relation)


_MM2 = Target(op="<=", bound=POSITION_MM)
_DEG1 = Target(op="<=", bound=ROTATION_DEG)
_FIG5 = "'high precision' (Fig. 5)"

BEHAVIOUR = Behaviour(
    name="arrange",
    title="1. Arranging objects by demonstration",
    section="chapter 1",
    summary="learn a spatial relation by demonstration and restore it (turning functions)",
    load_scenario=load_arrange_scenario,
    run=run,
    metrics=(
        Metric(key="trials", label="application trials (scenes)"),
        Metric(key="success_fraction", label="relations restored within 2 mm / 1 deg, "
               "grasp checked, no distractor moved (fraction)", report=_FIG5,
               target=Target(op=">=", bound=1.0)),
        Metric(key="declared_agrees", label="what the robot declared agrees with ground truth",
               target=Target(op="==", bound=True)),
        Metric(key="position_error_mean_mm", label="relation restored: position (mean)",
               unit="mm", report=_FIG5),
        Metric(key="position_error_max_mm", label="relation restored: position (max)",
               unit="mm", report=_FIG5, target=_MM2),
        Metric(key="rotation_error_mean_deg", label="relation restored: rotation, modulo the "
               "symmetry (mean)", unit="deg", report=_FIG5),
        Metric(key="rotation_error_max_deg", label="relation restored: rotation (max)",
               unit="deg", report=_FIG5, target=_DEG1),
        Metric(key="height_error_max_mm", label="on top (z offset): height error (max)",
               unit="mm", report="z offset (§1.6)", target=Target(op="<=", bound=3.0),
               required=False),
        Metric(key="distractor_picks", label="distractors picked", report="rejected (§1.4.1)",
               target=Target(op="==", bound=0)),
        Metric(key="checked_by_fingers", label="grasps checked by the finger opening (the "
               "arm hid the hull)"),
        Metric(key="calibration_rms_mm", label="plane calibration residual (rms)", unit="mm",
               report="not given"),
        Metric(key="height_model_rms_mm", label="height model residual (block on the risers, "
               "rms)", unit="mm", required=False),
    ),
    options=(
        Option(name="relation", help="arrange: the relation to restore (a name of the "
               "scenario's relations, e.g. beside or on-top; both/all: every one)",
               default="both"),
        Option(name="trials", help="number of seeds to run (run: default 1)", default=None,
               type=int, commands=("run",)),
        Option(name="knowledge-dir", help="arrange: folder of saved models and calibration "
               "(default: OUT/arrange_knowledge)"),
        Option(name="relearn", help="arrange: redo modelling and calibration even if saved",
               flag=True),
    ),
    evaluation=Evaluation(
        prepare=prepare,
        make_runner=make_runner,
        summarise=summarise,
        summary_metrics=(
            Metric(key="trials", label="trials"),
            Metric(key="success_rate", label="restored within 2 mm / 1 deg, grasp checked, "
                   "no distractor moved", target=Target(op=">=", bound=0.95)),
            Metric(key="position_error_mean_mm", label="position error (mean)", unit="mm",
                   target=_MM2),
            Metric(key="position_error_max_mm", label="position error (max)", unit="mm",
                   target=Target(op="<=", bound=4.0)),
            Metric(key="rotation_error_mean_deg", label="rotation error, modulo the symmetry "
                   "(mean)", unit="deg", target=_DEG1),
            Metric(key="rotation_error_max_deg", label="rotation error (max)", unit="deg"),
            Metric(key="height_error_max_mm", label="on top: height error (max)", unit="mm",
                   required=False),
            Metric(key="distractor_picks", label="distractors picked",
                   target=Target(op="==", bound=0)),
            Metric(key="checked_by_fingers", label="grasps checked by the finger opening"),
            Metric(key="per_relation", label="per relation: succeeded, position mean/max, "
                   "rotation mean"),
        ),
        scene_columns=("nadir_mm", "carry_mm", "distractors"),
        error_columns=("position_error_mm", "rotation_error_deg"),
        default_trials=20,
    ),
)
