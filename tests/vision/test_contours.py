"""Segmentation, contours and polygons of flat objects (report §1.4–1.4.3)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from kiel_drake.benchmarks.recognition import PX_PER_M, GroundTruth, render_scene
from kiel_drake.vision.contours import FlatObject, extract_objects
from kiel_drake.vision.shapes import SHAPES, polygon_area
from kiel_drake.vision.turning import turning_function


def shoelace(p: np.ndarray) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def flat_image(value: int = 120, size: int = 128) -> np.ndarray:
    return np.full((size, size), value, np.uint8)


def draw(img: np.ndarray, poly: np.ndarray, value: int) -> np.ndarray:
    """Exact-coverage anti-aliasing: 8× supersampled fill, area-averaged."""
    ss = 8
    h, w = img.shape
    fine = np.zeros((h * ss, w * ss), np.uint8)
    pts = ((np.asarray(poly, float) + 0.5) * ss - 0.5) * 16
    cv2.fillPoly(fine, [np.round(pts).astype(np.int32)], 255, cv2.LINE_8, 4)
    cov = cv2.resize(fine, (w, h), interpolation=cv2.INTER_AREA).astype(float) / 255.0
    return np.round(img * (1 - cov) + value * cov).astype(np.uint8)


@pytest.fixture(scope="module")
def scene():
    truths = [
        GroundTruth("triangle_block", (120.0, 110.0), 0.4, 1.1),
        GroundTruth("arch", (360.0, 130.0), -1.2, 0.9),
        GroundTruth("screw_nut", (100.0, 380.0), 2.0, 1.0),
        GroundTruth("half_circle_block", (380.0, 390.0), 3.0, 1.15),
        GroundTruth("l_bracket", (240.0, 260.0), 0.9, 0.85),
    ]
    img = render_scene(truths, rng=np.random.default_rng(3))
    return img, truths


def test_objects_found_with_subpixel_features(scene):
    img, truths = scene
    objs = extract_objects(img)
    assert len(objs) == len(truths)
    assert all(isinstance(o, FlatObject) for o in objs)
    for t in truths:
        d = [np.hypot(*(o.centroid - t.centroid)) for o in objs]
        o = objs[int(np.argmin(d))]
        assert min(d) < 0.3  # centre of area within 0.3 px
        true_area = abs(polygon_area(SHAPES[t.name])) * (t.scale * PX_PER_M) ** 2
        assert o.area == pytest.approx(true_area, rel=0.02)
        assert o.whole
        assert o.normalised_area == pytest.approx(o.area / o.length**2)
        assert o.contour.dtype.kind == "i" and o.contour.shape[1] == 2
        assert o.boundary.shape[1] == 2
        assert o.polygon.shape[0] >= 3


def test_sorted_by_area_and_circularity_meaning(scene):
    objs = extract_objects(scene[0])
    areas = [o.area for o in objs]
    assert areas == sorted(areas, reverse=True)
    for o in objs:
        assert 0 < o.normalised_area < 1 / (4 * np.pi) + 1e-3  # disc is the maximum


def test_orientation_interior_on_the_left_in_y_up_frame(scene):
    for o in extract_objects(scene[0]):
        assert shoelace(o.polygon) < 0  # (u, v), v down
        assert shoelace(o.plane_polygon) > 0  # (u, -v): counter-clockwise
        tf = turning_function(o.plane_polygon)
        np.testing.assert_allclose(tf.vertices[0], o.plane_polygon[0])


def test_rectangle_polygon_has_four_corners():
    img = draw(flat_image(110, 160), np.array([[30.3, 40.2], [120.6, 40.2], [120.6, 100.7],
                                               [30.3, 100.7]]), 210)
    (o,) = extract_objects(img)
    assert o.polygon.shape[0] == 4
    assert o.area == pytest.approx(90.3 * 60.5, rel=0.01)
    np.testing.assert_allclose(o.centroid, [75.45, 70.45], atol=0.15)
    assert o.length == pytest.approx(2 * (90.3 + 60.5), rel=0.01)


def test_dark_objects_and_polarity():
    img = draw(flat_image(150, 128), np.array([[30, 30], [90, 35], [60, 95]], float), 40)
    for pol in ("dark", "auto"):
        objs = extract_objects(img, polarity=pol)
        assert len(objs) == 1 and objs[0].polygon.shape[0] == 3
    assert extract_objects(img, polarity="bright") == []


def test_border_objects_are_not_whole():
    img = draw(flat_image(100, 128), np.array([[-5, 40], [50, 40], [50, 90], [-5, 90]], float),
               220)
    (o,) = extract_objects(img)
    assert not o.whole


def test_specks_dropped_by_min_area():
    img = draw(flat_image(100, 128), np.array([[20, 20], [70, 20], [70, 60], [20, 60]], float),
               220)
    img[100:103, 100:103] = 230
    assert len(extract_objects(img, min_area=30)) == 1
    assert len(extract_objects(img, min_area=5000)) == 0


def test_uneven_light_noise_and_shadow_alone_give_no_object():
    img = render_scene([], rng=np.random.default_rng(5))
    assert extract_objects(img) == []


@pytest.mark.parametrize("value", [0, 255, 128])
def test_uniform_images_give_empty_list(value):
    assert extract_objects(flat_image(value)) == []


def test_single_channel_3d_image_accepted():
    img = draw(flat_image(100, 96), np.array([[20, 20], [70, 20], [70, 60], [20, 60]], float),
               220)
    assert len(extract_objects(img[:, :, None])) == 1


@pytest.mark.parametrize(
    "image, exc, match",
    [
        (np.zeros((32, 32), np.float64), ValueError, "uint8"),
        (np.zeros((32, 32), np.uint16), ValueError, "uint8"),
        (np.zeros((32, 32, 3), np.uint8), ValueError, r"\(H, W\)"),
        (np.zeros(32, np.uint8), ValueError, r"\(H, W\)"),
        (np.zeros((2, 40), np.uint8), ValueError, "3 × 3"),
        ([[0, 1], [2, 3]], TypeError, "numpy"),
    ],
)
def test_bad_images_raise(image, exc, match):
    with pytest.raises(exc, match=match):
        extract_objects(image)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"polarity": "light"}, "polarity"),
        ({"epsilon": 0.0}, "epsilon"),
        ({"min_area": -1}, "min_area"),
        ({"blur_sigma": float("nan")}, "blur_sigma"),
        ({"background_size": -3}, "background_size"),
    ],
)
def test_bad_parameters_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        extract_objects(flat_image(), **kwargs)


def test_non_contiguous_image_and_no_flattening():
    img = draw(flat_image(100, 200), np.array([[40, 40], [120, 40], [120, 90], [40, 90]], float),
               220)
    view = img[:, ::2]  # non-contiguous
    assert len(extract_objects(view)) == 1
    assert len(extract_objects(img, background_size=0)) == 1
