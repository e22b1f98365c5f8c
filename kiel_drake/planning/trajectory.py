"""The trajectory structure of §3.5: definition, smoothing, placing and attraction.

Implements report §3.5.1 (nodes ``k_i`` with vector ``k_i.v``, increment ``k_i.d`` and
orientation ``k_i.φ``), §3.5.3 (smoothing of the node positions with ε₁, ε₂) and §3.5.2
(placing the structure at a start point with the three plane rotations φ_xy, φ_xz, φ_yz,
node-by-node attraction with the plane-passing test of Fig. 21, the distance-weighted
orientation φ', and the return to the trajectory of Fig. 22b).

All of it is hand-written: no library has this structure. Only numpy is used.

Readings of the report that had to be made (each is documented where it is used):

* **Increments.** §3.5.1 defines ``k_i.d = k_{i+1}.v − k_i.v`` but also says
  ``k_i.d ∈ [−1, 1]³``, and §3.5.3 uses ``k_{i−1}.v + d₁/2 · k_{i−1}.d`` as a point at
  distance d₁/2 from ``k_{i−1}``, which only works for a *unit* increment. Both are
  stored: :attr:`TrajectoryStructure.increments` (raw differences) and
  :attr:`TrajectoryStructure.directions` (the same, normalised to length 1). The last
  node has no successor: its raw increment is zero and its direction repeats the incoming
  one, so that its tangent is defined.
* **Orientation φ.** "orthogonal to the tangent": for a planar trajectory φ is the angle
  of the in-plane normal ``n × t`` of the tangent t, measured in the trajectory's plane.
  For a 3-D trajectory the plane is the best-fit plane of all nodes (normal ``n`` = the
  singular vector of the centred nodes with the smallest singular value); the tangent is
  projected into that plane, turned by +90° about ``n``, and φ is its angle from the
  in-plane axis ``e1`` towards ``e2 = n × e1`` in [0, 2π). ``n`` is oriented to have a
  non-negative z component (then y, then x), ``e1`` is the world x axis projected into the
  plane (the y axis if x is nearly normal to it), so for a trajectory in the xy plane φ is
  the ordinary angle in the xy plane: φ = (angle of the tangent) + 90°. For a straight
  trajectory (no plane) ``n`` is the world z axis made orthogonal to the line (x if the
  line is vertical). The tangent at an inner node is the sum of the incoming and outgoing
  unit directions; at the ends it is the one adjacent direction.
* **Smoothing sign.** §3.5.3 writes ``k_i.v' = k_i.v + ε₂ (x_d, y_d, z_d)`` with
  ``(x_d, y_d, z_d) = k_i.v − x_m``, which moves the node *away* from the midpoint x_m and
  roughens the trajectory. That is evidently a sign slip: here the node moves towards the
  midpoint, ``k_i.v' = k_i.v − ε₂ (x_d, y_d, z_d)`` (ε₂ = 1 puts it on the midpoint).
* **Midpoint.** The report calls x_m "the point in the middle position between k_{i−1}
  and k_{i+1}" but computes it along ``k_{i−1}.d``, the direction towards ``k_i``. Taken
  literally, x_m − k_i.v is then parallel to the incoming increment and the correction
  only re-spaces nodes along it and never removes sideways jitter. The default
  ``midpoint="chord"`` uses the stated meaning, the middle of k_{i−1} and k_{i+1}
  (which equals ``k_{i−1}.v + d₁/2 · unit(k_{i+1}.v − k_{i−1}.v)``);
  ``midpoint="report"`` computes the printed formula with the unit increment.
* **Placing.** Every node is translated by the start point and the structure is rotated
  about the start point by ``R = R_yz(φ_yz) · R_xz(φ_xz) · R_xy(φ_xy)`` (first in the xy
  plane, then xz, then yz). A plane rotation ``R_ab(φ)`` turns axis a towards axis b:
  ``R_xy = Rot_z(φ)``, ``R_yz = Rot_x(φ)``, ``R_xz = Rot_y(−φ)``. The node orientations
  φ keep their meaning relative to the rotated plane axes ``R e1, R e2`` about ``R n``
  (see :meth:`TrajectoryStructure.placed_plane`).
* **Passing test.** Node i (0-based, i ≥ 1) is passed when the signed distance of the
  position p to the plane through ``v_i`` with normal ``d_{i−1}`` is ≥ −tolerance
  (s = (p − v_i)·d_{i−1}; s > 0 passed, s = 0 reached, s < 0 not yet). A tolerance (1 mm
  by default) is needed because a follower that approaches its attractor asymptotically
  would otherwise never reach s = 0 exactly.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np

from kiel_drake import store

__all__ = [
    "TrajectoryStructure",
    "Attraction",
    "AttractorState",
    "attract",
    "plane_rotation",
    "orientation_direction",
    "STORE_KIND",
]

STORE_KIND = "trajectory_structure"
_TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------- helpers
def _as_array(name: str, value: object, shape_desc: str) -> np.ndarray:
    if value is None or isinstance(value, (str, bytes, dict)):
        raise TypeError(
            f"{name} must be an array of shape {shape_desc}, got {type(value).__name__}"
        )
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(
            f"{name} must be a numeric array of shape {shape_desc}, got {type(value).__name__}"
        ) from None
    return arr


def _points3(name: str, value: object) -> np.ndarray:
    arr = _as_array(name, value, "(n, 3)")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return arr


def _vector3(name: str, value: object) -> np.ndarray:
    arr = _as_array(name, value, "(3,)")
    if arr.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return arr


def _angle(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a float angle in radians, got {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return value


def _unit_rows(vectors: np.ndarray) -> np.ndarray:
    norms = np.linalg.norm(vectors, axis=1, keepdims=True)
    return np.divide(vectors, norms, out=np.zeros_like(vectors), where=norms > 0)


def plane_rotation(phi_xy: float, phi_xz: float, phi_yz: float) -> np.ndarray:
    """Rotation ``R = R_yz(φ_yz) · R_xz(φ_xz) · R_xy(φ_xy)`` of §3.5.2.

    A plane rotation ``R_ab(φ)`` turns axis a towards axis b by φ: ``R_xy = Rot_z(φ_xy)``,
    ``R_xz = Rot_y(−φ_xz)``, ``R_yz = Rot_x(φ_yz)``. The xy rotation is applied first.

    Parameters
    ----------
    phi_xy, phi_xz, phi_yz : float
        Rotation angles in the xy, xz and yz coordinate planes (radians).

    Returns
    -------
    (3, 3) ndarray
        Proper rotation matrix.
    """
    a = _angle("phi_xy", phi_xy)
    b = _angle("phi_xz", phi_xz)
    c = _angle("phi_yz", phi_yz)

    def plane(i: int, j: int, phi: float) -> np.ndarray:
        R = np.eye(3)
        R[i, i] = R[j, j] = math.cos(phi)
        R[j, i] = math.sin(phi)  # e_i -> cos e_i + sin e_j
        R[i, j] = -math.sin(phi)
        return R

    return plane(1, 2, c) @ plane(0, 2, b) @ plane(0, 1, a)


def orientation_direction(phi: float | np.ndarray, e1: np.ndarray, e2: np.ndarray) -> np.ndarray:
    """3-D unit vector ``cos φ · e1 + sin φ · e2`` of a node orientation φ (§3.5.1).

    Parameters
    ----------
    phi : float or (m,) array_like
        Orientation angle(s) in radians.
    e1, e2 : (3,) array_like
        In-plane axes, e.g. from :meth:`TrajectoryStructure.placed_plane`.

    Returns
    -------
    (3,) or (m, 3) ndarray
    """
    e1 = _vector3("e1", e1)
    e2 = _vector3("e2", e2)
    phi_arr = _as_array("phi", phi, "() or (m,)")
    if phi_arr.ndim > 1:
        raise ValueError(f"phi must be a scalar or 1-D, got shape {phi_arr.shape}")
    out = np.cos(phi_arr)[..., None] * e1 + np.sin(phi_arr)[..., None] * e2
    return out


def _fit_plane(v: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Best-fit plane (normal n, axes e1, e2) of the nodes, oriented as documented."""
    centred = v - v.mean(axis=0)
    _, s, vt = np.linalg.svd(centred, full_matrices=True)
    scale = s[0] if s.size else 0.0
    planar = s.size >= 2 and s[1] > 1e-9 * max(scale, 1e-300)
    if planar:
        n = vt[2]
    else:  # straight line: make world z (or x) orthogonal to the line
        t = directions[0]
        for axis in (np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])):
            cand = axis - (axis @ t) * t
            if np.linalg.norm(cand) > 1e-6:
                n = cand
                break
    n = n / np.linalg.norm(n)
    for k in (2, 1, 0):
        if abs(n[k]) > 1e-9:
            if n[k] < 0:
                n = -n
            break
    e1 = None
    for axis in (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
        cand = axis - (axis @ n) * n
        if np.linalg.norm(cand) > 1e-3:
            e1 = cand / np.linalg.norm(cand)
            break
    assert e1 is not None
    e2 = np.cross(n, e1)
    return n, e1, e2


def _tangent_normal_angles(
    directions: np.ndarray, n: np.ndarray, e1: np.ndarray, e2: np.ndarray
) -> np.ndarray:
    m = directions.shape[0]
    tangents = np.empty_like(directions)
    tangents[0] = directions[0]
    tangents[-1] = directions[-2] if m >= 2 else directions[0]
    if m > 2:
        tangents[1:-1] = directions[:-2] + directions[1:-1]
        # a reversal (incoming = −outgoing) leaves a zero sum: use the incoming direction
        zero = np.linalg.norm(tangents[1:-1], axis=1) < 1e-12
        tangents[1:-1][zero] = directions[:-2][zero]
    normals = np.cross(n, tangents)  # tangent projected into the plane, turned +90°
    return np.mod(np.arctan2(normals @ e2, normals @ e1), _TWO_PI)


# --------------------------------------------------------------------------- structure
@dataclass(frozen=True, eq=False)
class TrajectoryStructure:
    """A sorted sequence of nodes ``(k_1, ..., k_m)`` (§3.5.1).

    Build it with :meth:`from_points`; it is immutable (:meth:`smooth` returns a new one).

    Attributes
    ----------
    vectors : (m, 3) ndarray
        ``k_i.v = (x_i, y_i, z_i) − (x_1, y_1, z_1)``; ``vectors[0]`` is zero.
    increments : (m, 3) ndarray
        Raw increments ``k_i.d = k_{i+1}.v − k_i.v``; the last row is zero.
    directions : (m, 3) ndarray
        Unit increments (the report's ``[−1, 1]³`` increments); the last row repeats the
        incoming direction.
    phis : (m,) ndarray
        Orientations ``k_i.φ`` in [0, 2π) (see the module docstring for their definition).
    plane_normal, plane_e1, plane_e2 : (3,) ndarray
        The plane in which the φ are measured.
    origin : (3,) ndarray
        The absolute first demonstrated point ``(x_1, y_1, z_1)`` (kept for reference;
        :meth:`placed` does not use it).
    phis_given : bool
        True if the orientations were given by the caller rather than derived from the
        tangents; :meth:`smooth` keeps given orientations and re-derives the others.
    """

    vectors: np.ndarray
    phis: np.ndarray
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    phis_given: bool = False
    increments: np.ndarray = field(init=False, repr=False)
    directions: np.ndarray = field(init=False, repr=False)
    plane_normal: np.ndarray = field(init=False, repr=False)
    plane_e1: np.ndarray = field(init=False, repr=False)
    plane_e2: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        v = _points3("vectors", self.vectors).copy()
        if v.shape[0] < 2:
            raise ValueError(f"a trajectory structure needs at least 2 nodes, got {v.shape[0]}")
        if np.abs(v[0]).max() > 1e-12 * max(1.0, float(np.abs(v).max())):
            raise ValueError("vectors[0] must be zero: node vectors are relative to node 1")
        v[0] = 0.0
        increments = np.zeros_like(v)
        increments[:-1] = np.diff(v, axis=0)
        if np.any(np.linalg.norm(increments[:-1], axis=1) == 0.0):
            raise ValueError("consecutive nodes coincide: every increment must be non-zero")
        directions = _unit_rows(increments)
        directions[-1] = directions[-2]
        n, e1, e2 = _fit_plane(v, directions)
        phis = _as_array("phis", self.phis, "(m,)")
        if phis.shape != (v.shape[0],):
            raise ValueError(f"phis must have shape ({v.shape[0]},), got shape {phis.shape}")
        if not np.all(np.isfinite(phis)):
            raise ValueError("phis contains NaN or infinite values")
        origin = _vector3("origin", self.origin)
        for name, value in (
            ("vectors", v),
            ("phis", np.mod(phis, _TWO_PI)),
            ("origin", origin.copy()),
            ("phis_given", bool(self.phis_given)),
            ("increments", increments),
            ("directions", directions),
            ("plane_normal", n),
            ("plane_e1", e1),
            ("plane_e2", e2),
        ):
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            object.__setattr__(self, name, value)

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_points(
        cls,
        points: np.ndarray,
        phis: np.ndarray | None = None,
        *,
        min_step: float = 1e-9,
    ) -> TrajectoryStructure:
        """Build the structure from demonstrated 3-D positions (§3.5.1).

        Parameters
        ----------
        points : (n, 3) array_like
            Reconstructed reference-point positions ``(x_1, y_1, z_1) ... (x_n, y_n, z_n)``
            in metres, in demonstration order.
        phis : (n,) array_like, optional
            Orientations chosen by the caller ("can be chosen free"). By default each
            node's φ is orthogonal to the tangent (see the module docstring).
        min_step : float, optional
            A point closer than this (metres) to the previous kept point is a repeated
            record of the same stop and is dropped (with its given φ).

        Raises
        ------
        ValueError
            Fewer than 2 distinct points, wrong shapes, non-finite values.
        """
        pts = _points3("points", points)
        if pts.shape[0] < 2:
            raise ValueError(f"from_points needs at least 2 points, got {pts.shape[0]}")
        if not isinstance(min_step, (int, float)) or not min_step >= 0:
            raise ValueError(f"min_step must be a float >= 0, got {min_step!r}")
        given = None
        if phis is not None:
            given = _as_array("phis", phis, "(n,)")
            if given.shape != (pts.shape[0],):
                raise ValueError(f"phis must have shape ({pts.shape[0]},), got {given.shape}")
        keep = [0]
        for k in range(1, pts.shape[0]):
            if np.linalg.norm(pts[k] - pts[keep[-1]]) > min_step:
                keep.append(k)
        if len(keep) < 2:
            raise ValueError(
                "from_points needs at least 2 distinct points; all points lie within "
                f"min_step={min_step} of the first"
            )
        pts = pts[keep]
        v = pts - pts[0]
        if given is not None:
            return cls(v, given[keep], origin=pts[0], phis_given=True)
        return cls._with_tangent_phis(v, origin=pts[0])

    @classmethod
    def _with_tangent_phis(cls, v: np.ndarray, origin: np.ndarray) -> TrajectoryStructure:
        increments = np.diff(v, axis=0)
        if np.any(np.linalg.norm(increments, axis=1) == 0.0):
            raise ValueError("consecutive nodes coincide: every increment must be non-zero")
        directions = np.vstack([_unit_rows(increments), _unit_rows(increments[-1:])])
        n, e1, e2 = _fit_plane(v, directions)
        phis = _tangent_normal_angles(directions, n, e1, e2)
        return cls(v, phis, origin=origin, phis_given=False)

    def __len__(self) -> int:
        return int(self.vectors.shape[0])

    # ----------------------------------------------------------------- smoothing
    def smooth(
        self,
        eps1: float,
        eps2: float,
        iterations: int = 1,
        *,
        midpoint: Literal["chord", "report"] = "chord",
    ) -> TrajectoryStructure:
        """Smooth the node positions with the neighbour rule of §3.5.3.

        For every inner node ``k_i`` in order, starting with ``k_2`` (already-updated
        predecessors are used)::

            d₁  = ‖k_{i+1}.v − k_{i−1}.v‖
            x_m = the middle of k_{i−1} and k_{i+1}      (midpoint="chord")
                  k_{i−1}.v + d₁/2 · unit(k_{i−1}.d)      (midpoint="report")
            d₂  = ‖k_i.v − x_m‖,   x_d = k_i.v − x_m
            k_i.v' = k_i.v − ε₂ · x_d   if d₂ ≥ ε₁ · d₁, else k_i.v

        (The report prints ``+ ε₂ · x_d``; see the module docstring for why the sign is
        taken as towards the midpoint.) The first and last nodes stay fixed. Increments,
        directions and — unless they were given — orientations are recomputed.

        Parameters
        ----------
        eps1 : float in [0, 1]
            Correct only nodes whose distance to x_m is at least ``eps1 · d₁``.
        eps2 : float in [0, 1]
            Strength of the correction (1: move onto x_m).
        iterations : int >= 0
            Number of passes over the nodes.
        midpoint : {"chord", "report"}
            Which x_m to use (see above).

        Returns
        -------
        TrajectoryStructure
            A new, smoothed structure.
        """
        for name, value in (("eps1", eps1), ("eps2", eps2)):
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
                raise TypeError(f"{name} must be a float in [0, 1], got {type(value).__name__}")
            if not 0.0 <= float(value) <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {value}")
        if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)):
            raise TypeError(f"iterations must be an int, got {type(iterations).__name__}")
        if iterations < 0:
            raise ValueError(f"iterations must be >= 0, got {iterations}")
        if midpoint not in ("chord", "report"):
            raise ValueError(f"midpoint must be 'chord' or 'report', got {midpoint!r}")
        v = np.array(self.vectors, dtype=float)
        for _ in range(int(iterations)):
            for i in range(1, v.shape[0] - 1):
                d1 = float(np.linalg.norm(v[i + 1] - v[i - 1]))
                if midpoint == "chord":
                    xm = 0.5 * (v[i - 1] + v[i + 1])
                else:
                    inc = v[i] - v[i - 1]
                    norm = np.linalg.norm(inc)
                    unit = inc / norm if norm > 0 else inc
                    xm = v[i - 1] + 0.5 * d1 * unit
                xd = v[i] - xm
                d2 = float(np.linalg.norm(xd))
                if d2 >= eps1 * d1 and d2 > 0.0:
                    v[i] = v[i] - eps2 * xd
        # drop nodes that smoothing made coincide with their predecessor
        keep = [0]
        for k in range(1, v.shape[0]):
            if np.linalg.norm(v[k] - v[keep[-1]]) > 0.0:
                keep.append(k)
        if keep[-1] != v.shape[0] - 1:
            keep[-1] = v.shape[0] - 1
        v = v[keep]
        if len(keep) < 2:
            raise ValueError("smoothing collapsed the trajectory to a single point")
        if self.phis_given:
            return TrajectoryStructure(v, self.phis[keep], origin=self.origin, phis_given=True)
        return TrajectoryStructure._with_tangent_phis(v, origin=self.origin)

    def smooth_taubin(self, lam: float = 0.5, mu: float = -0.53,
                      iterations: int = 5) -> TrajectoryStructure:
        """Smoothing that does not shrink a curved trajectory (not in the report).

        The smoothing of §3.5.3 moves every inner node towards the midpoint of its
        neighbours; on a curve that midpoint lies inside, so the curve shrinks (three passes
        with ε₂ = 0.5 pull the middle of a quarter circle of 170 mm radius, 3° between
        nodes, 0.47 mm inwards). Taubin's λ|μ smoothing (G. Taubin, "A signal processing
        approach to fair surface design", SIGGRAPH 1995) follows every such step (factor
        ``lam``, all nodes at once) by one with a negative factor ``mu`` (|μ| slightly
        above λ), which removes the noise but keeps the curve's size: the same quarter
        circle moves by 0.07 mm after five passes. Hand-written (a few lines of numpy; no
        library smooths polylines this way). The first and last node stay where they are;
        given orientations are kept, the others re-derived from the tangents.
        """
        for name, value in (("lam", lam), ("mu", mu)):
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) \
                    or not math.isfinite(float(value)):
                raise TypeError(f"{name} must be a finite float, got {value!r}")
        if not 0.0 < lam <= 1.0 or not -1.0 <= mu < -lam:
            raise ValueError(f"need 0 < lam <= 1 and -1 <= mu < -lam, got lam={lam}, mu={mu}")
        if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) \
                or iterations < 0:
            raise ValueError(f"iterations must be an int >= 0, got {iterations!r}")
        v = np.array(self.vectors, dtype=float)
        for _ in range(int(iterations)):
            for factor in (float(lam), float(mu)):
                midpoints = 0.5 * (v[:-2] + v[2:])
                v[1:-1] = v[1:-1] - factor * (v[1:-1] - midpoints)
        if np.any(np.linalg.norm(np.diff(v, axis=0), axis=1) == 0.0):
            raise ValueError("smoothing made two consecutive nodes coincide")
        if self.phis_given:
            return TrajectoryStructure(v, self.phis, origin=self.origin, phis_given=True)
        return TrajectoryStructure._with_tangent_phis(v, origin=self.origin)

    def smooth_spline(self, stops: np.ndarray | None = None) -> TrajectoryStructure:
        """Smoothing by a cubic smoothing spline per coordinate (not in the report).

        Each coordinate of the nodes is fitted, as a function of the stop number
        ``stops`` (default 0, 1, ..., m − 1; give the demonstration's stop numbers when some
        stops were left out), with :func:`scipy.interpolate.make_smoothing_spline`, its
        smoothness chosen by generalised cross-validation. Unlike the neighbour rules of
        §3.5.3 (and Taubin's λ|μ, :meth:`smooth_taubin`) it also smooths the first and last
        node, whose errors would otherwise stay: node 1 is the origin of every vector, so
        its error shifts the whole placed trajectory. A circle is kept (no shrinking). Given
        orientations are kept, the others re-derived from the tangents.
        """
        from scipy.interpolate import make_smoothing_spline

        m = len(self)
        if m < 5:
            raise ValueError(f"the smoothing spline needs at least 5 nodes, got {m}")
        t = np.arange(m, dtype=float) if stops is None else _as_array("stops", stops, "(m,)")
        if t.shape != (m,) or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise ValueError(f"stops must be {m} increasing finite numbers, got {stops!r}")
        v = np.asarray(self.origin) + np.asarray(self.vectors)
        fitted = np.column_stack([make_smoothing_spline(t, v[:, k])(t) for k in range(3)])
        if np.any(np.linalg.norm(np.diff(fitted, axis=0), axis=1) == 0.0):
            raise ValueError("smoothing made two consecutive nodes coincide")
        origin, vectors = fitted[0], fitted - fitted[0]
        if self.phis_given:
            return TrajectoryStructure(vectors, self.phis, origin=origin, phis_given=True)
        return TrajectoryStructure._with_tangent_phis(vectors, origin=origin)

    # ----------------------------------------------------------------- placing
    def placed(
        self, start: np.ndarray, phi_xy: float = 0.0, phi_xz: float = 0.0, phi_yz: float = 0.0
    ) -> np.ndarray:
        """Absolute node positions for a start point and orientation (§3.5.2, Fig. 20).

        Every node is translated by the start point and rotated about it:
        ``p_i = start + R · k_i.v`` with ``R = R_yz · R_xz · R_xy``
        (:func:`plane_rotation`).

        Parameters
        ----------
        start : (3,) array_like
            Starting position ``(x_s, y_s, z_s)`` (metres).
        phi_xy, phi_xz, phi_yz : float
            Rotation angles in the xy, xz and yz planes (radians).

        Returns
        -------
        (m, 3) ndarray
        """
        start = _vector3("start", start)
        R = plane_rotation(phi_xy, phi_xz, phi_yz)
        return start + self.vectors @ R.T

    def placed_plane(
        self, phi_xy: float = 0.0, phi_xz: float = 0.0, phi_yz: float = 0.0
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The orientation plane ``(R n, R e1, R e2)`` after the rotation of :meth:`placed`.

        A node orientation φ points along ``cos φ · R e1 + sin φ · R e2``
        (:func:`orientation_direction`).
        """
        R = plane_rotation(phi_xy, phi_xz, phi_yz)
        return R @ self.plane_normal, R @ self.plane_e1, R @ self.plane_e2

    # ----------------------------------------------------------------- persistence
    def to_dict(self) -> dict:
        """Payload for :func:`kiel_drake.store.save`: the three components of each node."""
        return {
            "vectors": np.array(self.vectors),
            "increments": np.array(self.increments),
            "directions": np.array(self.directions),
            "phis": np.array(self.phis),
            "origin": np.array(self.origin),
            "phis_given": bool(self.phis_given),
        }

    @classmethod
    def from_dict(cls, payload: dict) -> TrajectoryStructure:
        """Inverse of :meth:`to_dict`.

        Raises ValueError if a field is missing or the stored increments do not match the
        stored vectors.
        """
        if not isinstance(payload, dict):
            raise TypeError(f"payload must be a dict, got {type(payload).__name__}")
        missing = {"vectors", "phis"} - set(payload)
        if missing:
            raise ValueError(f"trajectory structure payload lacks {sorted(missing)}")
        structure = cls(
            payload["vectors"],
            payload["phis"],
            origin=payload.get("origin", np.zeros(3)),
            phis_given=bool(payload.get("phis_given", False)),
        )
        for key in ("increments", "directions"):
            if key in payload:
                stored = _as_array(key, payload[key], "(m, 3)")
                ours = getattr(structure, key)
                if stored.shape != ours.shape or not np.allclose(stored, ours, atol=1e-9):
                    raise ValueError(f"stored {key} do not match the stored vectors")
        return structure

    def save(self, path: str | os.PathLike) -> Path:
        """Write the structure atomically via :mod:`kiel_drake.store`."""
        return store.save(path, STORE_KIND, self.to_dict(), version=1)

    @classmethod
    def load(cls, path: str | os.PathLike) -> TrajectoryStructure:
        """Read a structure written by :meth:`save`.

        Checks every field (finite ``(m, 3)`` vectors with ``m >= 2``, ``vectors[0]`` zero,
        no repeated node, ``m`` finite angles, a finite origin, the stored increments and
        directions consistent with the vectors); raises :class:`~kiel_drake.store.StoreError`
        ``"<file>: field '<name>': <reason>"``.
        """
        record = store.Record(store.load(path, STORE_KIND, max_version=1), path)
        vectors = record.array("vectors", shape=(None, 3))
        m = vectors.shape[0]
        if m < 2:
            record.fail("vectors", f"a trajectory structure needs at least 2 nodes, got {m}")
        if np.abs(vectors[0]).max() > 1e-12 * max(1.0, float(np.abs(vectors).max())):
            record.fail("vectors", "the first row must be zero (vectors are relative to node 1)")
        if np.any(np.linalg.norm(np.diff(vectors, axis=0), axis=1) == 0.0):
            record.fail("vectors", "consecutive nodes coincide (every increment must be non-zero)")
        phis = record.array("phis", shape=(m,))
        origin = record.array("origin", shape=(3,), optional=True, default=np.zeros(3))
        phis_given = record.flag("phis_given", optional=True, default=False)
        try:
            structure = cls(vectors, phis, origin=origin, phis_given=phis_given)
        except ValueError as err:
            record.fail("vectors", str(err))
        for key in ("increments", "directions"):
            stored = record.array(key, shape=(m, 3), optional=True)
            if stored is not None and not np.allclose(stored, getattr(structure, key),
                                                      atol=1e-9):
                record.fail(key, "does not match the stored vectors")
        return structure


# --------------------------------------------------------------------------- attraction
class Attraction(NamedTuple):
    """Result of :func:`attract`.

    Attributes
    ----------
    target_index : int
        Index (0-based) of the attracting node ``k_i``.
    target_position : (3,) ndarray
        Its absolute position.
    phi : float
        Orientation φ' in [0, 2π) interpolated between ``k_{i−1}.φ`` and ``k_i.φ``.
    done : bool
        True once the plane of the last node is reached or passed.
    """

    target_index: int
    target_position: np.ndarray
    phi: float
    done: bool


def _check_attractor_inputs(
    nodes_abs: object, phis: object, tolerance: object
) -> tuple[np.ndarray, np.ndarray, float]:
    nodes = _points3("nodes_abs", nodes_abs)
    if nodes.shape[0] < 2:
        raise ValueError(f"attraction needs at least 2 nodes, got {nodes.shape[0]}")
    ph = _as_array("phis", phis, "(m,)")
    if ph.shape != (nodes.shape[0],):
        raise ValueError(f"phis must have shape ({nodes.shape[0]},), got shape {ph.shape}")
    if not np.all(np.isfinite(ph)):
        raise ValueError("phis contains NaN or infinite values")
    if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float, np.floating)):
        raise TypeError(f"tolerance must be a float (metres), got {type(tolerance).__name__}")
    if not float(tolerance) >= 0.0:
        raise ValueError(f"tolerance must be >= 0, got {tolerance}")
    return nodes, ph, float(tolerance)


def _plane_distance(nodes: np.ndarray, i: int, p: np.ndarray) -> float:
    """Signed distance of p to node i's plane (normal d_{i−1}), the s test of Fig. 21."""
    d = nodes[i] - nodes[i - 1]
    norm = float(np.linalg.norm(d))
    if norm == 0.0:
        return 0.0
    return float((p - nodes[i]) @ d) / norm


def _interpolate_phi(nodes: np.ndarray, phis: np.ndarray, i: int, p: np.ndarray) -> float:
    dist_v = float(np.linalg.norm(p - nodes[i - 1]))  # to the preceding node
    dist_a = float(np.linalg.norm(p - nodes[i]))  # to the attracting node
    total = dist_a + dist_v
    w = 1.0 if total == 0.0 else dist_v / total
    # φ' = (dist_a φ_{i−1} + dist_v φ_i)/(dist_a + dist_v), on the circle
    delta = math.remainder(float(phis[i] - phis[i - 1]), _TWO_PI)
    return float(np.mod(phis[i - 1] + w * delta, _TWO_PI))


def attract(
    nodes_abs: np.ndarray,
    phis: np.ndarray,
    current_index: int,
    position: np.ndarray,
    *,
    tolerance: float = 1e-3,
) -> Attraction:
    """Node-by-node attraction with the plane-passing test (§3.5.2, Fig. 21–22).

    Starting with the current attractor ``k_i``, the plane through ``k_i.v`` with normal
    ``k_{i−1}.d`` is tested: ``s = (p − k_i.v) · k_{i−1}.d``; s < 0 not yet reached,
    s = 0 reached, s > 0 passed. While the plane is reached or passed (signed distance
    ``≥ −tolerance``) the next node becomes the attractor, so several nodes can be passed
    in one call. The test does not require the node itself to be reached: a gripper held
    off a node (Fig. 22b, an obstacle there) hands over to the next node as soon as it has
    crossed that node's plane, and the next node draws it back to the trajectory.

    The orientation is the distance-weighted mean
    ``φ' = (dist_a · k_{i−1}.φ + dist_v · k_i.φ) / (dist_a + dist_v)`` with
    ``dist_v = ‖p − k_{i−1}.v‖`` and ``dist_a = ‖p − k_i.v‖``, evaluated on the circle
    (the shorter way from ``k_{i−1}.φ`` to ``k_i.φ``).

    Parameters
    ----------
    nodes_abs : (m, 3) array_like
        Absolute node positions (:meth:`TrajectoryStructure.placed`), m ≥ 2.
    phis : (m,) array_like
        Node orientations (radians).
    current_index : int
        The current attractor, 1 ≤ current_index ≤ m − 1 (1 at the start: "the second node
        works as an attractor").
    position : (3,) array_like
        Current position ``(x_p, y_p, z_p)`` of the fingers.
    tolerance : float, optional
        Distance (metres) before a plane at which it counts as reached.

    Returns
    -------
    Attraction
        ``(target_index, target_position, phi, done)``; ``done`` when the last node's plane
        is reached (the target then stays the last node).
    """
    nodes, ph, tol = _check_attractor_inputs(nodes_abs, phis, tolerance)
    m = nodes.shape[0]
    if isinstance(current_index, bool) or not isinstance(current_index, (int, np.integer)):
        raise TypeError(f"current_index must be an int, got {type(current_index).__name__}")
    if not 1 <= int(current_index) <= m - 1:
        raise ValueError(f"current_index must lie in [1, {m - 1}], got {current_index}")
    p = _vector3("position", position)
    i = int(current_index)
    done = False
    while _plane_distance(nodes, i, p) >= -tol:
        if i == m - 1:
            done = True
            break
        i += 1
    return Attraction(i, nodes[i].copy(), _interpolate_phi(nodes, ph, i, p), done)


class AttractorState:
    """Stateful wrapper of :func:`attract` for a closed loop (§3.5.2).

    Holds the placed nodes, their orientations and the current attractor index. Each
    :meth:`update` call advances the index by the plane test and returns the
    :class:`Attraction`. Once done it stays done.

    Optionally (``stall_updates`` set; not in the report) a node whose plane the gripper
    has not come closer to by at least ``min_progress`` metres within ``stall_updates``
    consecutive updates is given up and the next node takes over. This covers a gripper
    held off straight in front of a node (e.g. by an obstacle centred on it), where it can
    never cross that node's plane.

    Parameters
    ----------
    nodes_abs : (m, 3) array_like
        Absolute node positions.
    phis : (m,) array_like
        Node orientations.
    tolerance : float, optional
        As in :func:`attract`.
    stall_updates : int or None, optional
        Give up a node after this many updates without progress (None: never).
    min_progress : float, optional
        Progress (metres of signed plane distance) that resets the stall counter.
    """

    def __init__(
        self,
        nodes_abs: np.ndarray,
        phis: np.ndarray,
        *,
        tolerance: float = 1e-3,
        stall_updates: int | None = None,
        min_progress: float = 1e-4,
    ) -> None:
        nodes, ph, tol = _check_attractor_inputs(nodes_abs, phis, tolerance)
        if stall_updates is not None:
            if isinstance(stall_updates, bool) or not isinstance(stall_updates, (int, np.integer)):
                raise TypeError(f"stall_updates must be an int or None, got {stall_updates!r}")
            if stall_updates < 1:
                raise ValueError(f"stall_updates must be >= 1, got {stall_updates}")
        if not isinstance(min_progress, (int, float)) or not min_progress >= 0:
            raise ValueError(f"min_progress must be a float >= 0, got {min_progress!r}")
        self.nodes = nodes
        self.phis = ph
        self.tolerance = tol
        self.stall_updates = stall_updates
        self.min_progress = float(min_progress)
        self.index = 1
        self.done = False
        self.skipped: list[int] = []
        self._best = -math.inf
        self._stalled = 0

    @classmethod
    def from_structure(
        cls,
        structure: TrajectoryStructure,
        start: np.ndarray,
        phi_xy: float = 0.0,
        phi_xz: float = 0.0,
        phi_yz: float = 0.0,
        **kwargs: object,
    ) -> AttractorState:
        """Place ``structure`` (:meth:`TrajectoryStructure.placed`) and wrap it."""
        if not isinstance(structure, TrajectoryStructure):
            raise TypeError(
                f"structure must be a TrajectoryStructure, got {type(structure).__name__}"
            )
        nodes = structure.placed(start, phi_xy, phi_xz, phi_yz)
        return cls(nodes, structure.phis, **kwargs)  # type: ignore[arg-type]

    def reset(self) -> None:
        """Start again with the second node as attractor."""
        self.index = 1
        self.done = False
        self.skipped = []
        self._best = -math.inf
        self._stalled = 0

    def update(self, position: np.ndarray) -> Attraction:
        """Advance by the plane test for the current position and return the attraction."""
        p = _vector3("position", position)
        if self.done:
            m = self.nodes.shape[0] - 1
            return Attraction(
                m, self.nodes[m].copy(), _interpolate_phi(self.nodes, self.phis, m, p), True
            )
        previous = self.index
        result = attract(self.nodes, self.phis, self.index, p, tolerance=self.tolerance)
        if result.target_index != previous or result.done:
            self._best, self._stalled = -math.inf, 0
        elif self.stall_updates is not None:
            s = _plane_distance(self.nodes, self.index, p)
            if s > self._best + self.min_progress:
                self._best, self._stalled = s, 0
            else:
                self._stalled += 1
                if self._stalled >= self.stall_updates:
                    self.skipped.append(self.index)
                    self._best, self._stalled = -math.inf, 0
                    if self.index == self.nodes.shape[0] - 1:
                        result = result._replace(done=True)
                    else:
                        nxt = self.index + 1
                        result = attract(
                            self.nodes, self.phis, nxt, p, tolerance=self.tolerance
                        )
        self.index = result.target_index
        self.done = result.done
        return result
