"""Camera faults in a scenario file: the ``camera_faults`` field of a behaviour's scenario.

The same faults as :class:`kiel_drake.vision.faults.FaultSpec` (dropped, frozen, darker or
brighter frames, noise, noise bursts, salt and pepper), as a plain dataclass that Drake's
``yaml_load_typed`` reads, checked like every scenario field. ``kiel-drake run|evaluate
--faults drop=0.05,noise=8`` sets it from the command line (:func:`with_faults`).

(No ``from __future__ import annotations``: Drake's yaml_load_typed needs real types.)
"""

import dataclasses
from dataclasses import dataclass
from typing import Any

from kiel_drake.vision.faults import FaultSpec, parse_faults

__all__ = ["CameraFaultsConfig", "with_faults"]


@dataclass
class CameraFaultsConfig:
    """Faults of the behaviour's cameras (all zero: perfect cameras)."""

    #: Fraction of frames dropped (all black), in [0, 1].
    drop: float = 0.0
    #: Fraction of frames frozen (the previous frame repeated), in [0, 1].
    freeze: float = 0.0
    #: Relative brightness change of every frame, >= -1 (-0.25: x0.75).
    brightness: float = 0.0
    #: σ of Gaussian noise on every frame (grey levels), in [0, 255].
    noise: float = 0.0
    #: Probability per frame that a noise burst starts, in [0, 1].
    burst: float = 0.0
    #: σ of the noise during a burst (grey levels).
    burst_noise: float = 25.0
    #: Frames a burst lasts (>= 1).
    burst_frames: int = 5
    #: Fraction of pixels set to black or white on every frame, in [0, 1].
    saltpepper: float = 0.0

    def spec(self) -> FaultSpec:
        """The faults as a :class:`FaultSpec` (``ValueError`` if a value is out of range)."""
        return FaultSpec(**dataclasses.asdict(self))

    @property
    def active(self) -> bool:
        return self.spec().active

    def validate(self, where: str, prefix: str = "") -> None:
        """Refuse out-of-range faults, naming the field."""
        from kiel_drake.robot.scenario_checks import fail

        try:
            self.spec()
        except (TypeError, ValueError) as err:
            name = str(err).split(" ", 1)[0]
            fail(where, f"{prefix}{name}", str(err))

    @classmethod
    def from_spec(cls, spec: FaultSpec) -> "CameraFaultsConfig":
        return cls(**{f.name: getattr(spec, f.name) for f in dataclasses.fields(FaultSpec)})


def with_faults(scenario: Any, text: str) -> Any:
    """A copy of ``scenario`` with its ``camera_faults`` set from the command-line form
    (``drop=0.05,noise=8``); ``ValueError`` when the text is bad or the scenario has no
    cameras to fault."""
    import copy

    if not (dataclasses.is_dataclass(scenario) and hasattr(scenario, "camera_faults")):
        raise ValueError("--faults: this behaviour's scenario has no camera_faults field")
    spec = parse_faults(text)
    scenario = copy.deepcopy(scenario)
    scenario.camera_faults = CameraFaultsConfig.from_spec(spec)
    return scenario
