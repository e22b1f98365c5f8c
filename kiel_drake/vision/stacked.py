"""Flat objects lying on top of other flat objects (report §1.6: "to allow that two objects
are rearranged upon each other, z stores the vertical offset").

Seen from above, an object put on top of another one lies inside the lower object's outer
contour, so :func:`kiel_drake.vision.contours.extract_objects` (outer contours only) sees the
pair as the lower object. The upper object is visible only by its grey level, which must
be brighter than the lower object's: under the overhead light the side faces of raised
objects are seen as dark strips along their edges, so an upper object darker than its
support could not be told from them (a premise of the scene, like the report's dark
table). :func:`objects_on_top` finds it: the lower object's region,
shrunk by ``margin_px`` (1 px: its anti-aliased rim is darker than its surface, so it cannot
look like a brighter object), is cut out of the image,
everything around it is set to the lower object's own (median) grey level, and the same
segmentation (:func:`extract_objects`, the median grey level taken as "table") runs on that
patch. The objects found are returned in image coordinates, like any other.

An upper object that overhangs its support (reaches the shrunk rim) is returned with
``whole = False``: its outline is cut, so the recogniser reports it unmatched.

Hand-written: the cut-out and the re-use of the segmentation; OpenCV does the masks.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from kiel_drake.vision.contours import FlatObject, check_grey_image, extract_objects

__all__ = ["objects_on_top", "extract_stacked_objects", "StackedObject"]


def _shifted(obj: FlatObject, offset: np.ndarray, whole: bool) -> FlatObject:
    moved = dataclasses.replace(
        obj,
        polygon=obj.polygon + offset,
        centroid=np.asarray(obj.centroid) + offset,
        contour=obj.contour + offset.astype(np.int64),
        boundary=obj.boundary + offset,
        whole=whole,
    )
    if "turning" in obj.__dict__:  # the turning function does not depend on the position
        moved.__dict__["turning"] = obj.__dict__["turning"]
    return moved


def objects_on_top(image: np.ndarray, base: FlatObject, *, margin_px: int = 1,
                   min_area: float = 40.0, min_contrast: float = 20.0,
                   epsilon: float = 1.2) -> list[FlatObject]:
    """Objects lying on ``base`` (one of ``extract_objects(image)``), largest first.

    ``base`` must cover more than half of its own bounding box (its median grey level is
    taken for its surface); an upper object must be brighter than it by ``min_contrast``
    grey levels.
    """
    img = check_grey_image(image)
    if not isinstance(base, FlatObject):
        raise TypeError(f"base: expected a FlatObject, got {type(base).__name__}")
    if margin_px < 0:
        raise ValueError(f"margin_px must be >= 0, got {margin_px}")
    h, w = img.shape
    pad = 4
    x, y, bw, bh = cv2.boundingRect(base.contour.reshape(-1, 1, 2).astype(np.int32))
    x0, y0 = max(0, x - pad), max(0, y - pad)
    x1, y1 = min(w, x + bw + pad), min(h, y + bh + pad)
    patch = img[y0:y1, x0:x1].copy()
    mask = np.zeros(patch.shape, np.uint8)
    cv2.drawContours(mask, [base.contour.reshape(-1, 1, 2).astype(np.int32)], -1, 1,
                     thickness=-1, offset=(-x0, -y0))
    if margin_px:
        kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (2 * margin_px + 1,) * 2)
        mask = cv2.erode(mask, kernel)
    inside = mask > 0
    if inside.sum() < 2 * min_area:
        return []
    level = int(np.median(patch[inside]))
    patch[~inside] = level
    found = extract_objects(patch, min_area=min_area, min_contrast=min_contrast,
                            epsilon=epsilon, background_size=0, polarity="bright")
    # an object reaching the shrunk rim is cut by it: not wholly on top
    rim = inside & ~cv2.erode(mask, np.ones((3, 3), np.uint8)).astype(bool)
    offset = np.array([x0, y0], dtype=float)
    result = []
    for obj in found:
        c = obj.contour
        u = np.clip(c[:, 0], 0, patch.shape[1] - 1)
        v = np.clip(c[:, 1], 0, patch.shape[0] - 1)
        touches = bool(rim[v, u].any()) or bool((~inside[v, u]).any())
        result.append(_shifted(obj, offset, whole=obj.whole and not touches))
    return result


@dataclasses.dataclass(frozen=True)
class StackedObject:
    """An object of the scene and what it lies on: ``support`` is None on the table, else
    the index (into the same list) of the object below it."""

    object: FlatObject
    support: int | None


def extract_stacked_objects(image: np.ndarray, **kwargs) -> list[StackedObject]:
    """Every object of ``image``: those on the table first (as :func:`extract_objects`),
    then those lying on one of them (one level of stacking), each with its support."""
    img = check_grey_image(image)
    on_table = extract_objects(img, **kwargs)
    result = [StackedObject(o, None) for o in on_table]
    for i, base in enumerate(on_table):
        if not base.whole:
            continue
        result.extend(StackedObject(o, i) for o in objects_on_top(img, base))
    return result
