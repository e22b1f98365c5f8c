"""Stereo calibration and reconstruction of the gripper reference point (report §3.4).

Implements, for each camera ``i = 1, 2``, the projection of §3.4

    (x_i, y_i, 1)ᵀ · δ_i = P_i · (x_w, y_w, z_w, 1)ᵀ,

the estimation of the 3×4 matrices ``P_i`` from pairs of 3-D points and image points
(the technique of the report's reference [21]: the direct linear transformation, here in
its Hartley-normalised form), and the reconstruction ``calib: 4D → 3D`` of §3.4: both
projections stacked into the overdetermined linear system ``b = P a`` in the five
unknowns ``a = (x_w, y_w, z_w, δ_1, δ_2)``, solved with the pseudo-inverse
``a = (PᵀP)⁻¹ Pᵀ b``.

What is hand-written and why: OpenCV has ``cv2.triangulatePoints`` (homogeneous DLT) and
``cv2.calibrateCamera`` (planar targets, full intrinsic model), but neither the report's
5-unknown pseudo-inverse reconstruction nor a plain normalised DLT for a general 3-D point
cloud (the robot-held reference point of §3.4), so both are written here over
``numpy.linalg``. OpenCV serves the tests as an independent reference.

Persistence of a calibration goes through :mod:`kiel_drake.store` (kind
``"stereo_calibration"``), see :class:`StereoCalibration`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kiel_drake import store

__all__ = [
    "calibrate_dlt",
    "project",
    "reprojection_error",
    "triangulate",
    "StereoCalibration",
    "STORE_KIND",
]

STORE_KIND = "stereo_calibration"

#: fewest point pairs the DLT accepts (11 unknowns, 2 equations a point → 6 points)
MIN_POINTS = 6


# --------------------------------------------------------------------------- helpers
def _as_points(name: str, value: object, dim: int) -> np.ndarray:
    """Return ``value`` as a finite float (N, dim) array or raise naming ``name``."""
    if isinstance(value, (str, bytes)) or value is None:
        raise TypeError(f"{name} must be an array of shape (N, {dim}), got {type(value).__name__}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(
            f"{name} must be a numeric array of shape (N, {dim}), got {type(value).__name__}"
        ) from None
    if arr.ndim == 1 and arr.shape[0] == dim:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise ValueError(f"{name} must have shape (N, {dim}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return arr


def _as_camera(name: str, value: object) -> np.ndarray:
    """Return ``value`` as a finite float (3, 4) projection matrix or raise."""
    if value is None or isinstance(value, (str, bytes)):
        raise TypeError(f"{name} must be a (3, 4) projection matrix, got {type(value).__name__}")
    try:
        P = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(
            f"{name} must be a numeric (3, 4) projection matrix, got {type(value).__name__}"
        ) from None
    if P.shape != (3, 4):
        raise ValueError(f"{name} must have shape (3, 4), got shape {P.shape}")
    if not np.all(np.isfinite(P)):
        raise ValueError(f"{name} contains NaN or infinite values")
    if np.linalg.norm(P[2, :3]) == 0.0:
        raise ValueError(f"{name} is not a projection matrix: its third row P[2, :3] is zero")
    return P


def _normalising_transform(points: np.ndarray) -> np.ndarray:
    """Hartley's similarity: centroid to the origin, mean distance √dim (homogeneous)."""
    dim = points.shape[1]
    centroid = points.mean(axis=0)
    mean_dist = np.mean(np.linalg.norm(points - centroid, axis=1))
    scale = np.sqrt(dim) / mean_dist
    T = np.eye(dim + 1)
    T[:dim, :dim] *= scale
    T[:dim, dim] = -scale * centroid
    return T


def _normalise_camera(P: np.ndarray, world: np.ndarray | None = None) -> np.ndarray:
    """Scale ``P`` so that ‖P[2, :3]‖ = 1 and the given points have positive depth δ."""
    P = P / np.linalg.norm(P[2, :3])
    if world is not None:
        depth = world @ P[2, :3] + P[2, 3]
        if np.mean(depth) < 0:
            P = -P
    return P


def _camera_problem(P: np.ndarray) -> str | None:
    """Why the finite (3, 4) array ``P`` is not a projection matrix, or None."""
    if np.linalg.norm(P[2, :3]) == 0.0:
        return "is not a projection matrix: its third row P[2, :3] is zero"
    singular = np.linalg.svd(P, compute_uv=False)
    if not singular[-1] > 1e-12 * singular[0]:
        return "is not a projection matrix: its rank is below 3"
    return None


def _camera_centre(P: np.ndarray) -> np.ndarray:
    """Homogeneous unit 4-vector C with P C = 0 (the camera centre)."""
    return np.linalg.svd(P)[2][-1]


#: Camera centres whose homogeneous unit vectors differ by less than this (the angle between
#: them, in radians) count as one centre: a stereo pair without a baseline.
BASELINE_TOL = 1e-9


def _baseline(P1: np.ndarray, P2: np.ndarray) -> float | None:
    """Distance between the two camera centres, ``inf`` if one is at infinity, or None when
    the centres coincide (zero baseline: nothing can be triangulated)."""
    c1, c2 = _camera_centre(P1), _camera_centre(P2)
    # chord between the unit vectors (either sign): the angle between them, for small ones
    chord = min(np.linalg.norm(c1 - c2), np.linalg.norm(c1 + c2))
    if chord < BASELINE_TOL:
        return None
    if abs(c1[3]) < 1e-12 or abs(c2[3]) < 1e-12:
        return float("inf")
    return float(np.linalg.norm(c1[:3] / c1[3] - c2[:3] / c2[3]))


# --------------------------------------------------------------------------- DLT
def calibrate_dlt(
    world_points: np.ndarray, image_points: np.ndarray, *, degeneracy_tol: float = 1e-4
) -> np.ndarray:
    """Estimate a camera's 3×4 projection matrix P from 3-D/2-D point pairs (§3.4).

    Solves the projection equation of §3.4, ``(x, y, 1)ᵀ δ = P (x_w, y_w, z_w, 1)ᵀ``, for
    the twelve entries of P by linear least squares: each pair gives the two rows
    ``[Xᵀ, 0, −x Xᵀ]`` and ``[0, Xᵀ, −y Xᵀ]`` of ``A p = 0``; p is the right singular
    vector of A for its smallest singular value. Both point sets are first normalised
    (Hartley: centroid to the origin, mean distance √3 resp. √2), and P is
    de-normalised afterwards.

    Parameters
    ----------
    world_points : (N, 3) array_like
        3-D points (metres), e.g. the gripper reference point in robot coordinates.
    image_points : (N, 2) array_like
        Their images ``(u, v)`` in pixels. ``N >= 6``.
    degeneracy_tol : float, optional
        Relative tolerance of the degeneracy tests (singular values of the centred,
        normalised 3-D points, and the gap between the two smallest singular values
        of the normalised DLT matrix).

    Returns
    -------
    P : (3, 4) ndarray
        Projection matrix, scaled so that ``‖P[2, :3]‖ = 1`` and the calibration points
        lie in front of the camera (δ > 0, δ is then the depth along the optical axis).

    Raises
    ------
    ValueError
        Fewer than 6 pairs, mismatched counts, non-finite values, or a degenerate
        configuration (all points coincident, collinear or coplanar in 3-D, or image
        points that leave P undetermined).
    TypeError
        Non-numeric input.
    """
    world = _as_points("world_points", world_points, 3)
    image = _as_points("image_points", image_points, 2)
    if world.shape[0] != image.shape[0]:
        raise ValueError(
            f"world_points and image_points must have the same number of rows, got "
            f"{world.shape[0]} and {image.shape[0]}"
        )
    n = world.shape[0]
    if n < MIN_POINTS:
        raise ValueError(f"calibrate_dlt needs at least {MIN_POINTS} point pairs, got {n}")
    if not isinstance(degeneracy_tol, (int, float)) or not 0 < degeneracy_tol < 1:
        raise ValueError(f"degeneracy_tol must be a float in (0, 1), got {degeneracy_tol!r}")

    centred = world - world.mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False)
    if sv[0] <= 1e-12 * max(1.0, float(np.abs(world).max())):
        raise ValueError("world_points are degenerate: all points coincide")
    if sv[1] <= degeneracy_tol * sv[0]:
        raise ValueError("world_points are degenerate: all points are collinear")
    if sv[2] <= degeneracy_tol * sv[0]:
        raise ValueError(
            "world_points are degenerate: all points are coplanar (a planar target does not "
            "determine P by the DLT; use points spread in depth)"
        )
    image_spread = np.linalg.svd(image - image.mean(axis=0), compute_uv=False)
    if image_spread[0] <= 1e-12 * max(1.0, float(np.abs(image).max())):
        raise ValueError("image_points are degenerate: all points coincide")

    T3 = _normalising_transform(world)
    T2 = _normalising_transform(image)
    Xn = (T3 @ np.c_[world, np.ones(n)].T).T  # (N, 4)
    xn = (T2 @ np.c_[image, np.ones(n)].T).T  # (N, 3)
    A = np.zeros((2 * n, 12))
    A[0::2, 0:4] = Xn
    A[0::2, 8:12] = -xn[:, [0]] * Xn
    A[1::2, 4:8] = Xn
    A[1::2, 8:12] = -xn[:, [1]] * Xn
    _, s, vt = np.linalg.svd(A)
    # A has 12 columns; with 2N >= 12 rows there are 12 singular values.
    if s[-2] <= degeneracy_tol * s[0]:
        raise ValueError(
            "the point pairs do not determine P (the DLT system has a null space of "
            "dimension > 1): the configuration is degenerate"
        )
    Pn = vt[-1].reshape(3, 4)
    P = np.linalg.inv(T2) @ Pn @ T3
    if np.linalg.norm(P[2, :3]) <= 1e-12 * np.linalg.norm(P):
        raise ValueError("the estimated P has no finite camera (P[2, :3] ≈ 0): degenerate data")
    return _normalise_camera(P, world)


def project(P: np.ndarray, world_points: np.ndarray) -> np.ndarray:
    """Image points ``(u, v)`` of 3-D points: the projection equation of §3.4.

    Parameters
    ----------
    P : (3, 4) array_like
        Projection matrix.
    world_points : (N, 3) array_like
        3-D points.

    Returns
    -------
    (N, 2) ndarray
        ``(x_i, y_i)`` with ``(x_i, y_i, 1)ᵀ δ = P (x_w, 1)ᵀ``. Points with δ = 0 (on the
        camera's focal plane) give ``inf``.
    """
    P = _as_camera("P", P)
    world = _as_points("world_points", world_points, 3)
    h = world @ P[:, :3].T + P[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = h[:, :2] / h[:, 2:3]
    uv[~np.isfinite(uv)] = np.inf
    return uv


def reprojection_error(P: np.ndarray, world: np.ndarray, image: np.ndarray) -> np.ndarray:
    """Per-point reprojection error in pixels, ``‖project(P, X) − x‖`` (§3.4).

    Parameters
    ----------
    P : (3, 4) array_like
        Projection matrix.
    world : (N, 3) array_like
        3-D points.
    image : (N, 2) array_like
        Measured image points ``(u, v)``.

    Returns
    -------
    (N,) ndarray
        Euclidean image distances in pixels (``inf`` for points on the focal plane).
    """
    world = _as_points("world", world, 3)
    image = _as_points("image", image, 2)
    if world.shape[0] != image.shape[0]:
        raise ValueError(
            f"world and image must have the same number of rows, got {world.shape[0]} and "
            f"{image.shape[0]}"
        )
    uv = project(P, world)
    with np.errstate(invalid="ignore"):
        err = np.linalg.norm(uv - image, axis=1)
    err[~np.isfinite(err)] = np.inf
    return err


# --------------------------------------------------------------------------- reconstruction
def triangulate(
    P1: np.ndarray,
    P2: np.ndarray,
    x1: np.ndarray,
    x2: np.ndarray,
    *,
    return_depths: bool = False,
    rank_tol: float = 1e-10,
    undetermined: str = "raise",
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Reconstruct 3-D points from stereo image points by the pseudo-inverse of §3.4.

    For every stereo point ``(x_1, y_1, x_2, y_2)`` the two projection equations are
    stacked into the overdetermined system ``b = P a`` (6 equations) in the 5 unknowns
    ``a = (x_w, y_w, z_w, δ_1, δ_2)``::

        [ P1[:, :3]  −(x1, y1, 1)ᵀ      0       ]       [ −P1[:, 3] ]
        [ P2[:, :3]       0        −(x2, y2, 1)ᵀ ] a  =  [ −P2[:, 3] ]

    and solved as ``a = (PᵀP)⁻¹ Pᵀ b``. The pseudo-inverse is evaluated through the SVD
    (the solution ``np.linalg.lstsq`` returns), batched over all N points because
    ``np.linalg.lstsq`` does not take stacks of matrices.

    Each camera matrix is first scaled to ``‖P[2, :3]‖ = 1`` (P is only defined up to
    scale; without this the weighting between the two cameras in the least-squares
    solution would depend on that arbitrary scale). δ is then the depth along each
    optical axis.

    Parameters
    ----------
    P1, P2 : (3, 4) array_like
        Projection matrices of camera 1 and camera 2.
    x1, x2 : (N, 2) array_like
        Corresponding image points ``(u, v)`` in camera 1 and camera 2.
    return_depths : bool, optional
        Also return the scale factors ``(δ_1, δ_2)``: depths along the optical axes,
        positive in front of a camera whose P has the sign :func:`calibrate_dlt` gives
        (P is only defined up to scale, so a negated P flips the sign of its δ).
    rank_tol : float, optional
        A point whose 6×5 system has ``s_min / s_max < rank_tol`` is undetermined: its two
        rays are parallel (a point at infinity, or on the line through both centres).
    undetermined : {"raise", "nan"}, optional
        What to do with undetermined points: raise ValueError (default), or return them
        as NaN rows (for a caller that skips them, e.g. a tracking loop).

    Returns
    -------
    X : (N, 3) ndarray
        World points (NaN rows for undetermined points with ``undetermined="nan"``).
    deltas : (N, 2) ndarray
        Only with ``return_depths=True``.

    Raises
    ------
    ValueError
        Non-finite or malformed input; a degenerate camera pair (P1 or P2 of rank < 3, or
        both with the same centre: zero baseline, every ray pair meets only at the centre);
        undetermined points with ``undetermined="raise"``.
    """
    if undetermined not in ("raise", "nan"):
        raise ValueError(f"undetermined must be 'raise' or 'nan', got {undetermined!r}")
    P1 = _normalise_camera(_as_camera("P1", P1))
    P2 = _normalise_camera(_as_camera("P2", P2))
    for name, P in (("P1", P1), ("P2", P2)):
        problem = _camera_problem(P)
        if problem:
            raise ValueError(f"{name} {problem}")
    if _baseline(P1, P2) is None:
        raise ValueError("P1 and P2 have the same camera centre (zero baseline): stereo "
                         "points cannot be triangulated")
    x1 = _as_points("x1", x1, 2)
    x2 = _as_points("x2", x2, 2)
    if x1.shape[0] != x2.shape[0]:
        raise ValueError(
            f"x1 and x2 must have the same number of rows, got {x1.shape[0]} and {x2.shape[0]}"
        )
    n = x1.shape[0]
    if n == 0:
        empty = np.zeros((0, 3))
        return (empty, np.zeros((0, 2))) if return_depths else empty
    M = np.zeros((n, 6, 5))
    M[:, 0:3, 0:3] = P1[:, :3]
    M[:, 3:6, 0:3] = P2[:, :3]
    M[:, 0:2, 3] = -x1
    M[:, 2, 3] = -1.0
    M[:, 3:5, 4] = -x2
    M[:, 5, 4] = -1.0
    b = np.concatenate([-P1[:, 3], -P2[:, 3]])
    u, s, vt = np.linalg.svd(M, full_matrices=False)  # (n,6,5), (n,5), (n,5,5)
    ok = s[:, -1] > rank_tol * s[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        coeff = np.einsum("nij,i->nj", u, b) / s  # Uᵀ b / s
    a = np.einsum("nji,nj->ni", vt, coeff)  # V (Uᵀ b / s)
    if not np.all(ok) and undetermined == "raise":
        bad = np.flatnonzero(~ok)
        raise ValueError(
            f"x1, x2: {bad.size} of {n} point pair(s) give parallel rays (first: row "
            f"{bad[0]}), their 3-D points are undetermined (pass undetermined='nan' to get "
            "NaN rows instead)"
        )
    a[~ok] = np.nan
    X = a[:, :3]
    if return_depths:
        return X, a[:, 3:5]
    return X


# --------------------------------------------------------------------------- persistence
@dataclass(frozen=True)
class StereoCalibration:
    """The calibration of the stereo camera system of §3.4: ``calib: 4D → 3D``.

    Attributes
    ----------
    P1, P2 : (3, 4) ndarray
        Projection matrices of camera 1 (left) and camera 2 (right).
    reprojection_rms : float
        RMS reprojection error in pixels over both cameras' calibration points.
    """

    P1: np.ndarray
    P2: np.ndarray
    reprojection_rms: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "P1", _as_camera("P1", self.P1).copy())
        object.__setattr__(self, "P2", _as_camera("P2", self.P2).copy())
        for name in ("P1", "P2"):
            problem = _camera_problem(getattr(self, name))
            if problem:
                raise ValueError(f"{name} {problem}")
        if _baseline(self.P1, self.P2) is None:
            raise ValueError("P1 and P2 have the same camera centre (zero baseline)")
        rms = self.reprojection_rms
        if isinstance(rms, bool) or not isinstance(rms, (int, float, np.floating, np.integer)):
            raise TypeError(f"reprojection_rms must be a float, got {type(rms).__name__}")
        rms = float(rms)
        if not np.isfinite(rms) or rms < 0:
            raise ValueError(f"reprojection_rms must be finite and >= 0, got {rms}")
        object.__setattr__(self, "reprojection_rms", rms)

    @classmethod
    def from_correspondences(
        cls, world_points: np.ndarray, image_points_1: np.ndarray, image_points_2: np.ndarray
    ) -> StereoCalibration:
        """Calibrate both cameras with :func:`calibrate_dlt` from 3-D/4-D pairs (§3.4).

        Parameters
        ----------
        world_points : (N, 3) array_like
            Reference-point positions in robot coordinates.
        image_points_1, image_points_2 : (N, 2) array_like
            The reference point detected in camera 1 and camera 2.
        """
        P1 = calibrate_dlt(world_points, image_points_1)
        P2 = calibrate_dlt(world_points, image_points_2)
        e1 = reprojection_error(P1, world_points, image_points_1)
        e2 = reprojection_error(P2, world_points, image_points_2)
        rms = float(np.sqrt(np.mean(np.concatenate([e1, e2]) ** 2)))
        return cls(P1, P2, rms)

    def triangulate(self, x1: np.ndarray, x2: np.ndarray, *,
                    undetermined: str = "raise") -> np.ndarray:
        """3-D points of stereo image points, :func:`triangulate` with this calibration."""
        return triangulate(self.P1, self.P2, x1, x2, undetermined=undetermined)

    def to_dict(self) -> dict:
        """Payload for :func:`kiel_drake.store.save`."""
        return {"P1": self.P1, "P2": self.P2, "reprojection_rms": self.reprojection_rms}

    @classmethod
    def from_dict(cls, payload: dict) -> StereoCalibration:
        """Inverse of :meth:`to_dict`; raises ValueError on a malformed payload."""
        if not isinstance(payload, dict):
            raise TypeError(f"payload must be a dict, got {type(payload).__name__}")
        missing = {"P1", "P2", "reprojection_rms"} - set(payload)
        if missing:
            raise ValueError(f"stereo calibration payload lacks {sorted(missing)}")
        return cls(payload["P1"], payload["P2"], payload["reprojection_rms"])

    def save(self, path: str | os.PathLike) -> Path:
        """Write this calibration atomically via :mod:`kiel_drake.store`."""
        return store.save(path, STORE_KIND, self.to_dict(), version=1)

    @classmethod
    def load(cls, path: str | os.PathLike) -> StereoCalibration:
        """Read a calibration written by :meth:`save`.

        Checks both matrices (finite 3×4, rank 3, a finite camera: ``P[2, :3]`` not zero),
        that their camera centres differ (a stereo pair needs a baseline) and that the
        residual is finite and >= 0; raises :class:`~kiel_drake.store.StoreError`
        ``"<file>: field '<name>': <reason>"``.
        """
        record = store.Record(store.load(path, STORE_KIND, max_version=1), path)
        P1 = record.array("P1", shape=(3, 4))
        P2 = record.array("P2", shape=(3, 4))
        for name, P in (("P1", P1), ("P2", P2)):
            problem = _camera_problem(P)
            if problem:
                record.fail(name, problem)
        if _baseline(P1, P2) is None:
            record.fail("P2", "has the same camera centre as P1 (no stereo baseline)")
        rms = record.number("reprojection_rms", minimum=0.0)
        return cls(P1, P2, rms)
