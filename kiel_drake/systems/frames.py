"""FrameMonitor: is the camera's current frame worth a decision? (issue 18)

::

                   ┌──────────────┐
    grey_image ───→│              │──→ frame_ok     (bool)
    watch ────────→│ FrameMonitor │──→ frame_check  (FrameCheck of the current frame)
                   │              │──→ looked       (bool: the current frame was judged)
                   └──────────────┘

Every ``period`` s (the camera's frame period, at ``offset`` into the frame) the current
frame is judged by :func:`kiel_drake.vision.plausibility.frame_is_plausible` against the
last frame judged plausible: all black or uniform (dropped), identical to it (frozen; only
with ``check_frozen``, i.e. for a camera with sensor noise: a noise-free camera on a still
scene delivers identical frames legitimately), or a global brightness jump. The verdict
and the last good frame live in the Context (:class:`MonitorState`); the outputs are read
from there, so a decision taken later in the same frame sees that frame's verdict. A thin
wrapper: the test is in :mod:`kiel_drake.vision.plausibility`.

The optional ``watch`` input (bool; every frame when it is not connected) says whether
anybody will decide on the current frame: when it is False the frame is not looked at
(so not rendered), the verdict is "not watched" (``frame_ok`` False) and the last good
frame is kept. A loop whose camera matters only at a few moments (the arrangement's look,
its grasp check and its look afterwards) then renders a few frames instead of all.
``looked`` tells a :class:`~kiel_drake.systems.camera.CameraFaults` upstream whether the
frame was looked at (its ``watch``), so that it keeps for a frozen frame only frames the
monitor has judged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from kiel_drake.vision.plausibility import FrameCheck, frame_is_plausible

__all__ = ["FrameMonitor", "MonitorState"]


@dataclass(frozen=True)
class MonitorState:
    """The verdict on the frame seen at the latest update and the last plausible frame."""

    check: FrameCheck = FrameCheck(False, "no frame checked yet")
    last_good: np.ndarray | None = None
    time: float = -1.0


class FrameMonitor(LeafSystem):
    """Judges each camera frame once (see the module docstring)."""

    def __init__(self, *, period: float, offset: float = 0.03,
                 check_frozen: bool = False) -> None:
        super().__init__()
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"period must be a positive number of seconds, got {period!r}")
        self._check_frozen = bool(check_frozen)
        self.DeclareAbstractInputPort("grey_image",
                                      AbstractValue.Make(np.zeros((1, 1), np.uint8)))
        self._watch = self.DeclareAbstractInputPort("watch", AbstractValue.Make(True))
        self._state = self.DeclareAbstractState(AbstractValue.Make(MonitorState()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(float(period), float(offset), self._update)
        self.DeclareAbstractOutputPort(
            "frame_ok", lambda: AbstractValue.Make(False), self._calc_ok,
            prerequisites_of_calc={self.abstract_state_ticket(self._state)})
        self.DeclareAbstractOutputPort(
            "frame_check", lambda: AbstractValue.Make(FrameCheck(False)), self._calc_check,
            prerequisites_of_calc={self.abstract_state_ticket(self._state)})
        self.DeclareAbstractOutputPort(
            "looked", lambda: AbstractValue.Make(True), self._calc_looked,
            prerequisites_of_calc={self.abstract_state_ticket(self._state)})

    def state_of(self, context) -> MonitorState:
        return context.get_abstract_state(self._state).get_value()

    def _update(self, context, state) -> None:
        old = self.state_of(context)
        if self._watch.HasValue(context) and not bool(self._watch.Eval(context)):
            state.get_mutable_abstract_state(self._state).set_value(
                MonitorState(FrameCheck(False, "not watched"), old.last_good,
                             context.get_time()))
            return
        image = self.get_input_port(0).Eval(context)
        if image.ndim != 2 or min(image.shape) < 3:
            check = FrameCheck(False, f"not an image (shape {image.shape})")
        else:
            check = frame_is_plausible(image, old.last_good, check_frozen=self._check_frozen)
        last = image.copy() if check.plausible else old.last_good
        state.get_mutable_abstract_state(self._state).set_value(
            MonitorState(check, last, context.get_time()))

    def _calc_ok(self, context, output: AbstractValue) -> None:
        output.set_value(bool(self.state_of(context).check.plausible))

    def _calc_looked(self, context, output: AbstractValue) -> None:
        state = self.state_of(context)
        output.set_value(state.time >= 0.0 and state.check.reason != "not watched")

    def _calc_check(self, context, output: AbstractValue) -> None:
        output.set_value(self.state_of(context).check)
