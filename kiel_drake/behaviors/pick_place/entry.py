"""Entry points of the pick-and-place behaviour for the registry: run, evaluate, targets."""

from __future__ import annotations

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
from kiel_drake.behaviors.pick_place.episode import PickPlaceLoop, PickPlaceResult
from kiel_drake.behaviors.pick_place.scene import PickPlaceScenario, load_pick_place_scenario
from kiel_drake.io import write_png

__all__ = ["BEHAVIOUR", "run", "parse_pose", "PickPlaceTrials"]

Pose2 = tuple[float, float, float]


def parse_pose(text: str) -> Pose2:
    """``"x,y,yaw"`` (m, m, rad) → a finite pose; ``ValueError`` naming the problem."""
    try:
        values = tuple(float(v) for v in str(text).split(","))
    except ValueError:
        raise ValueError(f"a pose is x,y,yaw in metres and radians, got '{text}'") from None
    if len(values) != 3:
        raise ValueError(f"a pose is x,y,yaw in metres and radians, got '{text}'")
    if not all(np.isfinite(values)):
        raise ValueError(f"a pose must be finite numbers, got '{text}'")
    return values  # type: ignore[return-value]


def _row(result: PickPlaceResult) -> dict[str, Any]:
    return {
        "seed": result.seed,
        "success": result.ok,
        "reason": "" if result.ok else ("not lifted" if not result.lifted
                                        else "placed outside 2 mm / 1 deg"),
        "pick_x": result.pick[0], "pick_y": result.pick[1],
        "place_x": result.place[0], "place_y": result.place[1],
        "lifted": result.lifted,
        "position_error_mm": result.position_error_mm,
        "rotation_error_deg": result.rotation_error_deg,
        "sim_s": result.sim_time,
        "wall_s": result.wall_time,
    }


def run(out: Path, *, scenario: PickPlaceScenario, seed: int = 0, meshcat=None,
        log=print, trials: int = 1, pick: str | None = None,
        place: str | None = None) -> RunOutcome:
    """Pick and place over ``trials`` seeds (or once at the given ``pick``/``place``)."""
    pick_pose = parse_pose(pick) if pick is not None else None
    place_pose = parse_pose(place) if place is not None else None
    if int(trials) < 1:
        raise ValueError(f"--trials must be at least 1, got {trials}")
    loop = PickPlaceLoop(scenario, meshcat=meshcat)
    results, figures = [], []
    for k in range(int(trials)):
        result = loop.run(pick_pose, place_pose, seed=seed + k)
        results.append(result)
        log(f"  seed {result.seed}: position error {result.position_error_mm:.2f} mm, rotation "
            f"error {result.rotation_error_deg:.2f} deg, real-time factor "
            f"{result.realtime_factor:.2f}")
        if result.final_image is not None:
            figures.append(write_png(Path(out) / f"pick_place_seed{result.seed}_final.png",
                                     result.final_image))
    pos = np.array([r.position_error_mm for r in results])
    rot = np.array([r.rotation_error_deg for r in results])
    values = {
        "trials": len(results),
        "lifted_fraction": float(np.mean([r.lifted for r in results])),
        "position_error_mean_mm": float(pos.mean()),
        "position_error_max_mm": float(pos.max()),
        "rotation_error_mean_deg": float(rot.mean()),
        "rotation_error_max_deg": float(rot.max()),
        "realtime_factor": float(np.median([r.realtime_factor for r in results])),
    }
    return RunOutcome(values=values, figures=figures,
                      tables={"per seed": [_row(r) for r in results]}, results=results)


# --------------------------------------------------------------------------- evaluation
def prepare(out: Path, *, scenario: PickPlaceScenario, seed: int = 0, log=print) -> None:
    """Pick and place needs no learned knowledge."""
    return None


class PickPlaceTrials:
    """The loop built once; trial after trial from a reset Context."""

    def __init__(self, scenario: PickPlaceScenario, knowledge: None = None) -> None:
        self._loop = PickPlaceLoop(scenario)

    def run_trial(self, seed: int) -> dict[str, Any]:
        return _row(self._loop.run(seed=seed))


def make_runner(scenario: PickPlaceScenario, knowledge: None = None) -> PickPlaceTrials:
    return PickPlaceTrials(scenario, knowledge)


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Success rate and error statistics over trial rows."""
    done = [r for r in rows if "position_error_mm" in r]
    pos = np.array([r["position_error_mm"] for r in done]) if done else np.array([np.nan])
    rot = np.array([r["rotation_error_deg"] for r in done]) if done else np.array([np.nan])
    return {
        "trials": len(rows),
        "success_rate": float(np.mean([bool(r["success"]) for r in rows])) if rows else 0.0,
        "position_error_mean_mm": float(np.mean(pos)),
        "position_error_max_mm": float(np.max(pos)),
        "rotation_error_mean_deg": float(np.mean(rot)),
        "rotation_error_max_deg": float(np.max(rot)),
    }


_MM2 = Target(op="<=", bound=2.0)
_DEG1 = Target(op="<=", bound=1.0)

BEHAVIOUR = Behaviour(
    name="pick-place",
    title="Station and first closed loop: pick and place",
    section="§1.3",
    summary="pick a block at a given pose and place it at a given pose",
    load_scenario=load_pick_place_scenario,
    run=run,
    metrics=(
        Metric(key="trials", label="episodes (seeds)"),
        Metric(key="lifted_fraction", label="blocks lifted by the fingers (fraction)",
               target=Target(op=">=", bound=1.0)),
        Metric(key="position_error_mean_mm", label="final block position error (mean)",
               unit="mm"),
        Metric(key="position_error_max_mm", label="final block position error (max)",
               unit="mm", target=_MM2),
        Metric(key="rotation_error_mean_deg", label="final block rotation error (mean)",
               unit="deg"),
        Metric(key="rotation_error_max_deg", label="final block rotation error (max)",
               unit="deg", target=_DEG1),
        Metric(key="realtime_factor", label="real-time factor (median; see bench sim)"),
    ),
    options=(
        Option(name="trials", help="number of seeds to run (run: default 1)", default=None,
               type=int, commands=("run",)),
        Option(name="pick", help="pick pose x,y,yaw (m, m, rad)", commands=("run",)),
        Option(name="place", help="place pose x,y,yaw (m, m, rad)", commands=("run",)),
    ),
    evaluation=Evaluation(
        prepare=prepare,
        make_runner=make_runner,
        summarise=summarise,
        summary_metrics=(
            Metric(key="trials", label="trials"),
            Metric(key="success_rate", label="lifted and placed within 2 mm / 1 deg",
                   target=Target(op=">=", bound=0.95)),
            Metric(key="position_error_mean_mm", label="position error (mean)", unit="mm",
                   target=_MM2),
            Metric(key="position_error_max_mm", label="position error (max)", unit="mm"),
            Metric(key="rotation_error_mean_deg", label="rotation error (mean)", unit="deg",
                   target=_DEG1),
            Metric(key="rotation_error_max_deg", label="rotation error (max)", unit="deg"),
        ),
        scene_columns=("pick_x", "pick_y", "place_x", "place_y"),
        error_columns=("position_error_mm", "rotation_error_deg"),
    ),
)
