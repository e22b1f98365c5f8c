"""The refrigerator scene on its true geometry: collision checks and a planner with full
knowledge (the baseline of issue #14, and the feasibility check of the random layouts).

FOR MEASURING AND SCENE SELECTION ONLY: nothing here is an input of the closed loop, which
sees the scene through its camera alone.

:class:`TrueGeometry` builds, for one :class:`~.scene.Arrangement`, a
:class:`~pydrake.planning.RobotDiagram` of the arm, the gripper (open), the cabinet and the
obstacles welded where they stand, and Drake's
:class:`~pydrake.planning.SceneGraphCollisionChecker` on it (robot: ``rx90`` and ``gripper``;
the goal object is left out: the fingers close around it). A hand position is turned into
joints by the closed-form IK of the horizontal approach (:func:`~.ik.analytic_ik`), so the
planning space is the tool centre point's position (the space the navigator moves in).

:func:`plan_rrt_connect` is OMPL's RRT-Connect (PyPI ``ompl``) in that space with the
checker as the validity test (``clearance`` of padding between the robot and the
environment), from the start to the pre-goal, shortened by OMPL's path simplifier; the
straight approach from the pre-goal to the goal is checked and appended.
:func:`check_feasible` is what a layout must pass before it is used: start, pre-goal and the
straight approach free with the padding and a path found.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
from pydrake.multibody.parsing import ModelDirectives, ProcessModelDirectives
from pydrake.planning import (
    RobotCollisionType,
    RobotDiagramBuilder,
    SceneGraphCollisionChecker,
)

from kiel_drake.behaviors.fridge import ik, objects, scene
from kiel_drake.behaviors.fridge.scene import Arrangement
from kiel_drake.behaviors.fridge.schema import FridgeScenario
from kiel_drake.robot.package import add_package
from kiel_drake.robot.scenario_edit import with_model

__all__ = ["TrueGeometry", "PlannedPath", "plan_rrt_connect", "check_feasible",
           "FINGERS_OPEN"]

#: Finger positions of the open gripper (m each, 80 mm opening).
FINGERS_OPEN = np.array([0.04, 0.04])


class TrueGeometry:
    """Collision checks of the hand at tool-centre positions in one arrangement (module
    docstring)."""

    def __init__(self, scenario: FridgeScenario, arrangement: Arrangement, *,
                 padding: float = 0.0) -> None:
        self.scenario, self.arrangement = scenario, arrangement
        station = scenario.station
        kinds = {k.name: k for k in scenario.kinds}
        placed = objects.assign_pool(scenario, arrangement)
        for model, where in placed.items():
            if where is None or where[0] == "goal":
                continue
            translation, yaw = objects.placed_pose(scenario, where[1])
            translation = translation - [0.0, 0.0, 0.0005]
            station = with_model(station, model, objects.model_url(kinds[where[1].kind]),
                                 weld_frame=objects.BODY, translation=translation,
                                 rpy_deg=[0.0, 0.0, float(np.degrees(yaw))])
        builder = RobotDiagramBuilder(time_step=0.0)
        parser = builder.parser()
        add_package(parser)
        ProcessModelDirectives(ModelDirectives(directives=station.directives),
                               builder.plant(), parser)
        plant = builder.plant()
        plant.Finalize()
        self.plant = plant
        self.diagram = builder.Build()
        robot = [plant.GetModelInstanceByName("rx90"), plant.GetModelInstanceByName("gripper")]
        self.checker = SceneGraphCollisionChecker(
            model=self.diagram, robot_model_instances=robot, edge_step_size=0.02,
            env_collision_padding=float(padding), self_collision_padding=0.0)
        self.padding = float(padding)
        self.n_q = plant.num_positions()

    def config(self, p: np.ndarray) -> np.ndarray:
        """Joint vector (arm by the closed-form IK of the horizontal approach, gripper open)."""
        return np.concatenate([ik.analytic_ik(np.asarray(p, dtype=float)), FINGERS_OPEN])

    def free(self, p: np.ndarray) -> bool:
        """Whether the hand at ``p`` keeps the padding from the cabinet and the obstacles."""
        try:
            q = self.config(p)
        except Exception:  # unreachable pose
            return False
        return bool(self.checker.CheckConfigCollisionFree(q))

    def clearance(self, p: np.ndarray, influence: float = 0.3) -> float:
        """Smallest signed distance (m) of the robot from the environment at ``p``
        (``influence`` if nothing is nearer)."""
        q = self.config(p)
        clearance = self.checker.CalcRobotClearance(q, influence)
        d = np.asarray(clearance.distances())
        env = np.array([t == RobotCollisionType.kEnvironmentCollision
                        for t in clearance.collision_types()], dtype=bool)
        d = d[env] if d.size else d
        # The checker's distances are less its padding: the true signed distance adds it.
        return float(d.min()) + self.padding if d.size else float(influence)

    def segment_free(self, a: np.ndarray, b: np.ndarray, step: float = 0.005) -> bool:
        """Whether every point of the straight segment a → b (every ``step`` m) is free."""
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)
        return all(self.free(a + (b - a) * s) for s in np.linspace(0.0, 1.0, n))

    def path_clearance(self, path: np.ndarray, step: float = 0.005) -> float:
        """Smallest clearance along the polyline ``path`` (sampled every ``step`` m)."""
        path = np.asarray(path, dtype=float).reshape(-1, 3)
        out = float("inf")
        for a, b in zip(path[:-1], path[1:], strict=True):
            n = max(2, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)
            for s in np.linspace(0.0, 1.0, n):
                out = min(out, self.clearance(a + (b - a) * s))
        return out


@dataclass(frozen=True)
class PlannedPath:
    """A path of the tool centre point from the start to the goal (None if not found), and
    the geometry it was planned on (reused to measure it: building one costs a checker)."""

    path: np.ndarray | None
    length: float
    plan_time: float
    message: str = ""
    geometry: TrueGeometry | None = None

    @property
    def found(self) -> bool:
        return self.path is not None


def plan_rrt_connect(geometry: TrueGeometry, *, time_limit: float = 5.0, seed: int = 0,
                     resolution: float = 0.005) -> PlannedPath:
    """OMPL RRT-Connect from the start to the pre-goal in the hand-position box, shortened,
    then the straight approach to the goal (module docstring)."""
    try:
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou
    except ImportError:
        raise ValueError("the fridge layouts' feasibility check and baseline need OMPL: "
                         "install the 'bench' extra (python3 -m pip install "
                         "'kiel-drake[bench]', or pip install ompl)") from None

    scenario, arrangement = geometry.scenario, geometry.arrangement
    start = np.asarray(arrangement.start, dtype=float)
    pre = scene.pre_goal_position(scenario, arrangement)
    goal = scene.goal_position(scenario, arrangement)
    t0 = time.perf_counter()
    for name, p in (("start", start), ("pre-goal", pre)):
        if not geometry.free(p):
            return PlannedPath(None, float("nan"), time.perf_counter() - t0,
                               f"the {name} is not free on the true geometry")
    if not geometry.segment_free(pre, goal):
        return PlannedPath(None, float("nan"), time.perf_counter() - t0,
                           "the straight approach is not free on the true geometry")
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(int(seed) + 1)
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    lo, hi = ik.WORKSPACE_LO + scene.WORKSPACE_MARGIN, ik.WORKSPACE_HI - scene.WORKSPACE_MARGIN
    for k in range(3):
        bounds.setLow(k, float(lo[k]))
        bounds.setHigh(k, float(hi[k]))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    setup.setStateValidityChecker(lambda s: geometry.free(np.array([s[0], s[1], s[2]])))
    span = float(np.linalg.norm(hi - lo))
    setup.getSpaceInformation().setStateValidityCheckingResolution(resolution / span)
    s0, s1 = space.allocState(), space.allocState()
    for k in range(3):
        s0[k], s1[k] = float(start[k]), float(pre[k])
    setup.setStartAndGoalStates(s0, s1)
    setup.setPlanner(og.RRTConnect(setup.getSpaceInformation()))
    solved = setup.solve(float(time_limit))
    if not solved or not setup.haveExactSolutionPath():
        return PlannedPath(None, float("nan"), time.perf_counter() - t0,
                           f"RRT-Connect found no path in {time_limit:.0f} s")
    # Shortened until no shortcut helps (no time limit: a time-limited simplification would
    # make the baseline's length depend on how busy the machine is).
    setup.simplifySolution()
    states = setup.getSolutionPath().getStates()
    path = np.array([[s[0], s[1], s[2]] for s in states])
    path = np.vstack([path, goal])
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    return PlannedPath(path, length, time.perf_counter() - t0)


def check_feasible(scenario: FridgeScenario, arrangement: Arrangement, *,
                   padding: float = 0.01, time_limit: float = 5.0,
                   seed: int = 0) -> PlannedPath:
    """Plan on the true geometry with ``padding``; ``found`` tells whether the layout is
    feasible (a collision-free path for the arm exists)."""
    geometry = TrueGeometry(scenario, arrangement, padding=padding)
    plan = plan_rrt_connect(geometry, time_limit=time_limit, seed=seed)
    return replace(plan, geometry=geometry)
