"""Scenes of the boundary behaviour: the snake's start, random scenes, scene parameters.

The snake starts on the user's selection rectangle mapped into the image through the plane
calibration (what the robot knows), a point every few pixels (§2.4: 5 px). Random scenes
for the evaluation put one to several library objects at random poses, each further one at
a random gap from its nearest neighbour, and the selection round them; a scene is drawn
again until it passes the scenario checks (in view, in reach, nothing overlapping).
"""

from __future__ import annotations

import numpy as np

from kiel_drake.behaviors.boundary.checks import scene_problem
from kiel_drake.behaviors.boundary.scenario import BoundaryScenario
from kiel_drake.behaviors.boundary.scene import BoundaryObject, BoundaryScene, Rectangle
from kiel_drake.planning.polygons import polygon_gap
from kiel_drake.robot.station import ScenarioError
from kiel_drake.vision.plane import PlaneCalibration

__all__ = [
    "initial_points",
    "random_scene",
    "random_pool",
    "scene_parameters",
    "smallest_gap",
]

_TRIES = 300


def initial_points(selection: Rectangle, calibration: PlaneCalibration,
                   spacing_px: float = 5.0) -> np.ndarray:
    """Snake start: the selection rectangle's corners mapped into the image, a point every
    ``spacing_px`` along its sides (N, 2) (u, v)."""
    corners = calibration.table_to_image(selection.corners())
    ring = np.vstack([corners, corners[:1]])
    points = []
    for a, b in zip(ring[:-1], ring[1:], strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing_px)))
        points += [a + (b - a) * k / n for k in range(n)]
    return np.array(points)


def smallest_gap(objects: list[BoundaryObject]) -> float:
    """Smallest gap (m) between two of ``objects`` (NaN for fewer than two)."""
    placed = [o.placed() for o in objects]
    gaps = [polygon_gap(a, b) for i, a in enumerate(placed) for b in placed[:i]]
    return float(min(gaps)) if gaps else float("nan")


def random_pool(scenario: BoundaryScenario) -> list[BoundaryObject]:
    """One object per shape of ``scenario.random`` (the bodies random scenes use)."""
    r = scenario.random
    return [BoundaryObject(name=shape, shape=shape, height=scenario.calibration.height,
                           color=list(r.color), pose=[0.0, 0.0, 0.0]) for shape in r.shapes]


def _beside(rng: np.random.Generator, placed: list[BoundaryObject], obj: BoundaryObject,
            gap: float) -> BoundaryObject:
    """``obj`` moved along a random direction from a random placed object until its gap
    to the nearest placed one is ``gap`` (bisection on the distance)."""
    anchor = placed[int(rng.integers(len(placed)))]
    direction = rng.uniform(-np.pi, np.pi)
    unit = np.array([np.cos(direction), np.sin(direction)])
    centre = np.asarray(anchor.pose[:2], float)

    def at(d: float) -> BoundaryObject:
        x, y = centre + d * unit
        return BoundaryObject(name=obj.name, shape=obj.shape, outline=obj.outline,
                              height=obj.height, color=obj.color,
                              pose=[float(x), float(y), float(obj.pose[2])])

    low, high = 0.0, 0.4
    for _ in range(40):
        middle = 0.5 * (low + high)
        if smallest_gap([*placed, at(middle)]) < gap:
            low = middle
        else:
            high = middle
    return at(high)


def random_scene(scenario: BoundaryScenario, seed: int) -> BoundaryScene:
    """The random scene of ``seed`` (see the module docstring); :class:`ScenarioError`
    when the ranges of ``scenario.random`` give no valid scene."""
    r = scenario.random
    rng = np.random.default_rng(seed)
    problem = ""
    for _ in range(_TRIES):
        count = int(rng.integers(r.count[0], r.count[1] + 1))
        shapes = [str(s) for s in rng.choice(r.shapes, size=count, replace=False)]
        objects: list[BoundaryObject] = []
        for shape in shapes:
            obj = BoundaryObject(name=shape, shape=shape, height=scenario.calibration.height,
                                 color=list(r.color),
                                 pose=[float(rng.uniform(*r.x)), float(rng.uniform(*r.y)),
                                       float(rng.uniform(*r.yaw))])
            if objects:
                obj = _beside(rng, objects, obj, float(rng.uniform(*r.gap)))
            objects.append(obj)
        gap = smallest_gap(objects)
        if count > 1 and not r.gap[0] - 1e-4 <= gap <= r.gap[1] + 1e-4:
            problem = f"gap {gap * 1000:.1f} mm out of random.gap"
            continue
        outlines = np.vstack([o.placed() for o in objects])
        lo, hi = outlines.min(axis=0) - r.margin, outlines.max(axis=0) + r.margin
        scene = BoundaryScene(name=f"random{seed}", rule=r.rule if count == 1 else "length",
                              selection=Rectangle(x=[float(lo[0]), float(hi[0])],
                                                  y=[float(lo[1]), float(hi[1])]),
                              objects=objects)
        problem = scene_problem(scene, station=scenario.station,
                                calibration=scenario.calibration,
                                follower=scenario.follower) or ""
        if not problem:
            return scene
    raise ScenarioError(f"random scenes: no valid scene for seed {seed} in {_TRIES} tries "
                        f"(last: {problem}); widen random.x / random.y or shrink random.gap")


def scene_parameters(scene: BoundaryScene, scenario: BoundaryScenario) -> dict[str, object]:
    """What describes a scene in a table row: objects, smallest gap, distance of the
    boundary's centre from the camera's nadir, selection size."""
    truth = scene.truth()
    nadir = np.asarray(scenario.station.cameras[0].X_PB.translation[:2], float)
    centre = 0.5 * (truth.min(axis=0) + truth.max(axis=0))
    sel = scene.selection
    return {
        "objects": len(scene.objects),
        "shapes": "+".join(o.shape or o.name for o in scene.objects),
        "gap_mm": smallest_gap(scene.objects) * 1000,
        "nadir_mm": float(np.linalg.norm(centre - nadir)) * 1000,
        "selection_mm": f"{(sel.x[1] - sel.x[0]) * 1000:.0f}x{(sel.y[1] - sel.y[0]) * 1000:.0f}",
    }
