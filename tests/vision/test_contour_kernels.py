"""The numba kernels of the contour stage equal their numpy twins in contours.py."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from kiel_drake.benchmarks.recognition import SHAPES, random_scene, render_scene
from kiel_drake.vision import contours as C

K = pytest.importorskip("kiel_drake.vision.contour_kernels")

NAMES = [*SHAPES, "screw_nut"]


def scene(seed: int) -> np.ndarray:
    return render_scene(random_scene(np.random.default_rng(seed), NAMES))


@pytest.fixture(scope="module")
def stages():
    """The intermediate arrays of extract_objects on a few scenes."""
    out = []
    for seed in (0, 1, 2):
        img = scene(seed)
        gray = img.astype(np.float32)
        blur = cv2.GaussianBlur(gray, (0, 0), 1.0)
        bg = C._background(blur, 256)
        bright = C._auto_bright(blur, bg)
        flat = blur - bg if bright else bg - blur
        f8 = np.clip(flat, 0, 255).astype(np.uint8)
        thr, _ = cv2.threshold(f8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        mask = cv2.morphologyEx((flat > thr).view(np.uint8), cv2.MORPH_OPEN, C._BOX3)
        cs, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        cs = [c for c in cs if c.shape[0] >= 20]
        gx = cv2.Sobel(flat, cv2.CV_32F, 1, 0, ksize=3)
        gy = cv2.Sobel(flat, cv2.CV_32F, 0, 1, ksize=3)
        out.append((blur, bg, flat, float(thr), cs, gx, gy))
    return out


def boundaries_of(stage):
    _, _, flat, thr, cs, gx, gy = stage
    levels = [C._object_level(flat, c, thr, 30.0) for c in cs]
    sizes = [c.shape[0] for c in cs]
    ref = C._refine(np.concatenate([c.reshape(-1, 2) for c in cs]), flat, gx, gy,
                    np.repeat([lv[0] for lv in levels], sizes),
                    np.repeat([lv[1] for lv in levels], sizes))
    return np.split(ref, np.cumsum(sizes)[:-1]), [c.reshape(-1, 2) for c in cs]


def test_kernels_are_in_use():
    assert C._compiled() is K  # numba is a dependency: the fast path runs


def test_extract_objects_same_with_and_without_kernels(monkeypatch):
    imgs = [scene(s) for s in range(4)]
    fast = [C.extract_objects(i) for i in imgs]
    monkeypatch.setattr(C, "_compiled", lambda: None)
    slow = [C.extract_objects(i) for i in imgs]
    assert sum(len(f) for f in fast) > 20
    for f, s in zip(fast, slow, strict=True):
        assert len(f) == len(s)
        for a, b in zip(f, s, strict=True):
            np.testing.assert_array_equal(a.polygon, b.polygon)
            np.testing.assert_array_equal(a.boundary, b.boundary)
            assert (a.area, a.length, a.whole) == (b.area, b.length, b.whole)


def test_select_and_order_stats_on_random_inputs():
    rng = np.random.default_rng(0)
    for n in (1, 2, 3, 10, 63, 64, 65, 1000, 5001):
        for kind in ("normal", "ints", "heavy"):
            x = rng.normal(size=n)
            if kind == "ints":
                x = rng.integers(0, 4, n).astype(float)
            elif kind == "heavy":
                x = rng.standard_cauchy(n)
            x = x.astype(np.float32)
            srt = np.sort(x)
            for k in {0, n // 2, n - 1}:
                assert K.select(x.copy(), k) == srt[k]
                r1 = min(k + 1, n - 1)
                assert K.order_stats(x.copy(), k, r1) == (srt[k], srt[r1])
            assert K._median(x.copy()) == C._median(x)


def auto_bright_of_tails(blur, bg):
    """The polarity from deviation_tails (as flattened_tails' tails decide it)."""
    n, n_low, n_high = C._tail_sizes(blur.shape)
    return C._bright_of_tails(n, *K.deviation_tails(blur, bg, n_low, n_high))


def full_rows(bg):
    """flattened's table arguments for a full-size table (the identity vertical pass)."""
    r, z = C._identity_rows(bg.shape[0])
    return bg, r, r, z


def test_deviation_tails_and_auto_bright(stages):
    rng = np.random.default_rng(1)
    for blur, bg, *_ in stages:
        assert auto_bright_of_tails(blur, bg) == C._auto_bright(blur, bg)
        dev = np.sort((blur[::2, ::2] - bg[::2, ::2]).ravel())
        low, high = K.deviation_tails(blur, bg, 70, 80)
        np.testing.assert_array_equal(low, dev[:70])
        np.testing.assert_array_equal(high, dev[-80:])
    for shape in ((3, 3), (5, 8), (33, 17), (200, 101)):
        blur = rng.normal(100, 30, shape).astype(np.float32)
        bg = rng.normal(100, 5, shape).astype(np.float32)
        assert auto_bright_of_tails(blur, bg) == C._auto_bright(blur, bg)
        blur = 2 * bg - blur  # the other polarity
        assert auto_bright_of_tails(blur, bg) == C._auto_bright(blur, bg)


def test_table_spread(stages):
    for _, _, flat, thr, *_ in stages:
        above = flat > thr
        table = flat[::3, ::3][~above[::3, ::3]]
        med = C._median(table)
        mad = C._median(np.abs(table - med))
        assert K.table_spread(flat, above) == (med, mad)


def test_above_count_spread(stages):
    """The fused pass equals above_count and table_spread."""
    rng = np.random.default_rng(12)
    flats = [s[2] for s in stages] + [rng.normal(0, 10, shape).astype(np.float32)
                                      for shape in ((3, 3), (4, 7), (31, 17), (100, 203))]
    for flat in flats:
        for thr in (30.0, 5.0, float(np.median(flat)), float(flat.max()) + 1.0):
            out, ref = np.empty(flat.shape, bool), np.empty(flat.shape, bool)
            n, med, mad, total = K.above_count_spread(flat, thr, out)
            assert n == K.above_count(flat, thr, ref)
            np.testing.assert_array_equal(out, ref)
            assert (med, mad) == K.table_spread(flat, ref)
            # the sum above (cv2.mean's numerator), in float64 and in another order
            assert total == pytest.approx(cv2.mean(flat, ref.view(np.uint8))[0] * n,
                                          rel=1e-12, abs=1e-9)
            assert total == pytest.approx(flat[ref].astype(np.float64).sum(), rel=1e-12,
                                          abs=1e-9)
    none = np.full((5, 5), 100.0, np.float32)  # no table: NaN
    assert np.isnan(K.above_count_spread(none, 1.0, np.empty((5, 5), bool))[1])


def test_ring_medians(stages):
    for _, _, flat, thr, cs, *_ in stages:
        for c in cs:
            fast = C._object_level(flat, c, thr, 1.0, K)
            assert fast == C._object_level(flat, c, thr, 1.0)
            assert fast != (thr, 1.0)  # the medians were taken
    # a mask without interior: the defaults
    roi = np.ones((9, 9), np.float32)
    one = np.zeros((9, 9), np.uint8)
    one[4, 4] = 1
    assert np.isnan(K.ring_medians(roi, cv2.erode(one, C._BOX5), cv2.dilate(one, C._BOX7),
                                   cv2.dilate(one, C._BOX3))[0])


def test_object_levels_of_all_contours_at_once(stages):
    """_object_levels (the filled contours in one buffer, one kernel call) equals
    _object_level (numpy) contour by contour, defaults included."""
    tiny = np.array([[[3, 3]], [[4, 3]], [[4, 4]]], np.int32)  # no interior: the defaults
    for _, _, flat, thr, cs, *_ in stages:
        h, w = flat.shape
        edge = np.array([[[0, 0]], [[40, 0]], [[40, 30]], [[0, 30]]], np.int32)
        corner = np.array([[[w - 30, h - 25]], [[w - 1, h - 25]], [[w - 1, h - 1]],
                           [[w - 30, h - 1]]], np.int32)
        contours = [*cs, tiny, edge, corner]
        levels, contrasts = C._object_levels(K, flat, contours, thr, 7.0)
        ref = [C._object_level(flat, c, thr, 7.0) for c in contours]
        assert levels.tolist() == [r[0] for r in ref]
        assert contrasts.tolist() == [r[1] for r in ref]
        assert ref[len(cs)] == (thr, 7.0)


def test_grey_range_flattened_above_count(stages):
    rng = np.random.default_rng(4)
    for img in (scene(0), rng.integers(3, 200, (7, 5)).astype(np.uint8),
                np.array([[9, 0, 255], [3, 4, 5], [6, 7, 8]], np.uint8),
                np.full((3, 3), 7, np.uint8)):
        out = np.empty(img.shape, np.float32)
        assert K.grey_range(img, out) == (int(img.min()), int(img.max()))
        np.testing.assert_array_equal(out, img.astype(np.float32))
    for blur, bg, *_ in stages:
        blur, bg = blur.copy(), bg.copy()
        blur[0, :4] = bg[0, :4]  # zero differences (numpy's maximum gives +0.0)
        blur[1, :4] = bg[1, :4] + 300.0  # above 255
        blur[2, 0], bg[2, 0], blur[2, 1], bg[2, 1] = -0.0, 0.0, 0.0, -0.0  # d = -0.0
        for bright in (True, False):
            ref = blur - bg if bright else bg - blur
            pos = np.maximum(ref, 0.0)
            f8ref = np.minimum(pos, 255.0).astype(np.uint8)
            flat, p, f8 = (np.empty_like(blur), np.empty_like(blur),
                           np.empty(blur.shape, np.uint8))
            total, hist = K.flattened(blur, *full_rows(bg), bright, flat, p, f8)
            assert flat.tobytes() == ref.tobytes()
            assert p.tobytes() == pos.tobytes()
            np.testing.assert_array_equal(f8, f8ref)
            # the sum (cv2.sumElems', in float64 in another order) and the histogram
            assert total == pytest.approx(cv2.sumElems(pos)[0], rel=1e-12)
            np.testing.assert_array_equal(hist, np.bincount(f8ref.ravel(), minlength=256))
            b2 = blur.copy()  # in place, as extract_objects calls it
            assert K.flattened(b2, *full_rows(bg), bright, b2, p, f8)[0] == total
            assert b2.tobytes() == ref.tobytes()
        flat = blur - bg
        vals = np.unique(flat[::17, ::13])
        # (Python floats, as extract_objects passes: numpy compares them in float32)
        for thr in (30.0, float(vals[len(vals) // 2]), float(np.nextafter(float(vals[5]), -np.inf)),
                    float(vals[0]) - 1.0):
            out = np.empty(flat.shape, bool)
            n = K.above_count(flat, thr, out)
            np.testing.assert_array_equal(out, flat > thr)
            assert n == np.count_nonzero(flat > thr)


def test_flattened_tails(stages):
    """The fused pass equals flattened (bright) and deviation_tails, and decides the
    polarity as _auto_bright."""
    rng = np.random.default_rng(7)
    cases = [(b, g) for b, g, *_ in stages]
    for shape in ((3, 3), (5, 8), (33, 17), (200, 101)):
        bg = rng.normal(100, 5, shape).astype(np.float32)
        blur = rng.normal(100, 30, shape).astype(np.float32)
        cases += [(blur, bg), (2 * bg - blur, bg)]  # both polarities
    for blur, bg in cases:
        blur, bg = blur.copy(), bg.copy()
        blur[0, :2] = bg[0, :2]  # zero differences
        if blur.shape[0] > 2:
            blur[2, 0], bg[2, 0] = -0.0, 0.0  # d = -0.0
        n, n_low, n_high = C._tail_sizes(blur.shape)
        flat, p, f8 = np.empty_like(blur), np.empty_like(blur), np.empty(blur.shape, np.uint8)
        low, high, total, hist = K.flattened_tails(blur, *full_rows(bg), flat, p, f8, n_low,
                                                   n_high)
        ref_low, ref_high = K.deviation_tails(blur, bg, n_low, n_high)
        assert low.tobytes() == ref_low.tobytes()
        assert high.tobytes() == ref_high.tobytes()
        rflat, rp, rf8 = np.empty_like(blur), np.empty_like(blur), np.empty(blur.shape, np.uint8)
        assert K.flattened(blur, *full_rows(bg), True, rflat, rp, rf8)[0] == total
        assert flat.tobytes() == rflat.tobytes()
        assert p.tobytes() == rp.tobytes()
        np.testing.assert_array_equal(f8, rf8)
        np.testing.assert_array_equal(hist, np.bincount(rf8.ravel(), minlength=256))
        assert total == pytest.approx(rp.astype(np.float64).sum(), rel=1e-12)
        assert C._bright_of_tails(n, low, high) == C._auto_bright(blur, bg)


def upsampled(small, shape):
    out = np.empty(shape, np.float32)
    K.upsampled(*C._background_rows_of(K, small, shape), out)
    return out


def test_upsampling_equals_cv2_resize():
    """lerp_rows and upsampled (IPP's bilinear resize: fma) equal cv2.resize bit for bit,
    on the sizes extract_objects resizes between and on random ones; without IPP
    _lerp_is_resize tells when they do not (extract_objects then takes cv2.resize)."""
    rng = np.random.default_rng(21)
    sizes = [((64, 64), (512, 512)), ((32, 32), (256, 256)), ((41, 41), (333, 333)),
             ((40, 51), (327, 412)), ((8, 8), (64, 71)), ((3, 2), (24, 19))]
    sizes += [((int(a), int(b)), (int(a * c), int(b * d)))
              for a, b, c, d in zip(rng.integers(2, 90, 40), rng.integers(2, 90, 40),
                                    rng.uniform(1, 9, 40), rng.uniform(1, 9, 40), strict=True)]
    ipp = cv2.ipp.useIPP()
    for small_shape, shape in sizes:
        for small in (rng.uniform(0, 255, small_shape).astype(np.float32),
                      cv2.GaussianBlur(rng.uniform(0, 255, small_shape).astype(np.float32),
                                       (0, 0), 2.0)):
            ref = cv2.resize(small, shape[::-1], interpolation=cv2.INTER_LINEAR)
            if ipp:
                assert upsampled(small, shape).tobytes() == ref.tobytes(), (small_shape, shape)
                assert C._lerp_is_resize(K, small_shape, shape, True)
    # a side of one pixel: cv2 takes other code (never in extract_objects: its reduced
    # table is at least 8 px wide); detected
    for small_shape, shape in (((1, 1), (9, 9)), ((1, 27), (1, 188)), ((22, 1), (66, 1))):
        small = rng.uniform(0, 255, small_shape).astype(np.float32)
        same = upsampled(small, shape).tobytes() == cv2.resize(
            small, shape[::-1], interpolation=cv2.INTER_LINEAR).tobytes()
        assert C._lerp_is_resize(K, small_shape, shape, ipp) == same
        # the kernels' table, row by row, is the one upsampled stores
        rows = C._background_rows_of(K, small, shape)
        flat, p, f8 = (np.empty(shape, np.float32), np.empty(shape, np.float32),
                       np.empty(shape, np.uint8))
        blur = rng.uniform(0, 255, shape).astype(np.float32)
        K.flattened(blur, *rows, True, flat, p, f8)
        assert flat.tobytes() == (blur - upsampled(small, shape)).tobytes()
    try:  # OpenCV's own resize rounds differently: detected
        cv2.ipp.setUseIPP(False)
        assert not C._lerp_is_resize(K, (64, 64), (512, 512), False)
    finally:
        cv2.ipp.setUseIPP(ipp)


def otsu_images(rng):
    """Random images, constant ones, two and three levels, exact ties."""
    out = []
    for t in range(600):
        kind = t % 6
        shape = (int(rng.integers(1, 200)), int(rng.integers(1, 200)))
        if kind == 0:
            img = rng.integers(0, 256, shape)
        elif kind == 1:
            img = np.full(shape, rng.integers(0, 256))
        elif kind == 2:
            img = rng.choice(rng.integers(0, 256, int(rng.integers(2, 4))), shape)
        elif kind == 3:
            img = rng.normal(rng.uniform(0, 50), 5, shape)
        elif kind == 4:  # a few objects on a dark table, an empty gap between
            img = np.where(rng.random(shape) < rng.uniform(0.001, 0.5),
                           rng.normal(150, 20, shape), rng.normal(3, 2, shape))
        else:
            img = rng.integers(0, 4, shape) * rng.integers(1, 80)
        out.append(np.clip(img, 0, 255).astype(np.uint8))
    for a in range(0, 256, 15):  # two levels split equally well at a and at their mean
        for b in range(a + 1, 256, 13):
            out.append(np.array([[a, b, a, b, (a + b) // 2]], np.uint8))
            out.append(np.array([[a] * 3 + [b] * 5], np.uint8))
    return out


def test_otsu_threshold_equals_cv2(stages):
    """otsu_threshold is cv2's Otsu threshold (OpenCV's own code, without IPP) on every
    histogram, and IPP's wherever it reports no near tie."""
    rng = np.random.default_rng(22)
    imgs = otsu_images(rng) + [np.clip(s[2], 0, 255).astype(np.uint8) for s in stages]
    ipp = cv2.ipp.useIPP()
    n_ties = 0
    try:
        for use_ipp in (False, True):
            cv2.ipp.setUseIPP(use_ipp and ipp)
            for img in imgs:
                ref, _ = cv2.threshold(img, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
                hist = np.bincount(img.ravel(), minlength=256).astype(np.int64)
                thr, tie = K.otsu_threshold(hist)
                if not (use_ipp and tie):
                    assert thr == int(ref)
                n_ties += tie
    finally:
        cv2.ipp.setUseIPP(ipp)
    assert n_ties > 50  # the ties were flagged (the rest of the tests is not vacuous)
    for img in imgs[-3:]:  # the rendered scenes: no tie
        assert not K.otsu_threshold(np.bincount(img.ravel(), minlength=256))[1]


def test_centroids(stages):
    """The centroids of concatenated curves equal _centroid's, bit for bit (numpy's
    pairwise sums: lengths across the 8- and 128-value blocks)."""
    rng = np.random.default_rng(8)
    curves = [b for stage in stages for b in boundaries_of(stage)[0]]
    for m in (3, 4, 7, 8, 9, 15, 16, 17, 127, 128, 129, 255, 256, 257, 1000, 3001):
        t = np.sort(rng.uniform(0, 2 * np.pi, m))
        r = rng.uniform(5, 50) * (1 + 0.3 * rng.random(m))
        curves.append(np.column_stack((100 + r * np.cos(t), 80 + r * np.sin(t)))[::-1])
    curves.append(np.array([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]]))  # no area: the mean
    offsets = np.zeros(len(curves) + 1, np.int64)
    offsets[1:] = np.cumsum([c.shape[0] for c in curves])
    area, cen = K.centroids(np.concatenate(curves), offsets)
    for k, curve in enumerate(curves):
        a, c = C._centroid(curve)
        assert area[k] == a
        if a != 0.0:
            assert cen[k].tobytes() == c.tobytes()
        else:
            assert np.isnan(cen[k]).all()
    x = rng.normal(size=5000) * 10.0 ** rng.uniform(-3, 6, 5000)
    for n in (*range(0, 300), 511, 512, 513, 4999):
        assert 0.0 + K._pairwise_sum(x, 1, n) == x[1:1 + n].sum()


def test_whole_and_lengths():
    """The border test and the perimeters equal extract_objects' numpy lines bit for bit."""
    rng = np.random.default_rng(9)
    w, h = 90, 70
    raws, polys = [], []
    for m in (3, 4, 7, 8, 9, 16, 17, 128, 129, 300, 1000):
        for _ in range(4):
            raws.append(np.column_stack((rng.integers(0, w, m), rng.integers(0, h, m)))
                        .astype(np.int32))
            raws.append(np.column_stack((rng.integers(1, w - 1, m), rng.integers(1, h - 1, m)))
                        .astype(np.int32))  # inside: whole
            for _ in range(2):
                polys.append(rng.normal(0, 10.0 ** rng.uniform(-2, 3), (m, 2)))
    raw_off = np.cumsum([0, *(r.shape[0] for r in raws)])
    poly_off = np.cumsum([0, *(p.shape[0] for p in polys)])
    whole, length = K.whole_and_lengths(np.concatenate(raws), raw_off, np.concatenate(polys),
                                        poly_off, w, h)
    for raw, polygon, wk, lk in zip(raws, polys, whole, length, strict=True):
        u, v = raw[:, 0], raw[:, 1]
        assert wk == (not bool(((u <= 0) | (u >= w - 1) | (v <= 0) | (v >= h - 1)).any()))
        assert lk == float(np.hypot(*(C._nxt(polygon) - polygon).T).sum())
    assert whole.any() and not whole.all()


def test_remap_points_equals_remap_of_the_point_rows(stages):
    """The samples of _remap_points (long rows of many points) equal cv2.remap's on the
    (N, S) maps, bit for bit, inside the image and beyond its border."""
    rng = np.random.default_rng(10)
    ns = C._STEPS32.shape[0]
    imgs = [s[2] for s in stages] + [rng.normal(0, 50, (40, 70)).astype(np.float32)]
    for img in imgs:
        h, w = img.shape
        for npt in (1, 2, 7, 1199, 1200, 1201, 2399, 2400, 2401, 3001):
            mx = rng.uniform(-4, w + 4, (npt, ns)).astype(np.float32)
            my = rng.uniform(-4, h + 4, (npt, ns)).astype(np.float32)
            mx[::5] = np.round(mx[::5])  # on pixels, as where the gradient is 0
            ref = cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            assert C._remap_points(img, mx, my).tobytes() == ref.tobytes()


def test_contour_sizes_equal_cv2(stages):
    """contour_sizes equals cv2.contourArea(c) + 0.5 * cv2.arcLength(c, True) bit for bit,
    on the scenes' contours and on those of random masks (specks of 1 and 2 pixels too)."""
    rng = np.random.default_rng(11)
    contours = [c for stage in stages for c in stage[4]]
    for _ in range(60):
        m = (rng.random((40, 70)) < rng.uniform(0.2, 0.8)).astype(np.uint8)
        contours += list(cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)[0])
    got = K.contour_sizes(np.concatenate(contours).reshape(-1, 2),
                          C._offsets([c.shape[0] for c in contours]))
    ref = [cv2.contourArea(c) + 0.5 * cv2.arcLength(c, True) for c in contours]
    assert got.tolist() == ref
    assert min(c.shape[0] for c in contours) == 1


def test_ring_masks_equal_cv2_morphology():
    rng = np.random.default_rng(5)
    masks = [np.ones((4, 6), np.uint8), np.zeros((5, 5), np.uint8)]
    for shape in ((9, 9), (12, 30), (40, 23), (1, 8), (8, 1)):
        for p in (0.05, 0.5, 0.95):
            masks.append((rng.random(shape) < p).astype(np.uint8))
    blob = np.zeros((40, 50), np.uint8)
    cv2.circle(blob, (0, 20), 15, 1, -1)  # touching the border
    masks.append(blob)
    for m in masks:
        inner, ring = K.ring_masks(m)
        np.testing.assert_array_equal(inner, cv2.erode(m, C._BOX5))
        np.testing.assert_array_equal(ring, cv2.dilate(m, C._BOX7) - cv2.dilate(m, C._BOX3))
        roi = rng.normal(0, 10, m.shape).astype(np.float32)
        got = K.object_medians(roi, m)
        ref = K.ring_medians(roi, cv2.erode(m, C._BOX5), cv2.dilate(m, C._BOX7),
                             cv2.dilate(m, C._BOX3))
        assert got == ref or (np.isnan(got[0]) and np.isnan(ref[0]))


def test_sobel_at_equals_cv2_sobel(stages):
    rng = np.random.default_rng(6)
    imgs = [s[2] for s in stages]
    imgs += [rng.uniform(-1000, 1000, shape).astype(np.float32)
             for shape in ((3, C._SOBEL_AT_MIN_WIDTH), (8, 65), (61, 77), (300, 257))]
    for img in imgs:
        h, w = img.shape
        v, u = np.mgrid[:h, :w]
        pts = np.column_stack((u.ravel(), v.ravel())).astype(np.int32)
        g = K.sobel_at(img, pts)
        gx = cv2.Sobel(img, cv2.CV_32F, 1, 0, ksize=3)
        gy = cv2.Sobel(img, cv2.CV_32F, 0, 1, ksize=3)
        assert g[:, 0].tobytes() == gx.ravel().tobytes()
        assert g[:, 1].tobytes() == gy.ravel().tobytes()
        for a, b in zip(K.refine_maps_at(pts, img, C._STEPS32),
                        K.refine_maps(pts, gx, gy, C._STEPS32), strict=True):
            np.testing.assert_array_equal(a, b)


def test_refine_kernels(stages):
    rng = np.random.default_rng(2)
    for _, _, flat, thr, cs, gx, gy in stages:
        pts = np.concatenate([c.reshape(-1, 2) for c in cs])
        level = rng.uniform(0.5 * thr, 1.5 * thr, pts.shape[0])
        contrast = rng.uniform(0, 60, pts.shape[0])
        old = C._refine(pts, flat, gx, gy, level, contrast)
        new = C._refine_compiled(K, pts, flat, level, contrast)
        np.testing.assert_array_equal(new, old)
        assert np.abs(old - pts).max() > 0.1  # the points moved
    # random points on a random image, including flat (zero-gradient) places
    img = cv2.GaussianBlur(rng.uniform(0, 100, (60, 70)).astype(np.float32), (0, 0), 2)
    img[:20, :20] = 5.0
    gx = cv2.Sobel(img, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(img, cv2.CV_32F, 0, 1, ksize=3)
    pts = np.column_stack((rng.integers(0, 70, 3000), rng.integers(0, 60, 3000))).astype(np.int32)
    level = rng.uniform(20, 80, 3000)
    contrast = rng.uniform(0, 20, 3000)
    np.testing.assert_array_equal(C._refine_compiled(K, pts, img, level, contrast),
                                  C._refine(pts, img, gx, gy, level, contrast))
    # narrow: cv2.Sobel over the image
    img = np.ascontiguousarray(img[:, :12])
    pts = pts[pts[:, 0] < 12]
    n = pts.shape[0]
    gx = cv2.Sobel(img, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(img, cv2.CV_32F, 0, 1, ksize=3)
    np.testing.assert_array_equal(C._refine_compiled(K, pts, img, level[:n], contrast[:n]),
                                  C._refine(pts, img, gx, gy, level[:n], contrast[:n]))


def test_indices_and_deviations_on_random_inputs():
    rng = np.random.default_rng(3)
    for m in (5, 40, 300):
        curve = rng.normal(0, 50, (m, 2))
        curve[m // 2] = curve[1]  # a repeated point: the first one is found
        c32 = np.ascontiguousarray(curve, dtype=np.float32)
        pick = np.sort(rng.choice(m, min(m, 12), replace=False))
        p32 = c32[pick].copy()
        p32[0] += 0.01  # not on the curve: the nearest point
        got = K.indices_of(p32, p32.view(np.uint64).ravel(), c32.view(np.uint64).ravel(),
                           curve)
        np.testing.assert_array_equal(got, C._indices_of(p32, c32, curve))
        idx = np.unique(rng.choice(m, min(m, 8), replace=False))
        if idx.shape[0] >= 3:
            np.testing.assert_array_equal(K.deviations(curve, idx), C._deviations(curve, idx))
        dup = curve.copy()
        dup[idx[2 % idx.shape[0]]] = dup[idx[0]]  # a null chord
        if idx.shape[0] == 3:
            np.testing.assert_array_equal(K.deviations(dup, idx), C._deviations(dup, idx))


def test_polygon_stage_equals_numpy(stages):
    """The kernels of _simple_polygons, on real boundaries, refined and raw, and with
    several tolerances."""
    n = 0
    for stage in stages:
        bounds, raws = boundaries_of(stage)
        raws64 = [r.astype(np.float64) for r in raws]
        for b, eps in ((bounds, 1.2), (bounds, 0.6), (bounds, 3.0), (raws64, 1.2)):
            new = C._simple_polygons_compiled(K, b, raws, eps)
            old = C._simple_polygons(b, raws, eps)
            for (pn, tn), (po, to) in zip(new, old, strict=True):
                n += 1
                np.testing.assert_array_equal(pn, po)
                assert (tn is None) == (to is None)
    assert n > 60


def test_polygon_stage_parts(stages):
    """_approx and _polish piece by piece, against the numpy versions."""
    bounds, _ = boundaries_of(stages[0])
    eps = 1.2
    for b in bounds:
        poly, idx = C._approx(b, eps)
        offsets = np.array([0, b.shape[0]])
        b32 = b.astype(np.float32)
        p32 = cv2.approxPolyDP(b32.reshape(-1, 1, 2), eps, True).reshape(-1, 2)
        p_off = np.array([0, p32.shape[0]])
        cross, dot = K.turn_parts(p32, p_off)
        turn = np.abs(np.arctan2(cross, dot))
        starts, r64, r32 = K.rolled_boundaries(turn, p32, p32.view(np.uint64).ravel(), p_off,
                                               b32.view(np.uint64).ravel(), b, b32, offsets)
        np.testing.assert_array_equal(r64, np.roll(b, -starts[0], axis=0))
        q32 = cv2.approxPolyDP(r32.reshape(-1, 1, 2), eps, True).reshape(-1, 2)
        count, v_off, verts, vidx = K.pruned_vertices(
            q32, q32.view(np.uint64).ravel(), np.array([0, q32.shape[0]]),
            r32.view(np.uint64).ravel(), r64, offsets, starts, eps)
        np.testing.assert_array_equal(verts, poly)
        np.testing.assert_array_equal(vidx, idx)
        sums = K.line_sums(b, offsets, verts, vidx, v_off, eps)
        chord, chamfer, fit, state, n_in, mean, sxx, syy, sxy = sums
        prep = C._polish_prepare(poly, idx, b, eps)
        assert state[0] == (prep is not None)
        if prep is None:
            continue
        _, chord0, chamfer0, fit0 = prep
        np.testing.assert_array_equal(chord, chord0)
        np.testing.assert_array_equal(chamfer, chamfer0)
        np.testing.assert_array_equal(fit.nonzero()[0], fit0)
        a = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
        u = np.column_stack((np.cos(a), np.sin(a)))
        res, res_count, oriented = K.polished_polygons(
            b, offsets, verts, vidx, v_off, eps, chord, chamfer, fit, state, n_in, mean, u,
            C._SIN_10)
        if fit0.size:
            lines = C._segment_lines(b, prep[0], idx[fit0].astype(np.int64),
                                     idx[(fit0 + 1) % poly.shape[0]].astype(np.int64),
                                     chord0[fit0])
            np.testing.assert_array_equal(n_in, lines[0])
            np.testing.assert_array_equal(mean, lines[1])
            np.testing.assert_array_equal(u, lines[2])
        np.testing.assert_array_equal(res[:res_count[0]],
                                      C._oriented(C._polish(poly, idx, b, eps)))
        np.testing.assert_array_equal(oriented, C._oriented(poly))
