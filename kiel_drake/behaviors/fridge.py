"""Behaviour 4: vision-based navigation into a refrigerator with RBF networks (report ch. 4).

Report Fig. 25: two drink cans and a beer bottle stand in a refrigerator; the hand, with a
wide-angle camera fastened onto it, must approach and grasp the middle can, bypassing the
other two. Pieces:

* §4.3 reconstruction: :mod:`kiel_drake.behaviors.fridge_calibration` (rendered dot-sheet
  calibration, HME of RBF networks, saved with :mod:`kiel_drake.store`).
* §4.4 inverse kinematics: :mod:`kiel_drake.behaviors.fridge_ik` (mixture of RBF networks
  for the horizontal approach; occupied-space check of the links, Fig. 28).
* §4.5 navigation: one closed-loop Diagram ::

      station ─hand.rgba→ GreyCamera ─grey_image→ ObstacleDetector ─obstacles→ RBFNavigator
         ↑  └──────────────── rx90.state ───────────────┴──────────────────────────┘  │
         └── rx90.position ← RBFInverseKinematics ← hand_position ───────────────────┘
         └── gripper.position ←──────────────────────────────────────────────────────┘

**Engineering additions to §4.5** (documented, the field itself is the report's):

* The hand is not a point: the tool centre point keeps a clearance of
  :data:`HAND_CLEARANCE` (the hand's 55 mm half-width plus margin; σ from clearance plus
  the 10 mm reconstruction inaccuracy, eq. 15–16).
* Pre-goal approach: the field (attractor eq. 14 + repellers, virtual repellers at
  near-null vectors) leads the hand to a pre-goal :data:`APPROACH_DISTANCE` in front of the
  goal can along the tool axis; from there it moves straight in, slowing over the last 2 cm,
  so that the finger plates close around the can (a side approach pushed the free can away).
  During field navigation the hand stays behind the pre-goal (1 cm tolerance), no lower
  than the grasp height less 5 mm (the goal stands on a support) and inside the IK box.
* Grasp: grip :data:`GRIP_OPENING`, lift :data:`LIFT` at 5 mm/s (faster lifts let the can
  slip in the plates' compliant hydroelastic contact: measured).
* The goal can's own corners (within :data:`GOAL_RADIUS` of the goal) are neither
  repellers nor counted by the occupied-space check (§4.4, Fig. 28).

**Task input**: the goal's approximate position (the middle can's axis at grasp height) is
given to the behaviour, as the report assumes the goal is known; the obstacles are *not*
given: they are reconstructed from the eye-in-hand images (SUSAN corners on the printed
labels, flow while the hand backs off 50 mm, HME). Ground truth (object poses, signed
distances from the scene graph) is read only to measure: goal error, minimum clearance of
arm and hand from the obstacles, grasp.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field
from dataclasses import field as _dc_field
from pathlib import Path

import cv2
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import QueryObject
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from kiel_drake import store
from kiel_drake.behaviors import fridge_calibration as fcal
from kiel_drake.behaviors import fridge_ik as fik
from kiel_drake.learning.hme import HMEReconstructor
from kiel_drake.learning.ik_mixture import IKMixture, occupied_space_contains
from kiel_drake.planning.force_field import ForceField, Navigator, navigate
from kiel_drake.robot.station import (
    Scenario,
    build_station,
    default_scenario_path,
    load_scenario,
    station_plant,
)
from kiel_drake.systems.navigation import (
    ObstacleDetector,
    RBFInverseKinematics,
    RBFNavigator,
)

__all__ = [
    "Layout",
    "FridgeKnowledge",
    "FridgeResult",
    "default_layout",
    "random_layout",
    "fridge_scenario",
    "prepare",
    "run_episode",
    "cli_run",
    "cli_evaluate",
    "cli_bench",
]

SHELF_Z = 0.30
GRASP_HEIGHT = 0.075  # TCP above the shelf when grasping (finger bottoms 25 mm above it)
CAN_RADIUS, BOTTLE_RADIUS = 0.03, 0.033
OBSTACLE_MODELS = ("fridge", "can_left", "bottle")
#: Point clearance of the tool centre point (m): the hand's half-width (gripper bar 110 mm,
#: finger plates ±50 mm about the tool axis) plus 15 mm margin (σ also takes the 10 mm
#: reconstruction inaccuracy: the repellers beat the attractor within 80 mm).
HAND_CLEARANCE = 0.07
#: Pre-goal distance in front of the goal can, along −x (the tool axis), metres.
APPROACH_DISTANCE = 0.12
#: Commanded grip opening: 20 mm below the can's 60 mm diameter (600 N/m finger drive: the
#: plates stop at 57 mm, measured 2.5 N normal force on each plate; 12 mm below gives 1.35 N).
GRIP_OPENING = 0.040
#: Lift height and lift step per 0.1 s period (5 mm/s): measured with the 2.5 N grip, a
#: 20 mm/s lift let the can slip 17 mm and tilt 11 deg, 10 mm/s 9 mm and 6 deg, 5 mm/s
#: 1 mm and 0.2 deg.
LIFT, LIFT_STEP = 0.03, 0.0005
#: Obstacle points within this horizontal distance of the goal are the goal can's own.
GOAL_RADIUS = 0.10


@dataclass
class Layout:
    """Positions (x, y) on the shelf of the goal can, the left can and the bottle; start TCP."""

    goal: tuple[float, float] = (0.86, 0.0)
    can_left: tuple[float, float] = (0.80, 0.15)
    bottle: tuple[float, float] = (0.79, -0.15)
    start: tuple[float, float, float] = (0.56, 0.0, SHELF_Z + GRASP_HEIGHT)

    @property
    def goal_position(self) -> np.ndarray:
        """The task input: the goal can's axis at grasp height."""
        return np.array([self.goal[0], self.goal[1], SHELF_Z + GRASP_HEIGHT])


def default_layout() -> Layout:
    """The layout of ``models/scenarios/fridge.yaml`` (Fig. 25)."""
    return Layout()


def random_layout(rng: np.random.Generator) -> Layout:
    """A random refrigerator layout: goal in the middle, an obstacle on each side in front.

    The obstacles stand 20–80 mm in front of the goal and 155–210 mm beside it (axis to
    axis, each side drawn independently), so they flank the hand's way in; this guarantees a
    feasible gap: at least 0.31 − 0.063 = 0.247 m free between their surfaces for the 0.11 m
    wide hand plus the repellers' reach on both sides, even with the reconstruction's ~3 cm
    depth errors (which pull points towards the camera, i.e. into the gap).
    """
    gx, gy = rng.uniform(0.84, 0.88), rng.uniform(-0.04, 0.04)
    left = (gx - rng.uniform(0.02, 0.08), gy + rng.uniform(0.155, 0.21))
    right = (gx - rng.uniform(0.02, 0.08), gy - rng.uniform(0.155, 0.21))
    start = (0.56, float(rng.uniform(-0.10, 0.10)), SHELF_Z + GRASP_HEIGHT + rng.uniform(0, 0.03))
    return Layout((gx, gy), left, right, start)


#: Layouts with an obstacle (the bottle) close beside the straight line from the start to the
#: pre-goal, which :func:`random_layout` never draws. Measured on 2026-12-14 (``run_episode``
#: with seed 0), both fail: ``near`` (the bottle 13 cm from the start, 1.5 cm beside the
#: line) collides, clearance -24 mm; ``far`` (14 cm from the start, 3.4 cm beside the line)
#: keeps 19.5 mm clearance but is caught in a local minimum of the field (9 virtual
#: repellers, path 2.3x the straight line, goal not reached in 30 s). Kept for whoever
#: improves the field: reproduce with ``run_episode(prepare(folder), BLOCKED_LAYOUTS[k])``.
BLOCKED_LAYOUTS = {
    "near": Layout(goal=(0.86, -0.03), can_left=(0.80, 0.21), bottle=(0.65, 0.09),
                   start=(0.56, 0.18, SHELF_Z + GRASP_HEIGHT)),
    "far": Layout(goal=(0.87, 0.10), can_left=(0.80, -0.20), bottle=(0.71, 0.04),
                  start=(0.56, 0.0, SHELF_Z + GRASP_HEIGHT)),
}


def fridge_scenario(layout: Layout) -> Scenario:
    """``fridge.yaml`` with the objects moved to ``layout`` and the arm at its start."""
    sc = load_scenario(default_scenario_path("fridge"))
    sc = copy.deepcopy(sc)
    for d in sc.directives:
        if d.add_weld is not None and d.add_weld.child == "can_left::body":
            d.add_weld.X_PC.translation = [layout.can_left[0], layout.can_left[1], SHELF_Z]
        if d.add_weld is not None and d.add_weld.child == "bottle::body":
            d.add_weld.X_PC.translation = [layout.bottle[0], layout.bottle[1], SHELF_Z]
        if d.add_model is not None and d.add_model.name == "goal_can":
            d.add_model.default_free_body_pose["body"].translation = [
                layout.goal[0], layout.goal[1], SHELF_Z + 0.0005]
    sc.q0 = fik.analytic_ik(np.asarray(layout.start)).tolist()
    return sc


# --------------------------------------------------------------------------- knowledge
@dataclass
class FridgeKnowledge:
    """Learned offline: the reconstruction HME (§4.3) and the IK mixture (§4.4)."""

    hme: HMEReconstructor
    ik: IKMixture
    calibration: fcal.CalibrationSequence | None = None
    rows: list = field(default_factory=list)


def prepare(folder: Path, seed: int = 0, reuse: bool = True, log=print) -> FridgeKnowledge:
    """Calibrate and train (or load) the HME and the IK mixture, saved under ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    hme_path, ik_path = folder / "hme.json", folder / "ik_mixture.json"
    cal = None
    if reuse and hme_path.is_file() and ik_path.is_file():
        return FridgeKnowledge(HMEReconstructor.load(hme_path), IKMixture.load(ik_path))
    t0 = time.perf_counter()
    cal = fcal.record_calibration(seed=seed)
    hme = fcal.train_reconstructor(cal, seed)
    hme.save(hme_path)
    log(f"calibration: {len(cal.images)} rendered images, "
        f"{sum(len(p.p1) for p in cal.pairs)} associations, HME trained "
        f"({time.perf_counter() - t0:.1f} s)")
    t0 = time.perf_counter()
    ik = fik.train_ik(seed=seed)
    ik.save(ik_path)
    log(f"IK mixture trained ({time.perf_counter() - t0:.1f} s)")
    return FridgeKnowledge(HMEReconstructor.load(hme_path), IKMixture.load(ik_path), cal)


# --------------------------------------------------------------------------- measuring
class ClearanceMonitor(LeafSystem):
    """FOR MEASURING ONLY: minimum signed distance of arm/hand from the obstacles.

    ::

                        ┌──────────────────┐
        query_object ──→│ ClearanceMonitor │──→ clearance  ((min distance, pair names))
                        │                  │──→ object_clearance  (same, cans/bottle only)
                        └──────────────────┘

    ``clearance`` covers all obstacles (cabinet included), ``object_clearance`` only the
    objects on the shelf beside the way in (the left can and the bottle).
    """

    def __init__(self, plant, period: float = 0.05) -> None:
        super().__init__()
        self._robot, self._obstacles, self._names = set(), set(), {}
        for name in ("rx90", "gripper") + OBSTACLE_MODELS:
            inst = plant.GetModelInstanceByName(name)
            for b in plant.GetBodyIndices(inst):
                body = plant.get_body(b)
                for gid in plant.GetCollisionGeometriesForBody(body):
                    (self._robot if name in ("rx90", "gripper") else self._obstacles).add(gid)
                    self._names[gid] = f"{name}:{body.name()}"
        self.DeclareAbstractInputPort("query_object", AbstractValue.Make(QueryObject()))
        self._objects = {g for g, n in self._names.items()
                         if n.split(":")[0] in ("can_left", "bottle")}
        self._min = self.DeclareAbstractState(AbstractValue.Make((np.inf, "")))
        self._min_obj = self.DeclareAbstractState(AbstractValue.Make((np.inf, "")))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("clearance", self._min)
        self.DeclareStateOutputPort("object_clearance", self._min_obj)

    def _update(self, context, state) -> None:
        query = self.get_input_port(0).Eval(context)
        best = context.get_abstract_state(self._min).get_value()
        best_obj = context.get_abstract_state(self._min_obj).get_value()
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(0.3):
            a, b = pair.id_A, pair.id_B
            if (a in self._robot and b in self._obstacles) or (b in self._robot
                                                              and a in self._obstacles):
                entry = (float(pair.distance), f"{self._names[a]} / {self._names[b]}")
                if pair.distance < best[0]:
                    best = entry
                if (a in self._objects or b in self._objects) and pair.distance < best_obj[0]:
                    best_obj = entry
        state.get_mutable_abstract_state(self._min).set_value(best)
        state.get_mutable_abstract_state(self._min_obj).set_value(best_obj)


@dataclass
class FridgeResult:
    """Outcome of one episode (measured with ground truth after the fact)."""

    reached: bool
    goal_error_mm: float
    min_clearance_mm: float
    clearance_pair: str
    object_clearance_mm: float
    path_length: float
    straight_length: float
    lifted: bool
    can_rise_mm: float
    can_tilt_deg: float
    n_obstacle_points: int
    n_repellers: int
    n_virtual: int
    sim_time: float
    wall_time: float
    status: object = None
    observation: object = None
    field: ForceField | None = None
    occupied_conflict: bool = False
    message: str = ""
    trace: list = _dc_field(default_factory=list)

    def row(self) -> dict:
        return {
            "reached_1cm": self.reached,
            "goal_err_mm": self.goal_error_mm,
            "min_clearance_mm": self.min_clearance_mm,
            "object_clearance_mm": self.object_clearance_mm,
            "path_m": self.path_length,
            "straight_m": self.straight_length,
            "path_ratio": self.path_length / max(self.straight_length, 1e-9),
            "lifted": self.lifted,
            "can_rise_mm": self.can_rise_mm,
            "can_tilt_deg": self.can_tilt_deg,
            "obstacle_points": self.n_obstacle_points,
            "repellers": self.n_repellers,
            "virtual": self.n_virtual,
            "sim_s": self.sim_time,
            "wall_s": self.wall_time,
        }


def _not_goal(points: np.ndarray, goal: np.ndarray, radius: float = GOAL_RADIUS) -> np.ndarray:
    """Obstacle points that are not the goal's own corners (horizontally > radius away)."""
    if points.shape[0] == 0:
        return points
    return points[np.hypot(points[:, 0] - goal[0], points[:, 1] - goal[1]) > radius]


def occupied_space_check(ik: IKMixture, goal: np.ndarray, points: np.ndarray) -> bool:
    """§4.4: simulate the move to the goal; are obstacle points inside V_m (Fig. 28)?"""
    q = ik.query(goal)
    if points.shape[0] == 0:
        return False
    return bool(np.any(occupied_space_contains(fik.arm_segments(q), fik.LINK_DIAMETERS,
                                               points, margin=0.01)))


def run_episode(knowledge: FridgeKnowledge, layout: Layout, *, seed: int = 0,
                max_time: float = 30.0, clearance: float = HAND_CLEARANCE,
                step_length: float = 0.01, approach: float = APPROACH_DISTANCE,
                max_wall: float = 240.0, grip_opening: float = GRIP_OPENING) -> FridgeResult:
    """One closed-loop approach-and-grasp in the refrigerator (§4.2–4.5).

    The force field (eq. 14–16) leads the hand's tool centre point to a pre-goal
    ``approach`` m in front of the goal can (along −x, the tool axis); from there the hand
    moves straight in and grasps (see :class:`~kiel_drake.systems.navigation.RBFNavigator`).
    ``clearance`` is the point clearance of the tool centre point: it covers the hand's
    half-width (110 mm wide gripper bar / finger plates ±50 mm about the tool axis) plus a
    margin. The hand never goes below the grasp height less 5 mm (the goal stands on a
    support: this follows from the given goal, not from the scene). The simulation stops
    after ``max_time`` simulated or ``max_wall`` wall-clock seconds.
    """
    goal = layout.goal_position
    pre_goal = goal - np.array([approach, 0.0, 0.0])
    start = np.asarray(layout.start, dtype=float)
    for name, p in (("goal", goal), ("pre-goal", pre_goal), ("start", start)):
        if not knowledge.ik.contains(p):
            raise ValueError(f"{name} {p} lies outside the trained IK workspace "
                             f"{fik.WORKSPACE_LO} .. {fik.WORKSPACE_HI}")
    t_wall = time.perf_counter()
    scenario = fridge_scenario(layout)
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", build_station(scenario))
    plant = station_plant(station)
    grey = builder.AddNamedSystem("grey", fcal.make_grey_camera(seed))
    detector = builder.AddNamedSystem(
        "detector", ObstacleDetector(knowledge.hme, fcal.camera_pose))
    ff = ForceField(pre_goal, clearance=clearance, inaccuracy=0.01)
    nav = Navigator(ff, step_length=step_length, goal_tolerance=0.008, seed=seed)
    # Field steps stay inside the trained IK box, no lower than the grasp height less 5 mm and
    # no further in than 1 cm past the pre-goal (the straight approach does the rest).
    lo, hi = fik.WORKSPACE_LO + 0.005, fik.WORKSPACE_HI - 0.005
    lo[2] = max(lo[2], goal[2] - 0.005)
    hi[0] = min(hi[0], pre_goal[0] + 0.01)
    navigator = builder.AddNamedSystem(
        "navigator", RBFNavigator(nav, fik.tcp_position, start=start,
                                  bounds=(lo, hi), grasp_goal=goal,
                                  approach_step=0.004, lift_step=LIFT_STEP, lift=LIFT,
                                  grip_opening=grip_opening))
    ik = builder.AddNamedSystem("ik", RBFInverseKinematics(knowledge.ik))
    monitor = builder.AddNamedSystem("monitor", ClearanceMonitor(plant))
    builder.Connect(station.GetOutputPort("hand.rgba"), grey.get_input_port())
    builder.Connect(grey.get_output_port(), detector.GetInputPort("grey_image"))
    builder.Connect(station.GetOutputPort("rx90.state"), detector.GetInputPort("rx90.state"))
    builder.Connect(station.GetOutputPort("rx90.state"), navigator.GetInputPort("rx90.state"))
    builder.Connect(detector.GetOutputPort("obstacles"), navigator.GetInputPort("obstacles"))
    builder.Connect(navigator.GetOutputPort("hand_position"), ik.get_input_port())
    builder.Connect(ik.get_output_port(), station.GetInputPort("rx90.position"))
    builder.Connect(navigator.GetOutputPort("gripper.position"),
                    station.GetInputPort("gripper.position"))
    builder.Connect(station.GetOutputPort("query_object"), monitor.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    nav_ctx = navigator.GetMyContextFromRoot(context)
    goal_body = plant.GetBodyByName("body", plant.GetModelInstanceByName("goal_can"))
    plant_ctx = plant.GetMyContextFromRoot(context)
    z0 = plant.EvalBodyPoseInWorld(plant_ctx, goal_body).translation()[2]
    tcp_at_arrival = None
    trace = []
    t = 0.0
    while t < max_time and time.perf_counter() - t_wall < max_wall:
        t += 0.5
        simulator.AdvanceTo(t)
        status = navigator.GetOutputPort("status").Eval(nav_ctx)
        # FOR MEASURING ONLY (after the fact): the can pose and the gripper over time.
        x_st = station.GetOutputPort("rx90.state").Eval(station.GetMyContextFromRoot(context))
        grip = station.GetOutputPort("gripper.state").Eval(station.GetMyContextFromRoot(context))
        trace.append((t, status.phase, fik.tcp_position(np.asarray(x_st[:6])),
                      plant.EvalBodyPoseInWorld(plant_ctx, goal_body).translation().copy(),
                      float(grip[0])))
        if status.phase in ("grasp", "lift", "done") and tcp_at_arrival is None:
            q = station.GetOutputPort("rx90.state").Eval(station.GetMyContextFromRoot(context))
            tcp_at_arrival = fik.tcp_position(np.asarray(q[:6]))
        if status.phase == "done":
            break
    status = navigator.GetOutputPort("status").Eval(nav_ctx)
    obs = detector.GetOutputPort("obstacles").Eval(detector.GetMyContextFromRoot(context))
    clr = monitor.GetOutputPort("clearance").Eval(monitor.GetMyContextFromRoot(context))
    clr_obj = monitor.GetOutputPort("object_clearance").Eval(
        monitor.GetMyContextFromRoot(context))
    X_can = plant.EvalBodyPoseInWorld(plant_ctx, goal_body)
    can_now = X_can.translation()
    tilt = float(np.degrees(np.arccos(np.clip(X_can.rotation().matrix()[2, 2], -1.0, 1.0))))
    upright = tilt < 15.0
    q_end = station.GetOutputPort("rx90.state").Eval(station.GetMyContextFromRoot(context))
    tcp_end = fik.tcp_position(np.asarray(q_end[:6]))
    held = np.hypot(*(can_now[:2] - tcp_end[:2])) < 0.03
    truth = np.array([layout.goal[0], layout.goal[1], SHELF_Z + GRASP_HEIGHT])
    err = (np.linalg.norm(tcp_at_arrival - truth) * 1000.0 if tcp_at_arrival is not None
           else float("nan"))
    # Commanded hand path from the measured start to the grasp (sensing moves excluded).
    path = np.array(status.path)
    if status.phase in ("grasp", "lift", "done") and len(path):
        path = path[: int(np.argmin(np.linalg.norm(path - goal, axis=1))) + 1]
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(
        path) > 1 else 0.0
    straight = float(np.linalg.norm(goal - start))
    return FridgeResult(
        reached=bool(np.isfinite(err) and err <= 10.0),
        goal_error_mm=float(err),
        min_clearance_mm=1000.0 * clr[0],
        clearance_pair=clr[1],
        object_clearance_mm=1000.0 * clr_obj[0],
        path_length=length,
        straight_length=straight,
        lifted=bool(can_now[2] - z0 > 0.02 and upright and held
                    and status.phase == "done"),
        can_rise_mm=float(1000.0 * (can_now[2] - z0)),
        can_tilt_deg=tilt,
        n_obstacle_points=int(obs.points.shape[0]),
        n_repellers=int(ff.repellers.shape[0]),
        n_virtual=int(ff.virtual_repellers.shape[0]),
        sim_time=float(context.get_time()),
        wall_time=time.perf_counter() - t_wall,
        status=status,
        observation=obs,
        field=ff,
        occupied_conflict=occupied_space_check(knowledge.ik, goal, _not_goal(obs.points, goal)),
        message=status.message,
        trace=trace,
    )


# --------------------------------------------------------------------------- figures
def _plot(path: Path, draw) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 5))
    draw(ax)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_figures(out: Path, knowledge: FridgeKnowledge, layout: Layout, result: FridgeResult,
                  starts: list | None = None) -> list[Path]:
    """Fig. 25 (corners), Fig. 26 (X–Z reconstruction), Fig. 29 (field slice), hand path."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    obs = result.observation
    if obs is not None and obs.first_near is not None:
        # Fig. 25: SUSAN corners (white dots) in the near image of the first sensing pair.
        img = cv2.cvtColor(obs.first_near, cv2.COLOR_GRAY2BGR)
        for u, v in obs.first_corners:
            cv2.circle(img, (int(round(u)), int(round(v))), 2, (255, 255, 255), -1)
        cv2.imwrite(str(out / "fridge_corners.png"), img)
        files.append(out / "fridge_corners.png")
    pts = obs.points if obs is not None else np.zeros((0, 3))
    g = layout.goal_position
    objects = {"G": layout.goal, "H1": layout.can_left, "H2": layout.bottle}

    def fig26(ax):
        if pts.shape[0]:
            lab = np.array([min(objects, key=lambda k: np.hypot(p[0] - objects[k][0],
                                                               p[1] - objects[k][1]))
                            for p in pts])
            for k, c in zip(objects, ("tab:blue", "tab:orange", "tab:green"), strict=True):
                m = lab == k
                ax.scatter(pts[m, 1], pts[m, 0], s=8, c=c, label=f"{k} (reconstructed)")
        for k, (x, y) in objects.items():
            r = CAN_RADIUS if k != "H2" else BOTTLE_RADIUS
            ax.add_patch(__import__("matplotlib.patches").patches.Circle(
                (y, x), r, fill=False, ls="--"))
            ax.text(y, x, k)
        ax.set_xlabel("world y (m)  [camera X]")
        ax.set_ylabel("world x (m)  [camera Z, depth]")
        ax.set_xlim(-0.35, 0.35)
        ax.set_ylim(0.55, 1.1)
        ax.invert_xaxis()
        ax.legend(fontsize=7)
        ax.set_title("Fig. 26: reconstructed obstacle points (dashed: true objects)")

    _plot(out / "fridge_reconstruction_xz.png", fig26)
    files.append(out / "fridge_reconstruction_xz.png")
    ff = result.field

    def fig29(ax):
        P, V = ff.sample_grid((0.5, 0.95), (-0.25, 0.25), n=(28, 30), axes=(0, 1), fixed=g)
        mag = np.linalg.norm(V, axis=2, keepdims=True)
        V = V * np.minimum(mag, 2.0 * ff.alpha) / np.maximum(mag, 1e-12)  # clip for display
        ax.quiver(P[..., 1], P[..., 0], V[..., 1], V[..., 0], scale=60, width=0.002)
        R = ff.repellers
        near = np.abs(R[:, 2] - g[2]) < 0.06 if R.size else np.zeros(0, bool)
        if R.size:
            ax.scatter(R[near, 1], R[near, 0], s=6, c="r", label="repellers (|dz| < 6 cm)")
        ax.scatter([g[1]], [g[0]], marker="*", s=120, c="b", label="goal")
        ax.scatter([ff.goal[1]], [ff.goal[0]], marker="+", s=80, c="b", label="pre-goal")
        path = np.array(result.status.path) if result.status is not None else np.zeros((0, 3))
        if len(path):
            ax.plot(path[:, 1], path[:, 0], "g-", lw=2, label="hand path (closed loop)")
        for s in starts or []:
            res = navigate(s, ff.goal, field=ff, step_length=0.01, max_steps=400, seed=1)
            ax.plot(res.path[:, 1], res.path[:, 0], "c-", lw=1)
        ax.set_xlabel("world y (m)")
        ax.set_ylabel("world x (m)")
        ax.invert_xaxis()
        ax.legend(fontsize=7, loc="lower left")
        ax.set_title("Fig. 29: force field at grasp height; paths from several starts")

    _plot(out / "fridge_force_field.png", fig29)
    files.append(out / "fridge_force_field.png")

    def path_fig(ax):
        path = np.array(result.status.path)
        ax.plot(path[:, 0], path[:, 2], "g.-", label="commanded hand (x, z)")
        ax.axhline(SHELF_Z, c="k", lw=1)
        ax.scatter([g[0]], [g[2]], marker="*", s=120, c="b", label="goal")
        ax.set_xlabel("world x (m)")
        ax.set_ylabel("world z (m)")
        ax.legend(fontsize=7)
        ax.set_title("hand path (side view)")

    _plot(out / "fridge_hand_path.png", path_fig)
    files.append(out / "fridge_hand_path.png")
    return files


# --------------------------------------------------------------------------- CLI
def cli_run(out: Path, seed: int, log=print) -> tuple[list[dict], bool]:
    """Calibrate, train, run the default refrigerator scene once, write the figures."""
    out = Path(out)
    knowledge = prepare(out / "knowledge", seed=seed, reuse=False, log=log)
    layout = default_layout()
    result = run_episode(knowledge, layout, seed=seed)
    starts = [np.array([0.56, y, SHELF_Z + GRASP_HEIGHT]) for y in (-0.15, -0.08, 0.08, 0.15)]
    files = write_figures(out, knowledge, layout, result, starts)
    row = result.row()
    row["occupied_space_conflict"] = result.occupied_conflict
    row["clearance_pair"] = result.clearance_pair
    log(f"wrote {', '.join(str(f) for f in files)}")
    ok = result.reached and result.min_clearance_mm > 0
    return [row], ok


def cli_evaluate(out: Path, trials: int, seed: int, log=print) -> tuple[list[dict], dict, bool]:
    """Navigation over ``trials`` random refrigerator layouts (§4.5)."""
    if int(trials) < 1:
        raise ValueError(f"trials must be >= 1, got {trials!r}")
    out = Path(out)
    knowledge = prepare(out / "knowledge", seed=seed, reuse=True, log=log)
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(int(trials)):
        layout = random_layout(rng)
        try:
            res = run_episode(knowledge, layout, seed=seed + k)
            row = {"trial": k, **res.row()}
        except ValueError as err:
            row = {"trial": k, "reached_1cm": False, "error": str(err)}
        log(" ".join(f"{a}={v:.4g}" if isinstance(v, float) else f"{a}={v}"
                     for a, v in row.items()))
        rows.append(row)
    done = [r for r in rows if "goal_err_mm" in r]
    reached = sum(bool(r["reached_1cm"]) for r in rows)
    collisions = sum(r["min_clearance_mm"] <= 0 for r in done)
    summary = {
        "trials": len(rows),
        "reached_1cm": reached,
        "collisions": collisions,
        "min_clearance_mm": min((r["min_clearance_mm"] for r in done), default=float("nan")),
        "min_object_clearance_mm": min((r["object_clearance_mm"] for r in done),
                                       default=float("nan")),
        "mean_goal_err_mm": float(np.nanmean([r["goal_err_mm"] for r in done]))
        if done else float("nan"),
        "mean_path_ratio": float(np.mean([r["path_ratio"] for r in done])) if done else
        float("nan"),
        "max_path_ratio": max((r["path_ratio"] for r in done), default=float("nan")),
        "mean_wall_s": float(np.mean([r["wall_s"] for r in done])) if done else float("nan"),
        "lifted": sum(bool(r["lifted"]) for r in done),
    }
    ok = reached >= int(np.ceil(0.95 * len(rows))) and collisions == 0
    return rows, summary, ok


def cli_bench(seed: int) -> list[dict]:
    """IK mixture vs Drake IK on the RX90 (§4.4) and reconstruction on rendered images (§4.3)."""
    rows = fik.ik_benchmark_rows(seed)
    rec, _ = fcal.reconstruction_rows(seed)
    return rows + rec


def check_network_file(path: Path) -> None:
    """Load both knowledge kinds to validate a file; raises ``store.StoreError`` if bad."""
    for cls in (HMEReconstructor, IKMixture):
        try:
            cls.load(path)
            return
        except store.StoreError:
            continue
    raise store.StoreError(f"{path}: neither an HME reconstructor nor an IK mixture file")
