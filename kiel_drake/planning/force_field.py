"""Dynamically built force vector field: one attractor and RBF-gradient repellers (§4.5).

Report §4.5, eq. 14–16:

    AF_G(P) := α (G − P) / ||G − P||                                   (14)
    Φ_σ(P, H) := −exp(−||P − H||² / σ²)                                (15)
    RF_H(P) := ∂Φ_σ(P, H) / ∂P = 2 (P − H) Φ_σ(P, H)    (as printed)   (16)

**Discrepancy in eq. 16 as printed.** Differentiating eq. 15 gives

    ∂Φ_σ/∂P = (2 (P − H) / σ²) exp(−||P − H||² / σ²) = −(2 / σ²) (P − H) Φ_σ(P, H),

which points *away* from H (the gradient of a negated Gaussian climbs out of its well) —
a repeller, as the text intends. The printed right-hand side ``2 (P − H) Φ`` has the
opposite sign (Φ < 0, so it points *towards* H: an attractor) and drops the factor 1/σ².
This module implements the true gradient, scaled by a gain κ (units of α · metres) so that
the repeller can dominate the attractor inside the clearance:

    RF_H(P) = κ · (2 (P − H) / σ²) · exp(−||P − H||² / σ²),     |RF| peaks at κ·0.858/σ.

**Choosing σ** (report: "computed by considering a desired minimal distance from the
obstacles and taking the (small) inaccuracy of reconstruction into account"): with
D = clearance + inaccuracy, :func:`sigma_for_clearance` picks σ so that the repeller's
magnitude equals α exactly at distance D on the *decaying* side of its profile:
κ (2D/σ²) e^{−D²/σ²} = α. With s = D/σ this is s² e^{−s²} = αD / (2κ), solved by the
lower branch of Lambert's W: s² = −W₋₁(−αD / (2κ)). A solution needs κ ≥ e α D / 2; the
default gain κ = e α D gives σ ≈ 0.61 D and a peak of about 3.8 α. Closer than D (down to
about 0.3 D) the repeller then beats the attractor, so the hand cannot approach an obstacle
closer than D (less one step) from any direction.

**Local minima** ("locally a set of null vectors can arise ... These places are simply
treated as obstacles"): :class:`Navigator` watches for ‖F‖ < ``null_threshold`` α far from
the goal, and for stalling (little net progress over a window of steps, i.e. oscillation
around a null point). Such a place becomes a *virtual* repeller, and the hand is nudged one
step sideways (perpendicular to the goal direction, seeded random) to break the symmetry
that produced the null vector. Virtual repellers are deliberately gentler than obstacle
repellers (peak ``virtual_strength`` α = 0.5 α by default): with full-strength ones the
push away from a null point, added to the attractor, could drive the hand through an
obstacle's clearance (observed in a narrow-gap test before this choice).

**State as values.** What changes during a navigation — the repellers, the recent positions
of the stall test, the random generator of the nudge and whether the goal was reached — can
be taken out of a :class:`Navigator` as one immutable :class:`NavigatorState` and put back
into a fresh one (:meth:`Navigator.state`, :meth:`Navigator.restored`). A Drake system keeps
that value in its Context, so a second context, a reset or a second trial starts from the
same state as the first (:class:`~kiel_drake.systems.navigation.RBFNavigator`).

**Additions of issue #14** (each off by default: the field above is the report's). The
report's text leaves open how a repeller straight ahead is bypassed ("the manipulator will
be pushed off and thus bypasses the obstacle"), how the non-rigid space of the arm enters
(§4.4) and on which side an obstacle is passed; these parameters fill that in:

* ``ForceField(circulation=τ)``: each repeller's push turned by 90° about the vertical, of
  sense +1/−1 per repeller, weighted by −cos of the angle between (P − H) and the way to the
  goal (1 straight ahead, 0 beside or behind): a null vector in front of an obstacle becomes
  a way round it.
* ``choose_senses`` (``Navigator(choose_sides=True)``): the sense of each obstacle (points
  grouped by single linkage) is the side needing less deviation from the line start → goal
  that has room (workspace, other obstacles).
* ``ForceField(hand_length=L, hand_clearance=c)``: a second term acts on the nearest point
  of the hand's segment behind P (its body, not only its tip).
* ``ForceField(planar=True)``: repellers act horizontally (a point stands for the column of
  an object on the shelf).
* ``Navigator(goal_zone=z)``: no virtual repellers within z of the goal.
* :func:`explore`: the report's global exploration, navigations from several starts
  through one field that keeps the virtual repellers of each.

Hand-written: the field and navigation are a few lines of numpy; ``scipy.special.lambertw``
solves for σ, SciPy's hierarchical clustering groups the points.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage
from scipy.special import lambertw

__all__ = [
    "attractor_field",
    "repeller_potential",
    "repeller_field",
    "sigma_for_clearance",
    "default_gain",
    "ForceField",
    "RepellerSet",
    "Navigator",
    "NavigatorState",
    "NavigationResult",
    "navigate",
    "choose_senses",
    "explore",
    "ExplorationResult",
]

_PEAK = np.sqrt(2.0) * np.exp(-0.5)  # max of 2 s e^{-s^2} over s, at s = 1/sqrt(2)


def _points(name: str, a, dim: int | None = None) -> tuple[np.ndarray, bool]:
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a numeric array, got {type(a).__name__}") from None
    single = arr.ndim == 1
    if single:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] == 0:
        raise ValueError(f"{name} must have shape (d,) or (N, d), got shape {np.shape(a)}")
    if dim is not None and arr.shape[1] != dim:
        raise ValueError(f"{name} must have {dim} coordinates per point, got shape {np.shape(a)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return arr, single


def _positive(name: str, value: float, *, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number, got {type(value).__name__}")
    v = float(value)
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise ValueError(f"{name} must be {'>= 0' if allow_zero else 'positive'}, got {value!r}")
    return v


def attractor_field(P: np.ndarray, goal: np.ndarray, alpha: float = 1.0) -> np.ndarray:
    """Attractor AF_G(P) = α (G − P) / ||G − P|| (eq. 14); zero at the goal itself.

    Parameters
    ----------
    P : array_like, shape (d,) or (N, d)
        Points.
    goal : array_like, shape (d,)
        Goal G.
    alpha : float
        Field length α > 0.

    Returns
    -------
    ndarray, same shape as ``P``
    """
    P2, single = _points("P", P)
    G, _ = _points("goal", goal, P2.shape[1])
    alpha = _positive("alpha", alpha)
    diff = G - P2
    dist = np.linalg.norm(diff, axis=1, keepdims=True)
    out = np.where(dist > 1e-12, alpha * diff / np.maximum(dist, 1e-12), 0.0)
    return out[0] if single else out


def repeller_potential(P: np.ndarray, H: np.ndarray, sigma: float) -> np.ndarray:
    """Negated Gaussian Φ_σ(P, H) = −exp(−||P − H||² / σ²) (eq. 15), summed over the H rows.

    Returns an array of shape (N,) (a float for a single point).
    """
    P2, single = _points("P", P)
    H2, _ = _points("H", H, P2.shape[1])
    sigma = _positive("sigma", sigma)
    d2 = ((P2[:, None, :] - H2[None, :, :]) ** 2).sum(2)
    out = -np.exp(-d2 / sigma**2).sum(1)
    return float(out[0]) if single else out


def repeller_field(
    P: np.ndarray, H: np.ndarray, sigma: float | np.ndarray, gain: float | np.ndarray = 1.0
) -> np.ndarray:
    """Repeller RF_H(P) = κ ∂Φ_σ/∂P = κ (2 (P − H) / σ²) exp(−||P − H||² / σ²) (eq. 16, corrected).

    Points away from H (see the module docstring for the sign of the printed eq. 16).

    Parameters
    ----------
    P : array_like, shape (d,) or (N, d)
        Points.
    H : array_like, shape (d,) or (R, d)
        Repeller centres (obstacle points); the fields of all rows are summed.
    sigma : float or array_like (R,)
        Gaussian widths σ > 0.
    gain : float or array_like (R,)
        Gains κ > 0 (units of α · metres).

    Returns
    -------
    ndarray, same shape as ``P``
    """
    P2, single = _points("P", P)
    H2, _ = _points("H", H, P2.shape[1])
    s = np.broadcast_to(np.asarray(sigma, dtype=float), (H2.shape[0],))
    k = np.broadcast_to(np.asarray(gain, dtype=float), (H2.shape[0],))
    if np.any(~np.isfinite(s)) or np.any(s <= 0) or np.any(~np.isfinite(k)) or np.any(k < 0):
        raise ValueError("sigma must be positive and gain non-negative")
    out = _repel(P2, H2, s, k)
    return out[0] if single else out


def _repel(P: np.ndarray, H: np.ndarray, sigma: np.ndarray, gain: np.ndarray,
           sense: np.ndarray | None = None, circulation: float = 0.0,
           hand_length: float = 0.0, axis: np.ndarray | None = None,
           goal: np.ndarray | None = None, planar: bool = False,
           body_sigma: np.ndarray | None = None, body_gain: np.ndarray | None = None
           ) -> np.ndarray:
    """Sum of the repellers (eq. 16, corrected) at P; optionally horizontal only, with a
    circulation about the vertical, and with a second term on the hand's segment behind P
    (width ``body_sigma``, gain ``body_gain``), see :class:`ForceField`."""
    if H.shape[0] == 0:
        return np.zeros_like(P)
    diff = P[:, None, :] - H[None, :, :]
    if planar and P.shape[1] == 3:
        diff[..., 2] = 0.0  # the repeller is a vertical column (an object on the shelf)
    d2 = (diff * diff).sum(2)
    inv = 1.0 / (sigma * sigma)
    coef = gain * 2.0 * inv * np.exp(-d2 * inv)
    out = np.einsum("nr,nrd->nd", coef, diff)
    if circulation > 0.0 and sense is not None and P.shape[1] == 3 and np.any(sense):
        w = np.ones_like(coef)
        if goal is not None:
            # −cos of the angle between r (from the repeller to the hand) and the way to the
            # goal, horizontally: 1 with the repeller straight ahead, 0 beside or behind.
            to_goal = goal[None, :2] - P[:, :2]
            to_goal = to_goal / np.maximum(np.linalg.norm(to_goal, axis=1, keepdims=True),
                                           1e-12)
            r = diff[..., :2] / np.maximum(np.linalg.norm(diff[..., :2], axis=2,
                                                          keepdims=True), 1e-12)
            w = np.clip(-np.einsum("nrd,nd->nr", r, to_goal), 0.0, 1.0)
        # ẑ × r = (−r_y, r_x, 0): the repeller's push turned by 90° about the vertical.
        turned = np.stack([-diff[..., 1], diff[..., 0], np.zeros_like(diff[..., 0])], axis=2)
        out = out + circulation * np.einsum("nr,nrd->nd", coef * sense * w, turned)
    if hand_length > 0.0 and axis is not None and body_sigma is not None:
        # The hand behind its tool centre: distance from H to the segment [P − L a, P).
        along = np.clip(diff @ axis, 0.0, hand_length)
        seg = diff - along[..., None] * axis
        binv = 1.0 / (body_sigma * body_sigma)
        bcoef = body_gain * 2.0 * binv * np.exp(-(seg * seg).sum(2) * binv)
        bcoef = np.where(along > 0.0, bcoef, 0.0)  # at the tip the first term acts
        out = out + np.einsum("nr,nrd->nd", bcoef, seg)
    return out


def default_gain(clearance: float, inaccuracy: float, alpha: float = 1.0) -> float:
    """Default repeller gain κ = e α D, D = clearance + inaccuracy (twice the minimum e α D / 2)."""
    D = _positive("clearance", clearance) + _positive("inaccuracy", inaccuracy, allow_zero=True)
    return float(np.e * _positive("alpha", alpha) * D)


def sigma_for_clearance(
    clearance: float, inaccuracy: float, alpha: float = 1.0, gain: float | None = None
) -> float:
    """Width σ of the repeller Gaussian for a minimal distance from obstacles (§4.5).

    σ is chosen so that the repeller magnitude equals the attractor length α at distance
    D = clearance + inaccuracy on the decaying side of its profile:
    κ (2D/σ²) exp(−D²/σ²) = α, i.e. σ = D / s with s² = −W₋₁(−αD / (2κ)).

    Parameters
    ----------
    clearance : float
        Desired minimal distance between hand and obstacle, metres (> 0).
    inaccuracy : float
        Reconstruction inaccuracy of the obstacle positions, metres (≥ 0).
    alpha : float
        Attractor length α.
    gain : float, optional
        Repeller gain κ; default :func:`default_gain`.

    Returns
    -------
    float
        σ, metres.

    Raises
    ------
    ValueError
        If ``gain`` < e α D / 2: then the repeller never reaches α.
    """
    D = _positive("clearance", clearance) + _positive("inaccuracy", inaccuracy, allow_zero=True)
    alpha = _positive("alpha", alpha)
    gain = default_gain(clearance, inaccuracy, alpha) if gain is None else _positive("gain", gain)
    q = alpha * D / (2.0 * gain)
    if q > np.exp(-1.0) * (1 + 1e-12):
        raise ValueError(
            f"gain {gain:.4g} too small: the repeller must be able to reach alpha at D = "
            f"{D:.4g} m, which needs gain >= e*alpha*D/2 = {np.e * alpha * D / 2:.4g}"
        )
    q = min(q, np.exp(-1.0))
    s2 = -float(np.real(lambertw(-q, k=-1)))
    return D / np.sqrt(s2)


def _frozen(a: np.ndarray, dtype: Any = float) -> np.ndarray:
    out = np.array(a, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class RepellerSet:
    """The repellers of a field as an immutable value (read-only copies of the arrays).

    Attributes
    ----------
    centres : ndarray, shape (R, d)
        Repeller centres H.
    sigma, gain : ndarray, shape (R,)
        Width σ and gain κ of each repeller (eq. 15–16).
    virtual : ndarray of bool, shape (R,)
        Whether the repeller was placed at a local minimum (not at a seen obstacle).
    sense : ndarray, shape (R,), optional
        Sense of each repeller's circulation (+1: the hand passes it on the right, −1: on
        the left, 0: none); default all 0 (the report's field).
    """

    centres: np.ndarray
    sigma: np.ndarray
    gain: np.ndarray
    virtual: np.ndarray
    sense: np.ndarray | None = None

    def __post_init__(self) -> None:
        centres = _frozen(self.centres)
        if centres.ndim != 2:
            raise ValueError(f"centres must have shape (R, d), got {centres.shape}")
        n = centres.shape[0]
        object.__setattr__(self, "centres", centres)
        if self.sense is None:
            object.__setattr__(self, "sense", np.zeros(n))
        for name, dtype in (("sigma", float), ("gain", float), ("virtual", bool),
                            ("sense", float)):
            arr = _frozen(getattr(self, name), dtype)
            if arr.shape != (n,):
                raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
            object.__setattr__(self, name, arr)

    @classmethod
    def empty(cls, dim: int) -> RepellerSet:
        """No repellers in ``dim`` dimensions."""
        return cls(np.zeros((0, int(dim))), np.zeros(0), np.zeros(0), np.zeros(0, bool),
                   np.zeros(0))

    def __len__(self) -> int:
        return int(self.centres.shape[0])

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, RepellerSet):
            return NotImplemented
        return all(np.array_equal(getattr(self, k), getattr(other, k))
                   for k in ("centres", "sigma", "gain", "virtual", "sense"))

    __hash__ = None  # type: ignore[assignment]


class ForceField:
    """Attractor at the goal plus repellers at obstacle points (report §4.5, eq. 14–16).

    Parameters
    ----------
    goal : array_like, shape (d,)
        Goal position G (any dimension d, normally 3).
    alpha : float
        Attractor length α.
    clearance, inaccuracy : float
        Minimal hand–obstacle distance and reconstruction inaccuracy, metres; they fix the
        default repeller width via :func:`sigma_for_clearance`.
    gain : float, optional
        Default repeller gain κ (default :func:`default_gain`).
    sigma : float, optional
        Override the default repeller width.
    circulation : float
        Gain τ of the circulation about each repeller (an addition to §4.5, see the module
        docstring); 0 (default): the report's field.
    hand_length : float
        Length L (m) of the hand behind the tool centre point along −``hand_axis``: a
        repeller acts on the nearest point of that segment (§4.4's occupied space, for the
        part of the arm inside the cabinet); 0 (default): on the point P itself.
    hand_axis : array_like (d,), optional
        The tool axis (default world +x, the horizontal approach).
    hand_clearance : float, optional
        Clearance (m) kept by the hand's segment behind the tool centre (its own σ and κ,
        as for ``clearance``); default ``clearance``.
    planar : bool
        Repellers act horizontally only (3-D fields): an obstacle point stands for the
        vertical column of the object it lies on, which the hand cannot pass over or under
        at grasp height. False (default): the report's 3-D repellers.
    """

    def __init__(
        self,
        goal: np.ndarray,
        *,
        alpha: float = 1.0,
        clearance: float = 0.05,
        inaccuracy: float = 0.01,
        gain: float | None = None,
        sigma: float | None = None,
        circulation: float = 0.0,
        hand_length: float = 0.0,
        hand_axis: np.ndarray | None = None,
        planar: bool = False,
        hand_clearance: float | None = None,
    ) -> None:
        G, single = _points("goal", goal)
        if not single:
            raise ValueError(f"goal must be one point of shape (d,), got shape {np.shape(goal)}")
        self.goal = G[0]
        self.dim = self.goal.size
        self.alpha = _positive("alpha", alpha)
        self.clearance = _positive("clearance", clearance)
        self.inaccuracy = _positive("inaccuracy", inaccuracy, allow_zero=True)
        self.gain = (
            default_gain(clearance, inaccuracy, alpha) if gain is None else _positive("gain", gain)
        )
        self.sigma = (
            sigma_for_clearance(clearance, inaccuracy, alpha, self.gain)
            if sigma is None
            else _positive("sigma", sigma)
        )
        self.circulation = _positive("circulation", circulation, allow_zero=True)
        self.planar = bool(planar)
        hc = self.clearance if hand_clearance is None else _positive("hand_clearance",
                                                                     hand_clearance)
        self.hand_clearance = hc
        self.body_gain = default_gain(hc, self.inaccuracy, self.alpha)
        self.body_sigma = sigma_for_clearance(hc, self.inaccuracy, self.alpha, self.body_gain)
        self.hand_length = _positive("hand_length", hand_length, allow_zero=True)
        axis = np.eye(self.dim)[0] if hand_axis is None else np.asarray(hand_axis, float)
        if axis.shape != (self.dim,) or not np.isfinite(axis).all() or not np.linalg.norm(
                axis) > 0:
            raise ValueError(f"hand_axis must be a non-zero {self.dim}-vector, got {hand_axis!r}")
        self.hand_axis = axis / np.linalg.norm(axis)
        self._H = np.zeros((0, self.dim))
        self._sig = np.zeros(0)
        self._gain = np.zeros(0)
        self._virtual = np.zeros(0, dtype=bool)
        self._sense = np.zeros(0)

    @property
    def repellers(self) -> np.ndarray:
        """All repeller centres, shape (R, d) (obstacles and virtual ones)."""
        return self._H.copy()

    @property
    def virtual_repellers(self) -> np.ndarray:
        """Repellers placed at local minima, shape (V, d)."""
        return self._H[self._virtual].copy()

    @property
    def influence_radius(self) -> float:
        """D = clearance + inaccuracy: inside it a default repeller beats the attractor."""
        return self.clearance + self.inaccuracy

    @property
    def repeller_set(self) -> RepellerSet:
        """All repellers as an immutable value (a copy)."""
        return RepellerSet(self._H, self._sig, self._gain, self._virtual, self._sense)

    def with_repellers(self, repellers: RepellerSet, goal: np.ndarray | None = None
                       ) -> ForceField:
        """A copy of this field (same α, σ, κ) with ``repellers`` instead of its own, and
        ``goal`` instead of its goal when given."""
        if not isinstance(repellers, RepellerSet):
            raise TypeError(f"repellers must be a RepellerSet, got {type(repellers).__name__}")
        if len(repellers) and repellers.centres.shape[1] != self.dim:
            raise ValueError(f"repellers have {repellers.centres.shape[1]} coordinates, the "
                             f"field {self.dim}")
        other = self.copy()
        if goal is not None:
            G, single = _points("goal", goal, self.dim)
            if not single:
                raise ValueError(f"goal must be one point of shape (d,), got {np.shape(goal)}")
            other.goal = G[0].copy()
        other._H = np.array(repellers.centres, dtype=float).reshape(-1, self.dim)
        other._sig = np.array(repellers.sigma, dtype=float)
        other._gain = np.array(repellers.gain, dtype=float)
        other._virtual = np.array(repellers.virtual, dtype=bool)
        other._sense = np.array(repellers.sense, dtype=float)
        return other

    def copy(self) -> ForceField:
        """An independent copy (same goal, parameters and repellers)."""
        other = ForceField.__new__(ForceField)
        other.__dict__.update(self.__dict__)
        other.goal = self.goal.copy()
        other._H = self._H.copy()
        other._sig = self._sig.copy()
        other._gain = self._gain.copy()
        other._virtual = self._virtual.copy()
        other._sense = self._sense.copy()
        return other

    def add_repeller(
        self,
        H: np.ndarray,
        *,
        sigma: float | None = None,
        gain: float | None = None,
        virtual: bool = False,
        merge_distance: float = 0.0,
    ) -> int:
        """Add repeller(s) at obstacle point(s) H (eq. 16); returns how many were added.

        Parameters
        ----------
        H : array_like, shape (d,) or (k, d)
            Obstacle points.
        sigma, gain : float, optional
            Width and gain of these repellers (defaults: the field's).
        virtual : bool
            Mark them as placed at a local minimum rather than at a seen obstacle.
        merge_distance : float
            Skip points closer than this to an existing repeller (or to an earlier point of
            the same call): an obstacle seen again is not counted twice.
        """
        H2, _ = _points("H", H, self.dim)
        s = self.sigma if sigma is None else _positive("sigma", sigma)
        k = self.gain if gain is None else _positive("gain", gain)
        md = _positive("merge_distance", merge_distance, allow_zero=True)
        added = 0
        for h in H2:
            if md > 0 and self._H.shape[0]:
                if np.min(np.linalg.norm(self._H - h, axis=1)) < md:
                    continue
            self._H = np.vstack([self._H, h])
            self._sig = np.append(self._sig, s)
            self._gain = np.append(self._gain, k)
            self._virtual = np.append(self._virtual, bool(virtual))
            self._sense = np.append(self._sense, 0.0)
            added += 1
        return added

    def set_senses(self, sense: np.ndarray) -> None:
        """Set the circulation sense of every repeller (R,), values in {−1, 0, +1}."""
        sense = np.asarray(sense, dtype=float).reshape(-1)
        if sense.shape != (self._H.shape[0],):
            raise ValueError(f"sense must have shape ({self._H.shape[0]},), got {sense.shape}")
        self._sense = np.sign(sense)

    @property
    def senses(self) -> np.ndarray:
        """Circulation sense of every repeller (R,)."""
        return self._sense.copy()

    @property
    def virtual_mask(self) -> np.ndarray:
        """Which repellers are virtual (R,) bool."""
        return self._virtual.copy()

    def hand_distances(self, P: np.ndarray, points: np.ndarray | None = None) -> np.ndarray:
        """Distances from the hand (the segment behind P, :attr:`hand_length`) to ``points``
        (default: the non-virtual repellers), shape (k,)."""
        H = self._H[~self._virtual] if points is None else np.asarray(points, float).reshape(
            -1, self.dim)
        if H.shape[0] == 0:
            return np.zeros(0)
        diff = np.asarray(P, dtype=float).reshape(1, self.dim) - H
        if self.planar and self.dim == 3:
            diff = diff.copy()
            diff[:, 2] = 0.0
        if self.hand_length > 0:
            along = np.clip(diff @ self.hand_axis, 0.0, self.hand_length)
            diff = diff - along[:, None] * self.hand_axis
        return np.linalg.norm(diff, axis=1)

    def field(self, P: np.ndarray) -> np.ndarray:
        """Total field F(P) = AF_G(P) + Σ_H RF_H(P) (eq. 14 + 16), vectorised over points.

        Parameters
        ----------
        P : array_like, shape (d,) or (N, d)

        Returns
        -------
        ndarray, same shape as ``P``
        """
        P2, single = _points("P", P, self.dim)
        diff = self.goal - P2
        dist = np.linalg.norm(diff, axis=1, keepdims=True)
        F = np.where(dist > 1e-12, self.alpha * diff / np.maximum(dist, 1e-12), 0.0)
        body_sigma = body_gain = None
        if self.hand_length > 0:
            body_sigma = np.full(self._H.shape[0], self.body_sigma)
            body_gain = np.where(self._virtual, 0.0, self.body_gain)
        F += _repel(P2, self._H, self._sig, self._gain, self._sense, self.circulation,
                    self.hand_length, self.hand_axis, self.goal, self.planar, body_sigma,
                    body_gain)
        return F[0] if single else F

    __call__ = field

    def step(self, P: np.ndarray, step_length: float) -> np.ndarray:
        """One navigation step P' = P + step_length · F(P) / α, at most ``step_length`` long.

        Far from obstacles (|F| = α) the hand moves exactly ``step_length`` towards the
        goal; near a balance of forces it slows down. A step never overshoots the goal.

        Parameters
        ----------
        P : array_like, shape (d,) or (N, d)
        step_length : float
            Metres (> 0).

        Returns
        -------
        ndarray, same shape as ``P``
        """
        P2, single = _points("P", P, self.dim)
        L = _positive("step_length", step_length)
        F = np.atleast_2d(self.field(P2))
        delta = L * F / self.alpha
        norm = np.linalg.norm(delta, axis=1, keepdims=True)
        delta = np.where(norm > L, delta * (L / np.maximum(norm, 1e-300)), delta)
        to_goal = np.linalg.norm(self.goal - P2, axis=1, keepdims=True)
        norm = np.linalg.norm(delta, axis=1, keepdims=True)
        # Never step past the goal: clip to the distance left.
        delta = np.where(norm > to_goal, delta * (to_goal / np.maximum(norm, 1e-300)), delta)
        out = P2 + delta
        return out[0] if single else out

    def sample_grid(
        self,
        xlim: tuple[float, float],
        ylim: tuple[float, float],
        *,
        n: int | tuple[int, int] = 21,
        axes: tuple[int, int] = (0, 1),
        fixed: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Sample the field on a planar grid, e.g. for a Fig. 29-like quiver plot.

        Parameters
        ----------
        xlim, ylim : (float, float)
            Ranges of the two varying coordinates.
        n : int or (nx, ny)
            Grid size.
        axes : (int, int)
            Which coordinates vary (default x and y).
        fixed : array_like (d,), optional
            Values of the other coordinates (default: the goal's).

        Returns
        -------
        points : ndarray, shape (ny, nx, d)
        vectors : ndarray, shape (ny, nx, d)
        """
        nx, ny = (n, n) if isinstance(n, (int, np.integer)) else (int(n[0]), int(n[1]))
        if nx < 2 or ny < 2:
            raise ValueError(f"n must give at least 2 samples per axis, got {n!r}")
        a0, a1 = (int(a) for a in axes)
        if not (0 <= a0 < self.dim and 0 <= a1 < self.dim and a0 != a1):
            raise ValueError(f"axes must be two different indices below {self.dim}, got {axes!r}")
        base = self.goal.copy() if fixed is None else _points("fixed", fixed, self.dim)[0][0]
        xs = np.linspace(float(xlim[0]), float(xlim[1]), nx)
        ys = np.linspace(float(ylim[0]), float(ylim[1]), ny)
        gx, gy = np.meshgrid(xs, ys)
        pts = np.tile(base, (ny, nx, 1))
        pts[..., a0] = gx
        pts[..., a1] = gy
        vec = self.field(pts.reshape(-1, self.dim)).reshape(pts.shape)
        return pts, vec


@dataclass
class NavigationResult:
    """Outcome of :func:`navigate`.

    Attributes
    ----------
    path : ndarray, shape (T, d)
        Hand positions from the start (first row) to the last one reached.
    reached : bool
        Whether the goal was reached within ``goal_tolerance`` (then ``path[-1]`` is G).
    reason : str
        ``"goal"`` or ``"max_steps"``.
    repellers : ndarray, shape (R, d)
        All repellers at the end (obstacles seen, plus virtual ones).
    virtual_repellers : ndarray, shape (V, d)
        Repellers placed at local minima (null vectors) on the way.
    field : ForceField
        The final field (a copy owned by the result).
    """

    path: np.ndarray
    reached: bool
    reason: str
    repellers: np.ndarray
    virtual_repellers: np.ndarray
    field: ForceField


@dataclass(frozen=True, eq=False)
class NavigatorState:
    """What a :class:`Navigator` changes while it runs, as one immutable value.

    Attributes
    ----------
    repellers : RepellerSet
        The field's repellers (seen obstacles and virtual ones).
    recent : tuple of ndarray
        The positions of the stall test's window (oldest first).
    rng_state : mapping
        The state of the nudge's random generator (``bit_generator.state``).
    reached : bool
        Whether the goal has been reached.
    origin : ndarray (d,), optional
        Where the navigation began (the line from it to the goal decides the sides on which
        the obstacles are passed, :func:`choose_senses`); ``None`` before the first step.
    """

    repellers: RepellerSet
    recent: tuple[np.ndarray, ...]
    rng_state: Mapping[str, Any]
    reached: bool
    origin: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "recent", tuple(_frozen(p) for p in self.recent))
        object.__setattr__(self, "rng_state", copy.deepcopy(dict(self.rng_state)))
        if self.origin is not None:
            object.__setattr__(self, "origin", _frozen(self.origin))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, NavigatorState):
            return NotImplemented
        return (self.repellers == other.repellers and self.reached == other.reached
                and len(self.recent) == len(other.recent)
                and all(np.array_equal(a, b) for a, b in zip(self.recent, other.recent,
                                                             strict=True))
                and self.rng_state == other.rng_state
                and (self.origin is None) == (other.origin is None)
                and (self.origin is None or np.array_equal(self.origin, other.origin)))

    __hash__ = None  # type: ignore[assignment]


class Navigator:
    """Step-by-step navigation in a dynamically growing force field (report §4.5).

    Each :meth:`advance` takes the current hand position and any obstacle points newly
    seen, adds their repellers, checks for a local minimum (null vector or stalling) and
    returns the next hand position. This is what a periodic Drake system calls.

    Parameters
    ----------
    field : ForceField
        The field to grow (used in place; pass ``field.copy()`` to keep the original).
    step_length : float
        Maximum step, metres.
    goal_tolerance : float, optional
        Distance at which the goal counts as reached (default ``step_length``).
    null_threshold : float
        ‖F‖ < null_threshold · α away from the goal counts as a null vector.
    stall_window : int
        Number of steps over which progress is checked (0 disables the stall test).
    stall_fraction : float
        Stalled if the net displacement over the window is below
        stall_fraction · stall_window · step_length.
    merge_distance : float, optional
        New obstacle points this close to an existing repeller are ignored
        (default half the field's inaccuracy).
    virtual_strength : float
        Peak magnitude, in units of α, of a repeller placed at a local minimum (width σ of
        the field). Kept below α so that attractor plus virtual repellers cannot push the
        hand through an obstacle's clearance: with 0.5 the obstacle repeller must balance
        1.5 α, which it does at about 0.9 D > clearance for the default inaccuracy.
    seed : int
        Seed for the sideways nudge after a local minimum.
    choose_sides : bool
        Give every seen obstacle cluster the circulation sense of the side with the free
        space (:func:`choose_senses`, an addition to §4.5); needs ``field.circulation > 0``
        to have an effect. False: the report's field.
    room : (lower, upper) corners, optional
        Where the hand may go (e.g. the trained IK box): a side without room for the hand is
        not chosen.
    cluster_distance : float
        Obstacle points closer than this (horizontally, single linkage) form one obstacle.
    goal_zone : float
        No virtual repeller is placed within this distance of the goal (m): a hand slowed
        down just before the goal is not at a local minimum, and a repeller there would push
        it off the goal for good (0: the report's rule everywhere).
    """

    def __init__(
        self,
        field: ForceField,
        *,
        step_length: float,
        goal_tolerance: float | None = None,
        null_threshold: float = 0.05,
        stall_window: int = 20,
        stall_fraction: float = 0.1,
        merge_distance: float | None = None,
        virtual_strength: float = 0.5,
        seed: int = 0,
        choose_sides: bool = False,
        room: tuple[np.ndarray, np.ndarray] | None = None,
        cluster_distance: float = 0.05,
        goal_zone: float = 0.0,
    ) -> None:
        if not isinstance(field, ForceField):
            raise TypeError(f"field must be a ForceField, got {type(field).__name__}")
        self.field = field
        self.step_length = _positive("step_length", step_length)
        self.goal_tolerance = (
            self.step_length
            if goal_tolerance is None
            else _positive("goal_tolerance", goal_tolerance)
        )
        self.null_threshold = _positive("null_threshold", null_threshold, allow_zero=True)
        if int(stall_window) < 0:
            raise ValueError(f"stall_window must be >= 0, got {stall_window!r}")
        self.stall_window = int(stall_window)
        self.stall_fraction = _positive("stall_fraction", stall_fraction, allow_zero=True)
        self.merge_distance = (
            0.5 * field.inaccuracy
            if merge_distance is None
            else _positive("merge_distance", merge_distance, allow_zero=True)
        )
        self.virtual_strength = _positive("virtual_strength", virtual_strength)
        self.choose_sides = bool(choose_sides)
        self.room = None if room is None else (np.asarray(room[0], float).copy(),
                                               np.asarray(room[1], float).copy())
        self.cluster_distance = _positive("cluster_distance", cluster_distance)
        self.goal_zone = _positive("goal_zone", goal_zone, allow_zero=True)
        self._rng = np.random.default_rng(seed)
        self._recent: list[np.ndarray] = []
        self.reached = False
        self.origin: np.ndarray | None = None

    @property
    def state(self) -> NavigatorState:
        """What has changed since construction, as an immutable value (copies)."""
        return NavigatorState(repellers=self.field.repeller_set, recent=tuple(self._recent),
                              rng_state=self._rng.bit_generator.state, reached=self.reached,
                              origin=self.origin)

    def restored(self, state: NavigatorState, goal: np.ndarray | None = None) -> Navigator:
        """A new navigator with this one's parameters and ``state`` (this one is unchanged).

        ``goal`` replaces the field's goal (the repellers stay where they are).
        """
        if not isinstance(state, NavigatorState):
            raise TypeError(f"state must be a NavigatorState, got {type(state).__name__}")
        other = copy.copy(self)
        other.field = self.field.with_repellers(state.repellers, goal)
        other._rng = np.random.default_rng(0)  # its state is replaced on the next line
        other._rng.bit_generator.state = copy.deepcopy(dict(state.rng_state))
        other._recent = [np.array(p, dtype=float) for p in state.recent]
        other.reached = bool(state.reached)
        other.origin = None if state.origin is None else np.array(state.origin, dtype=float)
        return other

    def observe(self, obstacles: np.ndarray | None, at: np.ndarray | None = None) -> int:
        """Add repellers for newly seen obstacle points (k, d); returns how many were new.

        With ``choose_sides`` the senses of all obstacle repellers are chosen again from
        the line between the navigation's origin (``at`` before the first step) and the goal.
        """
        if obstacles is None:
            return 0
        H = np.asarray(obstacles, dtype=float)
        if H.size == 0:
            return 0
        added = self.field.add_repeller(H, merge_distance=self.merge_distance)
        if added and self.choose_sides:
            self.update_sides(at)
        return added

    def update_sides(self, at: np.ndarray | None = None) -> None:
        """Choose the circulation senses of the obstacle repellers (:func:`choose_senses`)."""
        origin = self.origin if self.origin is not None else at
        if origin is None or self.field.dim != 3:
            return
        real = ~self.field.virtual_mask
        sense = self.field.senses
        sense[real] = choose_senses(self.field.repellers[real], origin, self.field.goal,
                                    self.field.influence_radius, room=self.room,
                                    cluster_distance=self.cluster_distance)
        self.field.set_senses(sense)

    def _nudge(self, P: np.ndarray) -> np.ndarray:
        to_goal = self.field.goal - P
        dist = np.linalg.norm(to_goal)
        v = self._rng.standard_normal(P.size)
        if dist > 0 and P.size > 1:
            u = to_goal / dist
            v -= (v @ u) * u
        nv = np.linalg.norm(v)
        if nv < 1e-12:
            return P
        return P + self.step_length * v / nv

    def advance(self, P: np.ndarray, obstacles: np.ndarray | None = None) -> np.ndarray:
        """Next hand position from ``P`` after registering ``obstacles`` (§4.5).

        Parameters
        ----------
        P : array_like, shape (d,)
            Current hand position.
        obstacles : array_like, shape (k, d), optional
            Obstacle points seen at this step.

        Returns
        -------
        ndarray, shape (d,)
            Next position (the goal itself once within ``goal_tolerance``).
        """
        P2, single = _points("P", P, self.field.dim)
        if not single:
            raise ValueError(f"P must be one position of shape (d,), got shape {np.shape(P)}")
        P = P2[0]
        if self.origin is None:
            self.origin = P.copy()
            if self.choose_sides and len(self.field.repellers):
                self.update_sides()
        self.observe(obstacles)
        G = self.field.goal
        if np.linalg.norm(G - P) <= self.goal_tolerance:
            self.reached = True
            return G.copy()
        F = self.field.field(P)
        stuck = np.linalg.norm(F) < self.null_threshold * self.field.alpha
        self._recent.append(P.copy())
        if self.stall_window and len(self._recent) > self.stall_window:
            self._recent.pop(0)
            net = np.linalg.norm(self._recent[-1] - self._recent[0])
            if net < self.stall_fraction * self.stall_window * self.step_length:
                stuck = True
        if stuck and self.goal_zone > 0 and np.linalg.norm(G - P) < self.goal_zone:
            stuck = False
            self._recent.clear()
        if stuck:
            # The null point: the hand itself, or the middle of its recent oscillation.
            centre = np.mean(self._recent[-max(1, self.stall_window // 2) :], axis=0)
            # A gentle repeller (peak virtual_strength * alpha): enough to lift the null
            # point, too weak to push the hand through an obstacle's clearance.
            sigma_v = self.field.sigma
            gain_v = self.virtual_strength * self.field.alpha * sigma_v / _PEAK
            self.field.add_repeller(centre, sigma=sigma_v, gain=gain_v, virtual=True)
            self._recent.clear()
            return self._nudge(P)
        return self.field.step(P, self.step_length)


def choose_senses(
    points: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    clearance: float,
    *,
    room: tuple[np.ndarray, np.ndarray] | None = None,
    cluster_distance: float = 0.05,
) -> np.ndarray:
    """The side on which to pass each seen obstacle, as a circulation sense per point.

    An addition to §4.5 ("choosing the approach side from the free space seen"): the
    obstacle points (k, 3) are grouped into obstacles (single linkage of their horizontal
    positions, ``cluster_distance``); for each obstacle the lateral deviation from the
    straight line ``start`` → ``goal`` needed to pass it ``clearance`` away on the right and
    on the left is computed, and the side needing less is chosen — unless that side has no
    room: the passing point leaves ``room`` (lower, upper corner) or comes closer than
    ``clearance`` to another obstacle's points. Returns (k,) senses: +1 pass on the right
    (the hand's right, looking along start → goal), −1 on the left.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    k = pts.shape[0]
    if k == 0:
        return np.zeros(0)
    S = np.asarray(start, dtype=float)[:2]
    G = np.asarray(goal, dtype=float)[:2]
    u = G - S
    norm = float(np.linalg.norm(u))
    u = np.array([1.0, 0.0]) if norm < 1e-9 else u / norm
    n = np.array([-u[1], u[0]])  # the left of the way
    rel = pts[:, :2] - S
    along, off = rel @ u, rel @ n
    labels = (fcluster(linkage(pts[:, :2], "single"), cluster_distance, "distance")
              if k > 1 else np.ones(1, dtype=int))
    sense = np.zeros(k)
    for c in np.unique(labels):
        m = labels == c
        lo, hi = float(off[m].min()), float(off[m].max())
        a = float(np.clip(along[m].mean(), 0.0, max(norm, 0.0)))
        costs = []
        for side, lateral in ((+1.0, min(0.0, lo - clearance)), (-1.0, max(0.0, hi + clearance))):
            q = S + a * u + lateral * n
            cost = abs(lateral)
            if room is not None and not (np.all(q >= np.asarray(room[0])[:2] - 1e-9)
                                         and np.all(q <= np.asarray(room[1])[:2] + 1e-9)):
                cost += 1.0
            others = pts[~m, :2]
            if others.shape[0] and np.min(np.linalg.norm(others - q, axis=1)) < clearance:
                cost += 1.0
            costs.append((cost, side))
        sense[m] = min(costs)[1]
    return sense


@dataclass
class ExplorationResult:
    """Outcome of :func:`explore`: the overall field and one navigation per start."""

    field: ForceField
    runs: list[NavigationResult]


def explore(field: ForceField, starts: np.ndarray, **kwargs: Any) -> ExplorationResult:
    """Global exploration (§4.5): "the navigation is repeated for different starting
    positions and thus an overall force vector field is constructed".

    Navigates from each of ``starts`` (m, d) in turn through the field; the repellers that a
    run places at null vectors stay for the next run, so the returned field is the overall
    one of all runs. ``kwargs`` go to :func:`navigate`.
    """
    starts = np.asarray(starts, dtype=float).reshape(-1, field.dim)
    overall = field.copy()
    runs = []
    for start in starts:
        run = navigate(start, overall.goal, field=overall, **kwargs)
        runs.append(run)
        overall = run.field
    return ExplorationResult(field=overall, runs=runs)


def navigate(
    start: np.ndarray,
    goal: np.ndarray,
    *,
    obstacles: np.ndarray | None = None,
    sense: Callable[[np.ndarray], np.ndarray | None] | None = None,
    field: ForceField | None = None,
    alpha: float = 1.0,
    clearance: float = 0.05,
    inaccuracy: float = 0.01,
    gain: float | None = None,
    step_length: float = 0.005,
    goal_tolerance: float | None = None,
    max_steps: int = 5000,
    null_threshold: float = 0.05,
    stall_window: int = 20,
    seed: int = 0,
    choose_sides: bool = False,
    room: tuple[np.ndarray, np.ndarray] | None = None,
) -> NavigationResult:
    """Navigate from ``start`` to ``goal`` through the force field (report §4.5).

    A pure function: the field is built here (or copied from ``field``), repellers are
    added for ``obstacles`` at once and for whatever ``sense(P)`` returns at every step
    (obstacles "seen" as the hand moves), and local minima become virtual repellers.

    Parameters
    ----------
    start, goal : array_like, shape (d,)
        Start and goal positions.
    obstacles : array_like, shape (k, d), optional
        Obstacle points known from the start.
    sense : callable, optional
        ``sense(P) -> (k, d) array or None``: obstacle points detected at hand position P.
    field : ForceField, optional
        Start from (a copy of) this field instead of a new one; its goal must equal ``goal``.
    alpha, clearance, inaccuracy, gain
        Parameters of a new :class:`ForceField`.
    step_length : float
        Maximum step, metres.
    goal_tolerance : float, optional
        Distance at which the goal counts as reached (default ``step_length``).
    max_steps : int
        Give up after this many steps.
    null_threshold, stall_window, seed
        Local-minimum handling, see :class:`Navigator`.
    choose_sides, room
        Side choice of the circulation, see :class:`Navigator`.

    Returns
    -------
    NavigationResult
    """
    S, single = _points("start", start)
    if not single:
        raise ValueError(f"start must be one position (d,), got shape {np.shape(start)}")
    if field is None:
        ff = ForceField(goal, alpha=alpha, clearance=clearance, inaccuracy=inaccuracy, gain=gain)
    else:
        if not isinstance(field, ForceField):
            raise TypeError(f"field must be a ForceField, got {type(field).__name__}")
        ff = field.copy()
        G, _ = _points("goal", goal, ff.dim)
        if not np.allclose(G[0], ff.goal):
            raise ValueError("goal differs from the goal of the given field")
    if S.shape[1] != ff.dim:
        raise ValueError(f"start must have {ff.dim} coordinates, got {S.shape[1]}")
    if sense is not None and not callable(sense):
        raise TypeError("sense must be callable or None")
    if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
        raise ValueError(f"max_steps must be a positive int, got {max_steps!r}")
    nav = Navigator(
        ff,
        step_length=step_length,
        goal_tolerance=goal_tolerance,
        null_threshold=null_threshold,
        stall_window=stall_window,
        seed=seed,
        choose_sides=choose_sides,
        room=room,
    )
    if obstacles is not None:
        nav.observe(obstacles, at=S[0])
    P = S[0].copy()
    path = [P.copy()]
    for _ in range(int(max_steps)):
        seen = sense(P.copy()) if sense is not None else None
        P = nav.advance(P, seen)
        path.append(P.copy())
        if nav.reached:
            break
    return NavigationResult(
        path=np.array(path),
        reached=nav.reached,
        reason="goal" if nav.reached else "max_steps",
        repellers=ff.repellers,
        virtual_repellers=ff.virtual_repellers,
        field=ff,
    )
