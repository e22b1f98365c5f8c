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


# ------------------------------------------------- the vectorised steps against references
def reference_approx(boundary: np.ndarray, epsilon: float):
    """The greedy Douglas–Peucker pruning written plainly: all deviations recomputed after
    every removal, vertices found by nearest point."""
    pts32 = boundary.astype(np.float32).reshape(-1, 1, 2)
    poly = cv2.approxPolyDP(pts32, epsilon, True).reshape(-1, 2).astype(np.float64)
    e_out = np.roll(poly, -1, axis=0) - poly
    e_in = np.roll(e_out, 1, axis=0)
    turn = np.abs(np.arctan2(e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0],
                             np.sum(e_in * e_out, axis=1)))
    corner = poly[int(np.argmax(turn))]
    start = int(np.argmin(np.sum((boundary - corner) ** 2, axis=1)))
    rolled = np.roll(boundary, -start, axis=0)
    poly = cv2.approxPolyDP(rolled.astype(np.float32).reshape(-1, 1, 2), epsilon, True)
    poly = poly.reshape(-1, 2).astype(np.float64)
    m = len(rolled)
    idx = np.argmin(((poly[:, None, :] - rolled[None, :, :]) ** 2).sum(axis=2), axis=1)
    idx = sorted(set(idx.tolist()))

    def deviation(j):
        a, b = idx[j - 1], idx[(j + 1) % len(idx)]
        sel = np.arange(a, b + 1) if b > a else np.concatenate((np.arange(a, m), np.arange(b + 1)))
        d = rolled[b] - rolled[a]
        q = rolled[sel] - rolled[a]
        return float(np.max(np.abs(q[:, 0] * d[1] - q[:, 1] * d[0]) / np.hypot(*d)))

    while len(idx) > 3:
        devs = [deviation(j) for j in range(len(idx))]
        j = int(np.argmin(devs))
        if devs[j] > epsilon:
            break
        del idx[j]
    ix = np.asarray(idx)
    return rolled[ix], (ix + start) % m


def noisy_outline(rng: np.random.Generator) -> np.ndarray:
    """A dense closed curve (about 1 point per px) with corners, arcs and sub-pixel noise."""
    name = ["triangle_block", "arch", "screw_spanner", "half_circle_block", "l_bracket"][
        int(rng.integers(0, 5))
    ]
    p = SHAPES[name] * PX_PER_M * rng.uniform(0.7, 1.3)
    c, s = np.cos(rng.uniform(-np.pi, np.pi)), np.sin(rng.uniform(-np.pi, np.pi))
    p = p @ np.array([[c, -s], [s, c]]).T + 256.0
    out = []
    for a, b in zip(p, np.roll(p, -1, axis=0), strict=True):
        k = max(1, int(np.ceil(np.hypot(*(b - a)))))
        out.append(a + (b - a) * (np.arange(k)[:, None] / k))
    q = np.concatenate(out)
    return q + rng.normal(0.0, 0.08, q.shape)


def test_polygon_approximation_equals_plain_greedy_pruning(scene):
    from kiel_drake.vision.contours import _approx

    curves = [o.boundary for o in extract_objects(scene[0])]
    rng = np.random.default_rng(4)
    curves += [noisy_outline(rng) for _ in range(25)]
    for q in curves:
        for eps in (0.8, 1.2, 3.0):
            poly, idx = _approx(q, eps)
            ref_poly, ref_idx = reference_approx(q, eps)
            np.testing.assert_array_equal(idx, ref_idx)
            np.testing.assert_array_equal(poly, ref_poly)


def test_line_fits_along_edges_equal_one_by_one_fits(scene):
    from kiel_drake.vision.contours import _approx, _segment_lines

    rng = np.random.default_rng(8)
    curves = [o.boundary for o in extract_objects(scene[0])] + [noisy_outline(rng)
                                                               for _ in range(10)]
    for q in curves:
        poly, idx = _approx(q, 1.2)
        m, n = len(q), len(poly)
        cum = np.concatenate(([0.0], np.cumsum(np.hypot(*(np.roll(q, -1, axis=0) - q).T))))
        chord = np.hypot(*(np.roll(poly, -1, axis=0) - poly).T)
        i0, i1 = idx, np.roll(idx, -1)
        n_in, c, u, rms = _segment_lines(q, cum, i0, i1, chord)
        for k in range(n):  # the trimmed stretch of boundary points, fitted on its own
            a, b = i0[k], i1[k]
            sel = np.arange(a, b + 1) if b >= a else np.concatenate((np.arange(a, m),
                                                                     np.arange(b + 1)))
            arc = (cum[sel] - cum[a]) % cum[-1]
            length = arc[-1] if arc[-1] > 0 else chord[k]
            trim = min(2.0, 0.2 * length)
            pts = q[sel[(arc >= trim) & (arc <= length - trim)]]
            assert n_in[k] == len(pts)
            if len(pts) < 3:
                continue
            mean = pts.mean(axis=0)
            w, v = np.linalg.eigh(np.cov((pts - mean).T, bias=True))
            np.testing.assert_allclose(c[k], mean, atol=1e-9)
            assert abs(abs(float(u[k] @ v[:, 1])) - 1.0) < 1e-9  # the principal direction
            assert rms[k] == pytest.approx(np.sqrt(max(w[0], 0.0)), abs=1e-9)


def test_contours_refined_together_or_one_by_one_alike(scene, monkeypatch):
    import kiel_drake.vision.contours as contours

    img = scene[0]
    flat = cv2.GaussianBlur(img.astype(np.float32), (0, 0), 1.0) - 115.0
    gx = cv2.Sobel(flat, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(flat, cv2.CV_32F, 0, 1, ksize=3)
    objs = extract_objects(img)
    raws = [o.contour for o in objs]
    levels = [40.0 + 5 * k for k in range(len(raws))]
    contrasts = [60.0 + 3 * k for k in range(len(raws))]
    one_by_one = [contours._refine(r, flat, gx, gy, lv, ct)
                  for r, lv, ct in zip(raws, levels, contrasts, strict=True)]
    sizes = [len(r) for r in raws]
    monkeypatch.setattr(contours, "_REMAP_ROWS", 97)  # also: sampling in several chunks
    together = contours._refine(np.concatenate(raws), flat, gx, gy,
                                np.repeat(levels, sizes), np.repeat(contrasts, sizes))
    np.testing.assert_array_equal(together, np.concatenate(one_by_one))


def test_flat_object_turning_function_is_the_plane_polygons_and_cached(scene):
    for o in extract_objects(scene[0]):
        tf = o.turning
        assert tf is o.turning
        ref = turning_function(o.plane_polygon)
        np.testing.assert_allclose(tf.breakpoints, ref.breakpoints, atol=1e-12)
        np.testing.assert_allclose(tf.angles, ref.angles, atol=1e-12)
        assert tf.perimeter == pytest.approx(o.length)
    made = FlatObject(
        polygon=np.array([[0.0, 0.0], [0.0, 2.0], [3.0, 0.0]]), area=3.0, length=0.0,
        normalised_area=0.0, centroid=np.zeros(2), whole=True,
        contour=np.zeros((3, 2), np.int64), boundary=np.zeros((3, 2)),
    )
    assert made.turning.area == pytest.approx(3.0)  # computed on first use


def test_order_statistics_as_numpy():
    from kiel_drake.vision.contours import _median, _percentile

    rng = np.random.default_rng(12)
    for n in (1, 2, 3, 10, 11, 1000, 4097):
        x = (rng.normal(size=n) * 40).astype(np.float32)
        assert _median(x) == pytest.approx(float(np.median(x)), abs=1e-4)
        for q in (0.0, 0.1, 50.0, 99.9, 100.0):
            assert _percentile(x, q) == pytest.approx(float(np.percentile(x, q)), abs=1e-4)


def test_polygons_of_several_objects_at_once_as_one_by_one(scene):
    from kiel_drake.vision.contours import _simple_polygon, _simple_polygons

    objs = extract_objects(scene[0])
    boundaries = [o.boundary for o in objs]
    raws = [o.contour for o in objs]
    # a boundary whose polygon is not simple (a figure eight) takes the retry path
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    eight = np.column_stack((200 + 60 * np.sin(t), 200 + 40 * np.sin(2 * t)))
    boundaries.append(eight)
    raws.append(np.round(eight).astype(np.int64))
    together = _simple_polygons(boundaries, raws, 1.2)
    for (poly, tf), b, r in zip(together, boundaries, raws, strict=True):
        ref_poly, ref_tf = _simple_polygon(b, r, 1.2)
        np.testing.assert_array_equal(poly, ref_poly)
        assert (tf is None) == (ref_tf is None)
        if tf is not None:
            np.testing.assert_array_equal(tf.angles, ref_tf.angles)
    assert together[-1][1] is None  # no simple polygon of a figure eight


def test_an_acute_tip_notched_by_two_short_edges_is_one_corner():
    """A drawn scene whose triangle's acute tip zigzags on the sub-pixel boundary: Douglas–
    Peucker leaves a notch of two short edges there (5 vertices before the two-edge chamfer
    rule); the corner is restored from the lines of the two long edges."""
    from kiel_drake.benchmarks.recognition import random_scene

    rng = np.random.default_rng(1008)
    truths = random_scene(rng, [*SHAPES, "screw_nut"], scale_range=(0.5, 1.0))
    objects = extract_objects(render_scene(truths, rng=rng))
    near = [o for o in objects if np.hypot(*(o.centroid - [440.0, 110.0])) < 25.0]
    assert len(near) == 1
    assert near[0].polygon.shape[0] == 3
    tip = near[0].polygon[np.argmin(near[0].polygon[:, 1])]
    assert np.hypot(*(tip - [478.6, 70.8])) < 1.0
