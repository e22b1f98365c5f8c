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
3. acceptance of the best model when ``d_O`` is below a threshold — the model's own,
   derived from the library (below) — and no negative is nearer; otherwise the object is
   unknown (a distractor, §1.4.1).

The best rotation of the turning-function match (the "side effect" noted in §1.4.2) and the
centres of area give the object's pose relative to the model. Beyond the report, that
rotation is then refined by aligning the dense sub-pixel boundaries of model and object
(:func:`refine_rotation`), because the turning-function angle inherits the small
differences between two polygon approximations of the same outline (about 0.5° mean on
the benchmark, 0.04° after refinement).

Hand-written: the pre-selection, eq. 6, the acceptance rule and the rotation refinement
(no library has them; compiled by numba in :mod:`kiel_drake.vision.recognition_kernels`,
with a numpy version on SciPy's k-d tree when numba is missing); the metric itself lives in
:mod:`kiel_drake.vision.turning`.

Conventions
-----------
* Rotations are radians, **counter-clockwise as the image is displayed** (i.e. in the y-up
  frame ``(u, −v)``; clockwise in raw ``(u, v)`` arithmetic), wrapped to ``(−π, π]``. A
  recognised object's ``rotation`` is the angle that turns the model, as it lay in its
  model image, into the object's orientation.
* Positions are image points ``(u, v)`` in px; ``translation`` is the object's centre of
  area minus the model's; ``scale`` is ``sqrt(F_O / F_O^model)``. Together
  :meth:`Recognition.model_to_image` maps model image points onto the object.
* Defaults ``omega = 0.1``, ``threshold = 0.33`` (chosen from data, see
  :data:`DEFAULT_THRESHOLD`): a scale change of ±20 % (area ratio 1.44) adds only 0.075 to
  ``d_O``, so shape decides; ``scale_invariant=True`` drops the area term altogether.
* Speed (not in the report, results unchanged): each model's turning function and
  :attr:`~kiel_drake.vision.turning.TurningFunction.spread` are computed once (the model is
  frozen), and so is each image object's (:attr:`FlatObject.turning`); after the
  circularity pre-selection the models are compared in the order of a lower bound of
  ``d_O`` (the area term and
  :func:`~kiel_drake.vision.turning.turning_lower_bound`), and a model whose bound exceeds
  the best ``d_O`` found so far is skipped: it cannot be the best, so the result is that
  of comparing with every pre-selected model. The rotations of all accepted objects are
  refined together, in one call of a compiled kernel (exact nearest boundary points from a
  grid per object boundary; the same result as one by one, and as the numpy version with a
  k-d tree to rounding).
* Objects that touch the image border (``whole`` False) are reported unmatched unless
  ``skip_partial=False``.

Acceptance from the library itself (not in the report)
------------------------------------------------------
One threshold for every model cannot serve parts that lie closer to each other, or to
their own mirror image, than that threshold. A :class:`ModelLibrary` therefore derives each
model's acceptance from the distances that matter:

* **Spread** ``ν_m`` of a model: how far images of the part itself scatter from its model
  at the model image's resolution. It is measured, not assumed (:func:`model_spread`): the
  model's own sub-pixel boundary is drawn again, anti-aliased, at 16 rotations and
  sub-pixel offsets, with noise, extracted as every image is, and ``ν_m`` is the second
  largest ``d_O`` of these views to the model.
* **Mirror image**: the model reflected (:func:`mirror_model`). When it lies farther than
  ``1.5 ν_m`` from the model (``d2``; mirror images have the same size) the part is
  *chiral* and its mirror image goes into the library as a **negative**: a model that is
  never reported, only used to refuse (an object nearest to a negative is refused). Closer
  than that the part is taken as mirror-symmetric at this resolution (for a symmetric part
  the distance is the asymmetry of the polygon approximations, below ``ν_m``; the margin
  1.5 keeps a symmetric part from refusing its own images). A mirror image that another
  model already stands for (within either's spread) is not kept as a negative.
* **Acceptance** ``τ_m = min(0.33, max(½ D_m, D_m − ν_m))`` with ``D_m = min_n d_O(m, n)``
  over every other model and kept negative n. An object is accepted as m only when m is
  also the nearest of all models and negatives, so ``τ_m`` need not decide between known
  shapes; it keeps out what lies between them. ``D_m − ν_m``: an object within it of m is
  farther than ``ν_m`` from the rival n (triangle inequality of d2, Arkin et al.; the area
  term of eq. 6 only adds to both), i.e. outside the scatter of n's own images, so n's
  images are never taken for m. It is never set below ``½ D_m``, which alone guarantees
  ``d_O(o, n) ≥ d_O(o, m)``. The cap is the data-chosen :data:`DEFAULT_THRESHOLD`, which
  keeps unknown distractors out. Model-to-model distances use ``ω = 0.1``. (Half the
  distance alone, the first rule tried, refused 5 of 200 rendered spanner images whose
  scatter, up to 0.264, exceeds half the spanner's 0.426 to its mirror image.)
* **Resolution warning**: two models, or a model and its mirror image, whose distance is
  below twice the larger spread (``τ`` would then be below the spread, so genuine images
  get refused) cannot be told apart at this camera resolution; adding them emits a
  :class:`ResolutionWarning` naming both. (A mirror image within ``ν_m`` is the part
  itself: no warning.)

:meth:`ModelLibrary.acceptance_rows` prints these figures. :func:`recognise` accepts an
object as model m when m is the nearest of all models and negatives and ``d_O ≤ τ_m``;
``threshold=`` a number restores one threshold for all models (negatives still refuse).
"""

from __future__ import annotations

import functools
import json
import math
import os
import warnings
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import cv2
import numpy as np

from kiel_drake import store
from kiel_drake.vision.contours import FlatObject, extract_objects
from kiel_drake.vision.turning import TurningFunction, turning_distance, turning_function

__all__ = [
    "ObjectModel",
    "ModelLibrary",
    "Acceptance",
    "Recognition",
    "ResolutionWarning",
    "model_from_object",
    "mirror_model",
    "model_spread",
    "area_term",
    "object_distance",
    "recognise",
    "refine_rotation",
    "DEFAULT_OMEGA",
    "DEFAULT_THRESHOLD",
    "DEFAULT_CIRCULARITY_TOLERANCE",
]

DEFAULT_OMEGA = 0.1
DEFAULT_THRESHOLD = 0.33
"""Acceptance threshold on ``d_O`` (eq. 6), chosen from data, not by hand.

On the rendered benchmark of seed 0 (40 scenes rendered by Drake's 512 × 512 overhead camera,
200 model instances, 160 distractors; :mod:`kiel_drake.benchmarks.recognition_rendered`),
with ``omega = 0.1`` and the extraction defaults, the largest ``d_O`` of a model instance to
its own model was 0.274 (a screw spanner; the arcs of the spanner head and of the half
circle are approximated by different chords in every image, so curved models stay at
``d_O`` ≈ 0.13–0.18 on average, straight-edged ones lower), and the smallest ``d_O`` of a
distractor to its nearest model 0.384 (the disc against the screw nut). The threshold is
midway in that gap, 0.329, rounded to 0.33
(:func:`kiel_drake.benchmarks.recognition.gap_threshold`; the benchmark prints it as
"threshold from the data"). Confirmed on the held-out seed 1: largest own-model ``d_O``
0.254, smallest distractor ``d_O`` 0.372, so all 200 instances are accepted and all 160
distractors rejected (with the former 0.25 one instance at 0.254 was missed). On the
synthetic benchmark the two are 0.196 and 0.382.

It is now the cap of each model's own acceptance (module docstring).

The margins are about 0.05 on either side. The disc is kept from the nut mostly by its size:
their shapes alone are only d2 ≈ 0.30 apart (exact outlines, and measured), and it is the
area term that lifts the disc to ``d_O`` ≥ 0.37; a disc of the nut's size would be accepted
as a nut. The mirror image of the triangle is at ``d_O`` ≈ 0.42.
"""
DEFAULT_CIRCULARITY_TOLERANCE = 0.2
LIBRARY_KIND = "model_library"
LIBRARY_VERSION = 2  # 2: with each model's spread; version-1 files (without) still load
CHIRAL_FACTOR = 1.5
"""A mirror image farther than this many spreads from its model makes the model chiral."""
SPREAD_VIEWS = 16
"""Views drawn by :func:`model_spread`."""
_FLIP_V = np.array([1.0, -1.0])
_TWO_PI = 2.0 * math.pi
# defaults of refine_rotation, also used by recognise
_REFINE_ITERATIONS, _REFINE_MAX_POINTS, _REFINE_TOLERANCE = 10, 400, 1e-5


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
    return _area_term(a1, a2, omega)


def _area_term(a1: float, a2: float, omega: float) -> float:
    """:func:`area_term` for arguments known to be valid."""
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


class ResolutionWarning(UserWarning):
    """Two models, or a model and its mirror image, cannot be told apart at this camera
    resolution (see the module docstring)."""


def mirror_model(model: ObjectModel, name: str | None = None) -> ObjectModel:
    """The mirror image of a model: reflected about the vertical line through its centre.

    Parameters
    ----------
    model : ObjectModel
    name : str, optional
        Name of the mirror model; default ``"<name> (mirror image)"``.

    Returns
    -------
    ObjectModel
        Same area, centre, circularity; polygon and boundary reflected (``u ↦ 2 c_u − u``)
        and reordered so that the interior stays on the left.
    """
    if not isinstance(model, ObjectModel):
        raise TypeError(f"model: expected an ObjectModel, got {type(model).__name__}")
    cu = float(model.centroid[0])

    def reflect(points: np.ndarray) -> np.ndarray:
        out = np.asarray(points, dtype=float)[::-1].copy()
        out[:, 0] = 2.0 * cu - out[:, 0]
        return out

    return _model(name or f"{model.name} (mirror image)", reflect(model.polygon), model.area,
                  model.centroid, reflect(model.boundary))


def _draw_outline(outline: np.ndarray, rotation: float, offset: np.ndarray,
                  rng: np.random.Generator) -> np.ndarray:
    """Grey image of an outline (relative to its centre) rotated on screen, anti-aliased by
    4× supersampling, with noise: a bright part on a dark table."""
    c, s = np.cos(rotation), np.sin(rotation)
    pts = outline @ np.array([[c, s], [-s, c]]).T
    size = int(np.ceil(3.0 * float(np.abs(pts).max()))) + 17  # the part covers < 35 %
    pts = pts + 0.5 * size + offset
    ss = 4
    fine = np.zeros((size * ss, size * ss), np.uint8)
    shift = 4
    fixed = np.round(((pts + 0.5) * ss - 0.5) * (1 << shift)).astype(np.int32)
    cv2.fillPoly(fine, [fixed], 255, cv2.LINE_8, shift)
    cover = cv2.resize(fine, (size, size), interpolation=cv2.INTER_AREA).astype(np.float32)
    image = 60.0 + cover * (130.0 / 255.0)
    image += rng.normal(0.0, 2.0, image.shape).astype(np.float32)
    return np.clip(np.round(image), 0, 255).astype(np.uint8)


def model_spread(model: ObjectModel, views: int = SPREAD_VIEWS, seed: int = 0) -> float:
    """How far images of a part scatter from its model at the model image's resolution.

    The model's sub-pixel boundary is drawn again (anti-aliased, no further blur, noise 2
    grey levels, contrast 130, the part covering at most a third of the image's side) at
    ``views`` rotations ``0.37 + 2πk/views`` with random sub-pixel offsets, each image goes
    through :func:`~kiel_drake.vision.contours.extract_objects`, and the second largest
    ``d_O`` (eq. 6) of a view to the model is returned (one view whose polygon missed a
    corner does not decide it). Not in the report (see the module docstring).

    Parameters
    ----------
    model : ObjectModel
    views : int
        Number of views (≥ 1).
    seed : int
        Seed of the offsets and noise (the result is deterministic).

    Returns
    -------
    float
        ``ν_m ≥ 0``; ``inf`` when no view could be extracted (a part too small to see).
        About 5 ms a view.
    """
    if not isinstance(model, ObjectModel):
        raise TypeError(f"model: expected an ObjectModel, got {type(model).__name__}")
    if isinstance(views, bool) or not isinstance(views, (int, np.integer)) or views < 1:
        raise ValueError(f"views: expected an int >= 1, got {views!r}")
    rng = np.random.default_rng(seed)
    outline = np.asarray(model.boundary, dtype=float) - model.centroid
    seen = []
    for k in range(int(views)):
        image = _draw_outline(outline, 0.37 + 2.0 * np.pi * k / views, rng.uniform(0, 1, 2),
                              rng)
        found = [o for o in extract_objects(image, polarity="bright", background_size=0)
                 if o.whole]
        if not found:
            continue
        try:
            d2 = turning_distance(model.turning, found[0].turning).distance
        except ValueError:  # a view whose polygon is not simple: not a measurement
            continue
        seen.append(float(np.hypot(d2, _area_term(model.area, found[0].area, DEFAULT_OMEGA))))
    if not seen:
        return float("inf")
    seen.sort()
    return seen[-2] if len(seen) > 1 else seen[-1]


@dataclass(frozen=True)
class Acceptance:
    """A model's acceptance and the figures it comes from (see the module docstring).

    Attributes
    ----------
    model : str
    threshold : float
        ``τ_m``: an object is accepted as the model when it is nearest to it (of all models
        and negatives) and ``d_O ≤ τ_m``.
    spread : float
        ``ν_m`` (:func:`model_spread`).
    mirror_distance : float
        ``d2`` between the model and its mirror image.
    chiral : bool
        The mirror image is a negative of the library.
    nearest : str or None
        The nearest other model or negative (None when there is none).
    nearest_distance : float
        ``d_O`` to it (``inf`` when there is none).
    rule : str
        Which term set ``τ_m``: ``"the distance to <nearest> less the spread"``, ``"half the
        distance to <nearest>"`` or ``"the cap 0.33"``.
    """

    model: str
    threshold: float
    spread: float
    mirror_distance: float
    chiral: bool
    nearest: str | None
    nearest_distance: float
    rule: str


class ModelLibrary:
    """Object models with unique names, their mirror-image negatives and per-model
    acceptance (see the module docstring); saved via ``store``.

    Parameters
    ----------
    models : iterable of ObjectModel, optional
        Added in order with :meth:`add` (which warns about models it cannot tell apart).
    """

    def __init__(self, models: Iterable[ObjectModel] = ()) -> None:
        self._models: dict[str, ObjectModel] = {}
        self._spreads: dict[str, float] = {}
        self._mirrors: dict[str, ObjectModel] = {}  # of every model, chiral or not
        self._distances: dict[tuple[str, str], float] = {}  # keys "name" or "~name"
        self._acceptance: dict[str, Acceptance] = {}
        self._negatives: list[str] = []
        for m in models:
            self.add(m)

    def add(self, model: ObjectModel, *, spread: float | None = None,
            warn: bool = True) -> None:
        """Add a model; raises ValueError if its name is taken.

        Measures its spread (:func:`model_spread`, unless ``spread`` is given), makes its
        mirror image, updates every model's acceptance and, with ``warn``, emits a
        :class:`ResolutionWarning` for each model (or the mirror image) that the new model
        cannot be told apart from at this resolution.
        """
        if not isinstance(model, ObjectModel):
            raise TypeError(f"model: expected an ObjectModel, got {type(model).__name__}")
        if model.name in self._models:
            raise ValueError(f"model '{model.name}' is already in the library")
        if spread is None:
            spread = model_spread(model)
        else:
            spread = _nonnegative_or_inf(spread, "spread")
        name = model.name
        mirror = mirror_model(model)
        shapes = self._shapes()
        self._models[name] = model
        self._spreads[name] = spread
        self._mirrors[name] = mirror
        new = {name: model, "~" + name: mirror}
        for key, shape in new.items():
            for other_key, other in shapes.items():
                d = object_distance(shape, other)
                self._distances[(key, other_key)] = self._distances[(other_key, key)] = d
        d_mirror = turning_distance(model.turning, mirror.turning).distance
        self._distances[(name, "~" + name)] = self._distances[("~" + name, name)] = d_mirror
        self._refresh()
        if warn:
            for message in self._confusions(name, [n for n in self._models if n != name]):
                warnings.warn(message, ResolutionWarning, stacklevel=2)

    def _shapes(self) -> dict[str, ObjectModel]:
        """Every model and every mirror image, keyed ``name`` and ``~name``."""
        out: dict[str, ObjectModel] = dict(self._models)
        out.update({"~" + k: v for k, v in self._mirrors.items()})
        return out

    def _refresh(self) -> None:
        """Negatives and acceptance of every model from the stored distances."""
        negatives = []
        for name in self._models:
            nu = self._spreads[name]
            if not self._distances[(name, "~" + name)] > CHIRAL_FACTOR * nu:
                continue  # mirror-symmetric at this resolution
            covered = any(
                self._distances[("~" + name, other)] <= max(nu, self._spreads[other])
                for other in self._models if other != name
            )
            if not covered:  # no other model stands for the mirror image
                negatives.append(name)
        self._negatives = negatives
        rivals = list(self._models) + ["~" + n for n in negatives]
        table = {}
        for name in self._models:
            best_key, best = None, float("inf")
            for key in rivals:
                if key != name and self._distances[(name, key)] < best:
                    best_key, best = key, self._distances[(name, key)]
            nu = self._spreads[name]
            reach = max(0.5 * best, best - nu)
            threshold = min(DEFAULT_THRESHOLD, reach)
            nearest = None if best_key is None else self._label(best_key)
            if reach >= DEFAULT_THRESHOLD:
                rule = f"the cap {DEFAULT_THRESHOLD}"
            elif best - nu > 0.5 * best:
                rule = f"the distance to {nearest} less the spread"
            else:
                rule = f"half the distance to {nearest}"
            table[name] = Acceptance(
                model=name, threshold=float(threshold), spread=float(self._spreads[name]),
                mirror_distance=float(self._distances[(name, "~" + name)]),
                chiral=name in negatives, nearest=nearest, nearest_distance=float(best),
                rule=rule)
        self._acceptance = table

    @staticmethod
    def _label(key: str) -> str:
        return f"the mirror image of '{key[1:]}'" if key.startswith("~") else f"'{key}'"

    def _confusions(self, name: str, others: Iterable[str]) -> list[str]:
        """Messages for its mirror image and those of ``others`` that model ``name`` cannot be
        told apart from."""
        out = []
        nu = self._spreads[name]
        d_mirror = self._distances[(name, "~" + name)]
        if nu < d_mirror < 2.0 * nu:
            kept = name in self._negatives
            out.append(
                f"model '{name}' and its mirror image cannot be told apart at this camera "
                f"resolution: they are {d_mirror:.3f} apart (d2) and images of '{name}' "
                f"scatter up to {nu:.3f} from it; "
                + (f"mirrored parts are refused, and so are images of '{name}' farther than "
                   f"{self._acceptance[name].threshold:.3f}" if kept else
                   "its mirror image is not kept as a negative (too close), so mirrored parts "
                   f"may be accepted as '{name}'"))
        for other in others:
            d = self._distances[(name, other)]
            spread = max(nu, self._spreads[other])
            if d < 2.0 * spread:
                out.append(
                    f"models '{name}' and '{other}' cannot be told apart at this camera "
                    f"resolution: they are {d:.3f} apart (d_O) and their images scatter up "
                    f"to {spread:.3f}; objects farther than "
                    f"{self._acceptance[name].threshold:.3f} from '{name}' or "
                    f"{self._acceptance[other].threshold:.3f} from '{other}' are refused")
        return out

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

    @property
    def negatives(self) -> list[ObjectModel]:
        """The mirror images kept as negatives (never reported, only used to refuse)."""
        return [self._mirrors[n] for n in self._negatives]

    def negative_of(self, negative: ObjectModel) -> str:
        """The model whose mirror image ``negative`` (one of :attr:`negatives`) is."""
        for name in self._negatives:
            if self._mirrors[name] is negative:
                return name
        raise KeyError(f"{negative.name!r} is not a negative of this library")

    def acceptance(self, name: str) -> Acceptance:
        """The acceptance of model ``name`` and the figures behind it."""
        self[name]  # a clear KeyError for an unknown name
        return self._acceptance[name]

    def threshold(self, name: str) -> float:
        """``τ_m`` of model ``name`` (:meth:`acceptance`)."""
        return self.acceptance(name).threshold

    def spread(self, name: str) -> float:
        """``ν_m`` of model ``name`` (:func:`model_spread`)."""
        return self.acceptance(name).spread

    def confusions(self) -> list[str]:
        """Every pair of models, or model and mirror image, that cannot be told apart (the
        messages :meth:`add` warns with), each pair once."""
        names = self.names
        return [message for k, name in enumerate(names)
                for message in self._confusions(name, names[k + 1:])]

    def acceptance_rows(self) -> list[dict]:
        """One row per model (for printing): its spread, the distance to its mirror image
        and what became of it (``negative``, ``symmetric``, or ``a model`` when another
        model stands for it), the nearest other model or negative and its ``d_O``, the
        acceptance and the rule that set it (``half nearest`` or ``cap``)."""
        rows = []
        for name in self._models:
            a = self._acceptance[name]
            if a.chiral:
                mirror = "negative"
            elif a.mirror_distance <= CHIRAL_FACTOR * a.spread:
                mirror = "symmetric"
            else:  # chiral, but another model stands for its mirror image
                mirror = "a model"
            nearest = a.nearest or "-"
            if nearest == f"the mirror image of '{name}'":
                nearest = "its mirror"
            elif nearest.startswith("the mirror image of "):
                nearest = f"mirror of {nearest[len('the mirror image of '):]}"
            rows.append({
                "model": name,
                "spread": a.spread,
                "mirror_d2": a.mirror_distance,
                "mirror": mirror,
                "nearest": nearest,
                "nearest_d_O": a.nearest_distance,
                "acceptance": a.threshold,
                "rule": "cap" if a.rule.startswith("the cap") else "half nearest",
            })
        return rows

    def save(self, path: str | os.PathLike) -> None:
        """Save through :func:`kiel_drake.store.save` (kind ``"model_library"``, version 2)."""
        payload = {
            "n_models": len(self),
            "models": [
                {
                    "name": m.name,
                    "polygon": np.asarray(m.polygon, dtype=np.float64),
                    "area": float(m.area),
                    "centroid": np.asarray(m.centroid, dtype=np.float64),
                    "boundary": np.asarray(m.boundary, dtype=np.float64),
                    "spread": float(self._spreads[m.name]),
                }
                for m in self
            ],
        }
        store.save(path, LIBRARY_KIND, payload, version=LIBRARY_VERSION)

    @classmethod
    def load(cls, path: str | os.PathLike) -> ModelLibrary:
        """Load a library saved by :meth:`save` (version 1 or 2).

        Every field is checked (type, dtype, shape, finite, positive, unique names, the
        model count); a bad file raises ``StoreError`` naming the file and the field.
        Version-1 files have no spreads: they are measured on loading.
        """
        try:
            payload = store.load(path, LIBRARY_KIND, max_version=LIBRARY_VERSION)
        except store.StoreError:
            raise
        except (KeyError, TypeError, ValueError) as err:  # a malformed array in the file
            raise store.StoreError(f"{path}: malformed array ({err})") from None
        version = _file_version(path)
        if version < 1:
            raise store.StoreError(f"{path}: version {version} is not a model library "
                                   f"version (1 to {LIBRARY_VERSION})")
        entries = _library_entries(path, payload, version)
        lib = cls()
        for entry in entries:
            lib.add(_model(*entry[:5]), spread=entry[5], warn=False)
        return lib


def _nonnegative_or_inf(x: Any, name: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name}: expected a number, got {type(x).__name__}")
    x = float(x)
    if np.isnan(x) or x < 0:
        raise ValueError(f"{name}: expected a number >= 0, got {x}")
    return x


def _file_version(path: str | os.PathLike) -> int:
    """The version in a knowledge file's header (read after :func:`store.load` accepted it)."""
    try:
        version = json.loads(Path(path).read_text(encoding="utf-8")).get("version")
    except (OSError, ValueError, AttributeError) as err:
        raise store.StoreError(f"{path}: cannot read ({err})") from None
    if isinstance(version, bool) or not isinstance(version, int):
        raise store.StoreError(f"{path}: field 'version': expected an int, got {version!r}")
    return version


def _library_entries(path: Any, payload: Any, version: int) -> list[tuple]:
    """Validated ``(name, polygon, area, centroid, boundary, spread)`` per model."""

    def bad(field: str, problem: str) -> store.StoreError:
        return store.StoreError(f"{path}: field '{field}': {problem}")

    if not isinstance(payload, dict):
        raise bad("payload", f"expected an object, got {type(payload).__name__}")
    models = payload.get("models")
    if not isinstance(models, list):
        raise bad("models", f"expected a list, got {type(models).__name__}")
    if version >= 2:
        count = payload.get("n_models")
        if isinstance(count, bool) or not isinstance(count, int) or count != len(models):
            raise bad("n_models", f"expected {len(models)} (the number of models), got "
                                  f"{count!r}")
    fields = ["name", "polygon", "area", "centroid", "boundary"] + (
        ["spread"] if version >= 2 else [])
    out, names = [], set()
    for k, entry in enumerate(models):
        where = f"models[{k}]"
        if not isinstance(entry, dict):
            raise bad(where, f"expected an object, got {type(entry).__name__}")
        for f in fields:
            if f not in entry:
                raise bad(f"{where}.{f}", "missing")
        name = entry["name"]
        if not isinstance(name, str) or not name:
            raise bad(f"{where}.name", f"expected a non-empty string, got {name!r}")
        if name in names:
            raise bad(f"{where}.name", f"model '{name}' appears twice")
        names.add(name)
        polygon = _stored_points(entry["polygon"], f"{where}.polygon", bad, minimum=3)
        boundary = _stored_points(entry["boundary"], f"{where}.boundary", bad, minimum=3)
        centroid = entry["centroid"]
        if (not isinstance(centroid, np.ndarray) or centroid.dtype.kind != "f"
                or centroid.shape != (2,) or not np.isfinite(centroid).all()):
            raise bad(f"{where}.centroid", "expected 2 finite floats")
        area = entry["area"]
        if (isinstance(area, bool) or not isinstance(area, (int, float))
                or not np.isfinite(area) or area <= 0):
            raise bad(f"{where}.area", f"expected a finite number > 0, got {area!r}")
        spread = entry.get("spread") if version >= 2 else None
        if version >= 2 and (isinstance(spread, bool) or not isinstance(spread, (int, float))
                             or np.isnan(spread) or spread < 0):
            raise bad(f"{where}.spread", f"expected a number >= 0, got {spread!r}")
        try:
            turning_function(polygon * _FLIP_V)
        except ValueError as err:
            raise bad(f"{where}.polygon", str(err).split(": ", 1)[-1]) from None
        out.append((name, polygon, float(area), centroid.astype(float), boundary,
                    None if spread is None else float(spread)))
    return out


def _stored_points(value: Any, field: str, bad, minimum: int) -> np.ndarray:
    if not isinstance(value, np.ndarray):
        raise bad(field, f"expected an array, got {type(value).__name__}")
    if value.dtype.kind != "f":
        raise bad(field, f"expected float numbers, got dtype {value.dtype}")
    if value.ndim != 2 or value.shape[1] != 2 or value.shape[0] < minimum:
        raise bad(field, f"expected shape (N, 2) with N >= {minimum}, got {value.shape}")
    if not np.isfinite(value).all():
        raise bad(field, "not finite (NaN or infinity)")
    if float(np.abs(value).max()) > 1e12:
        raise bad(field, "coordinates too large for an image (above 1e12 px)")
    return value.astype(float)


@dataclass(frozen=True, eq=False)
class Recognition:
    """Result of matching one image object against the model library.

    Attributes
    ----------
    object : FlatObject
        The image object.
    model : str or None
        Name of the accepted model; None when the object is refused (:attr:`refusal`).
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
    acceptance : float
        The acceptance ``τ`` of the candidate that was applied (NaN if none).
    refusal : str or None
        None when accepted; otherwise why not, in a few words, about :attr:`candidate`:
        ``"d_O above its acceptance 0.210"``, ``"nearer its mirror image (d_O 0.052)"``,
        ``"touches the image border"``, ``"no model of similar circularity F_A"``...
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
    acceptance: float = float("nan")
    refusal: str | None = None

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
    iterations: int = _REFINE_ITERATIONS,
    max_points: int = _REFINE_MAX_POINTS,
    tolerance: float = _REFINE_TOLERANCE,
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
    tolerance : float
        Stop when a step changes the rotation by less than this (rad; 1e-5 rad is
        0.0006°, far below the rotation errors measured on the benchmarks).

    Returns
    -------
    float
        Rotation in (−π, π].
    """
    a_pts = np.asarray(model_points, dtype=float)
    b_pts = np.asarray(object_points, dtype=float)
    for arr, nm in ((a_pts, "model_points"), (b_pts, "object_points")):
        if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 3:
            raise ValueError(f"{nm}: expected an (N, 2) array with N >= 3, got {arr.shape}")
        if not np.isfinite(arr).all():
            raise ValueError(f"{nm}: expected finite coordinates, got NaN or infinity")
    scale = _positive(scale, "scale")
    tol = _positive(tolerance, "tolerance")
    phi = float(rotation)
    if not np.isfinite(phi):
        raise ValueError(f"rotation: expected a finite angle, got {rotation}")
    return _refine_rotations([(a_pts, b_pts, scale, phi)], int(iterations), int(max_points),
                             tol)[0]


def _refine_rotations(
    jobs: Sequence[tuple[np.ndarray, np.ndarray, float, float]],
    iterations: int,
    max_points: int,
    tol: float,
) -> list[float]:
    """:func:`refine_rotation` of several (model points, object points, scale, rotation)
    pairs (validated) at once, each pair as on its own (each stops by itself).

    Runs the numba kernel :func:`kiel_drake.vision.recognition_kernels.refine_rotations`
    (exact nearest boundary points from a grid per object boundary), or, without numba,
    :func:`_refine_rotations_numpy`; the two agree to rounding.
    """
    kernels = _compiled()
    if kernels is None:
        return _refine_rotations_numpy(jobs, iterations, max_points, tol)
    zero = np.zeros(2)
    return _refine_compiled(kernels, [(a, zero, b, zero, scale, phi)
                                      for a, b, scale, phi in jobs],
                            iterations, max_points, tol)


def _refine_centred(
    pairs: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, float]],
    iterations: int,
    max_points: int,
    tol: float,
) -> list[float]:
    """:func:`_refine_rotations` of (model boundary, model centre, object boundary, object
    centre, scale, rotation): the points are taken relative to their centres inside the
    kernel (the same differences as ``boundary − centre`` in numpy)."""
    kernels = _compiled()
    if kernels is None:
        return _refine_rotations_numpy([(a - ca, b - cb, scale, phi)
                                        for a, ca, b, cb, scale, phi in pairs],
                                       iterations, max_points, tol)
    return _refine_compiled(kernels, pairs, iterations, max_points, tol)


def _refine_compiled(
    kernels: ModuleType,
    pairs: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, float]],
    iterations: int,
    max_points: int,
    tol: float,
) -> list[float]:
    """:func:`_refine_centred` by the kernel (validated pairs, float arrays)."""
    if not pairs:
        return []
    a_list = [p[0] if p[0].shape[0] <= max_points else p[0][_subsample(p[0].shape[0], max_points)]
              for p in pairs]
    b_list = [p[2] for p in pairs]
    a_off = np.zeros(len(pairs) + 1, dtype=np.int64)
    a_off[1:] = [x.shape[0] for x in a_list]
    b_off = np.zeros(len(pairs) + 1, dtype=np.int64)
    b_off[1:] = [x.shape[0] for x in b_list]
    phi, _ = kernels.refine_rotations(
        np.concatenate(a_list), a_off.cumsum(), np.array([p[1] for p in pairs], dtype=float),
        np.array([p[4] for p in pairs], dtype=float), np.concatenate(b_list), b_off.cumsum(),
        np.array([p[3] for p in pairs], dtype=float), np.array([p[5] for p in pairs], dtype=float),
        int(iterations), float(tol),
    )
    return [_wrap(p) for p in phi.tolist()]


@functools.cache
def _subsample(n: int, max_points: int) -> np.ndarray:
    """Indices of ``max_points`` of ``n`` points, evenly spread (as the numpy version)."""
    idx = np.linspace(0, n - 1, max_points).astype(int)
    idx.flags.writeable = False
    return idx


@functools.cache
def _compiled() -> ModuleType | None:
    """The numba kernels (:mod:`kiel_drake.vision.recognition_kernels`), or None without
    numba."""
    try:
        from kiel_drake.vision import recognition_kernels
        from kiel_drake.vision.compiled import ensure_compiled
    except ImportError:  # numba missing or unusable: the numpy version runs
        return None
    ensure_compiled(recognition_kernels, _warm_up)  # compiled once per machine
    return recognition_kernels


def _warm_up() -> None:
    """Every kernel of :mod:`recognition_kernels` compiled: the drawn scene of
    :func:`~kiel_drake.vision.contours.warm_up_image` recognised against its own objects."""
    from kiel_drake.vision.contours import warm_up_image

    objects = [o for o in extract_objects(warm_up_image()) if o.whole]
    library = ModelLibrary()
    for k, obj in enumerate(objects):
        library.add(model_from_object(f"warm_up_{k}", obj), warn=False)
    recognise(objects, library)


def _refine_rotations_numpy(
    jobs: Sequence[tuple[np.ndarray, np.ndarray, float, float]],
    iterations: int,
    max_points: int,
    tol: float,
) -> list[float]:
    """:func:`_refine_rotations` in numpy and SciPy: it runs without numba, and the tests
    compare the compiled kernel with it.

    The pairs are iterated together, each as on its own (each stops by itself): their
    object boundaries share one k-d tree, pair i shifted by ``i · sep`` along x with ``sep``
    more than four times the largest point radius, so that every point's nearest boundary
    point is one of its own pair's, and the Gauss–Newton sums are taken per pair.
    """
    from scipy.spatial import cKDTree

    a_list, b_list = [], []
    for a_pts, b_pts, scale, _ in jobs:
        if a_pts.shape[0] > max_points:
            a_pts = a_pts[np.linspace(0, a_pts.shape[0] - 1, max_points).astype(int)]
        # plane frame (y up): rotations are counter-clockwise there
        a_list.append(a_pts * np.array([scale, -scale]))
        b_list.append(b_pts * _FLIP_V)
    n_jobs = len(jobs)
    na = np.array([a.shape[0] for a in a_list])
    nb = np.array([b.shape[0] for b in b_list])
    a0 = np.concatenate(a_list)
    b = np.concatenate(b_list)
    owner_a = np.arange(n_jobs).repeat(na)
    owner_b = np.arange(n_jobs).repeat(nb)
    first_b = nb.cumsum() - nb
    last_b = first_b + nb - 1
    nxt = np.arange(1, b.shape[0] + 1)
    nxt[last_b] = first_b  # segment j runs from b[j] to b[nxt[j]], closed per pair
    prv = np.arange(-1, b.shape[0] - 1)
    prv[first_b] = last_b
    seg_d = b[nxt] - b
    sx, sy = seg_d[:, 0], seg_d[:, 1]
    seg_len2 = np.maximum(sx * sx + sy * sy, 1e-12)
    inv_len = 1.0 / np.sqrt(seg_len2)
    # rows: per boundary segment its start, direction, unit normal and 1 / length²
    table = np.stack((b[:, 0], b[:, 1], sx, sy, -sy * inv_len, sx * inv_len, 1.0 / seg_len2))
    sep = 4.0 * max(float(np.abs(a0).max()), float(np.abs(b).max())) * np.sqrt(2.0) + 1.0
    shift_b = b.copy()
    shift_b[:, 0] += owner_b * sep
    tree = cKDTree(shift_b)
    phi = np.array([float(job[3]) for job in jobs])
    active = np.ones(n_jobs, dtype=bool)
    for _ in range(max(1, iterations)):
        if active.all():
            pts, own = a0, owner_a
        else:
            keep = active[owner_a]
            pts, own = a0[keep], owner_a[keep]
        c, s = np.cos(phi)[own], np.sin(phi)[own]
        ax = pts[:, 0] * c - pts[:, 1] * s  # rotated counter-clockwise by phi
        ay = pts[:, 0] * s + pts[:, 1] * c
        _, j = tree.query(np.column_stack((ax + own * sep, ay)))
        # closest point on the two boundary segments at the nearest boundary point
        bx, by, ux, uy, nx, ny, il2 = table[:, np.stack((prv[j], j))]  # each (2, N)
        rx, ry = ax - bx, ay - by
        t = ((rx * ux + ry * uy) * il2).clip(0.0, 1.0)
        dx, dy = rx - t * ux, ry - t * uy  # a − q
        pick = (dx * dx + dy * dy).argmin(axis=0)  # the first on ties
        rows = np.arange(pick.shape[0])
        nx, ny = nx[pick, rows], ny[pick, rows]
        # Gauss-Newton step of the point-to-line residuals n·(R(φ) a − q), per pair
        r = nx * dx[pick, rows] + ny * dy[pick, rows]
        jac = ny * ax - nx * ay  # n · (J a), J = rot(90°)
        den = np.bincount(own, jac * jac, n_jobs)
        num = np.bincount(own, jac * r, n_jobs)
        for k in active.nonzero()[0].tolist():
            if den[k] <= 0.0:
                active[k] = False
                continue
            dphi = min(max(-float(num[k]) / float(den[k]), -0.05), 0.05)
            phi[k] += dphi
            if abs(dphi) < tol:
                active[k] = False
        if not active.any():
            break
    return [_wrap(float(p)) for p in phi]


def _wrap(phi: float) -> float:
    """Wrap an angle to (−π, π] (Python's float ``%`` is ``numpy.mod``: the remainder of
    ``fmod`` moved to the divisor's sign)."""
    w = (phi + math.pi) % _TWO_PI - math.pi
    return w + _TWO_PI if w <= -math.pi else w


def _unmatched(obj: FlatObject, reason: str) -> Recognition:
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
        refusal=reason,
    )


def _nearest(tf: TurningFunction, cands: list[tuple[float, int, float]],
             shapes: Sequence[ObjectModel], limit: float = float("inf")):
    """Best ``(d_O, match, index)`` of the candidates ``(bound, index, size term)``, sorted
    by bound; a candidate whose bound exceeds the best so far (or ``limit``) is skipped."""
    best = None
    for bound, k, size in cands:
        cap = limit if best is None else min(limit, best[0])
        if bound > cap * (1.0 + 1e-9) + 1e-12:
            break
        match = turning_distance(shapes[k].turning, tf)
        d_o = float(np.hypot(match.distance, size))
        if best is None or d_o < best[0] or (d_o == best[0] and k < best[2]):
            best = (d_o, match, k)
    return best


def recognise(
    objects: Sequence[FlatObject],
    library: ModelLibrary | Iterable[ObjectModel],
    *,
    omega: float = DEFAULT_OMEGA,
    threshold: float | None = None,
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
        The models; an empty library leaves every object unmatched. A
        :class:`ModelLibrary` brings its negatives (mirror images) and per-model acceptance;
        a plain iterable has neither (one threshold, :data:`DEFAULT_THRESHOLD`).
    omega : float
        ``ω`` of eq. 6 (≥ 0).
    threshold : float or None
        None: each model's own acceptance (:meth:`ModelLibrary.threshold`). A number
        (> 0): one acceptance threshold on ``d_O`` for every model. Either way an object
        nearer to a negative than to every model is refused.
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
        _positive(m.area, f"model '{m.name}' area")
    omega = _nonnegative(omega, "omega")
    if threshold is not None:
        threshold = _positive(threshold, "threshold")
    if isinstance(circularity_tolerance, (int, float)) and circularity_tolerance == float("inf"):
        tol = float("inf")
    else:
        tol = _positive(circularity_tolerance, "circularity_tolerance")
    if isinstance(library, ModelLibrary):
        negatives = library.negatives
        mirrored = [library.negative_of(n) for n in negatives]
        acceptance = [library.threshold(m.name) if threshold is None else threshold
                      for m in models]
    else:
        negatives, mirrored = [], []
        acceptance = [DEFAULT_THRESHOLD if threshold is None else threshold] * len(models)

    def bounds(shapes: Sequence[ObjectModel], obj: FlatObject, tf: TurningFunction):
        """Circularity pre-selection (§1.4.3), then a lower bound of d_O per shape (the
        area term and turning_lower_bound), sorted: a shape whose bound exceeds the best
        d_O found so far cannot be the best, so its exact d2 is not computed (ties: the
        first in library order wins)."""
        out = []
        for k, m in enumerate(shapes):
            if abs(obj.normalised_area - m.normalised_area) > tol * m.normalised_area:
                continue
            size = 0.0 if scale_invariant else _area_term(m.area, obj.area, omega)
            # math.hypot may differ from numpy's in the last bit: only the order of the
            # candidates and the (tolerant) skipping test see it, not the result
            out.append((math.hypot(abs(m.turning.spread - tf.spread), size), k, size))
        out.sort()
        return out

    out: list[Recognition | dict[str, Any]] = []  # dicts: made once the rotations are refined
    jobs: list[tuple[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float,
                                float]]] = []
    for obj in objects:
        if not models:
            out.append(_unmatched(obj, "the library is empty"))
            continue
        if skip_partial and not obj.whole:
            out.append(_unmatched(obj, "touches the image border"))
            continue
        if not 0 < obj.area < np.inf:
            out.append(_unmatched(obj, "no area"))
            continue
        try:
            tf = obj.turning
        except ValueError:
            out.append(_unmatched(obj, "its polygon is not simple"))
            continue
        best = _nearest(tf, bounds(models, obj, tf), models)
        if best is None:
            out.append(_unmatched(obj, "no model of similar circularity F_A"))
            continue
        d_o, match, k = best
        m = models[k]
        # a negative can only matter when it is nearer than the best model
        negative = _nearest(tf, bounds(negatives, obj, tf), negatives, limit=d_o)
        tau = float(acceptance[k])
        if negative is not None and negative[0] <= d_o:
            own = mirrored[negative[2]]
            whose = "its" if own == m.name else f"'{own}''s"
            refusal = f"nearer {whose} mirror image (d_O {negative[0]:.3f})"
        elif d_o > tau:
            refusal = f"d_O above its acceptance {tau:.3f}"
        else:
            refusal = None
        cen = np.asarray(obj.centroid, dtype=float)
        scale = math.sqrt(obj.area / m.area)  # correctly rounded, as numpy.sqrt
        rotation = float(match.rotation)
        if refine_pose and refusal is None:
            # refined below, all at once, before the Recognition is made
            jobs.append((len(out), (m.boundary, m.centroid, obj.boundary, cen, scale,
                                    rotation)))
        out.append(
            dict(
                object=obj,
                model=m.name if refusal is None else None,
                distance=d_o,
                shape_distance=float(match.distance),
                candidate=m.name,
                rotation=rotation,
                turning_rotation=rotation,
                centroid=cen,
                translation=cen - m.centroid,
                scale=scale,
                model_centroid=np.asarray(m.centroid, dtype=float),
                acceptance=tau,
                refusal=refusal,
            )
        )
    if jobs:  # refine the accepted objects' rotations, all at once (as one by one)
        rotations = _refine_centred(
            [(np.asarray(a, dtype=float), np.asarray(ca, dtype=float),
              np.asarray(o, dtype=float), co, sc, phi)
             for _, (a, ca, o, co, sc, phi) in jobs],
            _REFINE_ITERATIONS, _REFINE_MAX_POINTS, _REFINE_TOLERANCE,
        )
        for (k, _), rotation in zip(jobs, rotations, strict=True):
            out[k]["rotation"] = rotation
    return [r if isinstance(r, Recognition) else Recognition(**r) for r in out]
