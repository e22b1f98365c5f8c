"""Objects lying on top of other objects, on synthetic images with known geometry."""

import cv2
import numpy as np
import pytest

from kiel_drake.vision.contours import extract_objects
from kiel_drake.vision.stacked import extract_stacked_objects, objects_on_top

TABLE, BASE, TOP = 60, 150, 230


def _scene(top_centre=(200.0, 210.0), top_half=(22, 14), angle=20.0, dark_edge=True):
    """A dark table, a grey disc (the support) and a bright rotated rectangle on it, drawn
    8x larger and reduced (anti-aliased edges); the disc shows a dark side strip."""
    s = 8
    big = np.full((400 * s, 400 * s), TABLE, np.uint8)
    cv2.circle(big, (200 * s, 200 * s), 45 * s, BASE, -1)
    if dark_edge:  # the side face of a raised object, seen as a dark crescent
        cv2.ellipse(big, (200 * s, 200 * s), (45 * s, 45 * s), 0, 100, 170, 10, 2 * s)
    box = cv2.boxPoints(((top_centre[0] * s, top_centre[1] * s),
                         (2 * top_half[0] * s, 2 * top_half[1] * s), angle))
    cv2.fillPoly(big, [np.round(box).astype(np.int32)], TOP)
    image = cv2.resize(big, (400, 400), interpolation=cv2.INTER_AREA)
    return image, box / s


def test_the_object_on_top_is_found_with_its_outline():
    image, box = _scene()
    on_table = extract_objects(image)
    assert len(on_table) == 1  # seen from above, the pair is one outer contour
    found = objects_on_top(image, on_table[0])
    assert len(found) == 1
    top = found[0]
    assert top.whole
    # area and centre of the rectangle (pixel-centre convention: -0.5 px shift of the drawing)
    assert top.area == pytest.approx(4 * 22 * 14, rel=0.02)
    assert np.allclose(top.centroid, np.mean(box, axis=0) - 0.5, atol=0.15)
    assert len(top.polygon) == 4


def test_extract_stacked_objects_names_the_support():
    image, _ = _scene()
    stacked = extract_stacked_objects(image)
    assert [s.support for s in stacked] == [None, 0]
    assert stacked[1].object.area < stacked[0].object.area


def test_nothing_on_top_and_overhang():
    image, _ = _scene(top_centre=(330.0, 330.0))  # the rectangle lies on the table instead
    bases = extract_objects(image)
    assert len(bases) == 2
    assert all(objects_on_top(image, b) == [] for b in bases)
    image, _ = _scene(top_centre=(200.0, 245.0), top_half=(16, 12), angle=0.0)  # overhangs
    outer = extract_objects(image)
    assert len(outer) == 1  # merged with its support
    found = objects_on_top(image, outer[0])
    assert len(found) == 1 and not found[0].whole  # cut by its support's rim


def test_bad_input():
    image, _ = _scene()
    with pytest.raises(TypeError, match="FlatObject"):
        objects_on_top(image, "disc")
    with pytest.raises(ValueError, match="margin_px"):
        objects_on_top(image, extract_objects(image)[0], margin_px=-1)
    with pytest.raises((TypeError, ValueError)):
        objects_on_top(image.astype(float), extract_objects(image)[0])
