"""Camera faults for measuring robustness (issue 18): what real cameras do to a frame.

A :class:`FaultSpec` names the faults and their rates; :func:`parse_faults` reads the
command-line form ``drop=0.05,freeze=0.02,saltpepper=0.03,brightness=-0.25,noise=8``.
:func:`frame_faults` decides, for frame ``k``, which faults hit it and :func:`apply_faults`
applies them to a grey image. Both are pure functions of ``(spec, seed, k)`` and the little
state a camera carries from one frame to the next (the last output frame, the frames left
of a noise burst), so a system that keeps that state in its Context
(:class:`kiel_drake.systems.camera.CameraFaults`) gives the same frames on every run.

Faults (applied in this order):

* ``drop`` — fraction of frames lost: the frame is all black;
* ``freeze`` — fraction of frames that repeat the previous output frame;
* ``brightness`` — relative change of every grey level on every frame (−0.25: ×0.75);
* ``noise`` — σ (grey levels) of Gaussian noise on every frame;
* ``burst`` — probability per frame that a noise burst starts; it lasts ``burst_frames``
  frames with σ ``burst_noise`` (on top of ``noise``);
* ``saltpepper`` — fraction of pixels set to black or white (half each) on every frame.

A dropped or frozen frame gets no other fault (it is not a new exposure). No library models
camera faults; the noise is numpy's seeded generator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

__all__ = ["FaultSpec", "FrameFaults", "parse_faults", "frame_faults", "apply_faults"]


@dataclass(frozen=True, kw_only=True)
class FaultSpec:
    """Faults of a camera and their rates (all zero: a perfect camera).

    Attributes
    ----------
    drop : float
        Fraction of frames dropped (all black), in [0, 1].
    freeze : float
        Fraction of frames frozen (the previous output repeated), in [0, 1].
    brightness : float
        Relative brightness change of every frame, >= −1 (−0.25 gives ×0.75).
    noise : float
        σ of Gaussian noise on every frame, grey levels, in [0, 255].
    burst : float
        Probability that a noise burst starts at a frame, in [0, 1].
    burst_noise : float
        σ of the noise during a burst, grey levels, in [0, 255].
    burst_frames : int
        Frames a burst lasts, >= 1.
    saltpepper : float
        Fraction of pixels set to black or white on every frame, in [0, 1].
    """

    drop: float = 0.0
    freeze: float = 0.0
    brightness: float = 0.0
    noise: float = 0.0
    burst: float = 0.0
    burst_noise: float = 25.0
    burst_frames: int = 5
    saltpepper: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "burst_frames":
                if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                    raise TypeError(f"burst_frames must be an int, got {value!r}")
                if value < 1:
                    raise ValueError(f"burst_frames must be >= 1, got {value}")
                object.__setattr__(self, f.name, int(value))
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer,
                                                                 np.floating)):
                raise TypeError(f"{f.name} must be a number, got {value!r}")
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f"{f.name} must be finite, got {value}")
            low, high = _RANGES[f.name]
            if not low <= value <= high:
                raise ValueError(f"{f.name} must lie in {_range_text(f.name)}, got {value:g}")
            object.__setattr__(self, f.name, value)

    @property
    def active(self) -> bool:
        """True if any fault is switched on."""
        return any((self.drop, self.freeze, self.brightness, self.noise, self.burst,
                    self.saltpepper))

    def __str__(self) -> str:
        """The command-line form (:func:`parse_faults` reads it back); ``none`` if inactive."""
        default = FaultSpec()
        parts = [f"{f.name}={getattr(self, f.name):g}" for f in fields(self)
                 if getattr(self, f.name) != getattr(default, f.name)]
        return ",".join(parts) if parts else "none"


_RANGES = {
    "drop": (0.0, 1.0), "freeze": (0.0, 1.0), "burst": (0.0, 1.0), "saltpepper": (0.0, 1.0),
    "brightness": (-1.0, math.inf), "noise": (0.0, 255.0), "burst_noise": (0.0, 255.0),
}


def _range_text(name: str) -> str:
    low, high = _RANGES[name]
    return f"[{low:g}, {high:g}]" if math.isfinite(high) else f"[{low:g}, ∞)"


def parse_faults(text: str) -> FaultSpec:
    """Read the command-line form ``key=value,key=value`` (``""`` or ``none``: no faults).

    Keys: ``drop``, ``freeze``, ``brightness``, ``noise``, ``burst``, ``burst_noise``,
    ``burst_frames``, ``saltpepper``. Raises ValueError with a one-line message naming the
    bad key or value, e.g. ``"faults: drop=1.5: drop must lie in [0, 1], got 1.5"``.
    """
    if not isinstance(text, str):
        raise TypeError(f"faults must be a string such as 'drop=0.05,noise=8', "
                        f"got {type(text).__name__}")
    stripped = text.strip()
    if stripped.lower() in ("", "none"):
        return FaultSpec()
    known = [f.name for f in fields(FaultSpec)]
    values: dict[str, float | int] = {}
    texts: dict[str, str] = {}
    for item in stripped.split(","):
        item = item.strip()
        if not item:
            raise ValueError(f"faults: empty item in '{text}' (write key=value,key=value)")
        key, sep, raw = item.partition("=")
        key, raw = key.strip(), raw.strip()
        if not sep or not raw:
            raise ValueError(f"faults: '{item}' needs a value (key=value)")
        if key not in known:
            raise ValueError(f"faults: unknown key '{key}' (known: {', '.join(known)})")
        if key in values:
            raise ValueError(f"faults: '{key}' given twice")
        try:
            number = float(raw)
        except ValueError:
            raise ValueError(f"faults: {key}={raw}: not a number") from None
        if key == "burst_frames":
            if not number.is_integer():
                raise ValueError(f"faults: {key}={raw}: must be a whole number of frames")
            number = int(number)
        values[key] = number
        texts[key] = raw
    try:
        return FaultSpec(**values)
    except (TypeError, ValueError) as err:
        key = next(k for k in values if str(err).startswith(k + " "))
        raise ValueError(f"faults: {key}={texts[key]}: {err}") from None


@dataclass(frozen=True)
class FrameFaults:
    """Which faults hit one frame (for measuring; also on ``CameraFaults``' ``faults`` port).

    ``burst_left`` is the number of burst frames still to come after this one.
    """

    frame: int
    dropped: bool = False
    frozen: bool = False
    burst: bool = False
    burst_left: int = 0

    @property
    def clean(self) -> bool:
        """No fault that hides the scene hit this frame (brightness and noise aside)."""
        return not (self.dropped or self.frozen or self.burst)


def _generator(seed: int, frame: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), int(frame)])


def frame_faults(spec: FaultSpec, seed: int, frame: int, burst_left: int = 0,
                 can_freeze: bool = True) -> FrameFaults:
    """Decide the faults of frame ``frame`` (a pure function of its arguments).

    ``burst_left``: burst frames still due from an earlier frame (the state a camera keeps);
    ``can_freeze``: whether there is a previous frame to repeat.
    """
    _check_seed(seed)
    draws = _generator(seed, frame).random(3)
    dropped = bool(draws[0] < spec.drop)
    frozen = bool(not dropped and can_freeze and draws[1] < spec.freeze)
    if burst_left > 0:
        burst, left = True, burst_left - 1
    elif spec.burst > 0 and draws[2] < spec.burst:
        burst, left = True, spec.burst_frames - 1
    else:
        burst, left = False, 0
    return FrameFaults(frame, dropped, frozen, burst and not (dropped or frozen), left)


def apply_faults(image: np.ndarray, spec: FaultSpec, seed: int, faults: FrameFaults,
                 previous: np.ndarray | None = None) -> np.ndarray:
    """The frame the faulty camera delivers for ``image``, given the decided ``faults``.

    ``previous`` is the previous output frame (repeated when ``faults.frozen``). Returns a
    new (H, W) uint8 array; ``image`` is not changed.
    """
    _check_seed(seed)
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim != 2:
        raise ValueError(f"image must be an (H, W) uint8 grey image, got "
                         f"{getattr(image, 'dtype', type(image).__name__)} of shape "
                         f"{getattr(image, 'shape', '?')}")
    if faults.dropped:
        return np.zeros_like(image)
    if faults.frozen:
        if previous is None or previous.shape != image.shape:
            raise ValueError("a frozen frame needs the previous frame of the same shape")
        return previous.copy()
    rng = _generator(seed, faults.frame)
    rng.random(3)  # the draws frame_faults used
    sigma = math.hypot(spec.noise, spec.burst_noise if faults.burst else 0.0)
    if spec.brightness == 0.0 and sigma == 0.0 and spec.saltpepper == 0.0:
        return image.copy()
    out = image.astype(np.float32)
    if spec.brightness != 0.0:
        out *= np.float32(1.0 + spec.brightness)
    if sigma > 0.0:
        out += rng.normal(0.0, sigma, image.shape).astype(np.float32)
    out = np.clip(np.rint(out), 0, 255).astype(np.uint8)
    if spec.saltpepper > 0.0:
        hit = rng.random(image.shape) < spec.saltpepper
        out[hit] = np.where(rng.random(int(hit.sum())) < 0.5, 0, 255).astype(np.uint8)
    return out


def _check_seed(seed: int) -> None:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an int >= 0, got {seed!r}")
