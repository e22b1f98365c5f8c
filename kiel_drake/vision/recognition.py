"""Model-based recognition of flat objects (report §1.4.1–1.4.3, eq. 2–6).

Implements §1.4.3 of Kiel report 9901: an object model is the turning function of the
object's contour polygon, its normalised area ``F_A`` (circularity) and its size, the area
``F_O`` and contour length ``l_O``, taken from an image of the object lying alone (the
"modelling phase" of §1.4.1). Recognition compares every image object with every model:

1. pre-selection by circularity: only models with ``|F_A − F_A^model| ≤ tol · F_A^model``
   are compared further (a necessary, not sufficient, criterion: mirror images have equal
   ``F_A``);
2. the object metric of eq. 6,
   ``d_O = sqrt(d2(A_1, A_2)² + [ω (|F_1/F_2 − 1| + |F_2/F_1 − 1|)]²)``, with ``d2`` the
   turning-function metric of eq. 2 (:func:`kiel_drake.vision.turning.turning_distance`);
3. acceptance of the best model when ``d_O`` is below a threshold; otherwise the object is
   unknown (a distractor, §1.4.1).

The best rotation of the turning-function match (the "side effect" noted in §1.4.2) and the
centres of area give the object's pose relative to the model. Beyond the report, that
rotation is then refined by aligning the dense sub-pixel boundaries of model and object
(:func:`refine_rotation`), because the turning-function angle inherits the small
differences between two polygon approximations of the same outline (about 0.5° mean on
the benchmark, 0.04° after refinement).

Hand-written: the pre-selection, eq. 6, the acceptance rule and the rotation refinement
(no library has them; SciPy's k-d tree finds the closest points); the metric itself lives
in :mod:`kiel_drake.vision.turning`.

Conventions
-----------
* Rotations are radians, **counter-clockwise as the image is displayed** (i.e. in the y-up
  frame ``(u, −v)``; clockwise in raw ``(u, v)`` arithmetic), wrapped to ``(−π, π]``. A
  recognised object's ``rotation`` is the angle that turns the model, as it lay in its
  model image, into the object's orientation.
* Positions are image points ``(u, v)`` in px; ``translation`` is the object's centre of
  area minus the model's; ``scale`` is ``sqrt(F_O / F_O^model)``. Together
  :meth:`Recognition.model_to_image` maps model image points onto the object.
* Defaults ``omega = 0.1``, ``threshold = 0.25``: a scale change of ±20 % (area ratio
  1.44) adds only 0.075 to ``d_O``, so shape decides; ``scale_invariant=True`` drops the
  area term altogether. Measured on the synthetic benchmark (1.2 px/mm), the same object
  seen in two images is at d2 ≤ 0.19; the closest distractor (a disc against the hexagonal
  nut) at d2 ≥ 0.38 (0.30 between the exact outlines), a scalene triangle and its mirror
  image at d2 ≈ 0.42.
* Objects that touch the image border (``whole`` False) are reported unmatched unless
  ``skip_partial=False``.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from kiel_drake import store
from kiel_drake.vision.contours import FlatObject
from kiel_drake.vision.turning import TurningFunction, turning_distance, turning_function

__all__ = [
    "ObjectModel",
    "ModelLibrary",
    "Recognition",
    "model_from_object",
    "area_term",
    "object_distance",
    "recognise",
    "refine_rotation",
    "DEFAULT_OMEGA",
    "DEFAULT_THRESHOLD",
    "DEFAULT_CIRCULARITY_TOLERANCE",
]

DEFAULT_OMEGA = 0.1
DEFAULT_THRESHOLD = 0.25
DEFAULT_CIRCULARITY_TOLERANCE = 0.2
LIBRARY_KIND = "model_library"
LIBRARY_VERSION = 1


@dataclass(frozen=True, eq=False)
class ObjectModel:
    """Model of a flat object (report §1.4.3).

    Attributes
    ----------
    name : str
        Object name.
    turning : TurningFunction
        Turning function of :attr:`polygon` taken in the y-up frame ``(u, −v)``.
    normalised_area : float
        ``F_A = F_O / l_O²``.
    area : float
        ``F_O`` in px² (model image).
    length : float
        ``l_O`` in px (model image).
    centroid : numpy.ndarray
        ``(2,)`` centre of area ``(u, v)`` in the model image (the reference position).
    polygon : numpy.ndarray
        ``(N, 2)`` polygon ``(u, v)`` in the model image (the reference orientation:
        rotation 0).
    boundary : numpy.ndarray
        ``(M, 2)`` dense sub-pixel boundary ``(u, v)`` in the model image (used to refine
        the rotation of a recognised object).
    """

    name: str
    turning: TurningFunction
    normalised_area: float
    area: float
    length: float
    centroid: np.ndarray
    polygon: np.ndarray
    boundary: np.ndarray


def _check_name(name: Any) -> str:
    if not isinstance(name, str) or not name:
        raise TypeError(f"name: expected a non-empty str, got {name!r}")
    return name


def _model(
    name: str,
    polygon: np.ndarray,
    area: float,
    centroid: np.ndarray,
    boundary: np.ndarray | None = None,
) -> ObjectModel:
    poly = np.asarray(polygon, dtype=float)
    bnd = poly if boundary is None else np.asarray(boundary, dtype=float)
    if bnd.ndim != 2 or bnd.shape[1] != 2 or not np.all(np.isfinite(bnd)):
        raise ValueError(f"boundary: expected a finite (M, 2) array, got shape {bnd.shape}")
    tf = turning_function(poly * np.array([1.0, -1.0]))
    length = tf.perimeter
    return ObjectModel(
        name=name,
        turning=tf,
        normalised_area=float(area) / (length * length),
        area=float(area),
        length=float(length),
        centroid=np.asarray(centroid, dtype=float).reshape(2),
        polygon=poly,
        boundary=bnd,
    )


def model_from_object(name: str, obj: FlatObject) -> ObjectModel:
    """Build an object model (§1.4.3) from an image object seen alone (modelling phase).

    Parameters
    ----------
    name : str
        Model name.
    obj : FlatObject
        The object, as extracted by :func:`kiel_drake.vision.contours.extract_objects`;
        it must be whole (not touching the image border) and have a valid simple polygon.

    Returns
    -------
    ObjectModel

    Raises
    ------
    TypeError
        ``obj`` is not a FlatObject or ``name`` not a string.
    ValueError
        The object touches the border or its polygon is degenerate.
    """
    name = _check_name(name)
    if not isinstance(obj, FlatObject):
        raise TypeError(f"obj: expected a FlatObject, got {type(obj).__name__}")
    if not obj.whole:
        raise ValueError(f"model '{name}': the object touches the image border; a model "
                         "needs the whole object in view")
    try:
        return _model(name, obj.polygon, obj.area, obj.centroid, obj.boundary)
    except ValueError as err:
        raise ValueError(f"model '{name}': unusable contour ({err})") from None


def area_term(area_1: float, area_2: float, omega: float) -> float:
    """Size term of eq. 6: ``ω (|F_1/F_2 − 1| + |F_2/F_1 − 1|)``.

    Parameters
    ----------
    area_1, area_2 : float
        Areas ``F_O1``, ``F_O2`` (> 0).
    omega : float
        Weight ``ω ≥ 0``.

    Returns
    -------
    float
    """
    a1 = _positive(area_1, "area_1")
    a2 = _positive(area_2, "area_2")
    omega = _nonnegative(omega, "omega")
    return omega * (abs(a1 / a2 - 1.0) + abs(a2 / a1 - 1.0))


def _positive(x: Any, name: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name}: expected a number, got {type(x).__name__}")
    x = float(x)
    if not np.isfinite(x) or x <= 0:
        raise ValueError(f"{name}: expected a finite number > 0, got {x}")
    return x


def _nonnegative(x: Any, name: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name}: expected a number, got {type(x).__name__}")
    x = float(x)
    if not np.isfinite(x) or x < 0:
        raise ValueError(f"{name}: expected a finite number >= 0, got {x}")
    return x


def _as_model(x: Any, name: str) -> ObjectModel:
    if isinstance(x, ObjectModel):
        return x
    if isinstance(x, FlatObject):
        try:
            return _model(name, x.polygon, x.area, x.centroid, x.boundary)
        except ValueError as err:
            raise ValueError(f"{name}: unusable contour ({err})") from None
    raise TypeError(f"{name}: expected an ObjectModel or FlatObject, got {type(x).__name__}")


def object_distance(model_a: ObjectModel | FlatObject, model_b: ObjectModel | FlatObject,
                    omega: float = DEFAULT_OMEGA) -> float:
    """Object metric ``d_O`` of eq. 6 (shape by eq. 2, size by the area ratio).

    Parameters
    ----------
    model_a, model_b : ObjectModel or FlatObject
        The two objects.
    omega : float
        Weight ``ω ≥ 0`` of the relative area errors; 0 measures shape only.

    Returns
    -------
    float
        ``sqrt(d2² + [ω (|F_a/F_b − 1| + |F_b/F_a − 1|)]²)``.
    """
    a = _as_model(model_a, "model_a")
    b = _as_model(model_b, "model_b")
    omega = _nonnegative(omega, "omega")
    d2 = turning_distance(a.turning, b.turning).distance
    return float(np.hypot(d2, area_term(a.area, b.area, omega)))


class ModelLibrary:
    """An ordered collection of object models with unique names, saved via ``store``.

    Parameters
    ----------
    models : iterable of ObjectModel, optional
    """

    def __init__(self, models: Iterable[ObjectModel] = ()) -> None:
        self._models: dict[str, ObjectModel] = {}
        for m in models:
            self.add(m)

    def add(self, model: ObjectModel) -> None:
        """Add a model; raises ValueError if its name is taken."""
        if not isinstance(model, ObjectModel):
            raise TypeError(f"model: expected an ObjectModel, got {type(model).__name__}")
        if model.name in self._models:
            raise ValueError(f"model '{model.name}' is already in the library")
        self._models[model.name] = model

    def __len__(self) -> int:
        return len(self._models)

    def __iter__(self) -> Iterator[ObjectModel]:
        return iter(self._models.values())

    def __contains__(self, name: object) -> bool:
        return name in self._models

    def __getitem__(self, name: str) -> ObjectModel:
        try:
            return self._models[name]
        except KeyError:
            raise KeyError(f"no model named {name!r}; the library has {self.names}") from None

    @property
    def names(self) -> list[str]:
        """Model names in insertion order."""
        return list(self._models)

    def save(self, path: str | os.PathLike) -> None:
        """Save through :func:`kiel_drake.store.save` (kind ``"model_library"``)."""
        payload = {
            "models": [
                {
                    "name": m.name,
                    "polygon": np.asarray(m.polygon, dtype=float),
                    "area": float(m.area),
                    "centroid": np.asarray(m.centroid, dtype=float),
                    "boundary": np.asarray(m.boundary, dtype=float),
                }
                for m in self
            ]
        }
        store.save(path, LIBRARY_KIND, payload, version=LIBRARY_VERSION)

    @classmethod
    def load(cls, path: str | os.PathLike) -> ModelLibrary:
        """Load a library saved by :meth:`save`; raises ``StoreError`` on a bad file."""
        payload = store.load(path, LIBRARY_KIND, max_version=LIBRARY_VERSION)
        models = payload.get("models")
        if not isinstance(models, list):
            raise store.StoreError(f"{path}: model library without a 'models' list")
        lib = cls()
        for k, entry in enumerate(models):
            try:
                lib.add(
                    _model(
                        _check_name(entry["name"]),
                        np.asarray(entry["polygon"], dtype=float),
                        float(entry["area"]),
                        np.asarray(entry["centroid"], dtype=float),
                        np.asarray(entry["boundary"], dtype=float),
                    )
                )
            except (KeyError, TypeError, ValueError) as err:
                raise store.StoreError(f"{path}: model {k} is invalid ({err})") from None
        return lib


@dataclass(frozen=True, eq=False)
class Recognition:
    """Result of matching one image object against the model library.

    Attributes
    ----------
    object : FlatObject
        The image object.
    model : str or None
        Name of the accepted model; None when no model is below the threshold.
    distance : float
        ``d_O`` (eq. 6) to the best candidate model (``inf`` if there was no candidate).
    shape_distance : float
        ``d2`` (eq. 2) to the best candidate (``inf`` if none).
    candidate : str or None
        Best candidate model, accepted or not.
    rotation : float
        Rotation (rad, (−π, π], counter-clockwise on screen) of the object relative to the
        best candidate model; 0 if there is none. For an accepted object with
        ``refine_pose`` it is the refined value, otherwise :attr:`turning_rotation`.
    turning_rotation : float
        The best matching angle φ of the turning-function match itself (§1.4.2).
    centroid : numpy.ndarray
        ``(2,)`` object centre of area ``(u, v)`` px.
    translation : numpy.ndarray
        ``(2,)`` object centroid minus the candidate model's centroid (px); zeros if none.
    scale : float
        ``sqrt(F_O / F_O^model)``; 1 if no candidate.
    model_centroid : numpy.ndarray
        ``(2,)`` the candidate model's centroid in its model image (NaN if none).
    """

    object: FlatObject
    model: str | None
    distance: float
    shape_distance: float
    candidate: str | None
    rotation: float
    turning_rotation: float
    centroid: np.ndarray
    translation: np.ndarray
    scale: float
    model_centroid: np.ndarray

    @property
    def accepted(self) -> bool:
        """True when a model was accepted."""
        return self.model is not None

    def model_to_image(self, points: Any) -> np.ndarray:
        """Map model-image points ``(u, v)`` onto the object in this image.

        ``p ↦ c + s R (p − c_model)``, with R the on-screen counter-clockwise rotation by
        :attr:`rotation`, which in ``(u, v)`` (v down) is ``[[cos, sin], [−sin, cos]]``.

        Parameters
        ----------
        points : array_like
            ``(N, 2)`` model image points.

        Returns
        -------
        numpy.ndarray
            ``(N, 2)`` image points.
        """
        if self.candidate is None:
            raise ValueError("no candidate model: the object has no pose relative to a model")
        p = np.asarray(points, dtype=float)
        if p.ndim != 2 or p.shape[1] != 2:
            raise ValueError(f"points: expected an (N, 2) array, got shape {p.shape}")
        c, s = np.cos(self.rotation), np.sin(self.rotation)
        r = np.array([[c, s], [-s, c]])
        return self.centroid + self.scale * (p - self.model_centroid) @ r.T


def refine_rotation(
    model_points: np.ndarray,
    object_points: np.ndarray,
    scale: float,
    rotation: float,
    *,
    iterations: int = 10,
    max_points: int = 400,
) -> float:
    """Refine the rotation between two boundaries about their centres of area.

    Not in the report: the turning-function angle φ (§1.4.2) is a length-weighted mean of
    the tangent-angle differences of two *polygon approximations*, which differ slightly
    between images. Starting from φ, this aligns the dense model boundary, scaled by
    ``scale`` and rotated, to the object boundary by iterated closest points (each model
    point to the nearest point on the object's boundary polyline, Gauss–Newton steps on
    the point-to-line distances, rotation only); the centres of area stay fixed.

    Parameters
    ----------
    model_points, object_points : numpy.ndarray
        ``(M, 2)`` and ``(K, 2)`` boundary points ``(u, v)`` relative to each object's
        centre of area (``object_points`` ordered along the boundary, as
        :attr:`FlatObject.boundary`).
    scale : float
        Object size / model size (> 0).
    rotation : float
        Initial rotation (rad, counter-clockwise on screen).
    iterations : int
        Maximum number of iterations.
    max_points : int
        Model points used (evenly subsampled).

    Returns
    -------
    float
        Rotation in (−π, π].
    """
    from scipy.spatial import cKDTree

    a_pts = np.asarray(model_points, dtype=float)
    b_pts = np.asarray(object_points, dtype=float)
    for arr, nm in ((a_pts, "model_points"), (b_pts, "object_points")):
        if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 3:
            raise ValueError(f"{nm}: expected an (N, 2) array with N >= 3, got {arr.shape}")
    scale = _positive(scale, "scale")
    phi = float(rotation)
    if not np.isfinite(phi):
        raise ValueError(f"rotation: expected a finite angle, got {rotation}")
    if a_pts.shape[0] > max_points:
        a_pts = a_pts[np.linspace(0, a_pts.shape[0] - 1, max_points).astype(int)]
    # plane frame (y up): rotations are counter-clockwise there
    a0 = scale * a_pts * np.array([1.0, -1.0])
    b = b_pts * np.array([1.0, -1.0])
    seg_a = b
    seg_d = np.roll(b, -1, axis=0) - b
    seg_len2 = np.maximum(np.einsum("ij,ij->i", seg_d, seg_d), 1e-12)
    seg_n = np.column_stack((-seg_d[:, 1], seg_d[:, 0])) / np.sqrt(seg_len2)[:, None]
    tree = cKDTree(b)
    k = b.shape[0]
    for _ in range(max(1, int(iterations))):
        c, s = np.cos(phi), np.sin(phi)
        a = a0 @ np.array([[c, -s], [s, c]]).T
        _, j = tree.query(a)
        best_q = b[j]
        best_n = np.zeros_like(a)
        best_d = np.full(len(j), np.inf)
        for jj in ((j - 1) % k, j):  # the two boundary segments at the nearest point
            t = np.einsum("ij,ij->i", a - seg_a[jj], seg_d[jj]) / seg_len2[jj]
            q = seg_a[jj] + np.clip(t, 0.0, 1.0)[:, None] * seg_d[jj]
            d = np.einsum("ij,ij->i", a - q, a - q)
            better = d < best_d
            best_q = np.where(better[:, None], q, best_q)
            best_n = np.where(better[:, None], seg_n[jj], best_n)
            best_d = np.where(better, d, best_d)
        # Gauss-Newton step of the point-to-line residuals n·(R(φ) a − q)
        r = np.einsum("ij,ij->i", best_n, a - best_q)
        jac = best_n[:, 1] * a[:, 0] - best_n[:, 0] * a[:, 1]  # n · (J a), J = rot(90°)
        den = float(np.dot(jac, jac))
        if den <= 0.0:
            break
        dphi = float(np.clip(-np.dot(jac, r) / den, -0.05, 0.05))
        phi += dphi
        if abs(dphi) < 1e-7:
            break
    return _wrap(phi)


def _wrap(phi: float) -> float:
    """Wrap an angle to (−π, π]."""
    w = float(np.mod(phi + np.pi, 2.0 * np.pi) - np.pi)
    return w + 2.0 * np.pi if w <= -np.pi else w


def _unmatched(obj: FlatObject) -> Recognition:
    return Recognition(
        object=obj,
        model=None,
        distance=float("inf"),
        shape_distance=float("inf"),
        candidate=None,
        rotation=0.0,
        turning_rotation=0.0,
        centroid=np.asarray(obj.centroid, dtype=float),
        translation=np.zeros(2),
        scale=1.0,
        model_centroid=np.full(2, np.nan),
    )


def recognise(
    objects: Sequence[FlatObject],
    library: ModelLibrary | Iterable[ObjectModel],
    *,
    omega: float = DEFAULT_OMEGA,
    threshold: float = DEFAULT_THRESHOLD,
    circularity_tolerance: float = DEFAULT_CIRCULARITY_TOLERANCE,
    scale_invariant: bool = False,
    skip_partial: bool = True,
    refine_pose: bool = True,
) -> list[Recognition]:
    """Match every image object against the model library (§1.4.3, eq. 6).

    Parameters
    ----------
    objects : sequence of FlatObject
        Image objects (e.g. from :func:`kiel_drake.vision.contours.extract_objects`).
    library : ModelLibrary or iterable of ObjectModel
        The models; an empty library leaves every object unmatched.
    omega : float
        ``ω`` of eq. 6 (≥ 0).
    threshold : float
        Acceptance threshold on ``d_O`` (> 0).
    circularity_tolerance : float
        Relative tolerance of the ``F_A`` pre-selection (> 0); ``inf`` disables it.
    scale_invariant : bool
        Drop the area term of eq. 6 (shape only, whatever ``omega``).
    skip_partial : bool
        Leave objects touching the image border unmatched.
    refine_pose : bool
        Refine the rotation of each accepted object by aligning the dense boundaries
        (:func:`refine_rotation`), starting from the turning-function angle.

    Returns
    -------
    list of Recognition
        One per object, in the order of ``objects``.

    Raises
    ------
    TypeError, ValueError
        Bad arguments.
    """
    if isinstance(objects, FlatObject):
        raise TypeError("objects: expected a sequence of FlatObject, got one FlatObject")
    try:
        objects = list(objects)
    except TypeError:
        raise TypeError(
            f"objects: expected a sequence of FlatObject, got {type(objects).__name__}"
        ) from None
    for k, o in enumerate(objects):
        if not isinstance(o, FlatObject):
            raise TypeError(f"objects[{k}]: expected a FlatObject, got {type(o).__name__}")
    if isinstance(library, ObjectModel):
        raise TypeError("library: expected a ModelLibrary or iterable of ObjectModel")
    models = list(library)
    for k, m in enumerate(models):
        if not isinstance(m, ObjectModel):
            raise TypeError(f"library[{k}]: expected an ObjectModel, got {type(m).__name__}")
    omega = _nonnegative(omega, "omega")
    threshold = _positive(threshold, "threshold")
    if isinstance(circularity_tolerance, (int, float)) and circularity_tolerance == float("inf"):
        tol = float("inf")
    else:
        tol = _positive(circularity_tolerance, "circularity_tolerance")

    out: list[Recognition] = []
    for obj in objects:
        if not models or (skip_partial and not obj.whole) or obj.area <= 0:
            out.append(_unmatched(obj))
            continue
        try:
            tf = turning_function(obj.plane_polygon)
        except ValueError:
            out.append(_unmatched(obj))
            continue
        best = None
        for m in models:
            if abs(obj.normalised_area - m.normalised_area) > tol * m.normalised_area:
                continue
            match = turning_distance(m.turning, tf)
            size = 0.0 if scale_invariant else area_term(m.area, obj.area, omega)
            d_o = float(np.hypot(match.distance, size))
            if best is None or d_o < best[0]:
                best = (d_o, match, m)
        if best is None:
            out.append(_unmatched(obj))
            continue
        d_o, match, m = best
        cen = np.asarray(obj.centroid, dtype=float)
        scale = float(np.sqrt(obj.area / m.area))
        rotation = float(match.rotation)
        if refine_pose and d_o <= threshold:
            rotation = refine_rotation(m.boundary - m.centroid, obj.boundary - cen, scale,
                                       rotation)
        out.append(
            Recognition(
                object=obj,
                model=m.name if d_o <= threshold else None,
                distance=d_o,
                shape_distance=float(match.distance),
                candidate=m.name,
                rotation=rotation,
                turning_rotation=float(match.rotation),
                centroid=cen,
                translation=cen - m.centroid,
                scale=scale,
                model_centroid=np.asarray(m.centroid, dtype=float),
            )
        )
    return out
