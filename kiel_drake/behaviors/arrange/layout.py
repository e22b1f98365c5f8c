"""Scenes of the application phase: random scenes for a relation, the fixed scenes of the
scenario, and what describes a scene in a table row.

A random scene puts the relation's target at a uniform random pose, checks that the place
where the relation will be restored lies in view (``random.margin`` inside the ranges),
then the grasped object and the distractors at uniform random poses whose circumcircles keep
``random.clearance`` from each other and from the place (for on-top relations the place is
the target itself). Hand-written rejection sampling.
"""

from __future__ import annotations

import numpy as np

from kiel_drake.behaviors.arrange.scenario import ArrangeScenario
from kiel_drake.behaviors.arrange.scene import RelationSpec
from kiel_drake.planning.geometry import compose, outline_radius
from kiel_drake.robot.station import ScenarioError

__all__ = ["random_scene", "fixed_scenes", "scene_parameters"]

Placed = list[tuple[str, tuple[float, float, float]]]
_TRIES = 5000


def _distractors(scenario: ArrangeScenario, rng: np.random.Generator) -> list[str]:
    r = scenario.random
    low, high = r.count
    if low == high == len(r.distractors):
        return list(r.distractors)
    n = int(rng.integers(low, high + 1))
    return [str(d) for d in rng.choice(r.distractors, size=n, replace=False)]


def random_scene(scenario: ArrangeScenario, relation: RelationSpec, seed: int) -> Placed:
    """The random scene of ``seed`` for ``relation`` (see the module docstring);
    :class:`ScenarioError` when the ranges leave no room."""
    r = scenario.random
    rng = np.random.default_rng(seed)
    distractors = _distractors(scenario, rng)

    def radius(name: str) -> float:
        return outline_radius(scenario.object(name).outline_m())

    for _ in range(_TRIES):
        t = (rng.uniform(*r.x), rng.uniform(*r.y), rng.uniform(*r.yaw))
        goal = compose(t, relation.relative)
        if not (r.x[0] + r.margin < goal[0] < r.x[1] - r.margin
                and r.y[0] + r.margin < goal[1] < r.y[1] - r.margin):
            continue
        discs = [(np.asarray(t[:2]), radius(relation.target))]
        if not relation.on_top:
            discs.append((np.asarray(goal[:2]), radius(relation.grasped)))
        placed: Placed = [(relation.target, tuple(float(v) for v in t))]
        ok = True
        for name in [relation.grasped, *distractors]:
            for _ in range(200):
                p = (rng.uniform(*r.x), rng.uniform(*r.y), rng.uniform(*r.yaw))
                rp = radius(name)
                if all(np.linalg.norm(np.asarray(p[:2]) - c) > rp + rc + r.clearance
                       for c, rc in discs):
                    discs.append((np.asarray(p[:2]), rp))
                    placed.append((name, tuple(float(v) for v in p)))
                    break
            else:
                ok = False
                break
        if ok:
            return placed
    raise ScenarioError(f"random scenes: no free scene for relation '{relation.name}' and "
                        f"seed {seed} in {_TRIES} tries; widen random.x / random.y or reduce "
                        "random.clearance or random.count")


def fixed_scenes(scenario: ArrangeScenario) -> list[tuple[str, RelationSpec, Placed]]:
    """The scenario's fixed scenes: (name, relation, placed objects)."""
    out = []
    for scene in scenario.scenes:
        placed = [(p.name, tuple(float(v) for v in (p.pose or scenario.object(p.name).pose)))
                  for p in scene.objects]
        out.append((scene.name, scenario.relation(scene.relation), placed))
    return out


def scene_parameters(scenario: ArrangeScenario, relation: RelationSpec,
                     placed: Placed) -> dict[str, object]:
    """What describes a scene in a table row: the relation, how many distractors, the
    target's distance from the camera's nadir and the grasped object's distance from it."""
    nadir = np.asarray(scenario.station.cameras[0].X_PB.translation[:2], float)
    poses = dict(placed)
    target, grasped = np.asarray(poses[relation.target][:2]), np.asarray(
        poses[relation.grasped][:2])
    return {"relation": relation.name,
            "distractors": sum(scenario.object(n).role == "distractor" for n in poses),
            "nadir_mm": float(np.linalg.norm(target - nadir)) * 1000,
            "carry_mm": float(np.linalg.norm(grasped - target)) * 1000}
