"""ObjectExtractor and Recogniser: the chapter-1 object recognition (§1.4, eq. 2–6) as systems.

Thin Drake wrappers around :func:`kiel_drake.vision.contours.extract_objects` and
:func:`kiel_drake.vision.recognition.recognise`. Both have abstract ports carrying Python
objects; their outputs are pure functions of their inputs, so Drake's output cache
recomputes them only when the input changes.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from kiel_drake.vision.contours import check_grey_image, extract_objects
from kiel_drake.vision.impulse import suppress_impulses
from kiel_drake.vision.recognition import (
    DEFAULT_CIRCULARITY_TOLERANCE,
    DEFAULT_OMEGA,
    ModelLibrary,
    ObjectModel,
    recognise,
)

__all__ = ["ObjectExtractor", "Recogniser"]


class ObjectExtractor(LeafSystem):
    """Flat objects of a grey image: polygons, area, length, circularity, centroid (§1.4).

    ::

                    ┌──────────────────┐
        grey_image →│ ObjectExtractor  │→ objects
                    └──────────────────┘

    ``grey_image`` (abstract): an ``(H, W)`` uint8 numpy array, e.g. from ``GreyCamera``.
    ``objects`` (abstract): ``list[FlatObject]``, sorted by decreasing area; empty when
    the image shows no object.

    Parameters
    ----------
    suppress_impulses : bool
        Median-filter a frame that shows impulse (salt-and-pepper) noise first
        (:func:`kiel_drake.vision.impulse.suppress_impulses`; a clean frame is unchanged).
    **extract_kwargs
        Keyword arguments of :func:`kiel_drake.vision.contours.extract_objects`
        (``min_area``, ``epsilon``, ``polarity``, ...), checked here once.
    """

    def __init__(self, *, suppress_impulses: bool = False, **extract_kwargs: Any) -> None:
        super().__init__()
        # validate the parameters now, not at the first evaluation
        extract_objects(np.zeros((8, 8), np.uint8), **extract_kwargs)
        self._kwargs = dict(extract_kwargs)
        self._suppress = bool(suppress_impulses)
        self.DeclareAbstractInputPort("grey_image", AbstractValue.Make(np.zeros((1, 1), np.uint8)))
        self.DeclareAbstractOutputPort("objects", lambda: AbstractValue.Make([]), self._calc)

    def _calc(self, context, output) -> None:
        image = self.get_input_port(0).Eval(context)
        image = check_grey_image(image, "grey_image")
        if self._suppress:
            image = suppress_impulses(image)
        output.set_value(extract_objects(image, **self._kwargs))


class Recogniser(LeafSystem):
    """Recognises image objects against a model library (§1.4.2–1.4.3, eq. 2–6).

    ::

                 ┌────────────┐
        objects →│ Recogniser │→ recognitions
                 └────────────┘

    ``objects`` (abstract): ``list[FlatObject]`` (from :class:`ObjectExtractor`).
    ``recognitions`` (abstract): ``list[Recognition]``, one per object in the same order:
    accepted model name or None (and why not), distance ``d_O``, rotation relative to the
    model (rad, counter-clockwise on screen) and centre of area.

    Each model is accepted by its own threshold, derived from the library (the distances
    to the other models and to the mirror images kept as negatives; see
    :mod:`kiel_drake.vision.recognition`), unless ``threshold`` sets one for all.

    Parameters
    ----------
    library : ModelLibrary or iterable of ObjectModel
        The models (fixed at construction; an iterable is made a ModelLibrary).
    omega, threshold, circularity_tolerance, scale_invariant, skip_partial, refine_pose
        As :func:`kiel_drake.vision.recognition.recognise` (``threshold`` None: per
        model).
    """

    def __init__(
        self,
        library: ModelLibrary | Iterable[ObjectModel],
        *,
        omega: float = DEFAULT_OMEGA,
        threshold: float | None = None,
        circularity_tolerance: float = DEFAULT_CIRCULARITY_TOLERANCE,
        scale_invariant: bool = False,
        skip_partial: bool = True,
        refine_pose: bool = True,
    ) -> None:
        super().__init__()
        if isinstance(library, (ObjectModel, Mapping, str)):
            raise TypeError(
                f"library: expected a ModelLibrary or iterable of ObjectModel, got "
                f"{type(library).__name__}"
            )
        self._library = library if isinstance(library, ModelLibrary) else ModelLibrary(library)
        self._kwargs = dict(
            omega=omega,
            threshold=threshold,
            circularity_tolerance=circularity_tolerance,
            scale_invariant=scale_invariant,
            skip_partial=skip_partial,
            refine_pose=refine_pose,
        )
        recognise([], self._library, **self._kwargs)  # validate the parameters now
        self.DeclareAbstractInputPort("objects", AbstractValue.Make([]))
        self.DeclareAbstractOutputPort(
            "recognitions", lambda: AbstractValue.Make([]), self._calc
        )

    @property
    def library(self) -> ModelLibrary:
        """The model library."""
        return self._library

    def _calc(self, context, output) -> None:
        objects = self.get_input_port(0).Eval(context)
        output.set_value(recognise(objects, self._library, **self._kwargs))
