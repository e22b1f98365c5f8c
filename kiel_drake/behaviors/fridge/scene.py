"""The refrigerator scene: where the goal and the obstacles stand and where the hand starts.

:func:`load_fridge_scenario` reads the scenario: the station of
``models/scenarios/refrigerator.yaml`` (RX90, open cabinet, eye-in-hand camera), the
behaviour's defaults ``models/scenarios/fridge.yaml``, a user's file, then ``--set``
overrides (:mod:`kiel_drake.robot.scenario_files`); the schema's fields are checked by
:meth:`~.schema.FridgeScenario.validate`, then :func:`check_scenario` checks its scene and its
layout distribution — all before anything is built.

An :class:`Arrangement` is one concrete scene (a value): the scenario's own
(:func:`scenario_arrangement`) or a random one for a seed (:func:`random_arrangement`),
drawn by a generator of :data:`LAYOUT_GENERATORS` (``flanking``: an obstacle on each side in
front of the goal, today's ``evaluate`` distribution). A generator is a function
``(scenario, rng) -> Arrangement``; new ones (an obstacle on the direct line, clutter) are
added to the dictionary. :func:`check_arrangement` refuses a scene whose objects overlap each
other or the cabinet's walls, stand off the shelf, or whose start or goal lies outside the IK
mixture's trained workspace, in one line naming the field.

Footprints are convex polygons (a cylinder as a 32-gon around its circle); their overlap is
OpenCV's ``intersectConvexConvex``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from kiel_drake.behaviors.fridge.ik import WORKSPACE_HI, WORKSPACE_LO
from kiel_drake.behaviors.fridge.schema import FridgeScenario, ObjectKind
from kiel_drake.planning.geometry import placed_outline
from kiel_drake.robot.scenario_files import load_layered
from kiel_drake.robot.station import ScenarioError, default_scenario_path, load_scenario

__all__ = [
    "load_fridge_scenario",
    "check_scenario",
    "Placement",
    "Arrangement",
    "scenario_arrangement",
    "random_arrangement",
    "flanking_layout",
    "blocked_layout",
    "cluttered_layout",
    "LAYOUT_GENERATORS",
    "footprint",
    "goal_position",
    "pre_goal_position",
    "line_offsets",
    "check_arrangement",
    "check_layouts",
    "WORKSPACE_MARGIN",
]

#: Start, goal and pre-goal keep this distance inside the IK mixture's trained box (m): the
#: navigator's steps are clipped to the box shrunk by it.
WORKSPACE_MARGIN = 0.005
#: Half-width of the hand about the tool axis (gripper bar 110 mm), m.
HAND_HALF_WIDTH = 0.055


@dataclass(frozen=True, kw_only=True)
class Placement:
    """An object of ``kind`` standing on the shelf with its axis at (x, y), turned by yaw."""

    kind: str
    x: float
    y: float
    yaw: float = 0.0


@dataclass(frozen=True, kw_only=True)
class Arrangement:
    """One scene: the goal, the obstacles and the start of the tool centre point."""

    goal: Placement
    obstacles: tuple[Placement, ...]
    start: tuple[float, float, float]


def scenario_arrangement(scenario: FridgeScenario) -> Arrangement:
    """The scene the scenario file describes."""
    g = scenario.goal
    return Arrangement(
        goal=Placement(kind=g.kind, x=float(g.position[0]), y=float(g.position[1]),
                       yaw=float(g.yaw)),
        obstacles=tuple(Placement(kind=o.kind, x=float(o.position[0]), y=float(o.position[1]),
                                  yaw=float(o.yaw)) for o in scenario.obstacles),
        start=tuple(float(v) for v in scenario.start))  # type: ignore[arg-type]


def flanking_layout(scenario: FridgeScenario, rng: np.random.Generator) -> Arrangement:
    """Goal in the middle, an obstacle on each side in front of it (:class:`~.scene.Layouts`).

    With the default ranges the obstacles stand 20–80 mm in front of the goal and 155–210 mm
    beside it, so they flank the hand's way in: at least 0.31 − 0.063 = 0.247 m free between
    their surfaces for the 0.11 m wide hand plus the repellers' reach on both sides, even with
    the reconstruction's ~3 cm depth errors (which pull points towards the camera, i.e. into
    the gap).
    """
    r = scenario.layouts
    gx, gy = rng.uniform(*r.goal_x), rng.uniform(*r.goal_y)
    left = Placement(kind=r.left_kind, x=float(gx - rng.uniform(*r.front)),
                     y=float(gy + rng.uniform(*r.side)))
    right = Placement(kind=r.right_kind, x=float(gx - rng.uniform(*r.front)),
                      y=float(gy - rng.uniform(*r.side)))
    z = scenario.shelf.top + scenario.goal.grasp_height + rng.uniform(*r.start_dz)
    start = (float(r.start_x), float(rng.uniform(*r.start_y)), float(z))
    goal = Placement(kind=scenario.goal.kind, x=float(gx), y=float(gy))
    return Arrangement(goal=goal, obstacles=(left, right), start=start)


def _pool_left(scenario: FridgeScenario, used: Sequence[str], kinds: Sequence[str]
               ) -> list[str]:
    """The kinds of ``kinds`` of which the pool still has a body after ``used``."""
    return [k for k in kinds if list(used).count(k) < scenario.kind(k).pool]


def _geometric_draw(scenario: FridgeScenario, rng: np.random.Generator,
                    draw: Callable[[np.random.Generator], Arrangement]) -> Arrangement:
    """The first of up to ``layouts.max_draws`` draws that :func:`check_arrangement` accepts
    (the last one if none: the check then names its problem)."""
    arrangement = draw(rng)
    for _ in range(max(1, int(scenario.layouts.max_draws)) - 1):
        try:
            check_arrangement(scenario, arrangement, "layout", "")
            return arrangement
        except ScenarioError:
            arrangement = draw(rng)
    return arrangement


def blocked_layout(scenario: FridgeScenario, rng: np.random.Generator) -> Arrangement:
    """An obstacle on the way in: within ``layouts.blocked_offset`` (3 cm) of the straight line
    from the start to the goal (:class:`~.schema.Layouts`).

    The hand starts off to one side (``blocked_start_y``), the goal stands in the middle, one
    obstacle stands on the line between them at x in ``blocked_x`` and a second one flanks the
    goal on the far side. Whether the arm can reach the goal at all is checked on the true
    geometry before the scene is used (:mod:`.feasibility`).
    """
    r = scenario.layouts

    def draw(g: np.random.Generator) -> Arrangement:
        gx, gy = g.uniform(*r.goal_x), g.uniform(*r.goal_y)
        side = 1.0 if g.uniform() < 0.5 else -1.0
        z = scenario.shelf.top + scenario.goal.grasp_height + g.uniform(*r.start_dz)
        start = np.array([r.start_x, side * g.uniform(*r.blocked_start_y), z])
        goal = np.array([gx, gy])
        bx = g.uniform(*r.blocked_x)
        t = (bx - start[0]) / (gx - start[0])
        on_line = start[:2] + t * (goal - start[:2])
        u = (goal - start[:2]) / np.linalg.norm(goal - start[:2])
        n = np.array([-u[1], u[0]])
        p = on_line + g.uniform(-r.blocked_offset, r.blocked_offset) * n
        kinds = _pool_left(scenario, [scenario.goal.kind], r.blocked_kinds) or [r.left_kind]
        blocker = Placement(kind=str(g.choice(kinds)), x=float(p[0]), y=float(p[1]),
                            yaw=float(g.uniform(0.0, np.pi)))
        flank_kinds = _pool_left(scenario, [scenario.goal.kind, blocker.kind],
                                 [r.right_kind, r.left_kind]) or [r.left_kind]
        flank = Placement(kind=str(flank_kinds[0]), x=float(gx - g.uniform(*r.front)),
                          y=float(gy - side * g.uniform(*r.side)))
        return Arrangement(goal=Placement(kind=scenario.goal.kind, x=float(gx), y=float(gy)),
                           obstacles=(blocker, flank),
                           start=tuple(float(v) for v in start))  # type: ignore[arg-type]

    return _geometric_draw(scenario, rng, draw)


def cluttered_layout(scenario: FridgeScenario, rng: np.random.Generator) -> Arrangement:
    """Three or more obstacles: the two flanking ones and ``layouts.extra`` more of
    ``extra_kinds`` anywhere on the shelf (each scene checked on the true geometry before it
    is used, :mod:`.feasibility`)."""
    r = scenario.layouts
    shelf = scenario.shelf

    def draw(g: np.random.Generator) -> Arrangement:
        base = flanking_layout(scenario, g)
        used = [base.goal.kind] + [o.kind for o in base.obstacles]
        extra = []
        for _ in range(int(g.integers(int(r.extra[0]), int(r.extra[1]) + 1))):
            kinds = _pool_left(scenario, used, r.extra_kinds) or _pool_left(
                scenario, used, [k.name for k in scenario.kinds if k.name != base.goal.kind])
            if not kinds:
                break
            kind = str(g.choice(kinds))
            used.append(kind)
            extra.append(Placement(kind=kind,
                                   x=float(g.uniform(shelf.front + 0.05,
                                                     shelf.front + shelf.depth - 0.05)),
                                   y=float(g.uniform(-0.5 * shelf.width + 0.05,
                                                     0.5 * shelf.width - 0.05)),
                                   yaw=float(g.uniform(0.0, np.pi))))
        return Arrangement(goal=base.goal, obstacles=base.obstacles + tuple(extra),
                           start=base.start)

    return _geometric_draw(scenario, rng, draw)


#: Layout generators by name: ``(scenario, rng) -> Arrangement``.
LAYOUT_GENERATORS: dict[str, Callable[[FridgeScenario, np.random.Generator], Arrangement]] = {
    "flanking": flanking_layout,
    "blocked": blocked_layout,
    "cluttered": cluttered_layout,
}


def random_arrangement(scenario: FridgeScenario, seed: int, draw: int = 0) -> Arrangement:
    """The random scene of ``seed`` from the scenario's layout generator (its own random
    generator: the scene of a seed does not depend on other trials); ``draw`` > 0 gives the
    next scenes of the same seed (when a scene is infeasible, :mod:`.feasibility`)."""
    generator = LAYOUT_GENERATORS.get(scenario.layouts.generator)
    if generator is None:
        raise ScenarioError(f"unknown layout generator '{scenario.layouts.generator}' (known: "
                            f"{', '.join(LAYOUT_GENERATORS)})")
    rng = np.random.default_rng([int(seed), int(draw)] if draw else int(seed))
    return generator(scenario, rng)


# --------------------------------------------------------------------------- geometry
def footprint(kind: ObjectKind, placement: Placement) -> np.ndarray:
    """The object's outline on the shelf, (N, 2) counter-clockwise (a cylinder: a 32-gon
    circumscribing its circle)."""
    if kind.shape == "cylinder":
        a = np.linspace(0.0, 2.0 * np.pi, 32, endpoint=False)
        r = kind.radius / np.cos(np.pi / 32)
        local = np.column_stack([r * np.cos(a), r * np.sin(a)])
    else:
        hx, hy = 0.5 * kind.size[0], 0.5 * kind.size[1]
        local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    return placed_outline(local, (placement.x, placement.y, placement.yaw))


def goal_position(scenario: FridgeScenario, arrangement: Arrangement) -> np.ndarray:
    """The grasp goal: the goal's axis at the grasp height (the loop's task input)."""
    return np.array([arrangement.goal.x, arrangement.goal.y,
                     scenario.shelf.top + scenario.goal.grasp_height])


def pre_goal_position(scenario: FridgeScenario, arrangement: Arrangement) -> np.ndarray:
    """The force field's goal, ``navigation.approach`` in front of the grasp goal along −x."""
    return goal_position(scenario, arrangement) - [scenario.navigation.approach, 0.0, 0.0]


def line_offsets(scenario: FridgeScenario, arrangement: Arrangement) -> list[float]:
    """Signed horizontal distance (m) of each obstacle's axis from the straight line from the
    start to the goal (positive on the left, +y side of the way in)."""
    a = np.asarray(arrangement.start[:2], dtype=float)
    b = goal_position(scenario, arrangement)[:2]
    u = (b - a) / max(float(np.linalg.norm(b - a)), 1e-12)
    return [float(u[0] * (o.y - a[1]) - u[1] * (o.x - a[0])) for o in arrangement.obstacles]


def _overlap(p: np.ndarray, q: np.ndarray) -> bool:
    """Whether two convex outlines (m) overlap by more than 0.1 mm² (computed in mm: at
    metre scale OpenCV's intersection misses large overlaps), or one holds the other's
    centre."""
    a, b = (1000.0 * p).astype(np.float32), (1000.0 * q).astype(np.float32)
    area, _ = cv2.intersectConvexConvex(a, b)
    if area > 0.1:
        return True
    return any(cv2.pointPolygonTest(u.reshape(-1, 1, 2), tuple(map(float, v.mean(axis=0))),
                                    False) >= 0 for u, v in ((a, b), (b, a)))


def _in_workspace(p: np.ndarray) -> bool:
    return bool(np.all(p >= WORKSPACE_LO + WORKSPACE_MARGIN)
                and np.all(p <= WORKSPACE_HI - WORKSPACE_MARGIN))


def _workspace_text() -> str:
    lo, hi = WORKSPACE_LO + WORKSPACE_MARGIN, WORKSPACE_HI - WORKSPACE_MARGIN
    return " x ".join(f"[{a:.3f}, {b:.3f}]" for a, b in zip(lo, hi, strict=True))


def check_arrangement(scenario: FridgeScenario, arrangement: Arrangement, where: str,
                      what: str) -> None:
    """Raise :class:`ScenarioError` if ``arrangement`` cannot be set up (module docstring).

    ``what`` prefixes the field names (``""`` for the scenario's own scene, e.g.
    ``"layouts (seed 3): "`` for a drawn one).
    """
    shelf = scenario.shelf
    x0, x1 = shelf.front, shelf.front + shelf.depth
    y0, y1 = -0.5 * shelf.width, 0.5 * shelf.width
    names = [k.name for k in scenario.kinds]
    items = [("goal", arrangement.goal)] + [(f"obstacles[{i}]", o)
                                            for i, o in enumerate(arrangement.obstacles)]
    outlines = []
    for field_name, item in items:
        if item.kind not in names:
            raise ScenarioError(f"{where}: field '{what}{field_name}.kind': unknown kind "
                                f"'{item.kind}' (kinds: {', '.join(names)})")
        kind = scenario.kinds[names.index(item.kind)]
        outline = footprint(kind, item)
        if not (x0 < item.x < x1 and y0 < item.y < y1):
            raise ScenarioError(f"{where}: field '{what}{field_name}.position': ({item.x:.3f}, "
                                f"{item.y:.3f}) lies outside the shelf (x in [{x0:.2f}, "
                                f"{x1:.2f}], y in [{y0:.2f}, {y1:.2f}] m)")
        for bad, side in ((outline[:, 0].min() < x0, "stands over the shelf's front edge"),
                          (outline[:, 0].max() > x1, "overlaps the cabinet's back wall"),
                          (outline[:, 1].max() > y1, "overlaps the cabinet's left wall"),
                          (outline[:, 1].min() < y0, "overlaps the cabinet's right wall")):
            if bad:
                raise ScenarioError(f"{where}: field '{what}{field_name}.position': the "
                                    f"'{item.kind}' at ({item.x:.3f}, {item.y:.3f}) {side}")
        for other_name, _, other in outlines:
            if _overlap(outline, other):
                raise ScenarioError(f"{where}: field '{what}{field_name}.position': overlaps "
                                    f"{other_name}")
        outlines.append((field_name, kind, outline))
    start = np.asarray(arrangement.start, dtype=float)
    goal = goal_position(scenario, arrangement)
    pre = pre_goal_position(scenario, arrangement)
    for field_name, point, label in ((f"{what}start", start, "the start"),
                                     (f"{what}goal.position", goal, "the grasp goal"),
                                     (f"{what}goal.position", pre, "the pre-goal")):
        if not _in_workspace(point):
            raise ScenarioError(f"{where}: field '{field_name}': {label} {np.round(point, 3)} "
                                f"lies outside the IK mixture's trained workspace "
                                f"{_workspace_text()} m")
    for field_name, kind, outline in outlines[1:]:
        if start[2] < shelf.top + kind.height + HAND_HALF_WIDTH and _distance_to(
                outline, start[:2]) < HAND_HALF_WIDTH:
            raise ScenarioError(f"{where}: field '{what}start': the hand would start inside "
                                f"{field_name}")


def _distance_to(outline: np.ndarray, point: np.ndarray) -> float:
    """Distance of ``point`` from the convex ``outline`` (0 inside)."""
    inside = cv2.pointPolygonTest(outline.astype(np.float32).reshape(-1, 1, 2),
                                  (float(point[0]), float(point[1])), True)
    return max(0.0, -float(inside))


def check_layouts(scenario: FridgeScenario, where: str, samples: int = 200) -> None:
    """Refuse a layout distribution that is malformed or can draw a scene that
    :func:`check_arrangement` refuses (checked on ``samples`` seeds)."""
    r = scenario.layouts
    if r.generator not in LAYOUT_GENERATORS:
        raise ScenarioError(f"{where}: field 'layouts.generator': unknown generator "
                            f"'{r.generator}' (known: {', '.join(LAYOUT_GENERATORS)})")
    for name in ("goal_x", "goal_y", "front", "side", "start_y", "start_dz"):
        pair = getattr(r, name)
        if len(pair) != 2 or pair[0] > pair[1]:
            raise ScenarioError(f"{where}: field 'layouts.{name}': expected [low, high] with "
                                f"low <= high, got {pair}")
    names = [k.name for k in scenario.kinds]
    for name in ("left_kind", "right_kind"):
        if getattr(r, name) not in names:
            raise ScenarioError(f"{where}: field 'layouts.{name}': unknown kind "
                                f"'{getattr(r, name)}' (kinds: {', '.join(names)})")
    for name in ("blocked_kinds", "extra_kinds"):
        for kind in getattr(r, name):
            if kind not in names:
                raise ScenarioError(f"{where}: field 'layouts.{name}': unknown kind "
                                    f"'{kind}' (kinds: {', '.join(names)})")
    for name in ("blocked_start_y", "blocked_x", "extra"):
        pair = getattr(r, name)
        if len(pair) != 2 or pair[0] > pair[1]:
            raise ScenarioError(f"{where}: field 'layouts.{name}': expected [low, high] with "
                                f"low <= high, got {pair}")
    if not r.blocked_offset >= 0 or int(r.max_draws) < 1:
        raise ScenarioError(f"{where}: field 'layouts.blocked_offset' must be >= 0 and "
                            f"'layouts.max_draws' >= 1")
    for seed in range(int(samples)):
        arrangement = random_arrangement(scenario, seed)
        wanted = [arrangement.goal.kind] + [o.kind for o in arrangement.obstacles]
        for k in scenario.kinds:
            if wanted.count(k.name) > k.pool:
                raise ScenarioError(f"{where}: field 'layouts': its scenes need "
                                    f"{wanted.count(k.name)} '{k.name}' objects, the pool "
                                    f"holds {k.pool}")
        check_arrangement(scenario, arrangement, where, f"layouts (seed {seed}): ")


def check_scenario(scenario: FridgeScenario, where: str) -> None:
    """The scenario's own scene and its layout distribution (:class:`ScenarioError`)."""
    check_arrangement(scenario, scenario_arrangement(scenario), where, "")
    check_layouts(scenario, where)


def load_fridge_scenario(path: str | Path | None = None,
                         overrides: Sequence[str] = ()) -> FridgeScenario:
    """The layered refrigerator scenario, checked (see the module docstring)."""
    defaults = FridgeScenario(station=load_scenario(default_scenario_path("refrigerator")))
    files: list[str | Path] = [default_scenario_path("fridge")]
    if path is not None:
        files.append(path)
    scenario = load_layered(FridgeScenario, defaults=defaults, files=files, overrides=overrides)
    where = str(files[-1]) + (f" with --set {', '.join(overrides)}" if overrides else "")
    check_scenario(scenario, where)
    return scenario
