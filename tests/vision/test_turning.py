"""Turning function and Arkin metric (report §1.4.2, eq. 2–5)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kiel_drake.vision.shapes import SHAPES
from kiel_drake.vision.turning import (
    TurningFunction,
    clean_polygon,
    turning_distance,
    turning_function,
    turning_lower_bound,
)

SEEDS = st.integers(min_value=0, max_value=2**32 - 1)


def random_polygon(rng: np.random.Generator, n: int) -> np.ndarray:
    """Star-shaped (hence simple) random polygon with n vertices, counter-clockwise."""
    ang = (np.arange(n) + rng.uniform(0.1, 0.9, n)) * 2.0 * np.pi / n
    r = rng.uniform(0.4, 1.6, n)
    return np.column_stack((r * np.cos(ang), r * np.sin(ang)))


def rot(phi: float) -> np.ndarray:
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -s], [s, c]])


def wrap(a: float) -> float:
    return float(np.mod(a + np.pi, 2 * np.pi) - np.pi)


# ---------------------------------------------------------------- reference (brute force)
def reference_D2(a: TurningFunction, b: TurningFunction, ts: np.ndarray) -> np.ndarray:
    """min over φ of ∫(Θ_A(s+t) + φ − Θ_B(s))² ds, integrated strip by strip, per t.

    Written independently of the module: the strips come from the union of both sets of
    breakpoints, the functions are evaluated with TurningFunction.__call__ (which extends
    Θ by Θ(s+1) = Θ(s) + 2π).
    """
    out = np.empty(len(ts))
    for k, t in enumerate(ts):
        pa = np.mod(a.breakpoints - t, 1.0)
        br = np.unique(np.concatenate(([0.0, 1.0], pa, b.breakpoints)))
        br = br[(br >= 0) & (br <= 1)]
        w = np.diff(br)
        mid = 0.5 * (br[:-1] + br[1:])
        f = a(mid + t) - b(mid)
        mean = np.sum(w * f)
        out[k] = np.sum(w * (f - mean) ** 2)
    return out


def reference_distance(a, b, n_grid: int = 3000) -> tuple[float, float]:
    """Dense grid of t, then golden-section refinement around the best grid points."""
    A, B = turning_function(a), turning_function(b)
    ts = np.linspace(0.0, 1.0, n_grid, endpoint=False)
    vals = reference_D2(A, B, ts)
    best_v, best_t = float(vals.min()), float(ts[np.argmin(vals)])
    h = 1.0 / n_grid
    for k in np.argsort(vals)[:6]:
        lo, hi = ts[k] - h, ts[k] + h
        g = (np.sqrt(5) - 1) / 2
        for _ in range(60):
            m1, m2 = hi - g * (hi - lo), lo + g * (hi - lo)
            v1, v2 = reference_D2(A, B, np.array([m1 % 1, m2 % 1]))
            if v1 < v2:
                hi = m2
            else:
                lo = m1
        # the minimum of a piecewise concave function is at a kink: probe the bracket
        cand = np.linspace(lo, hi, 5) % 1.0
        v = reference_D2(A, B, cand)
        if v.min() < best_v:
            best_v, best_t = float(v.min()), float(cand[np.argmin(v)])
    return float(np.sqrt(max(best_v, 0.0))), best_t


# ---------------------------------------------------------------- turning function
def test_square_turning_function():
    tf = turning_function([[0, 0], [2, 0], [2, 2], [0, 2]])
    np.testing.assert_allclose(tf.breakpoints, [0, 0.25, 0.5, 0.75])
    np.testing.assert_allclose(tf.angles, [0, np.pi / 2, np.pi, 3 * np.pi / 2])
    assert tf.perimeter == pytest.approx(8.0)
    assert tf.area == pytest.approx(4.0)
    np.testing.assert_allclose(tf.jumps, [np.pi / 2] * 4)
    assert tf.integral() == pytest.approx(np.mean([0, np.pi / 2, np.pi, 3 * np.pi / 2]))


def test_clockwise_input_is_normalised_keeping_vertex_0():
    ccw = np.array([[0, 0], [3, 0], [0, 1]], float)
    tf = turning_function(ccw[::-1])  # clockwise, starts at (0, 1)
    assert tf.area > 0
    np.testing.assert_allclose(tf.vertices[0], [0, 1])
    assert np.sum(tf.jumps) == pytest.approx(2 * np.pi)


def test_extension_by_circulations():
    tf = turning_function(SHAPES["arch"])
    s = np.linspace(-2, 2, 101)
    np.testing.assert_allclose(tf(s + 1.0), tf(s) + 2 * np.pi)
    assert tf(0.0) == pytest.approx(tf.angles[0])


def test_collinear_and_repeated_vertices_are_removed():
    square = [[0, 0], [1, 0], [2, 0], [2, 0], [2, 1], [2, 2], [1, 2], [0, 2], [0, 1], [0, 0]]
    tf = turning_function(square)
    assert tf.n == 4
    np.testing.assert_allclose(tf.breakpoints, [0, 0.25, 0.5, 0.75])


@pytest.mark.parametrize(
    "bad, match",
    [
        ([[0, 0], [1, 1], [2, 2], [3, 3]], "collinear"),
        ([[0, 0], [0, 0], [1, 0], [1, 0]], "collinear|distinct"),
        ([[1, 1], [1, 1], [1, 1]], "coincide"),
        ([[0, 0], [2, 2], [2, 0], [0, 2]], "intersect"),  # bow tie
        ([[0, 0], [2, 0], [2, 2], [1, 2], [1, 3], [1, 1]], "intersect|doubles back"),
        ([[0, 0], [1, 0], [1, 1], [1, 3], [1, 2], [0, 2]], "doubles back"),  # 180° spike
        ([[0, 0], [1, 0], [np.nan, 1]], "NaN"),
        ([[0, 0], [1, 0]], "at least 3"),
        (np.zeros((4, 3)), r"\(N, 2\)"),
        (np.zeros(6), r"\(N, 2\)"),
    ],
)
def test_degenerate_polygons_raise(bad, match):
    with pytest.raises(ValueError, match=match):
        turning_function(bad)


def test_non_numeric_polygon_raises_type_error():
    with pytest.raises(TypeError):
        turning_function([["a", "b"], ["c", "d"], ["e", "f"]])
    with pytest.raises(TypeError):
        clean_polygon(object())


def test_error_names_the_argument():
    with pytest.raises(ValueError, match="poly_b"):
        turning_distance(SHAPES["arch"], [[0, 0], [1, 1], [2, 2]])


# ---------------------------------------------------------------- metric properties
@settings(max_examples=25, deadline=None)
@given(seed=SEEDS)
def test_zero_under_similarity_and_start_vertex(seed):
    rng = np.random.default_rng(seed)
    a = random_polygon(rng, int(rng.integers(3, 20)))
    phi = float(rng.uniform(-np.pi, np.pi))
    b = rng.uniform(0.01, 100.0) * a @ rot(phi).T + rng.uniform(-50, 50, 2)
    b = np.roll(b, int(rng.integers(0, len(a))), axis=0)
    m = turning_distance(a, b)
    assert m.distance <= 1e-9
    assert abs(wrap(m.rotation - phi)) <= 1e-7
    assert 0.0 <= m.shift < 1.0


@settings(max_examples=20, deadline=None)
@given(seed=SEEDS)
def test_symmetric_and_rotation_antisymmetric(seed):
    rng = np.random.default_rng(seed)
    a = random_polygon(rng, int(rng.integers(3, 15)))
    b = random_polygon(rng, int(rng.integers(3, 15)))
    ab, ba = turning_distance(a, b), turning_distance(b, a)
    assert ab.distance == pytest.approx(ba.distance, abs=1e-9)
    assert abs(wrap(ab.rotation + ba.rotation)) <= 1e-6


@settings(max_examples=20, deadline=None)
@given(seed=SEEDS)
def test_triangle_inequality(seed):
    rng = np.random.default_rng(seed)
    a, b, c = (random_polygon(rng, int(rng.integers(3, 12))) for _ in range(3))
    dab = turning_distance(a, b).distance
    dbc = turning_distance(b, c).distance
    dac = turning_distance(a, c).distance
    assert dac <= dab + dbc + 1e-9
    assert dab <= dac + dbc + 1e-9


@pytest.mark.parametrize("seed", range(6))
def test_agrees_with_brute_force_reference(seed):
    rng = np.random.default_rng(100 + seed)
    a = random_polygon(rng, int(rng.integers(3, 9)))
    b = random_polygon(rng, int(rng.integers(3, 9)))
    m = turning_distance(a, b)
    ref, _ = reference_distance(a, b)
    # the reference samples t, so it can only be above the true minimum
    assert m.distance == pytest.approx(ref, abs=1e-6)
    # and the returned (t, φ) achieve the returned distance
    A, B = turning_function(a), turning_function(b)
    s = np.linspace(0, 1, 200001)[:-1] + 0.5 / 200000
    # rotation is wrapped to (−π, π]: compare with the unwrapped optimum −mean(f)
    mean_f = np.mean(A(s + m.shift) - B(s))
    d2_num = np.mean((A(s + m.shift) - B(s) - mean_f) ** 2)
    assert np.sqrt(d2_num) == pytest.approx(m.distance, abs=2e-3)
    assert abs(wrap(-mean_f - m.rotation)) < 1e-3


@pytest.mark.parametrize("seed", range(4))
def test_minimum_lies_at_a_critical_event(seed):
    """Arkin's claim (h − (α − 2πt)² concave between events) checked numerically."""
    rng = np.random.default_rng(200 + seed)
    a = random_polygon(rng, int(rng.integers(3, 7)))
    b = random_polygon(rng, int(rng.integers(3, 7)))
    _, t_ref = reference_distance(a, b, n_grid=2000)
    A, B = turning_function(a), turning_function(b)
    events = np.mod(A.breakpoints[:, None] - B.breakpoints[None, :], 1.0).ravel()
    gap = np.abs(np.mod(events - t_ref + 0.5, 1.0) - 0.5).min()
    assert gap < 1e-5
    # concavity between consecutive events: midpoint above the chord
    ev = np.sort(np.unique(np.round(events, 14)))
    ev = np.concatenate((ev, [ev[0] + 1.0]))
    for lo, hi in zip(ev[:-1], ev[1:], strict=True):
        if hi - lo < 1e-6:
            continue
        x = np.array([lo + 1e-9, 0.5 * (lo + hi), hi - 1e-9]) % 1.0
        g = reference_D2(A, B, x)
        assert g[1] >= 0.5 * (g[0] + g[2]) - 1e-9


def test_mirror_images_are_distinguished():
    assert turning_distance(SHAPES["triangle_block"], SHAPES["mirrored_triangle"]).distance > 0.3
    spanner = SHAPES["screw_spanner"]
    assert turning_distance(spanner, spanner * [-1.0, 1.0]).distance > 0.05
    rng = np.random.default_rng(7)
    p = random_polygon(rng, 9)
    assert turning_distance(p, p * [1.0, -1.0]).distance > 1e-3


def test_rotation_recovered_for_report_shapes():
    for name in ("triangle_block", "arch", "screw_spanner", "half_circle_block"):
        p = SHAPES[name]
        for phi in (-2.5, -0.3, 0.01, 1.0, 3.0):
            m = turning_distance(p, 1.7 * p @ rot(phi).T)
            assert m.distance < 1e-9
            assert abs(wrap(m.rotation - phi)) < 1e-9


def test_symmetric_shape_rotation_modulo_symmetry():
    nut = SHAPES["screw_nut"]
    m = turning_distance(nut, nut @ rot(0.2).T)
    assert m.distance < 1e-9
    assert abs(wrap(6 * (m.rotation - 0.2))) < 1e-8  # defined modulo 60°


def test_distance_positive_for_different_shapes_and_accepts_turning_functions():
    a = turning_function(SHAPES["arch"])
    b = turning_function(SHAPES["l_bracket"])
    m = turning_distance(a, b)
    assert m.distance > 0.3
    assert turning_distance(SHAPES["arch"], SHAPES["l_bracket"]).distance == pytest.approx(
        m.distance, abs=1e-12
    )
    assert -np.pi < m.rotation <= np.pi


def benchmark_turning_distance_64():  # not collected: a speed figure, run by hand
    import time

    rng = np.random.default_rng(0)
    a, b = random_polygon(rng, 64), random_polygon(rng, 64)
    times = []
    for _ in range(200):
        t0 = time.perf_counter()
        turning_distance(a, b)
        times.append(time.perf_counter() - t0)
    print(f"turning_distance 64x64: median {1e3 * np.median(times):.3f} ms")


def test_report_shapes_are_simple_ccw_and_centred():
    from kiel_drake.vision.shapes import (
        DISTRACTOR_NAMES,
        MODEL_NAMES,
        SYMMETRY_ORDER,
        polygon_area,
        polygon_centroid,
    )

    assert set(MODEL_NAMES) | set(DISTRACTOR_NAMES) == set(SHAPES) == set(SYMMETRY_ORDER)
    for name, p in SHAPES.items():
        assert p.shape[1] == 2 and 3 <= p.shape[0] <= 80, name
        assert polygon_area(p) > 0, name  # counter-clockwise, y up
        np.testing.assert_allclose(polygon_centroid(p), 0.0, atol=1e-12)
        assert clean_polygon(p).shape[0] == p.shape[0], name  # simple, no redundant vertex
        assert np.max(np.abs(p)) < 0.2  # metres
    # the scalene triangle is chiral: its mirror is a different shape with the same F_A
    a = turning_function(SHAPES["triangle_block"])
    b = turning_function(SHAPES["mirrored_triangle"])
    assert a.area / a.perimeter**2 == pytest.approx(b.area / b.perimeter**2)
    assert polygon_area(SHAPES["arch"]) == pytest.approx(120e-3 * 70e-3 - 50e-3 * 35e-3)


# ---------------------------------------------------------------- lower bound, caching
@settings(max_examples=30, deadline=None)
@given(seed=SEEDS)
def test_lower_bound_never_exceeds_the_distance(seed):
    rng = np.random.default_rng(seed)
    a = random_polygon(rng, int(rng.integers(3, 25)))
    b = random_polygon(rng, int(rng.integers(3, 25)))
    lb = turning_lower_bound(a, b)
    assert 0.0 <= lb <= turning_distance(a, b).distance + 1e-12
    assert lb == pytest.approx(
        abs(turning_function(a).spread - turning_function(b).spread), abs=1e-15
    )


def test_lower_bound_of_report_shapes_and_spread_by_sampling():
    names = list(SHAPES)
    for i, x in enumerate(names):
        for y in names[i:]:
            d = turning_distance(SHAPES[x], SHAPES[y]).distance
            assert turning_lower_bound(SHAPES[x], SHAPES[y]) <= d + 1e-12, (x, y)
    tf = turning_function(SHAPES["screw_spanner"])
    s = (np.arange(400000) + 0.5) / 400000
    assert tf.spread == pytest.approx(np.std(tf(s) - 2 * np.pi * s), abs=1e-4)


@settings(max_examples=20, deadline=None)
@given(seed=SEEDS)
def test_spread_invariant_under_similarity_start_vertex_and_order(seed):
    rng = np.random.default_rng(seed)
    a = random_polygon(rng, int(rng.integers(3, 20)))
    b = rng.uniform(0.1, 10.0) * a @ rot(float(rng.uniform(-np.pi, np.pi))).T
    b = np.roll(b, int(rng.integers(0, len(a))), axis=0)[::-1]  # also clockwise
    assert turning_function(b).spread == pytest.approx(turning_function(a).spread, abs=1e-9)


def test_derived_quantities_are_cached_and_read_only():
    tf = turning_function(SHAPES["arch"])
    assert tf.jumps is tf.jumps
    assert not tf.jumps.flags.writeable
    assert tf.integral() == tf.integral()
    with pytest.raises(ValueError):
        tf.jumps[0] = 1.0


def reference_first_intersection(p: np.ndarray, tol: float) -> tuple[int, int] | None:
    """All pairs of non-adjacent edges by brute force, in (i, j) order."""
    n = len(p)
    q = np.roll(p, -1, axis=0)
    eps = 1e-12 * (1.0 + float(np.max(np.abs(p))))

    def orient(o, a, b):
        v = (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
        return 0 if abs(v) <= tol else (1 if v > 0 else -1)

    def on_seg(o, a, r):
        return all(min(o[k], a[k]) - eps <= r[k] <= max(o[k], a[k]) + eps for k in (0, 1))

    for i in range(n):
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue
            a, b, c, d = p[i], q[i], p[j], q[j]
            if not (
                min(a[0], b[0]) <= max(c[0], d[0]) + eps
                and min(c[0], d[0]) <= max(a[0], b[0]) + eps
                and min(a[1], b[1]) <= max(c[1], d[1]) + eps
                and min(c[1], d[1]) <= max(a[1], b[1]) + eps
            ):
                continue
            s1, s2, s3, s4 = orient(c, d, a), orient(c, d, b), orient(a, b, c), orient(a, b, d)
            if (s1 * s2 < 0 and s3 * s4 < 0) or (
                (s1 == 0 and on_seg(c, d, a))
                or (s2 == 0 and on_seg(c, d, b))
                or (s3 == 0 and on_seg(a, b, c))
                or (s4 == 0 and on_seg(a, b, d))
            ):
                return i, j
    return None


def test_simplicity_check_agrees_with_brute_force():
    from kiel_drake.vision.turning import _segments_intersect

    rng = np.random.default_rng(5)
    hits = 0
    for k in range(600):
        n = int(rng.integers(4, 13))
        if k % 3 == 0:  # integer grid: many collinear, touching and shared vertices
            p = rng.integers(0, 5, (n, 2)).astype(float)
        elif k % 3 == 1:
            p = rng.normal(size=(n, 2))
        else:  # mostly simple star polygons
            p = random_polygon(rng, n)
        ref = reference_first_intersection(p, 1e-12)
        assert _segments_intersect(p, 1e-12) == ref
        hits += ref is not None
    assert 100 < hits < 550


def test_convex_shortcut_still_rejects_a_twice_winding_star():
    ang = np.arange(5) * 2 * np.pi / 5
    pentagon = np.column_stack((np.cos(ang), np.sin(ang)))
    pentagram = pentagon[[0, 2, 4, 1, 3]]  # turns left at every vertex, 4π in all
    with pytest.raises(ValueError, match="intersect"):
        clean_polygon(pentagram)
    with pytest.raises(ValueError, match="intersect"):
        clean_polygon(pentagram[::-1])
    tf = turning_function(pentagon[::-1])  # convex, clockwise: accepted and reversed
    assert tf.area > 0 and np.sum(tf.jumps) == pytest.approx(2 * np.pi)


# ---------------------------------------------------------------- compiled kernels vs numpy
def test_numba_kernels_are_in_use():
    from kiel_drake.vision import turning

    assert turning._compiled() is not None  # numba is a dependency: the fast path runs


@settings(max_examples=40, deadline=None)
@given(seed=SEEDS)
def test_compiled_distance_equals_the_numpy_version(seed):
    from kiel_drake.vision import turning

    rng = np.random.default_rng(seed)
    n_a, n_b = (int(rng.integers(3, 40)) for _ in range(2))
    a = turning_function(random_polygon(rng, n_a))
    b = turning_function(random_polygon(rng, n_b))
    if seed % 4 == 0:  # regular polygons: many coinciding events and equal minima
        ang = np.arange(n_a) * 2 * np.pi / n_a
        a = turning_function(np.column_stack((np.cos(ang), np.sin(ang))))
        b = turning_function(np.roll(a.vertices, int(rng.integers(0, n_a)), axis=0) @ rot(0.3))
    fast = turning_distance(a, b)
    slow = turning._distance_numpy(a, b)
    assert fast.distance == pytest.approx(slow.distance, abs=1e-9)
    if slow.distance > 1e-6:  # at zero distance every equal minimum is as good
        assert fast.shift == pytest.approx(slow.shift, abs=1e-9)
        assert abs(wrap(fast.rotation - slow.rotation)) < 1e-9


@settings(max_examples=40, deadline=None)
@given(seed=SEEDS)
def test_fused_distance_kernel_equals_its_three_steps(seed):
    from kiel_drake.vision import turning
    from kiel_drake.vision import turning_kernels as tk

    rng = np.random.default_rng(seed)
    a = turning_function(random_polygon(rng, int(rng.integers(3, 40))))
    b = turning_function(random_polygon(rng, int(rng.integers(3, 40))))
    t, keys = tk.event_keys(a.breakpoints, b.breakpoints)
    tk.sort_keys(keys)
    steps = tk.distance_from_events(a.breakpoints, a.angles, b.breakpoints, b.angles, t, keys,
                                    turning._MAX_CANDIDATES, turning._SNAP_TOL)
    fused = tk.distance(a.breakpoints, a.angles, b.breakpoints, b.angles,
                        turning._MAX_CANDIDATES, turning._SNAP_TOL)
    assert fused == steps


@settings(max_examples=40, deadline=None)
@given(seed=SEEDS)
def test_bucket_sort_of_the_events_equals_numpy_sort(seed):
    from kiel_drake.vision import turning_kernels

    rng = np.random.default_rng(seed)
    n_a, n_b = (int(rng.integers(1, 70)) for _ in range(2))
    kind = seed % 3
    if kind == 0:  # random breakpoints
        sa = np.concatenate(([0.0], np.sort(rng.uniform(0, 1, n_a - 1))))
        sb = np.concatenate(([0.0], np.sort(rng.uniform(0, 1, n_b - 1))))
    else:  # regular: whole groups of equal shifts, one bucket holding many keys
        sa = np.arange(n_a) / n_a
        sb = np.arange(n_b) / n_b if kind == 1 else sa.copy()
    _, keys = turning_kernels.event_keys(sa, sb)
    expected = np.sort(keys)
    got = turning_kernels.sort_keys(keys)
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(keys, expected)  # in place


@settings(max_examples=60, deadline=None)
@given(seed=SEEDS)
def test_compiled_turning_function_equals_the_numpy_version(seed):
    from kiel_drake.vision import turning

    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 14))
    kind = seed % 4
    if kind == 0:  # integer grid: repeated, collinear, touching vertices
        p = rng.integers(0, 4, (n, 2)).astype(float)
    elif kind == 1:
        p = rng.normal(size=(n, 2))
    elif kind == 2:
        p = random_polygon(rng, n)[::-1]  # clockwise
    else:  # with repeated and collinear vertices inserted
        q = random_polygon(rng, n)
        p = np.repeat(q, 2, axis=0)
        p[1::2] = 0.5 * (q + np.roll(q, -1, axis=0))
        p = np.insert(p, 0, p[0], axis=0)
    try:
        ref = turning._turning_parts_numpy(p)
    except ValueError as err:
        with pytest.raises(ValueError) as got:
            turning_function(p)
        assert str(got.value) == str(err)
        return
    tf = turning_function(p)
    np.testing.assert_allclose(tf.vertices, ref[0], rtol=0, atol=0)
    np.testing.assert_allclose(tf.breakpoints, ref[1], rtol=0, atol=1e-14)
    np.testing.assert_allclose(tf.angles, ref[2], rtol=0, atol=1e-12)
    assert tf.perimeter == pytest.approx(ref[3], rel=1e-14)
    assert tf.area == pytest.approx(ref[4], rel=1e-12)
    np.testing.assert_array_equal(clean_polygon(p), turning._clean(p, "polygon")[0])


def test_compiled_simplicity_check_equals_the_numpy_version():
    from kiel_drake.vision.turning import _segments_intersect, _segments_intersect_numpy

    rng = np.random.default_rng(11)
    for k in range(300):
        n = int(rng.integers(4, 60))
        p = (rng.integers(0, 6, (n, 2)).astype(float) if k % 2 else rng.normal(size=(n, 2)))
        assert _segments_intersect(p, 1e-12) == _segments_intersect_numpy(p, 1e-12)


def test_batched_turning_functions_equal_turning_function():
    """turning_functions_batch (one kernel call for many polygons) gives turning_function's
    results bit for bit, and None exactly where turning_function raises."""
    from kiel_drake.vision.turning import turning_functions_batch

    rng = np.random.default_rng(12)
    polys = []
    for k in range(400):
        n = int(rng.integers(3, 40))
        kind = k % 6
        if kind == 0:  # integer grid: repeated, collinear, touching vertices
            p = rng.integers(0, 4, (n, 2)).astype(float)
        elif kind == 1:  # mostly not simple
            p = rng.normal(size=(n, 2))
        elif kind == 2:
            p = random_polygon(rng, n)[::-1] * 100.0  # clockwise
        elif kind == 3:
            p = random_polygon(rng, n) * 50.0 + 200.0
        elif kind == 4:  # with repeated and collinear vertices inserted
            q = random_polygon(rng, n)
            p = np.repeat(q, 2, axis=0)
            p[1::2] = 0.5 * (q + np.roll(q, -1, axis=0))
            p = np.insert(p, 0, p[0], axis=0)
        else:  # the checks before the kernel
            p = random_polygon(rng, n)
            p = [p[:2], np.full((4, 2), 3.0), p * 1e200, p * 1e-200,
                 np.where(np.arange(n)[:, None] == 1, np.nan, p),
                 np.where(np.arange(n)[:, None] == 2, np.inf, p), -0.0 * p][k // 6 % 7]
        polys.append(np.ascontiguousarray(p, dtype=float))
    polys += [
        np.array([[-0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [-0.0, 1.0]]),  # signed zeros kept
        # a near-duplicate vertex: within 1e-12 of the larger extent (y), not of x's
        np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1000.0], [0.5, 1000.0],
                  [0.5 - 3e-10, 1000.0 + 3e-10], [0.0, 1000.0]]),
    ]
    sizes = [p.shape[0] for p in polys]
    starts = np.cumsum([0, *sizes[:-1]]).astype(np.int64)
    ends = starts + np.array(sizes, np.int64)
    ends[::9] = starts[::9]  # empty: None
    cat = np.concatenate(polys)
    n_ok = 0
    for flip in (False, True):
        got = turning_functions_batch(cat, starts, ends, flip)
        for p, tf, empty in zip(polys, got, ends == starts, strict=True):
            q = p * np.array([1.0, -1.0]) if flip else p
            if empty:
                assert tf is None
                continue
            try:
                ref = turning_function(q)
            except ValueError:
                assert tf is None
                continue
            assert tf is not None
            n_ok += 1
            for f in ("breakpoints", "angles", "vertices"):
                assert getattr(tf, f).tobytes() == getattr(ref, f).tobytes()
                assert not getattr(tf, f).flags.writeable
            assert (tf.perimeter, tf.area) == (ref.perimeter, ref.area)
            assert type(tf.perimeter) is float and type(tf.area) is float
    assert n_ok > 300


@pytest.mark.parametrize("scale, match", [(1e200, "too large"), (1e-200, "too small")])
def test_coordinates_out_of_range_are_named(scale, match):
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float) * scale
    with pytest.raises(ValueError, match=match):
        turning_function(square)
    with pytest.raises(ValueError, match=match):
        turning_distance(SHAPES["arch"], square)
    assert turning_function(square / scale * 1e100).area == pytest.approx(1e200)


def test_numpy_versions_run_without_numba(monkeypatch):
    from kiel_drake.vision import turning

    rng = np.random.default_rng(3)
    a, b = random_polygon(rng, 12), random_polygon(rng, 9)
    fast = turning_distance(a, b)
    fast_tf = turning_function(a)
    monkeypatch.setattr(turning, "_compiled", lambda: None)
    slow = turning_distance(a, b)
    assert slow.distance == pytest.approx(fast.distance, abs=1e-12)
    assert slow.shift == pytest.approx(fast.shift, abs=1e-12)
    np.testing.assert_allclose(turning_function(a).angles, fast_tf.angles, atol=1e-12)
    with pytest.raises(ValueError, match="intersect"):
        clean_polygon([[0, 0], [2, 2], [2, 0], [0, 2]])
