"""Measuring a refrigerator episode with ground truth, after the fact (never fed to the loop).

:class:`ClearanceMonitor` is a **measuring-only** system: it reads the scene graph's signed
distances (ground truth) and keeps, for every body of the scene, the smallest distance any
part of the arm or hand came to it. :class:`FridgeResult` is what an episode measured,
with the final ground-truth poses of the goal and the obstacles; :func:`occupied_space_check`
is the report's check whether obstacle points lie in the occupied space of the arm at the
goal (§4.4, Fig. 28).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import QueryObject
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import LeafSystem

from kiel_drake.behaviors.fridge.ik import LINK_DIAMETERS
from kiel_drake.behaviors.fridge.scene import Arrangement
from kiel_drake.learning.ik_mixture import IKMixture, occupied_space_contains
from kiel_drake.planning.force_field import ForceField
from kiel_drake.robot.tool_point import arm_segments
from kiel_drake.systems.navigation import ObstacleObservation

__all__ = ["ClearanceMonitor", "Closest", "ObjectPose", "FridgeResult", "not_goal",
           "occupied_space_check", "ROBOT_MODELS"]

#: The models that move with the arm; everything else is what they must not touch.
ROBOT_MODELS = ("rx90", "gripper")


@dataclass(frozen=True, kw_only=True)
class Closest:
    """The smallest signed distance (m) of the arm/hand from one model, and between which
    bodies (``"gripper:left_finger / fridge:cabinet"``)."""

    distance: float
    pair: str


class ClearanceMonitor(LeafSystem):
    """FOR MEASURING ONLY: per model of the scene, the arm's and hand's minimum signed distance.

    ::

                        ┌──────────────────┐
        query_object ──→│ ClearanceMonitor │──→ closest  (dict model name → Closest)
                        └──────────────────┘

    Every ``period`` s the scene graph's signed distances between the robot's collision
    geometries (models :data:`ROBOT_MODELS`) and all others within ``near`` are read (a
    collision, a touch and every approach closer than ``near`` are exact at every update);
    every ``far_every``-th update all within ``max_distance`` (closest approaches between
    ``near`` and ``max_distance`` are sampled at that period). The narrow query is what makes
    monitoring every step cheap: Drake computes a distance for every candidate pair, and
    within 0.3 m most are the scene's own (a can beside a wall), which this system discards.
    The state is a vector (per model: distance, and which pair of geometries), so the
    simulator copies no Python objects at each update. Which models are obstacles, and which
    is the goal, is for the caller to decide afterwards (they change from trial to trial; the
    monitor does not).
    """

    def __init__(self, plant, period: float = 0.05, max_distance: float = 0.3,
                 near: float = 0.05, far_every: int = 10) -> None:
        super().__init__()
        if not 0.0 < near <= max_distance or far_every < 1:
            raise ValueError("need 0 < near <= max_distance and far_every >= 1")
        self._robot: set = set()
        self._model: dict = {}
        self._names: list[str] = []
        self._index: dict = {}
        for k in range(plant.num_bodies()):
            body = plant.get_body(BodyIndex(k))
            model = plant.GetModelInstanceName(body.model_instance())
            for gid in plant.GetCollisionGeometriesForBody(body):
                self._index[gid] = len(self._names)
                self._names.append(f"{model}:{body.name()}")
                self._model[gid] = model
                if model in ROBOT_MODELS:
                    self._robot.add(gid)
        self._models = sorted({m for m in self._model.values() if m not in ROBOT_MODELS})
        self._slot = {m: i for i, m in enumerate(self._models)}
        self._max, self._near, self._far_every = float(max_distance), float(near), far_every
        self.DeclareAbstractInputPort("query_object", AbstractValue.Make(QueryObject()))
        n = len(self._models)
        # [update count, distance per model, geometry A per model, geometry B per model]
        initial = np.concatenate([[0.0], np.full(n, np.inf), np.full(2 * n, -1.0)])
        self._state = self.DeclareDiscreteState(initial)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareAbstractOutputPort("closest", lambda: AbstractValue.Make({}),
                                       self._calc_closest)

    def _update(self, context, discrete_state) -> None:
        x = context.get_discrete_state(self._state).get_value().copy()
        n = len(self._models)
        count = int(x[0])
        reach = self._max if count % self._far_every == 0 else self._near
        query = self.get_input_port(0).Eval(context)
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(reach):
            a, b = pair.id_A, pair.id_B
            if (a in self._robot) == (b in self._robot) or a not in self._index or (
                    b not in self._index):
                continue
            slot = 1 + self._slot[self._model[b] if a in self._robot else self._model[a]]
            d = float(pair.distance)
            if d < x[slot]:
                x[slot] = d
                x[slot + n], x[slot + 2 * n] = self._index[a], self._index[b]
        x[0] = count + 1
        discrete_state.get_mutable_vector(self._state).SetFromVector(x)

    def _calc_closest(self, context, output) -> None:
        x = context.get_discrete_state(self._state).get_value()
        n = len(self._models)
        closest = {}
        for i, model in enumerate(self._models):
            if np.isfinite(x[1 + i]):
                a, b = int(x[1 + n + i]), int(x[1 + 2 * n + i])
                closest[model] = Closest(distance=float(x[1 + i]),
                                         pair=f"{self._names[a]} / {self._names[b]}")
        output.set_value(closest)


@dataclass(frozen=True, kw_only=True)
class ObjectPose:
    """Final ground-truth pose of an object (for measuring only)."""

    model: str
    role: str  # "goal" or "obstacles[i]"
    kind: str
    x: float
    y: float
    z: float
    tilt_deg: float  # angle of its axis from the vertical
    shift_mm: float  # horizontal distance from where it was put


@dataclass(frozen=True, kw_only=True)
class FridgeResult:
    """One refrigerator episode, measured with ground truth after the fact."""

    seed: int
    arrangement: Arrangement
    #: Goal error at the grasp within the reach tolerance (1 cm).
    reached: bool
    goal_error_mm: float
    #: Smallest signed distance of arm/hand from the cabinet and the obstacles (the goal,
    #: which the hand grasps, excluded); negative: a collision.
    min_clearance_mm: float
    clearance_pair: str
    #: The same for the obstacles alone.
    object_clearance_mm: float
    #: Commanded hand path from the start to the grasp (sensing moves excluded), the straight
    #: distance from the start to the goal.
    path_length: float
    straight_length: float
    #: The goal lifted by 2 cm, upright and between the fingers at the end.
    lifted: bool
    goal_rise_mm: float
    goal_tilt_deg: float
    obstacle_points: int
    repellers: int
    virtual_repellers: int
    #: Whether obstacle points lie in the occupied space of the arm at the goal (§4.4).
    occupied_conflict: bool
    phase: str
    message: str
    sim_time: float
    wall_time: float
    #: Seconds spent resetting the built loop for this episode (the per-trial overhead).
    reset_time: float
    #: Final ground-truth poses of the goal and the obstacles (for measuring only).
    final_poses: tuple[ObjectPose, ...]
    #: The commanded hand path (N, 3), the detector's observation and the final force field.
    path: np.ndarray
    observation: ObstacleObservation
    field: ForceField
    #: Horizontal distance (mm) of the goal the loop used (from the camera, or given) at the
    #: end from the true goal axis: the goal error from vision alone.
    goal_vision_error_mm: float = float("nan")
    #: Where the goal came from ("camera" or "given").
    goal_source: str = "given"

    @property
    def path_ratio(self) -> float:
        return self.path_length / max(self.straight_length, 1e-9)

    @property
    def collided(self) -> bool:
        return not self.min_clearance_mm > 0.0

    @property
    def success(self) -> bool:
        """Reached within the tolerance and no collision (the evaluation's criterion)."""
        return bool(self.reached and not self.collided)

    @property
    def reason(self) -> str:
        """Why the episode failed ("" if it did not)."""
        reasons = []
        if not self.reached:
            reasons.append(f"goal not reached ({self.phase}; "
                           f"error {self.goal_error_mm:.1f} mm)" if np.isfinite(
                               self.goal_error_mm) else f"goal not reached ({self.phase})")
        if self.collided:
            reasons.append(f"collision {self.min_clearance_mm:.1f} mm ({self.clearance_pair})")
        return "; ".join(reasons)


def not_goal(points: np.ndarray, goal: np.ndarray, radius: float) -> np.ndarray:
    """Obstacle points that are not the goal's own corners (horizontally > radius away)."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    return points[np.hypot(points[:, 0] - goal[0], points[:, 1] - goal[1]) > radius]


def occupied_space_check(ik: IKMixture, goal: np.ndarray, points: np.ndarray) -> bool:
    """§4.4: simulate the move to the goal; are obstacle points inside V_m (Fig. 28)?"""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if points.shape[0] == 0:
        return False
    q = ik.query(np.asarray(goal, dtype=float))
    return bool(np.any(occupied_space_contains(arm_segments(q), LINK_DIAMETERS, points,
                                               margin=0.01)))
