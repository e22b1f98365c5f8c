"""Fig. 22b: the learned trajectory executed past an obstacle (report §3.5.2).

"If a certain intermediate point can not be reached exactly, maybe due to an obstacle at
that place ... the subsequent node attracts the gripper and thus it comes back to the
original trajectory." Shown in Drake's simulator without the spanner:

* the free gripper (fingers open as at the calibration) executes the learned structure,
  placed where the application at the obstacle pose places it, with the
  :class:`~kiel_drake.systems.trajectory.TrajectoryAttractor` fed by the stereo cameras;
* a fixed box (``models/scenes/obstacle_box.sdf``) stands where the gripper body would be
  at one node (``obstacle.blocked_node``): the body would reach ``obstacle.overlap`` into
  it, so the node cannot be reached. The box hangs above the finger plates (they pass under
  it), turned by 45° so that the body meets a vertical face obliquely and slides along it;
  the finger top faces stay visible to both cameras.

The attractor passes the blocked node's plane beside the node or gives it up after
stalling, and the next nodes draw the gripper back. Hand-written here (no library has it):
the box placement relative to a node and the footprint overlap (separating axes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from kiel_drake.behaviors.spanner.knowledge import SpannerKnowledge
from kiel_drake.behaviors.spanner.loop import YAW_OFFSET, AttractionLoop
from kiel_drake.behaviors.spanner.measurement import polyline_distance, reference_path
from kiel_drake.behaviors.spanner.scene import (
    REFERENCE_IN_TCP,
    SpannerPose,
    SpannerSettings,
    grasp_tcp,
    ik,
    reference_point_world,
)
from kiel_drake.planning.trajectory import TrajectoryStructure
from kiel_drake.robot.motion import MotionPlan
from kiel_drake.systems.trajectory import node_yaw, tcp_for_reference

__all__ = ["OBSTACLE_SIZE", "OBSTACLE_HEIGHT", "BODY_HALF", "ObstacleResult", "placed_nodes",
           "node_tcp", "obstacle_pose", "footprint", "overlap_depth", "ObstacleEpisode"]

#: Box size (m), see models/scenes/obstacle_box.sdf, and the height (m) of its centre: its
#: bottom 13 mm above the finger top faces.
OBSTACLE_SIZE = (0.03, 0.03, 0.032)
OBSTACLE_HEIGHT = 0.129
#: Half extents (m) of the gripper body's box about the TCP axis (models/rx90/gripper.urdf).
BODY_HALF = (0.02, 0.015)


def placed_nodes(knowledge: SpannerKnowledge, q0: np.ndarray,
                 pose: SpannerPose) -> tuple[np.ndarray, float]:
    """The nodes where the application at ``pose`` would place the learned structure, and
    φ_xy: the start is the reference point of the grasp of the handle there, from the
    joint angles (proprioception)."""
    q_grasp = ik(grasp_tcp(pose), np.asarray(q0, float))
    phi_xy = pose.angle - knowledge.demonstration_pose.angle
    structure = knowledge.structure
    return structure.placed(reference_point_world(q_grasp), phi_xy), phi_xy


def node_tcp(structure: TrajectoryStructure, nodes: np.ndarray, phi_xy: float,
             index: int) -> RigidTransform:
    """TCP pose of the attractor's command at node ``index`` (reference point on it)."""
    yaw = node_yaw(structure, float(structure.phis[index]), (phi_xy, 0.0, 0.0), YAW_OFFSET)
    return tcp_for_reference(nodes[index], yaw, REFERENCE_IN_TCP)


def obstacle_pose(X_node: RigidTransform, overlap: float) -> RigidTransform:
    """World pose of the box for the TCP pose ``X_node`` at the blocked node: turned by
    45° against the gripper's x axis, its corner nearest the reference point ``overlap``
    inside the gripper body's inner edge, on the gripper's x axis."""
    if not 0.0 < overlap < 0.02:
        raise ValueError(f"overlap must lie in (0, 0.02) m, got {overlap}")
    x_axis = X_node.rotation().matrix()[:, 0]
    yaw = math.atan2(x_axis[1], x_axis[0])
    inner = -BODY_HALF[0] + overlap  # the box corner, along the gripper x axis from the TCP
    c = X_node.translation()[:2] + (inner - OBSTACLE_SIZE[0] / math.sqrt(2.0)) * np.array(
        [math.cos(yaw), math.sin(yaw)])
    return RigidTransform(RollPitchYaw(0.0, 0.0, yaw + math.pi / 4), [c[0], c[1],
                                                                       OBSTACLE_HEIGHT])


def footprint(X: RigidTransform, half: tuple[float, float],
              centre: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """(4, 2) horizontal corners of a rectangle in frame X (half sizes along X's x, y)."""
    a, b = half
    c = np.asarray(centre, float)
    return np.array([X.multiply(np.r_[c + q, 0.0])[:2]
                     for q in ([a, b], [-a, b], [-a, -b], [a, -b])])


def overlap_depth(a: np.ndarray, b: np.ndarray) -> float:
    """Penetration depth of two convex polygons (separating-axis test; <= 0: apart)."""
    depth = math.inf
    for poly in (a, b):
        for k in range(len(poly)):
            e = poly[(k + 1) % len(poly)] - poly[k]
            n = np.array([-e[1], e[0]]) / np.linalg.norm(e)
            pa, pb = a @ n, b @ n
            depth = min(depth, min(pa.max() - pb.min(), pb.max() - pa.min()))
    return float(depth)


@dataclass(frozen=True, kw_only=True)
class ObstacleResult:
    """The Fig. 22b episode, measured from the joint angles' forward kinematics."""

    pose: SpannerPose
    done: bool
    message: str
    #: Node numbers count the whole structure; the episode executed nodes ``first_node``
    #: to ``first_node + len(nodes) - 1``.
    first_node: int
    blocked_node: int
    #: The executed nodes as the attractor placed them (M, 3) and as placed at the true
    #: start (where the application would start).
    nodes: np.ndarray
    ideal_nodes: np.ndarray
    #: Where the box stood (its final pose: it is fixed) and the gripper's outlines (body,
    #: two fingers) were it at the blocked node.
    obstacle: RigidTransform
    blocked_footprint: tuple[np.ndarray, ...]
    #: Attractor updates: times, stereo-measured input (N, 3) and the truth then (N, 3).
    times: np.ndarray
    measured: np.ndarray
    truth_at_updates: np.ndarray
    #: True reference-point path (20 Hz), its distance from the node polyline and its
    #: arc-length position along it (m).
    path: np.ndarray
    path_deviation: np.ndarray
    path_arc: np.ndarray
    #: Per executed node: distance from the true path (m), against the placed and the
    #: ideal nodes, and the depth (m) of the gripper body in the box, were it at the node.
    node_deviation: np.ndarray
    ideal_node_deviation: np.ndarray
    body_overlap: np.ndarray
    skipped: tuple[int, ...]
    #: Closest approach (m) of the true path to the blocked node.
    blocked_clearance: float
    tracking_found: float
    sim_time: float
    wall_time: float

    @property
    def stereo_error(self) -> np.ndarray:
        return np.linalg.norm(self.measured - self.truth_at_updates, axis=1)

    def local(self, node: int) -> int:
        """Index into the per-node arrays of node number ``node``."""
        return int(node) - self.first_node

    @property
    def span(self) -> tuple[int, int]:
        """First and last node (numbers) where the gripper body would be inside the box."""
        inside = np.flatnonzero(self.body_overlap > 0.0)
        if not len(inside):
            return (self.blocked_node, self.blocked_node)
        return (self.first_node + int(inside[0]), self.first_node + int(inside[-1]))

    def arc_of_node(self, node: int) -> float:
        arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(self.nodes, axis=0), axis=1))]
        return float(arc[int(np.clip(self.local(node), 0, len(arc) - 1))])

    def region_max(self, region: str) -> float:
        """Max true-path deviation before / at / after the obstacle ("at": from the node
        before :attr:`span` to the node after it, by arc length)."""
        lo, hi = self.span
        a, b = self.arc_of_node(lo - 1), self.arc_of_node(hi + 1)
        sel = {"before": self.path_arc < a, "at": (self.path_arc >= a) & (self.path_arc <= b),
               "after": self.path_arc > b}[region]
        return float(self.path_deviation[sel].max()) if sel.any() else float("nan")

    def after_nodes(self, skip: int = 1, ideal: bool = False) -> np.ndarray:
        """Node deviations from ``span[1] + skip`` on (after the obstacle)."""
        dev = self.ideal_node_deviation if ideal else self.node_deviation
        return dev[self.local(self.span[1] + skip):]


class ObstacleEpisode:
    """The Fig. 22b loop, built once (the box a free body each run places).

    ``nodes`` = (first, last) executes only that part of the structure (a short run
    around the obstacle); default: all of it."""

    def __init__(self, scenario: SpannerSettings, knowledge: SpannerKnowledge, *,
                 nodes: tuple[int, int] | None = None, meshcat=None) -> None:
        self.scenario, self.knowledge, self.structure = scenario, knowledge, knowledge.structure
        m = len(self.structure)
        first, last = (0, m - 1) if nodes is None else (int(nodes[0]), int(nodes[1]))
        if not 0 <= first < last <= m - 1 or last - first < 2:
            raise ValueError(f"nodes must be (first, last) with 0 <= first < last <= {m - 1} "
                             f"and at least 3 nodes, got {nodes}")
        self.first, self.last = first, last
        self.loop = AttractionLoop(scenario, knowledge.calibration, knowledge.structure,
                                   grasped=False, with_spanner=False, with_obstacle=True,
                                   first_node=first, node_count=last - first + 1,
                                   meshcat=meshcat)

    def run(self, pose: SpannerPose | None = None, *, log=None, context=None) -> ObstacleResult:
        """The free gripper past the box, the trajectory placed as at ``pose`` (default:
        the scenario's obstacle pose); ``context``: see :meth:`AttractionLoop.run`."""
        s, structure = self.scenario, self.structure
        pose = s.obstacle_pose() if pose is None else pose
        blocked, opening = int(s.obstacle.blocked_node), float(s.obstacle.opening)
        first, last = self.first, self.last
        if not first + 2 <= blocked <= last - 2:
            raise ValueError(f"obstacle.blocked_node must lie in [{first + 2}, {last - 2}] (two "
                             f"nodes either side of the executed ones), got {blocked}")
        every, phi_xy = placed_nodes(self.knowledge, np.asarray(s.station.q0, float), pose)
        X_blocked = node_tcp(structure, every, phi_xy, blocked)
        X_box = obstacle_pose(X_blocked, float(s.obstacle.overlap))
        X_start = node_tcp(structure, every, phi_xy, first)
        ideal = every[first:last + 1]
        above = RigidTransform(X_start.rotation(), X_start.translation() + [0.0, 0.0, 0.06])
        plan = MotionPlan(np.asarray(s.station.q0, float),
                          opening0=float(s.station.gripper_opening0))
        move, down, close, _ = s.application.grasp_durations
        plan.gripper(opening, close).move_joints_to_tcp(above, move).move_tcp(X_start, down)
        episode = self.loop.run(plan, phi_xy=phi_xy, obstacle=X_box, log=log,
                                context=context)
        status = episode.status
        times = np.array([h[0] for h in status.history])
        measured = np.array([h[1] for h in status.history]).reshape(-1, 3)
        # ---- measuring only: the true reference point from the joint angles
        after = episode.arm_times >= self.loop.handover
        path = reference_path(episode.arm_times[after], episode.arm_q[after])
        nodes = status.nodes if status.started else ideal
        dev, arc = polyline_distance(path, nodes)
        half_gap = opening / 2 + 0.005  # finger plates: 10 mm thick, 100 mm wide
        box = footprint(X_box, (OBSTACLE_SIZE[0] / 2, OBSTACLE_SIZE[1] / 2))
        done = bool(status.done)
        return ObstacleResult(
            pose=pose, done=done, first_node=first, blocked_node=blocked, nodes=nodes,
            ideal_nodes=ideal,
            message="done" if done else f"stopped at node {status.target_index} (timeout)",
            obstacle=X_box, blocked_footprint=(
                footprint(X_blocked, BODY_HALF), footprint(X_blocked, (0.05, 0.005),
                                                           (0.0, half_gap)),
                footprint(X_blocked, (0.05, 0.005), (0.0, -half_gap))),
            times=times, measured=measured,
            truth_at_updates=reference_path(episode.arm_times, episode.arm_q, times),
            path=path, path_deviation=dev, path_arc=arc,
            node_deviation=polyline_distance(nodes, path)[0],
            ideal_node_deviation=polyline_distance(ideal, path)[0],
            body_overlap=np.array([
                overlap_depth(footprint(node_tcp(structure, every, phi_xy, k), BODY_HALF), box)
                for k in range(first, last + 1)]),
            skipped=tuple(first + k for k in (status.attractor.skipped if status.attractor
                                              else ())),
            blocked_clearance=float(np.min(np.linalg.norm(path - every[blocked], axis=1))),
            tracking_found=float(np.mean(episode.found_both)) if len(episode.found_both)
            else 0.0,
            sim_time=episode.sim_time, wall_time=episode.wall_time)
