"""Snake: the chapter-2 active contour (§2.3–2.4, eq. 10–13) as a Drake system.

A thin periodic wrapper around :class:`kiel_drake.vision.snake.SnakeStepper` and
:class:`kiel_drake.vision.snake.CombinedSnakeStepper`: every update advances the snake a
fixed number of iterations and publishes the current points, so a user (or a meshcat
recording) can watch the contour close in on the object.
"""

from __future__ import annotations

import copy

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from kiel_drake.vision.snake import (
    CombinedSnakeStepper,
    SnakeResult,
    SnakeStepper,
    check_points,
    dedupe_closed,
)

__all__ = ["Snake", "SnakeState"]

_RULES = ("length", "area", "combined")


class SnakeState:
    """Abstract state of :class:`Snake`: the stepper (None before the first update) and the
    final result once the stepper is done."""

    def __init__(self) -> None:
        self.stepper: SnakeStepper | CombinedSnakeStepper | None = None
        self.result: SnakeResult | None = None

    def __deepcopy__(self, memo):
        # Drake copies abstract state for every update; the image-derived masks inside a
        # stepper never change after construction, so they are shared, not copied.
        new = SnakeState.__new__(SnakeState)
        new.result = self.result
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
    frame (its masks are derived once); a scene that moves needs a new ``Snake`` context.

    ``contour`` (abstract): ``(N, 2)`` float array of (u, v) points — the initial points
    before the first update, the current (distinct) pixel points while iterating, the final
    (sub-pixel refined) contour once the snake is done. Empty ``(0, 2)`` when the snake
    finished without finding a boundary.

    ``converged`` (vector, size 1): 1.0 once the energy has converged (the snake is done
    and found a boundary), else 0.0.

    State: one abstract state holding a :class:`SnakeState`.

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
        **snake_kwargs,
    ) -> None:
        super().__init__()
        self._initial = check_points(initial_points, None, "initial_points").copy()
        if rule not in _RULES:
            raise ValueError(f"rule must be one of {_RULES}, got {rule!r}")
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
        self._rule = rule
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
            allowed |= {"spacing", "area_max_distance"}
        unknown = set(kwargs) - allowed
        if unknown:
            raise TypeError(
                f"unexpected snake parameter(s) {sorted(unknown)} for rule={rule!r}; "
                f"expected some of {sorted(allowed | {'refine'})}"
            )
        self._kwargs = kwargs
        # validate the parameters now, not at the first update
        probe = np.zeros((8, 8), np.uint8)
        self._make_stepper(probe, np.array([[1.0, 1.0], [6.0, 1.0], [6.0, 6.0]]))

        self._image_port = self.DeclareAbstractInputPort(
            "grey_image", AbstractValue.Make(np.zeros((1, 1), np.uint8))
        )
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(SnakeState()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        ticket = {self.abstract_state_ticket(self._state_index)}
        self.DeclareAbstractOutputPort(
            "contour",
            lambda: AbstractValue.Make(np.zeros((0, 2))),
            self._calc_contour,
            prerequisites_of_calc=ticket,
        )
        self.DeclareVectorOutputPort(
            "converged", BasicVector(1), self._calc_converged, prerequisites_of_calc=ticket
        )

    @property
    def rule(self) -> str:
        """``"combined"``, ``"length"`` or ``"area"``."""
        return self._rule

    @property
    def period(self) -> float:
        """Update period, s."""
        return self._period

    def _make_stepper(self, image: np.ndarray, points: np.ndarray):
        if self._rule == "combined":
            return CombinedSnakeStepper(image, points, **self._kwargs)
        return SnakeStepper(image, points, rule=self._rule, **self._kwargs)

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
            image = self._image_port.Eval(context)
            holder.stepper = self._make_stepper(image, self._initial)
        holder.stepper.step(self._n)
        if holder.stepper.done:
            holder.result = holder.stepper.result(refine=self._refine)

    def _calc_contour(self, context, output) -> None:
        holder = self.get_snake_state(context)
        if holder.result is not None:
            points = holder.result.points if holder.result.found else np.zeros((0, 2))
        elif holder.stepper is not None:
            points = dedupe_closed(holder.stepper.points.astype(float))
        else:
            points = self._initial
        output.set_value(np.array(points, dtype=float))

    def _calc_converged(self, context, output) -> None:
        holder = self.get_snake_state(context)
        done = holder.result is not None and holder.result.found and holder.result.converged
        output.SetAtIndex(0, 1.0 if done else 0.0)
