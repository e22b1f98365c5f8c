"""Snake: the chapter-2 active contour (§2.3–2.4, eq. 10–13) as a Drake system.

A thin periodic wrapper around :class:`kiel_drake.vision.snake.SnakeStepper` and
:class:`kiel_drake.vision.snake.CombinedSnakeStepper`: every update advances the snake a
fixed number of iterations and publishes the current points, so a user (or a meshcat
recording) can watch the contour close in on the object.

Everything that changes lives in the Context: the start (initial points and rule, an
abstract parameter that :meth:`Snake.set_start` changes per episode) and the iteration
(the stepper, the frame it works on and the result, abstract state). A diagram built once
can run episode after episode from a reset Context.

With ``frame_gate`` (issue 18) the snake starts only on a frame the gate of
:func:`kiel_drake.vision.plausibility.gate_frame` accepts (not blank, frozen, darker or
brighter all at once, or a noise burst, checked against the frame before), with impulse
noise removed; until then it waits for the next frame. The gate's memory is part of the
abstract state.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import AbstractParameterIndex, BasicVector, LeafSystem

from kiel_drake.vision.plausibility import FrameGate, gate_frame
from kiel_drake.vision.snake import (
    CombinedSnakeStepper,
    SnakeResult,
    SnakeStepper,
    check_points,
    dedupe_closed,
)

__all__ = ["Snake", "SnakeState", "SnakeStart"]

_RULES = ("length", "area", "combined")
#: Stepper parameters of the combined rule only.
_COMBINED_ONLY = frozenset({"spacing", "area_max_distance"})


@dataclass(frozen=True)
class SnakeStart:
    """Abstract parameter of :class:`Snake`: where the snake starts and which rule it runs.

    ``points``: (N, 2) initial points (u, v); ``rule``: ``"combined"``, ``"length"`` or
    ``"area"``.
    """

    points: np.ndarray
    rule: str


class SnakeState:
    """Abstract state of :class:`Snake`: the frame the snake works on and its stepper (None
    before the first update), the final result once the stepper is done, and (with a frame
    gate) the gate's memory and the frames it refused (``skipped``: their reasons)."""

    def __init__(self) -> None:
        self.image: np.ndarray | None = None
        self.stepper: SnakeStepper | CombinedSnakeStepper | None = None
        self.result: SnakeResult | None = None
        self.gate: FrameGate = FrameGate()
        self.skipped: tuple[str, ...] = ()
        self.refused: str = ""
        self.agreement: tuple[float, float] = (float("nan"), float("nan"))

    def __deepcopy__(self, memo):
        # Drake copies abstract state for every update; the frame and the image-derived
        # masks inside a stepper never change after construction, so they are shared.
        new = SnakeState.__new__(SnakeState)
        new.image = self.image
        new.result = self.result
        new.gate = self.gate  # immutable
        new.skipped = self.skipped
        new.refused = self.refused
        new.agreement = self.agreement
        new.stepper = _copy_stepper(self.stepper) if self.stepper is not None else None
        return new


_SHARED = {"image", "_grey", "_passable", "_solid", "_deep", "_clearance", "_region"}


def _copy_single(stepper: SnakeStepper) -> SnakeStepper:
    new = copy.copy(stepper)
    for key, value in stepper.__dict__.items():
        if key not in _SHARED:
            setattr(new, key, copy.deepcopy(value))
    return new


def _copy_stepper(stepper):
    if isinstance(stepper, CombinedSnakeStepper):
        new = copy.copy(stepper)
        new.length_stepper = _copy_single(stepper.length_stepper)
        if stepper.area_stepper is not None:
            new.area_stepper = _copy_single(stepper.area_stepper)
        return new
    return _copy_single(stepper)


class Snake(LeafSystem):
    """The snake of §2.3–2.4, advanced a few iterations per periodic update.

    ::

                    ┌───────┐
        grey_image →│ Snake │→ contour
                    │       │→ converged
                    └───────┘

    ``grey_image`` (abstract): an ``(H, W)`` uint8 numpy array (e.g. from ``GreyCamera``).
    The snake is started on the image present at the first update and then works on that
    frame (its masks are derived once); a scene that moves needs a reset Context.

    ``contour`` (abstract): ``(N, 2)`` float array of (u, v) points — the initial points
    before the first update, the current (distinct) pixel points while iterating, the final
    (sub-pixel refined) contour once the snake is done. Empty ``(0, 2)`` when the snake
    finished without finding a boundary.

    ``converged`` (vector, size 1): 1.0 once the energy has converged (the snake is done
    and found a boundary), else 0.0.

    Context: an abstract parameter holding the :class:`SnakeStart` (default: the
    constructor's ``initial_points`` and ``rule``; :meth:`set_start` changes it in a
    Context), and an abstract state holding a :class:`SnakeState`.

    Parameters
    ----------
    initial_points : (N, 2) array_like
        Initial snake points (u, v), N ≥ 3, on the background round the object.
    rule : {"combined", "length", "area"}
        The combined use of §2.4 (default), or one calculation rule of §2.3.
    iterations_per_update : int
        Iterations performed per update.
    period : float
        Update period, s.
    frame_gate : dict or None
        None: the snake starts on the first frame. A dict (``{}`` for the defaults): start
        only on a frame :func:`~kiel_drake.vision.plausibility.gate_frame` accepts, these
        its keyword arguments (e.g. ``{"check_frozen": False}`` for a noise-free camera).
    verify : callable or None
        ``verify(image, result, rule, start_points) -> ((mean, hausdorff), reason)``: the
        user's check of a found contour on the frame it was found in; a non-empty
        ``reason`` refuses it (``refused`` in the state, an empty contour, ``converged``
        0), so that nothing downstream acts on it.
    **snake_kwargs
        Passed to the stepper: ``threshold``, ``max_hits``, ``max_distance``,
        ``max_iterations``, ``jump``, ``background``, ``tol``, ``patience`` and, for
        ``rule="combined"``, ``spacing`` and ``area_max_distance``. ``refine`` (default
        True) switches the final sub-pixel refinement.
    """

    def __init__(
        self,
        initial_points: np.ndarray,
        rule: str = "combined",
        iterations_per_update: int = 5,
        period: float = 0.1,
        frame_gate: dict | None = None,
        verify=None,
        **snake_kwargs,
    ) -> None:
        super().__init__()
        if verify is not None and not callable(verify):
            raise TypeError(f"verify must be callable or None, got {type(verify).__name__}")
        self._verify = verify
        if frame_gate is not None and not isinstance(frame_gate, dict):
            raise TypeError(f"frame_gate must be a dict of gate_frame options or None, got "
                            f"{type(frame_gate).__name__}")
        self._gate = None if frame_gate is None else dict(frame_gate)
        if self._gate is not None:  # the options checked now, not at the first frame
            gate_frame(FrameGate(), np.full((8, 8), 100, np.uint8), **self._gate)
        initial = check_points(initial_points, None, "initial_points").copy()
        self._check_rule(rule)
        if (
            isinstance(iterations_per_update, bool)
            or not isinstance(iterations_per_update, (int, np.integer))
            or iterations_per_update < 1
        ):
            raise ValueError(
                f"iterations_per_update must be a positive int, got {iterations_per_update!r}"
            )
        if not isinstance(period, (int, float)) or not np.isfinite(period) or period <= 0:
            raise ValueError(f"period must be a positive number of seconds, got {period!r}")
        self._n = int(iterations_per_update)
        self._period = float(period)
        kwargs = dict(snake_kwargs)
        self._refine = bool(kwargs.pop("refine", True))
        allowed = {
            "threshold",
            "max_hits",
            "max_distance",
            "max_iterations",
            "jump",
            "background",
            "tol",
            "patience",
        }
        if rule == "combined":
            allowed |= _COMBINED_ONLY
        unknown = set(kwargs) - allowed
        if unknown:
            raise TypeError(
                f"unexpected snake parameter(s) {sorted(unknown)} for rule={rule!r}; "
                f"expected some of {sorted(allowed | {'refine'})}"
            )
        self._kwargs = kwargs
        # validate the parameters now, not at the first update
        probe = np.zeros((8, 8), np.uint8)
        self._make_stepper(probe, np.array([[1.0, 1.0], [6.0, 1.0], [6.0, 6.0]]), rule)
        self._default_start = SnakeStart(points=initial, rule=rule)

        self._image_port = self.DeclareAbstractInputPort(
            "grey_image", AbstractValue.Make(np.zeros((1, 1), np.uint8))
        )
        self._start_index = self.DeclareAbstractParameter(
            AbstractValue.Make(self._default_start)
        )
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(SnakeState()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        tickets = {
            self.abstract_state_ticket(self._state_index),
            self.abstract_parameter_ticket(AbstractParameterIndex(self._start_index)),
        }
        self.DeclareAbstractOutputPort(
            "contour",
            lambda: AbstractValue.Make(np.zeros((0, 2))),
            self._calc_contour,
            prerequisites_of_calc=tickets,
        )
        self.DeclareVectorOutputPort(
            "converged", BasicVector(1), self._calc_converged, prerequisites_of_calc=tickets
        )

    @property
    def rule(self) -> str:
        """The default rule: ``"combined"``, ``"length"`` or ``"area"``."""
        return self._default_start.rule

    @property
    def period(self) -> float:
        """Update period, s."""
        return self._period

    @staticmethod
    def _check_rule(rule: object) -> None:
        if rule not in _RULES:
            raise ValueError(f"rule must be one of {_RULES}, got {rule!r}")

    def _make_stepper(self, image: np.ndarray, points: np.ndarray, rule: str):
        if rule == "combined":
            return CombinedSnakeStepper(image, points, **self._kwargs)
        kwargs = {k: v for k, v in self._kwargs.items() if k not in _COMBINED_ONLY}
        return SnakeStepper(image, points, rule=rule, **kwargs)

    def get_start(self, context) -> SnakeStart:
        """The :class:`SnakeStart` (initial points and rule) held in ``context``."""
        return context.get_abstract_parameter(self._start_index).get_value()

    def set_start(self, context, initial_points: np.ndarray, rule: str | None = None) -> None:
        """Start the snake in ``context`` from ``initial_points`` with ``rule`` (default:
        the constructor's rule). Call it on a reset Context, before the first update."""
        points = check_points(initial_points, None, "initial_points").copy()
        rule = self.rule if rule is None else rule
        self._check_rule(rule)
        context.get_mutable_abstract_parameter(self._start_index).set_value(
            SnakeStart(points=points, rule=rule)
        )

    def get_snake_state(self, context) -> SnakeState:
        """The :class:`SnakeState` held in ``context`` (read-only use)."""
        return context.get_abstract_state(self._state_index).get_value()

    def _update(self, context, state) -> None:
        holder: SnakeState = state.get_mutable_abstract_state(self._state_index).get_value()
        if holder.result is not None:
            return
        if holder.stepper is None:
            if not self._image_port.HasValue(context):
                return
            start = self.get_start(context)
            image = self._image_port.Eval(context)
            if self._gate is not None:
                verdict = gate_frame(holder.gate, image, **self._gate)
                holder.gate = verdict.gate
                if not verdict:
                    holder.skipped = (*holder.skipped, verdict.reason)
                    return  # wait for the next frame
                image = verdict.image
            holder.image = image
            holder.stepper = self._make_stepper(holder.image, start.points, start.rule)
        holder.stepper.step(self._n)
        if holder.stepper.done:
            holder.result = holder.stepper.result(refine=self._refine)
            if self._verify is not None and holder.result.found:
                start = self.get_start(context)
                holder.agreement, holder.refused = self._verify(
                    holder.image, holder.result, start.rule, start.points)

    def _calc_contour(self, context, output) -> None:
        holder = self.get_snake_state(context)
        if holder.result is not None:
            found = holder.result.found and not holder.refused
            points = holder.result.points if found else np.zeros((0, 2))
        elif holder.stepper is not None:
            points = dedupe_closed(holder.stepper.points.astype(float))
        else:
            points = self.get_start(context).points
        output.set_value(np.array(points, dtype=float))

    def _calc_converged(self, context, output) -> None:
        holder = self.get_snake_state(context)
        done = (holder.result is not None and holder.result.found and holder.result.converged
                and not holder.refused)
        output.SetAtIndex(0, 1.0 if done else 0.0)
