"""Behaviour 3, Fig. 22b: the learned trajectory executed past an obstacle (§3.5.2).

Report §3.5.2: "if a certain intermediate point can not be reached exactly, maybe due to an
obstacle at that place ... the subsequent node attracts the gripper and thus it comes back
to the original trajectory". Here this is shown in Drake's simulator, without the spanner:

* the free gripper (fingers open 30 mm, as at the calibration) executes the learned
  trajectory structure (the quarter circle of the screw spanner, placed where the
  application of :mod:`kiel_drake.behaviors.spanner` places it) with the
  :class:`~kiel_drake.systems.trajectory.TrajectoryAttractor`, fed with the reference point
  tracked in both cameras and triangulated (§3.3–3.4) exactly as in the normal application;
* a fixed box, welded to the world (``models/scenes/obstacle_box.sdf``), stands where the
  gripper body would be at one intermediate node (:data:`BLOCKED_NODE`): the body would
  have to overlap the box by :data:`OBSTACLE_OVERLAP`, so the node cannot be reached. The box
  hangs above the finger plates (they pass under it), turned by 45° so that the gripper body
  meets a vertical face obliquely and slides along it (physical contact, no planning);
  the finger top faces and the reference point stay visible to both cameras.

The attractor either passes the blocked node's plane beside the node (the plane test of
Fig. 21 does not require the node itself) or gives it up after stalling, and the next
nodes draw the gripper back to the trajectory. Ground truth (the joint angles' forward
kinematics) is used only to measure the path.

Hand-written here (no library has it): the obstacle placement relative to a node and the
deviation measures (distance of the true path from the polyline of the placed nodes).
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from kiel_drake.behaviors import spanner as sp
from kiel_drake.planning.trajectory import TrajectoryStructure
from kiel_drake.robot.motion import MotionPlan
from kiel_drake.robot.station import Scenario, default_scenario_path, load_scenario
from kiel_drake.systems.trajectory import TrajectoryAttractor, tcp_for_reference
from kiel_drake.vision.stereo import StereoCalibration

__all__ = [
    "BLOCKED_NODE",
    "OBSTACLE_OVERLAP",
    "OBSTACLE_SIZE",
    "ObstacleRun",
    "obstacle_pose",
    "obstacle_scenario",
    "apply_with_obstacle",
    "obstacle_figure",
    "cli_obstacle",
]

#: The node (0-based, of the 31-node quarter circle) the obstacle blocks.
BLOCKED_NODE = 15
#: How far (m) the gripper body would reach into the box at the blocked node (radially).
OBSTACLE_OVERLAP = 0.006
#: Box size (m), see models/scenes/obstacle_box.sdf.
OBSTACLE_SIZE = (0.03, 0.03, 0.032)
#: Height (m) of the box's centre: its bottom 13 mm above the finger top faces.
OBSTACLE_Z = 0.129
#: Opening of the free gripper (m), as at the stereo calibration (free-gripper tracking).
OPENING = 0.03
#: Gripper body half-extent along the TCP x axis (models/rx90/gripper.urdf: 0.04 m box).
_BODY_HALF_X = 0.02


# --------------------------------------------------------------------------- geometry
def _yaw_helper(structure: TrajectoryStructure, phi_xy: float) -> TrajectoryAttractor:
    return TrajectoryAttractor(structure, phi_xy=phi_xy, reference_in_tcp=sp.REFERENCE_IN_TCP,
                               yaw_offset=math.pi)


def placed_nodes(structure: TrajectoryStructure, pose: sp.SpannerPose,
                 q0: np.ndarray) -> tuple[np.ndarray, float]:
    """Placed nodes where the spanner application would place them, and φ_xy.

    The start x_s is the reference point of the (virtual) grasp of the handle at ``pose``,
    from the joint angles (proprioception); φ_xy = pose.angle − DEMO_POSE.angle."""
    q_grasp = sp.ik(sp.grasp_tcp(pose), q0)
    phi_xy = pose.angle - sp.DEMO_POSE.angle
    return structure.placed(sp.reference_point_world(q_grasp), phi_xy), phi_xy


def node_tcp(structure: TrajectoryStructure, nodes: np.ndarray, phi_xy: float,
             index: int) -> RigidTransform:
    """TCP pose of the attractor's command at node ``index`` (reference point on the node)."""
    yaw = _yaw_helper(structure, phi_xy).gripper_yaw(float(structure.phis[index]))
    return tcp_for_reference(nodes[index], yaw, sp.REFERENCE_IN_TCP)


def obstacle_pose(X_node: RigidTransform, overlap: float = OBSTACLE_OVERLAP) -> RigidTransform:
    """World pose of the box for the TCP pose ``X_node`` at the blocked node.

    The box is turned by 45° about the vertical against the gripper's x axis; its corner
    nearest the reference point lies ``overlap`` inside the gripper body's inner edge, on the
    gripper's x axis (the centre ``overlap + half diagonal`` further inwards)."""
    if not 0.0 < overlap < 0.02:
        raise ValueError(f"overlap must lie in (0, 0.02) m, got {overlap}")
    x_axis = X_node.rotation().matrix()[:, 0]
    yaw = math.atan2(x_axis[1], x_axis[0])
    half_diag = OBSTACLE_SIZE[0] / math.sqrt(2.0)
    p = X_node.translation()
    inner = -_BODY_HALF_X + overlap  # the box corner, along the gripper x axis from the TCP
    c = p[:2] + (inner - half_diag) * np.array([math.cos(yaw), math.sin(yaw)])
    return RigidTransform(RollPitchYaw(0.0, 0.0, yaw + math.pi / 4), [c[0], c[1], OBSTACLE_Z])


def obstacle_corners(X_WO: RigidTransform) -> np.ndarray:
    """(4, 2) horizontal corners of the box."""
    return _rect(X_WO, (OBSTACLE_SIZE[0] / 2, OBSTACLE_SIZE[1] / 2))


def _rect(X: RigidTransform, half: tuple[float, float], centre=(0.0, 0.0)) -> np.ndarray:
    """(4, 2) horizontal corners of a rectangle in the frame X (half sizes along X's x, y)."""
    a, b = half
    c = np.asarray(centre, float)
    pts = [c + [a, b], c + [-a, b], c + [-a, -b], c + [a, -b]]
    return np.array([X.multiply(np.r_[q, 0.0])[:2] for q in pts])


def body_footprint(X_tcp: RigidTransform) -> np.ndarray:
    """(4, 2) horizontal outline of the gripper body (0.04 × 0.03 m box about the TCP axis)."""
    return _rect(X_tcp, (_BODY_HALF_X, 0.015))


def overlap_depth(a: np.ndarray, b: np.ndarray) -> float:
    """Penetration depth of two convex polygons (separating-axis test; ≤ 0: apart)."""
    depth = math.inf
    for poly in (a, b):
        for k in range(len(poly)):
            e = poly[(k + 1) % len(poly)] - poly[k]
            n = np.array([-e[1], e[0]]) / np.linalg.norm(e)
            pa, pb = a @ n, b @ n
            depth = min(depth, min(pa.max() - pb.min(), pb.max() - pa.min()))
    return float(depth)


def obstacle_scenario(X_WO: RigidTransform | None, *, camera_size: int | None = None
                      ) -> Scenario:
    """``models/scenarios/spanner.yaml`` without the spanner, with the box welded at X_WO
    (None: no obstacle)."""
    text = default_scenario_path("spanner").read_text(encoding="utf-8")
    block = re.compile(
        r"- add_model:\n    name: spanner\n.*?rotation: !Rpy \{deg: \[[^\]]*\]\}\n", re.S
    )
    if block.search(text) is None:
        raise ValueError("spanner.yaml: the spanner directives were not found")
    add = ""
    if X_WO is not None:
        if not isinstance(X_WO, RigidTransform):
            raise TypeError(f"X_WO must be a RigidTransform or None, got {type(X_WO).__name__}")
        t = X_WO.translation()
        rpy = np.degrees(RollPitchYaw(X_WO.rotation()).vector())
        add = (
            "- add_model:\n    name: obstacle\n"
            "    file: package://kiel_drake/scenes/obstacle_box.sdf\n"
            "- add_weld:\n    parent: world\n    child: obstacle::box\n    X_PC:\n"
            f"      translation: [{t[0]:.6f}, {t[1]:.6f}, {t[2]:.6f}]\n"
            f"      rotation: !Rpy {{deg: [{rpy[0]:.6f}, {rpy[1]:.6f}, {rpy[2]:.6f}]}}\n"
        )
    scenario = load_scenario(text=block.sub(lambda _m: add, text))
    if camera_size is not None:
        for cam in scenario.cameras:
            scale = camera_size / cam.width
            cam.width = cam.height = int(camera_size)
            cam.focal.x *= scale
            cam.focal.y *= scale
    return scenario


# --------------------------------------------------------------------------- measuring
def _polyline_distance(points: np.ndarray, line: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance of each point from a polyline and its arc-length position along it."""
    a, b = line[:-1], line[1:]
    ab = b - a
    seg_len = np.linalg.norm(ab, axis=1)
    cum = np.r_[0.0, np.cumsum(seg_len)]
    ap = points[:, None, :] - a[None]
    t = np.clip(np.einsum("nkd,kd->nk", ap, ab) / np.maximum(seg_len ** 2, 1e-18), 0.0, 1.0)
    foot = a[None] + t[..., None] * ab[None]
    d = np.linalg.norm(points[:, None, :] - foot, axis=2)
    k = np.argmin(d, axis=1)
    idx = np.arange(len(points))
    return d[idx, k], cum[k] + t[idx, k] * seg_len[k]


@dataclass
class ObstacleRun:
    """Result of :func:`apply_with_obstacle` (indices are global node numbers)."""

    ok: bool
    message: str
    first_node: int
    blocked_node: int
    nodes: np.ndarray  # nodes executed (first_node ... last), placed by the attractor
    obstacle: RigidTransform | None
    times: np.ndarray  # attractor updates
    measured: np.ndarray  # stereo-measured reference point at the updates
    truth: np.ndarray  # forward-kinematics reference point (measuring only), 20 Hz
    truth_deviation: np.ndarray  # distance of `truth` from the node polyline (m)
    truth_arc: np.ndarray  # arc-length position of `truth` along the polyline (m)
    node_deviation: np.ndarray  # per executed node: distance from the true path (m)
    skipped: list  # global indices of nodes given up by the stall rule
    blocked_clearance: float  # closest approach of the true path to the blocked node (m)
    stereo_error: np.ndarray  # |measured − truth| at the updates (m)
    tracking_found: float  # fraction of the tracker updates with the point found in both
    sim_time: float
    wall_time: float
    body_overlap: np.ndarray  # per executed node: depth of the body in the box there (m)
    blocked_footprint: list | None = None  # body and finger outlines at the blocked node
    ideal_nodes: np.ndarray | None = None  # the nodes placed at the true start point
    ideal_node_deviation: np.ndarray | None = None  # per node: distance from the true path

    @property
    def span(self) -> tuple[int, int]:
        """First and last node (global) where the gripper body would be inside the box."""
        inside = np.flatnonzero(self.body_overlap > 0.0)
        if not len(inside):
            return (self.blocked_node, self.blocked_node)
        return (self.first_node + int(inside[0]), self.first_node + int(inside[-1]))

    def arc_of_node(self, index: int) -> float:
        arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(self.nodes, axis=0), axis=1))]
        return float(arc[int(np.clip(index - self.first_node, 0, len(arc) - 1))])

    def region_max(self, region: str) -> float:
        """Max true-path deviation before / at / after the obstacle: "at" runs from the node
        before the :attr:`span` to the node after it (by arc length along the trajectory)."""
        lo, hi = self.span
        a, b = self.arc_of_node(lo - 1), self.arc_of_node(hi + 1)
        sel = {"before": self.truth_arc < a,
               "at": (self.truth_arc >= a) & (self.truth_arc <= b),
               "after": self.truth_arc > b}[region]
        return float(self.truth_deviation[sel].max()) if sel.any() else float("nan")

    def after_nodes(self, skip: int = 1) -> np.ndarray:
        """Deviation at the nodes from ``span[1] + skip`` on (after the obstacle)."""
        return self.node_deviation[self.span[1] + skip - self.first_node:]


def apply_with_obstacle(
    structure: TrajectoryStructure,
    calibration: StereoCalibration,
    pose: sp.SpannerPose = sp.APPLICATION_POSE,
    *,
    blocked_node: int | None = BLOCKED_NODE,
    first_node: int = 0,
    last_node: int | None = None,
    overlap: float = OBSTACLE_OVERLAP,
    step: float = 0.006,
    stall_updates: int = 15,
    camera_size: int | None = None,
    timeout: float = 20.0,
    log=None,
) -> ObstacleRun:
    """Execute the learned structure, free gripper, past a fixed obstacle (§3.5.2, Fig. 22b).

    The structure is placed as the spanner application places it for the (absent) spanner
    at ``pose``; the gripper moves to node ``first_node`` (a prepared joint move), then the
    :class:`~kiel_drake.systems.trajectory.TrajectoryAttractor`, fed with the stereo
    reconstruction of the tracked reference point at 10 Hz, drives it node by node to
    ``last_node``. The box (:func:`obstacle_pose`) blocks ``blocked_node``
    (None: no obstacle, the reference run).

    Parameters
    ----------
    structure : TrajectoryStructure
        The learned (smoothed) structure.
    calibration : StereoCalibration
        The learned stereo calibration.
    pose : SpannerPose
        Where the application would stand (start and φ_xy of the placement).
    blocked_node, first_node, last_node : int
        Global node indices; ``first_node + 2 <= blocked_node <= last_node - 2``.
    overlap : float
        How deep (m) the gripper body would reach into the box at the blocked node.
    step, stall_updates
        Attractor parameters (largest commanded step per update, stall rule).
    camera_size : int or None
        Scale both cameras (None: 512×512 as calibrated).
    timeout : float
        Simulated seconds allowed after the hand-over to the attractor.
    log : callable or None
        Progress messages.

    Returns
    -------
    ObstacleRun
    """
    if not isinstance(structure, TrajectoryStructure):
        raise TypeError(f"structure must be a TrajectoryStructure, got {type(structure).__name__}")
    if not isinstance(calibration, StereoCalibration):
        raise TypeError(
            f"calibration must be a StereoCalibration, got {type(calibration).__name__}"
        )
    m = len(structure)
    last = m - 1 if last_node is None else int(last_node)
    first = int(first_node)
    if not 0 <= first < last <= m - 1 or last - first < 2:
        raise ValueError(
            f"need 0 <= first_node < last_node <= {m - 1} with at least 3 nodes, "
            f"got first_node={first_node}, last_node={last_node}"
        )
    if blocked_node is not None and not first + 2 <= int(blocked_node) <= last - 2:
        raise ValueError(
            f"blocked_node must lie in [{first + 2}, {last - 2}] (two nodes either side), "
            f"got {blocked_node}"
        )
    t_wall = time.perf_counter()
    q0 = np.asarray(sp.spanner_scenario(None).q0, float)
    nodes_all, phi_xy = placed_nodes(structure, pose, q0)
    X_start = node_tcp(structure, nodes_all, phi_xy, first)
    X_WO = None
    if blocked_node is not None:
        X_WO = obstacle_pose(node_tcp(structure, nodes_all, phi_xy, int(blocked_node)), overlap)
    scenario = obstacle_scenario(X_WO, camera_size=camera_size)
    # the prepared move to the first node (from above), fingers at the calibration opening
    above = RigidTransform(X_start.rotation(), X_start.translation() + [0.0, 0.0, 0.06])
    plan = MotionPlan(q0, opening0=float(scenario.gripper_opening0))
    plan.gripper(OPENING, 0.5).move_joints_to_tcp(above, 2.0).move_tcp(X_start, 1.0).wait(0.3)
    t_start = plan.duration
    period = 0.1
    builder = DiagramBuilder()
    station, tracker, attractor = sp.build_attraction_loop(
        builder, scenario, calibration, structure, plan, grasped=False, phi_xy=phi_xy,
        step=step, period=period, t_start=t_start, stall_updates=stall_updates,
        first_node=first, node_count=last - first + 1)
    arm_log = LogVectorOutput(station.GetOutputPort("rx90.state"), builder, 0.05)  # measuring
    found_log = LogVectorOutput(tracker.GetOutputPort("found"), builder, period)
    diagram = builder.Build()
    sim = Simulator(diagram)
    context = sim.get_mutable_context()
    sim.Initialize()
    att_context = attractor.GetMyContextFromRoot(context)
    t, end, done_at = 0.0, t_start + timeout, None
    while t < end:
        t = min(t + 0.5, end)
        sim.AdvanceTo(t)
        status = attractor.status(att_context)
        if status.done and done_at is None:
            done_at = t
        if done_at is not None and t >= done_at + 0.5:
            break
        if log is not None and abs(t - round(t)) < 1e-9 and t > t_start:
            log(f"  t={t:.1f}s node {first + status.target_index}/{last}")
    status = attractor.status(att_context)
    # ---- measuring only: the true reference point from the joint angles
    log_data = arm_log.FindLog(context)
    ts = log_data.sample_times()
    sel = ts >= t_start
    truth = np.array([sp.reference_point_world(q[:6]) for q in log_data.data().T[sel]])
    truth = truth.reshape(-1, 3)
    # the trajectory as the robot placed it (at the stereo-measured start point), and as
    # placed at the true start point (the stereo error of the start point included)
    ideal = nodes_all[first:last + 1]
    nodes = status.nodes if status.started else nodes_all[first:last + 1]
    dev, arc = _polyline_distance(truth, nodes)
    node_dev = (_polyline_distance(nodes, truth)[0] if len(truth) >= 2
                else np.full(len(nodes), np.nan))
    times = np.array([h[0] for h in status.history])
    measured = np.array([h[1] for h in status.history]).reshape(-1, 3)
    q_at = np.array([np.interp(times, ts, log_data.data()[j]) for j in range(6)]).T
    truth_at = np.array([sp.reference_point_world(q) for q in q_at]).reshape(-1, 3)
    clearance = float("nan")
    if blocked_node is not None and len(truth):
        clearance = float(np.min(np.linalg.norm(truth - nodes_all[int(blocked_node)], axis=1)))
    overlap_nodes, footprint = np.zeros(len(nodes)), None
    if X_WO is not None:
        X_b = node_tcp(structure, nodes_all, phi_xy, int(blocked_node))
        half_gap = OPENING / 2 + 0.005  # finger plates: 10 mm thick, 100 mm wide
        footprint = [body_footprint(X_b), _rect(X_b, (0.05, 0.005), (0.0, half_gap)),
                     _rect(X_b, (0.05, 0.005), (0.0, -half_gap))]
        box = obstacle_corners(X_WO)
        overlap_nodes = np.array([
            overlap_depth(body_footprint(node_tcp(structure, nodes_all, phi_xy, k)), box)
            for k in range(first, last + 1)])
    skipped = [first + k for k in (status.attractor.skipped if status.attractor else [])]
    ok = bool(status.done)
    msg = "done" if ok else f"stopped at node {first + status.target_index} (timeout)"
    flog = found_log.FindLog(context)
    tracked = flog.data()[:, flog.sample_times() > t_start + 0.05]
    found = float(np.mean(tracked.min(axis=0) > 0.5)) if tracked.size else 0.0
    return ObstacleRun(
        ok, msg, first, -1 if blocked_node is None else int(blocked_node), nodes, X_WO,
        times, measured, truth, dev, arc, node_dev, skipped, clearance,
        np.linalg.norm(measured - truth_at, axis=1), found, float(context.get_time()),
        time.perf_counter() - t_wall, overlap_nodes, footprint, ideal,
        _polyline_distance(ideal, truth)[0] if len(truth) >= 2 else None,
    )


# --------------------------------------------------------------------------- figure
def obstacle_figure(path: Path, run: ObstacleRun) -> None:
    """Top view of the placed trajectory, the true and measured paths and the box, and the
    true path's deviation from the trajectory against arc length."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    ax = axes[0]
    mm = 1000.0
    ax.plot(mm * run.nodes[:, 0], mm * run.nodes[:, 1], "b.-", lw=0.7, ms=5,
            label="placed trajectory (nodes)")
    if run.blocked_node >= 0:
        nb = run.nodes[run.blocked_node - run.first_node]
        ax.plot(mm * nb[0], mm * nb[1], "o", mfc="none", mec="r", ms=12,
                label=f"blocked node {run.blocked_node}")
    if run.obstacle is not None:
        c = obstacle_corners(run.obstacle)
        ax.fill(mm * c[:, 0], mm * c[:, 1], color="0.3", alpha=0.6,
                label="obstacle (box, hangs above the fingers)")
    if run.blocked_footprint is not None:
        for poly, style, lab in zip(run.blocked_footprint, ("r--", "r:", "r:"),
                                    ("gripper body and fingers if at the blocked node", None,
                                     None), strict=True):
            c = np.vstack([poly, poly[:1]])
            ax.plot(mm * c[:, 0], mm * c[:, 1], style, lw=0.9, label=lab)
    ax.plot(mm * run.truth[:, 0], mm * run.truth[:, 1], "g-", lw=1.2,
            label="true reference-point path")
    if len(run.measured):
        ax.plot(mm * run.measured[:, 0], mm * run.measured[:, 1], "m+", ms=4,
                label="stereo-measured (attractor input)")
    for k in run.skipped:
        p = run.nodes[k - run.first_node]
        ax.plot(mm * p[0], mm * p[1], "rx", ms=9)
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title("Fig. 22b in Drake: passing an obstacle")
    ax.legend(fontsize=7, loc="best")
    ax = axes[1]
    arc_nodes = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(run.nodes, axis=0), axis=1))]
    ax.plot(mm * run.truth_arc, mm * run.truth_deviation, "g-", lw=1.0,
            label="true path: distance from the trajectory")
    ax.plot(mm * arc_nodes, mm * run.node_deviation, "b.", label="node: distance from the path")
    if run.blocked_node >= 0:
        ax.axvline(mm * arc_nodes[run.blocked_node - run.first_node], color="r", lw=0.8,
                   label="blocked node")
    ax.axhline(2.0, color="k", lw=0.5, ls="--")
    ax.set_xlabel("arc length along the trajectory [mm]")
    ax.set_ylabel("deviation [mm]")
    ax.set_title("deviation from the learned trajectory")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --------------------------------------------------------------------------- CLI
def _knowledge(out: Path, log) -> tuple[TrajectoryStructure, StereoCalibration, str]:
    """The saved calibration and structure under ``out`` (from ``kiel-drake run spanner``),
    else learned here as :func:`kiel_drake.behaviors.spanner.cli_run` does."""
    cal_path, traj_path = out / "stereo_calibration.kd", out / "trajectory_structure.kd"
    if cal_path.exists() and traj_path.exists():
        return (TrajectoryStructure.load(traj_path), StereoCalibration.load(cal_path),
                "loaded")
    log("no saved knowledge: calibrating and learning the spanner trajectory ...")
    empty = sp.spanner_scenario(None)
    q0 = np.asarray(empty.q0, float)
    cal = sp.calibrate(empty, q0)
    cal.calibration.save(cal_path)
    demo = sp.demonstrate(sp.spanner_scenario(sp.DEMO_POSE), sp.DEMO_POSE, cal.calibration, q0)
    learned = sp.learn(demo)
    learned.smoothed.save(traj_path)
    return learned.smoothed, cal.calibration, "learned"


def cli_obstacle(out: Path, seed: int = 0, log=print) -> tuple[list[dict], bool]:
    """The trajectory past an obstacle (Fig. 22b); writes ``spanner_obstacle.png``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    structure, calibration, source = _knowledge(out, log)
    pose = sp.application_pose(seed)
    log(f"obstacle run: box over node {BLOCKED_NODE} of {len(structure)}, free gripper ...")
    run = apply_with_obstacle(structure, calibration, pose, log=log)
    obstacle_figure(out / "spanner_obstacle.png", run)
    return obstacle_rows(run, source, time.perf_counter() - t0), run.ok


def obstacle_rows(run: ObstacleRun, source: str = "", total: float | None = None) -> list[dict]:
    """Table rows of an :class:`ObstacleRun`."""
    row = sp._row
    after, back = run.after_nodes(1), run.after_nodes(2)
    ideal = np.zeros(0)
    if run.ideal_node_deviation is not None:
        ideal = run.ideal_node_deviation[run.span[1] + 1 - run.first_node:]
    mean_after = float(after.mean()) if len(after) else float("nan")
    before, at, aft = run.region_max("before"), run.region_max("at"), run.region_max("after")
    rows = [
        row("obstacle: knowledge (calibration, trajectory)", source, ""),
        row("obstacle: finished", run.message, "", "done", run.ok),
        row("obstacle: blocked node / nodes the gripper body cannot reach / nodes given up",
            f"{run.blocked_node} / {run.span[0]}-{run.span[1]} / {run.skipped}", ""),
        row("obstacle: depth of the body in the box, were it at the blocked node",
            round(1000 * float(run.body_overlap[run.blocked_node - run.first_node]), 2), "mm"),
        row("obstacle: closest approach of the true path to the blocked node",
            round(1000 * run.blocked_clearance, 2), "mm", "> 3 (not reached)",
            run.blocked_clearance > 3e-3),
        row("obstacle: true path deviation, before the obstacle (max)",
            round(1000 * before, 2), "mm"),
        row("obstacle: true path deviation, at the obstacle (max)",
            round(1000 * at, 2), "mm"),
        row("obstacle: true path deviation, after the obstacle (max)",
            round(1000 * aft, 2), "mm"),
        row(f"obstacle: deviation at the nodes after the obstacle, {run.span[1] + 1}- (mean)",
            round(1000 * mean_after, 2), "mm", "<= 2", mean_after <= 2e-3),
        row(f"obstacle: deviation at the nodes after the obstacle, {run.span[1] + 1}- (max)",
            round(1000 * float(after.max()) if len(after) else float("nan"), 2), "mm"),
        row(f"obstacle: deviation at the nodes after returning, {run.span[1] + 2}- (mean / max)",
            f"{1000 * float(back.mean()):.2f} / {1000 * float(back.max()):.2f}"
            if len(back) else "nan", "mm"),
        row("obstacle: same, against the trajectory placed at the true start (mean / max)",
            f"{1000 * float(ideal.mean()):.2f} / {1000 * float(ideal.max()):.2f}"
            if len(ideal) else "nan", "mm"),
        row("obstacle: stereo error of the attractor input (mean / max)",
            f"{1000 * run.stereo_error.mean():.2f} / {1000 * run.stereo_error.max():.2f}",
            "mm"),
        row("obstacle: tracker updates with the reference point found in both images",
            round(run.tracking_found, 2), "fraction"),
        row("obstacle: simulated / wall time", f"{run.sim_time:.1f} / {run.wall_time:.1f}", "s"),
    ]
    if total is not None:
        rows.append(row("obstacle: total wall time", round(total, 1), "s"))
    return rows
