"""Executing a learned trajectory structure as Drake systems (report §3.5.2, Fig. 20–22).

Thin LeafSystems over :mod:`kiel_drake.planning.trajectory`:

* :class:`TrajectoryAttractor` — places the structure at the start point and orientation
  (§3.5.2, Fig. 20) and, from the *measured* gripper position (the stereo reconstruction
  of the tracked reference point), lets node after node attract the gripper with the
  plane-passing test of Fig. 21; the orientation is the distance-weighted mean φ' of the
  neighbouring nodes' φ. A node the gripper cannot reach (an obstacle there) is handed over
  to the next one, which draws the gripper back to the trajectory (Fig. 22b).
* :class:`ArmCommander` — joint commands for the RX90: a prepared joint trajectory until
  the hand-over time, then the closed-form IK of the attractor's TCP pose, ramped linearly
  over each update period so that the joint-state interpolator sees no steps.
* :class:`ContextTrajectorySource` — a trajectory's value (e.g. the gripper opening of the
  same plan), the trajectory held in the Context.

The application's orientation, the prepared approach and the gripper plan are Context
parameters, so one built diagram runs episode after episode at other spanner poses.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import BasicVector, LeafSystem

from kiel_drake.planning.trajectory import (
    AttractorState,
    TrajectoryStructure,
    orientation_direction,
)
from kiel_drake.robot.kinematics import UnreachablePoseError, inverse_kinematics
from kiel_drake.robot.tool_point import flange_from_tcp

__all__ = ["AttractorStatus", "TrajectoryAttractor", "ArmCommander", "ContextTrajectorySource",
           "node_yaw", "tcp_for_reference"]


def tcp_for_reference(
    position: np.ndarray, yaw: float, reference_in_tcp: np.ndarray
) -> RigidTransform:
    """TCP pose pointing down, turned by ``yaw``, that puts the reference point at
    ``position`` (the reference point sits at ``reference_in_tcp`` in the TCP frame)."""
    R = RotationMatrix.MakeZRotation(yaw) @ RotationMatrix.MakeXRotation(math.pi)
    p = np.asarray(position, float) - R.multiply(np.asarray(reference_in_tcp, float))
    return RigidTransform(R, p)


def node_yaw(structure: TrajectoryStructure, phi: float, orientation: tuple[float, float, float],
             yaw_offset: float = 0.0) -> float:
    """Yaw (rad) of a gripper pointing down whose x axis makes ``yaw_offset`` with the unit
    vector of the node orientation φ in the plane of ``structure`` placed at ``orientation``
    (φ_xy, φ_xz, φ_yz) (§3.5.1–3.5.2)."""
    _, e1, e2 = structure.placed_plane(*orientation)
    d = orientation_direction(phi, e1, e2)
    return math.atan2(d[1], d[0]) + float(yaw_offset)


@dataclass
class AttractorStatus:
    """State of :class:`TrajectoryAttractor` (copied on every update).

    Attributes
    ----------
    started : bool
        The structure has been placed.
    attractor : AttractorState or None
        Placed nodes, current attractor index, skipped nodes.
    nodes : (m, 3) ndarray
        Placed node positions (empty before the start).
    target_index : int
        Current attracting node (0-based).
    phi : float
        Interpolated orientation φ'.
    done : bool
        The last node's plane has been reached.
    measured : (3,) ndarray
        Last measured position.
    commanded : (3,) ndarray
        Commanded reference-point position.
    tcp_pose : RigidTransform or None
        Commanded TCP pose.
    history : list of (t, measured, target_index, commanded)
        Every update, for plotting and measuring.
    """

    started: bool = False
    attractor: AttractorState | None = None
    nodes: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    target_index: int = 1
    phi: float = 0.0
    done: bool = False
    measured: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    commanded: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    tcp_pose: RigidTransform | None = None
    history: list = field(default_factory=list)


class TrajectoryAttractor(LeafSystem):
    """Node-by-node attraction along a placed trajectory structure (§3.5.2, Fig. 21–22).

    ::

                     ┌─────────────────────┐
        position ───→│                     │──→ commanded_position (3)
                     │ TrajectoryAttractor │──→ target             (5: index, x, y, z, φ')
                     │                     │──→ tcp_pose           (abstract RigidTransform)
                     │                     │──→ done               (1)
                     │                     │──→ status             (abstract AttractorStatus)
                     └─────────────────────┘

    ``position`` is the measured gripper reference point (metres, robot coordinates).
    At the first update at or after ``start_time`` the structure is placed with its first
    node at ``start`` (or, if None, at the measured position) and rotated by
    ``(φ_xy, φ_xz, φ_yz)``; the second node attracts first. On every update the plane test
    advances the attractor, and the commanded position is the measured one moved by at
    most ``step`` towards the attracting node (a simple visual servo). The commanded tool
    pose keeps the gripper pointing down, turned so that the unit vector of the node
    orientation φ' (in the placed plane of the structure) makes the angle ``yaw_offset``
    with the gripper's x axis, and carries the reference point (at ``reference_in_tcp`` in
    the TCP frame) to the commanded position.

    Parameters
    ----------
    structure : TrajectoryStructure
        The learned structure.
    phi_xy, phi_xz, phi_yz : float
        Orientation of the application (rad), e.g. given by the operator: the default of
        the Context parameter that :meth:`set_orientation` changes per episode.
    start : (3,) array_like or None
        Start point (x_s, y_s, z_s); None: the measured position at ``start_time``.
    reference_in_tcp : (3,) array_like
        The gripper reference point in the TCP frame.
    yaw_offset : float
        Gripper x axis = direction of φ' turned by this about the vertical (rad).
    step : float
        Largest commanded displacement per update (m).
    tolerance, stall_updates
        Passed to :class:`~kiel_drake.planning.trajectory.AttractorState`.
    period, offset, start_time : float
        Update timing (s).
    node_count : int or None
        Execute only ``node_count`` nodes from ``first_node`` on (≥ 2; the orientation plane
        stays that of the whole structure). None: all up to the last.
    first_node : int
        Start at this node (0-based) instead of the first: the structure is placed so that
        node ``first_node`` lies at the start point and node ``first_node + 1`` attracts
        first (a part of the trajectory, e.g. a short run around an obstacle). The indices
        in the status and the ``target`` output count from ``first_node``.
    """

    def __init__(
        self,
        structure: TrajectoryStructure,
        *,
        phi_xy: float = 0.0,
        phi_xz: float = 0.0,
        phi_yz: float = 0.0,
        start: np.ndarray | None = None,
        reference_in_tcp: np.ndarray = (0.0, 0.0, 0.0),
        yaw_offset: float = 0.0,
        step: float = 0.004,
        tolerance: float = 1e-3,
        stall_updates: int | None = 10,
        period: float = 0.1,
        offset: float = 0.0,
        start_time: float = 0.0,
        node_count: int | None = None,
        first_node: int = 0,
    ) -> None:
        super().__init__()
        if node_count is not None and not 2 <= int(node_count):
            raise ValueError(f"node_count must be >= 2 or None, got {node_count}")
        if not isinstance(structure, TrajectoryStructure):
            raise TypeError(
                f"structure must be a TrajectoryStructure, got {type(structure).__name__}"
            )
        if isinstance(first_node, bool) or not isinstance(first_node, (int, np.integer)):
            raise TypeError(f"first_node must be an int, got {type(first_node).__name__}")
        if not 0 <= int(first_node) <= len(structure) - 2:
            raise ValueError(
                f"first_node must lie in [0, {len(structure) - 2}] (at least 2 nodes left), "
                f"got {first_node}"
            )
        self._first = int(first_node)
        self._count = None if node_count is None else self._first + int(node_count)
        if not step > 0:
            raise ValueError(f"step must be > 0 (metres), got {step}")
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period}")
        self._structure = structure
        angles = np.array([phi_xy, phi_xz, phi_yz], dtype=float)
        if not np.all(np.isfinite(angles)):
            raise ValueError(f"phi_xy, phi_xz, phi_yz must be finite, got {angles}")
        self._default_angles = angles
        self._start = None if start is None else np.asarray(start, float).reshape(3)
        self._ref = np.asarray(reference_in_tcp, float).reshape(3)
        self._yaw_offset = float(yaw_offset)
        self._step = float(step)
        self._tol = float(tolerance)
        self._stall = stall_updates
        self._start_time = float(start_time)
        self.DeclareVectorInputPort("position", 3)
        # the application's orientation (φ_xy, φ_xz, φ_yz): a parameter, so that one built
        # diagram can execute the structure at another orientation per episode
        self._orientation = self.DeclareNumericParameter(BasicVector(angles))
        self._status = self.DeclareAbstractState(AbstractValue.Make(AttractorStatus()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, offset, self._update)
        self.DeclareVectorOutputPort("commanded_position", 3, self._calc_commanded)
        self.DeclareVectorOutputPort("target", 5, self._calc_target)
        self.DeclareAbstractOutputPort(
            "tcp_pose", lambda: AbstractValue.Make(RigidTransform()), self._calc_tcp
        )
        self.DeclareVectorOutputPort("done", 1, self._calc_done)
        self.DeclareStateOutputPort("status", self._status)

    def orientation(self, context=None) -> tuple[float, float, float]:
        """(φ_xy, φ_xz, φ_yz) of ``context`` (None: the constructor's)."""
        if context is None:
            return tuple(float(a) for a in self._default_angles)  # type: ignore[return-value]
        angles = context.get_numeric_parameter(self._orientation).get_value()
        return tuple(float(a) for a in angles)  # type: ignore[return-value]

    def set_orientation(self, context, phi_xy: float, phi_xz: float = 0.0,
                        phi_yz: float = 0.0) -> None:
        """Set the application's orientation in this system's ``context`` (e.g. after
        ``diagram.SetDefaultContext``, before an episode)."""
        angles = np.array([phi_xy, phi_xz, phi_yz], dtype=float)
        if not np.all(np.isfinite(angles)):
            raise ValueError(f"phi_xy, phi_xz, phi_yz must be finite, got {angles}")
        context.get_mutable_numeric_parameter(self._orientation).SetFromVector(angles)

    def gripper_yaw(self, phi: float, context=None) -> float:
        """Gripper yaw (rad) for the node orientation φ (see the class docstring), at the
        orientation of ``context`` (None: the constructor's)."""
        return node_yaw(self._structure, phi, self.orientation(context), self._yaw_offset)

    def status(self, context) -> AttractorStatus:
        return context.get_abstract_state(self._status).get_value()

    def _update(self, context, state) -> None:
        t = context.get_time()
        if t < self._start_time - 1e-9:
            return
        old = self.status(context)
        p = np.asarray(self.get_input_port(0).Eval(context), float).copy()
        new = AttractorStatus(**{**old.__dict__, "history": list(old.history)})
        if not np.all(np.isfinite(p)):  # no measurement: hold the last command
            state.get_mutable_abstract_state(self._status).set_value(new)
            return
        new.measured = p
        angles = self.orientation(context)
        if not old.started:
            start = p if self._start is None else self._start
            first = self._first
            if first == 0:
                nodes = self._structure.placed(start, *angles)[: self._count]
            else:  # node `first` at the start point
                rel = self._structure.placed(np.zeros(3), *angles)
                nodes = (rel - rel[first] + start)[first: self._count]
            new.attractor = AttractorState(
                nodes, self._structure.phis[first: self._count], tolerance=self._tol,
                stall_updates=self._stall,
            )
            new.nodes = new.attractor.nodes.copy()
            new.started = True
        else:
            new.attractor = copy.deepcopy(old.attractor)
        att = new.attractor.update(p)
        new.target_index, new.phi, new.done = att.target_index, att.phi, att.done
        delta = att.target_position - p
        dist = float(np.linalg.norm(delta))
        if att.done:
            commanded = att.target_position
        elif dist > self._step:
            commanded = p + delta * (self._step / dist)
        else:
            commanded = att.target_position
        new.commanded = np.asarray(commanded, float)
        new.tcp_pose = tcp_for_reference(new.commanded, self.gripper_yaw(att.phi, context),
                                         self._ref)
        new.history.append((t, p, att.target_index, new.commanded.copy()))
        state.get_mutable_abstract_state(self._status).set_value(new)

    def _calc_commanded(self, context, output: BasicVector) -> None:
        output.SetFromVector(self.status(context).commanded)

    def _calc_target(self, context, output: BasicVector) -> None:
        s = self.status(context)
        pos = s.nodes[s.target_index] if s.started else np.full(3, np.nan)
        output.SetFromVector(np.r_[s.target_index, pos, s.phi])

    def _calc_tcp(self, context, output: AbstractValue) -> None:
        pose = self.status(context).tcp_pose
        output.set_value(pose if pose is not None else RigidTransform())

    def _calc_done(self, context, output: BasicVector) -> None:
        output.SetFromVector([1.0 if self.status(context).done else 0.0])


@dataclass
class _CommanderState:
    t0: float = -1.0
    q_from: np.ndarray | None = None
    q_to: np.ndarray | None = None
    failures: int = 0


def _check_trajectory(name: str, trajectory, rows: int | None = None) -> None:
    if not (hasattr(trajectory, "value") and hasattr(trajectory, "start_time")
            and hasattr(trajectory, "end_time")):
        raise TypeError(f"{name} must be a Drake trajectory, got {type(trajectory).__name__}")
    if rows is not None and trajectory.rows() != rows:
        raise ValueError(f"{name} must have {rows} rows, got {trajectory.rows()}")


class ArmCommander(LeafSystem):
    """RX90 joint commands: a prepared trajectory, then IK of a commanded TCP pose.

    ::

                     ┌──────────────┐
        tcp_pose ───→│ ArmCommander │──→ rx90.position (6)
                     └──────────────┘

    Until ``handover_time`` the output is ``q_trajectory(t)`` (e.g. the approach and grasp
    of a :class:`~kiel_drake.robot.motion.MotionPlan`). From then on, every ``period`` the
    ``tcp_pose`` input is solved with the closed-form IK (the solution nearest the previous
    command) and the output ramps linearly from the previous command to it within the
    period. An unreachable pose keeps the previous command.

    The prepared trajectory is a parameter of the Context (the constructor's is the
    default): :meth:`set_prepared_trajectory` gives one built diagram another approach per
    episode.
    """

    def __init__(
        self, q_trajectory, handover_time: float, *, period: float = 0.1, offset: float = 0.0
    ) -> None:
        super().__init__()
        _check_trajectory("q_trajectory", q_trajectory, 6)
        self._handover = float(handover_time)
        self._period = float(period)
        self.DeclareAbstractInputPort("tcp_pose", AbstractValue.Make(RigidTransform()))
        self._plan = self.DeclareAbstractParameter(AbstractValue.Make(q_trajectory))
        self._state = self.DeclareAbstractState(AbstractValue.Make(_CommanderState()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, offset, self._update)
        # the command depends on the clock, the state and the prepared trajectory only
        self.DeclareVectorOutputPort("rx90.position", 6, self._calc, {
            self.time_ticket(), self.abstract_state_ticket(self._state),
            self.all_parameters_ticket()})

    def set_prepared_trajectory(self, context, q_trajectory) -> None:
        """Set the joint trajectory before the hand-over in this system's ``context``."""
        _check_trajectory("q_trajectory", q_trajectory, 6)
        context.get_mutable_abstract_parameter(self._plan).set_value(q_trajectory)

    def _plan_q(self, context, t: float) -> np.ndarray:
        traj = context.get_abstract_parameter(self._plan).get_value()
        t = min(max(t, traj.start_time()), traj.end_time())
        return np.asarray(traj.value(t)).ravel()

    def _current(self, context, s: _CommanderState, t: float) -> np.ndarray:
        if s.q_to is None:
            return self._plan_q(context, t)
        a = min(max((t - s.t0) / self._period, 0.0), 1.0)
        return s.q_from + a * (s.q_to - s.q_from)

    def _update(self, context, state) -> None:
        t = context.get_time()
        if t < self._handover - 1e-9:
            return
        s = context.get_abstract_state(self._state).get_value()
        q_now = self._current(context, s, t)
        pose = self.get_input_port(0).Eval(context)
        new = _CommanderState(t, q_now, q_now, s.failures)
        if isinstance(pose, RigidTransform) and np.linalg.norm(pose.translation()) > 0:
            try:
                new.q_to = inverse_kinematics(flange_from_tcp(pose), q_near=q_now)[0]
            except UnreachablePoseError:
                new.failures += 1
        state.get_mutable_abstract_state(self._state).set_value(new)

    def _calc(self, context, output: BasicVector) -> None:
        s = context.get_abstract_state(self._state).get_value()
        output.SetFromVector(self._current(context, s, context.get_time()))


class ContextTrajectorySource(LeafSystem):
    """The value of a trajectory at the current time; the trajectory is a parameter of the
    Context (Drake's ``TrajectorySource`` keeps it in the system).

    ::

        ┌─────────────────────────┐
        │ ContextTrajectorySource │──→ value (rows of the trajectory)
        └─────────────────────────┘

    Before its start and after its end the trajectory's first and last value are held.
    :meth:`set_trajectory` loads another one (of the same size) for the next episode.
    """

    def __init__(self, trajectory) -> None:
        super().__init__()
        _check_trajectory("trajectory", trajectory)
        self._rows = int(trajectory.rows())
        self._trajectory = self.DeclareAbstractParameter(AbstractValue.Make(trajectory))
        self.DeclareVectorOutputPort("value", self._rows, self._calc,
                                     {self.time_ticket(), self.all_parameters_ticket()})

    def set_trajectory(self, context, trajectory) -> None:
        """Set the trajectory in this system's ``context``."""
        _check_trajectory("trajectory", trajectory, self._rows)
        context.get_mutable_abstract_parameter(self._trajectory).set_value(trajectory)

    def _calc(self, context, output: BasicVector) -> None:
        traj = context.get_abstract_parameter(self._trajectory).get_value()
        t = min(max(context.get_time(), traj.start_time()), traj.end_time())
        output.SetFromVector(np.asarray(traj.value(t)).ravel())
