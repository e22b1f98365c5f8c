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
