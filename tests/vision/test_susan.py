"""SUSAN corner detector (Smith & Brady 1997; report §4.2)."""

import cv2
import numpy as np
import pytest

from kiel_drake.vision.susan import MASK_OFFSETS, susan_corners, susan_response


def render(polygons, size=(200, 200), fg=180, bg=60, blur=0.8, noise=2.0, seed=0, aa=False):
    """Polygons on a background, slightly defocused (Gaussian sigma 0.8 px) and noisy."""
    img = np.full(size, bg, np.uint8)
    line = cv2.LINE_AA if aa else cv2.LINE_8
    for poly in polygons:
        cv2.fillPoly(img, [np.asarray(poly, np.int32)], fg, lineType=line)
    img = cv2.GaussianBlur(img, (0, 0), blur)
    rng = np.random.default_rng(seed)
    return np.clip(img + rng.normal(0, noise, img.shape), 0, 255).astype(np.uint8)


def assert_matches(found, expected, tol):
    """Every vertex has a corner within tol px per axis, and every corner is near a vertex."""
    expected = np.asarray(expected, float)
    assert len(found) == len(expected), found
    d = np.abs(found[:, None] - expected[None]).max(axis=2)
    assert d.min(0).max() <= tol, d.min(0)
    assert d.min(1).max() <= tol, d.min(1)


def test_mask_has_37_pixels():
    assert len(MASK_OFFSETS) == 37
    assert np.all((MASK_OFFSETS**2).sum(1) <= 3.4**2)


def test_square_corners():
    square = [[40, 50], [120, 50], [120, 130], [40, 130]]
    c = susan_corners(render([square]))
    assert_matches(c, square, 2)
    assert c.dtype == float and c.shape[1] == 2


def test_triangle_corners():
    tri = [[100, 30], [170, 150], [30, 150]]
    assert_matches(susan_corners(render([tri])), tri, 2)


def test_l_shape_including_concave_corner():
    ell = [[30, 30], [150, 30], [150, 70], [80, 70], [80, 170], [30, 170]]
    # The concave vertex is found on the dark side, about 2 px diagonally from the vertex
    # (fillPoly paints the boundary pixels bright, so the dark corner starts at (81, 71)).
    assert_matches(susan_corners(render([ell], noise=1.0)), ell, 3.0)
    convex = np.delete(np.array(ell, float), 3, axis=0)
    found = susan_corners(render([ell], noise=1.0))
    assert np.abs(found[:, None] - convex[None]).max(axis=2).min(0).max() <= 2


def test_dark_object_on_bright_background():
    square = [[60, 60], [140, 60], [140, 140], [60, 140]]
    assert_matches(susan_corners(render([square], fg=40, bg=200)), square, 2)


@pytest.mark.parametrize(
    "make",
    [
        lambda img: img,  # flat
        lambda img: cv2.rectangle(img, (80, -10), (300, 300), 170, -1),  # straight edge
        lambda img: cv2.fillPoly(img, [np.array([[0, 0], [120, 0], [60, 199], [0, 199]])], 170),
        lambda img: cv2.circle(img, (100, 100), 50, 170, -1, cv2.LINE_AA),  # smooth curve
    ],
)
def test_no_corners_on_flat_edges_and_curves(make):
    img = make(np.full((200, 200), 60, np.uint8))
    img = np.clip(
        cv2.GaussianBlur(img, (0, 0), 0.8) + np.random.default_rng(1).normal(0, 2, img.shape),
        0,
        255,
    ).astype(np.uint8)
    assert susan_corners(img).shape == (0, 2)


def test_threshold_t_controls_contrast_sensitivity():
    square = [[40, 50], [120, 50], [120, 130], [40, 130]]
    faint = render([square], fg=100, bg=60, noise=0.5)  # contrast 40 grey levels
    assert_matches(susan_corners(faint, t=8), square, 2)
    assert len(susan_corners(faint, t=25)) == 0  # below the brightness threshold


def test_antialiased_edges_need_a_smaller_t():
    square = [[40, 50], [120, 50], [120, 130], [40, 130]]
    img = render([square], aa=True)
    assert_matches(susan_corners(img, t=20), square, 2)


def test_response_map_and_options():
    square = [[40, 50], [120, 50], [120, 130], [40, 130]]
    img = render([square])
    R = susan_response(img)
    assert R.shape == img.shape and R.dtype == np.float32
    assert R.max() > 0 and R.min() == 0
    assert R.max() <= len(MASK_OFFSETS) / 2
    raw = susan_response(img, suppress_false=False)
    assert np.count_nonzero(raw) >= np.count_nonzero(R)
    assert len(susan_corners(img, max_corners=2)) == 2
    strongest = susan_corners(img)
    assert np.array_equal(susan_corners(img, max_corners=2), strongest[:2])


def test_tiny_and_bad_images():
    assert susan_corners(np.zeros((7, 7), np.uint8)).shape == (0, 2)  # smallest accepted
    with pytest.raises(ValueError, match="at least 7 × 7"):
        susan_corners(np.zeros((3, 3), np.uint8))
    with pytest.raises(ValueError, match="empty"):
        susan_corners(np.zeros((0, 5), np.uint8))
    with pytest.raises(ValueError, match="2-D grey"):
        susan_corners(np.zeros((10, 10, 3), np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        susan_corners(np.zeros((10, 10), np.float32))
    with pytest.raises(TypeError):
        susan_corners([[1, 2], [3, 4]])
    with pytest.raises(ValueError, match="t must be positive"):
        susan_corners(np.zeros((10, 10), np.uint8), t=0)
    with pytest.raises(ValueError, match="geometric threshold"):
        susan_corners(np.zeros((10, 10), np.uint8), g=50)
    with pytest.raises(ValueError, match="nms_radius"):
        susan_corners(np.zeros((10, 10), np.uint8), nms_radius=0)


def test_512_image_runs():
    rng = np.random.default_rng(2)
    polys = []
    for _ in range(12):
        x, y = rng.integers(20, 440, 2)
        polys.append([[x, y], [x + 50, y + 5], [x + 40, y + 45]])
    img = render(polys, size=(512, 512))
    c = susan_corners(img)
    assert 20 <= len(c) <= 60
