"""Tests of the chapter-2 snake (report §2.3–2.4, eq. 10–13)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from kiel_drake.benchmarks.snake import (
    BACKGROUND,
    OBJECT,
    arch_polygon,
    arch_scene,
    assembly_scene,
    convex_hull_polygon,
    draw_polygons,
    hausdorff,
    mean_distance,
    run_on_image,
)
from kiel_drake.vision.snake import (
    _OFFSETS,
    CombinedSnakeStepper,
    SnakeStepper,
    combined_snake,
    initial_points_around,
    initial_points_border,
    orientation_sigma,
    polygon_length,
    polygon_signed_area,
    refine_subpixel,
    resample_closed,
    restore_corners,
    snake,
    triangle_areas,
)

# ----------------------------------------------------------------- shared scenes


@pytest.fixture(scope="module")
def arch():
    return arch_scene(seed=0)


@pytest.fixture(scope="module")
def assembly():
    return assembly_scene(seed=0)


@pytest.fixture(scope="module")
def assembly_sp():
    return assembly_scene(salt_pepper=0.01, seed=1)


@pytest.fixture(scope="module")
def arch_combined(arch):
    return combined_snake(arch.image, arch.initial_points)


@pytest.fixture(scope="module")
def assembly_length(assembly):
    return snake(assembly.image, assembly.initial_points, rule="length")


def _inside_depth(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Signed depth of points inside a polygon (positive inside), px."""
    import cv2

    contour = np.asarray(polygon, np.float32).reshape(-1, 1, 2)
    return np.array([cv2.pointPolygonTest(contour, (float(u), float(v)), True) for u, v in points])


# ----------------------------------------------------------------- geometry (eq. 10–12)


def test_signed_area_and_sigma_of_eq12():
    square = np.array([(0, 0), (10, 0), (10, 10), (0, 10)], float)
    assert polygon_signed_area(square) == pytest.approx(100.0)
    assert orientation_sigma(square) == 1
    assert orientation_sigma(square[::-1]) == -1
    assert polygon_length(square) == pytest.approx(40.0)
    # eq. 12 fan sum equals the shoelace formula for a non-convex polygon
    poly = arch_polygon()
    x, y = poly[:, 0], poly[:, 1]
    shoelace = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert polygon_signed_area(poly) == pytest.approx(shoelace)


def test_triangle_areas_sign_marks_concave_vertices_fig8b():
    poly = arch_polygon()
    sigma = orientation_sigma(poly)
    tri = sigma * triangle_areas(poly)  # eq. 13 for the vertex i+1
    concave = np.nonzero(tri < 0)[0]
    # the arch has exactly two concave vertices: the inner corners of the notch
    assert len(concave) == 2
    inner = poly[(concave + 1) % len(poly)]
    notch_top = poly[:, 1].max() - 35.0
    assert np.allclose(inner[:, 1], notch_top)


def test_resample_closed_is_equidistant():
    square = np.array([(0, 0), (20, 0), (20, 20), (0, 20)], float)
    pts = resample_closed(square, 5.0)
    assert len(pts) == 16
    d = np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)
    assert np.allclose(d, 5.0)
    with pytest.raises(ValueError, match="spacing"):
        resample_closed(square, 0.0)


def test_initial_point_helpers():
    pts = initial_points_border((100, 200), margin=10, spacing=5)
    assert pts[:, 0].min() == pytest.approx(10) and pts[:, 0].max() == pytest.approx(189)
    assert pts[:, 1].min() == pytest.approx(10) and pts[:, 1].max() == pytest.approx(89)
    d = np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)
    # equidistant along the rectangle (chords across the four corners are shorter)
    assert abs(np.median(d) - 5) < 0.1 and np.sum(~np.isclose(d, np.median(d))) <= 4
    mask = np.zeros((100, 100), np.uint8)
    mask[40:60, 30:50] = 1
    around = initial_points_around(mask, margin=20, spacing=5)
    assert around[:, 0].min() == pytest.approx(10) and around[:, 0].max() == pytest.approx(69)
    clipped = initial_points_around((5, 5, 20, 20), margin=30, shape=(50, 50))
    assert clipped.min() >= 0 and clipped.max() <= 49
    with pytest.raises(ValueError, match="empty"):
        initial_points_around(np.zeros((10, 10)), 5)
    with pytest.raises(ValueError, match="margin"):
        initial_points_border((20, 20), margin=15)
    with pytest.raises(ValueError, match="bbox"):
        initial_points_around((10, 10, 5, 5), 5)


# ----------------------------------------------------------------- the two rules, one step


def _one_object_image(shape=(80, 80)):
    img = np.full(shape, BACKGROUND, np.uint8)
    img[35:45, 35:45] = OBJECT
    return img


def test_length_rule_moves_to_neighbour_nearest_predecessor():
    img = _one_object_image()
    pts = np.array([(10, 10), (40, 8), (70, 10), (72, 40), (70, 70), (40, 72), (10, 70)])
    st = SnakeStepper(img, pts, rule="length")
    st.step(1)
    # even points move first against unmoved odd predecessors (§2.3.1, Fig. 7b)
    for i in (2, 4):
        cand = pts[i] + _OFFSETS
        best = cand[np.argmin(np.linalg.norm(cand - pts[i - 1], axis=1))]
        assert tuple(st.points[i]) == tuple(best)
    assert st.hits.sum() == 0


def test_area_rule_minimises_signed_triangle_eq13():
    img = _one_object_image()
    pts = np.array([(10, 10), (40, 5), (70, 10), (75, 40), (70, 70), (40, 75), (10, 70)])
    st = SnakeStepper(img, pts, rule="area")
    sigma = orientation_sigma(pts)
    st.step(1)
    for i in (2, 4):
        a, b = pts[i - 1], pts[i + 1]
        cand = pts[i] + _OFFSETS
        rel, chord = cand - a, b - a
        area = sigma * 0.5 * (rel[:, 0] * chord[1] - rel[:, 1] * chord[0])
        moved = st.points[i]
        rel0 = moved - a
        got = sigma * 0.5 * (rel0[0] * chord[1] - rel0[1] * chord[0])
        assert got == pytest.approx(area.min())


# ----------------------------------------------------------------- whole runs


def test_length_rule_gives_convex_hull_of_arch(arch):
    res = snake(arch.image, arch.initial_points, rule="length")
    hull = convex_hull_polygon(arch.polygons)
    assert res.found and res.converged
    assert mean_distance(res.points, hull) <= 1.0
    assert hausdorff(res.points, hull) <= 3.0
    # the notch is bridged: no point reaches into it
    assert not np.any(_inside_depth(res.points, hull) > 3.0)
    assert res.energy[-1] < res.energy[0]


def test_combined_rules_mould_the_arch(arch, arch_combined):
    res = arch_combined
    assert res.found and res.converged and res.rule == "combined"
    assert mean_distance(res.points, arch.truth) <= 1.0
    assert hausdorff(res.points, arch.truth) <= 3.0
    # the area phase reached the top of the notch
    notch_top = arch.truth[:, 1].max() - 35.0
    assert np.any(np.abs(res.points[:, 1] - notch_top) < 1.0)
    assert res.iterations == len(res.energy)


def test_length_rule_bridges_gaps_of_assembly(assembly, assembly_length):
    res = assembly_length
    assert res.found and res.converged
    assert mean_distance(res.points, assembly.truth) <= 1.5
    # the polygon does not cut through any object
    for poly in assembly.polygons:
        assert np.all(_inside_depth(res.points, poly) < 1.0)
        samples = resample_closed(res.points, 0.5)
        assert np.all(_inside_depth(samples, poly) < 2.5)


def test_max_distance_inserts_points(arch):
    res = snake(arch.image, arch.initial_points, rule="length", max_distance=6.0)
    pix = res.pixel_points
    gaps = np.linalg.norm(np.roll(pix, -1, axis=0) - pix, axis=1)
    assert gaps.max() <= 6.0 + 1e-9
    assert len(pix) > len(arch.initial_points)
    hull = convex_hull_polygon(arch.polygons)
    assert mean_distance(res.points, hull) <= 1.0


def test_salt_and_pepper_is_passed(assembly_sp):
    res = snake(assembly_sp.image, assembly_sp.initial_points, rule="length")
    assert res.found
    assert mean_distance(res.points, assembly_sp.truth) <= 1.5
    assert hausdorff(res.points, assembly_sp.truth) <= 5.0


def test_salt_and_pepper_combined_arch():
    sc = arch_scene(salt_pepper=0.01, seed=3)
    res = combined_snake(sc.image, sc.initial_points)
    assert res.found
    assert mean_distance(res.points, sc.truth) <= 1.0


def test_background_fluctuation_does_not_stop_points():
    sc = arch_scene(fluctuation=8.0, seed=5)
    res = snake(sc.image, sc.initial_points, rule="length")
    hull = convex_hull_polygon(sc.polygons)
    # every final point rests on the object, none stayed out on the background
    assert mean_distance(res.points, hull) <= 1.0
    assert np.all(np.abs(_inside_depth(res.points, hull)) < 3.0)


def test_local_jump_definition_also_works(arch):
    res = snake(arch.image, arch.initial_points, rule="length", jump="local")
    hull = convex_hull_polygon(arch.polygons)
    assert res.found and mean_distance(res.points, hull) <= 1.5


def test_subpixel_refinement_reaches_the_edge():
    edge = 40.3
    poly = np.array([(edge, -5), (200, -5), (200, 105), (edge, 105)])
    img = draw_polygons([poly], shape=(100, 100), fluctuation=0)
    pts = np.column_stack([np.full(20, 38.0), np.linspace(10, 90, 20)])
    out = refine_subpixel(img, pts, background=BACKGROUND)
    assert np.all(np.abs(out[:, 0] - edge) < 0.1)
    assert np.allclose(out[:, 1], pts[:, 1], atol=0.05)
    far = np.array([[5.0, 50.0]])  # nothing within reach: stays
    assert np.allclose(refine_subpixel(img, far, background=BACKGROUND), far)


def test_refinement_is_what_brings_the_error_below_a_pixel(arch):
    raw = combined_snake(arch.image, arch.initial_points, refine=False)
    assert mean_distance(raw.points, arch.truth) > 0.3
    refined = refine_subpixel(arch.image, raw.points, threshold=20)
    assert mean_distance(refined, arch.truth) < mean_distance(raw.points, arch.truth)


# ----------------------------------------------------------------- stepping, bounds


def test_stepper_advances_in_chunks(arch):
    st = SnakeStepper(arch.image, arch.initial_points, rule="length")
    length0 = polygon_length(st.points)
    pts = st.step(10)
    assert st.iteration == 10 and pts.shape == st.points.shape and pts.dtype == float
    assert polygon_length(pts) < length0
    st.step(5)
    assert st.iteration == 15 and len(st.energy_history) == 15
    assert st.hits.shape == (len(st.points),)
    assert not st.done


def test_combined_stepper_matches_function(arch, arch_combined):
    st = CombinedSnakeStepper(arch.image, arch.initial_points)
    while not st.done:
        st.step(50)
    res = st.result()
    assert st.phase == "area"
    assert res.iterations == arch_combined.iterations
    assert np.allclose(res.points, arch_combined.points)


def test_callback_sees_every_iteration(arch):
    seen = []
    res = snake(
        arch.image,
        arch.initial_points,
        max_iterations=12,
        callback=lambda i, p: seen.append((i, len(p))),
    )
    assert [i for i, _ in seen] == list(range(1, 13))
    assert res.iterations == 12 and not res.converged
    assert "without converging" in res.message


def test_iterations_are_bounded(arch):
    res = combined_snake(arch.image, arch.initial_points, max_iterations=7)
    assert res.iterations <= 14
    res = snake(arch.image, arch.initial_points, rule="area", max_iterations=3)
    assert res.iterations == 3


def test_no_object_means_not_found_and_no_loop():
    img = draw_polygons([], fluctuation=5.0, seed=2)
    init = initial_points_border(img.shape, 20, 5)
    for rule in ("length", "area"):
        res = snake(img, init, rule=rule)
        assert not res.found and res.converged and res.iterations == 0
        assert "no boundary found" in res.message
    res = combined_snake(img, init)
    assert not res.found and "no boundary found" in res.message


def test_object_outside_the_polygon_is_not_found(arch):
    init = initial_points_around((10, 10, 40, 40), margin=5, shape=arch.image.shape)
    res = snake(arch.image, init)
    assert not res.found


def test_salt_and_pepper_alone_is_not_an_object():
    img = draw_polygons([], fluctuation=0.0, salt_pepper=0.01, seed=4)
    res = snake(img, initial_points_border(img.shape, 20, 5))
    assert not res.found


# ----------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "image, points, match",
    [
        (np.zeros((50, 50, 3), np.uint8), [(1, 1), (40, 1), (40, 40)], "2-D grey"),
        (np.zeros((0, 0), np.uint8), [(1, 1), (40, 1), (40, 40)], "2-D grey|at least"),
        (np.zeros((50, 50), np.float32), [(1, 1), (40, 1), (40, 40)], "uint8"),
        (np.zeros((50, 50), np.uint8), [(1, 1), (40, 1)], "at least 3"),
        (np.zeros((50, 50), np.uint8), [(1, 1), (60, 1), (40, 40)], "outside the image"),
        (np.zeros((50, 50), np.uint8), [(1, 1), (-1, 1), (40, 40)], "outside the image"),
        (np.zeros((50, 50), np.uint8), [(1, 1), (np.nan, 1), (40, 40)], "NaN"),
        (np.zeros((50, 50), np.uint8), [(1, 1, 1), (4, 1, 1), (4, 4, 1)], "shape"),
    ],
)
def test_bad_input_raises_value_error(image, points, match):
    with pytest.raises(ValueError, match=match):
        snake(image, np.asarray(points, float))
    with pytest.raises(ValueError, match=match):
        combined_snake(image, np.asarray(points, float))


def test_bad_parameters(arch):
    img, pts = arch.image, arch.initial_points
    with pytest.raises(TypeError, match="numpy array"):
        snake([[1, 2], [3, 4]], pts)
    with pytest.raises(ValueError, match="rule"):
        snake(img, pts, rule="curvature")
    with pytest.raises(ValueError, match="threshold"):
        snake(img, pts, threshold=0)
    with pytest.raises(ValueError, match="max_hits"):
        snake(img, pts, max_hits=2.5)
    with pytest.raises(ValueError, match="max_distance"):
        snake(img, pts, max_distance=1.0)
    with pytest.raises(ValueError, match="max_iterations"):
        snake(img, pts, max_iterations=0)
    with pytest.raises(ValueError, match="jump"):
        snake(img, pts, jump="gradient")
    with pytest.raises(TypeError, match="callback"):
        snake(img, pts, callback=3)
    st = SnakeStepper(img, pts)
    with pytest.raises(ValueError, match="n_iterations"):
        st.step(0)


# ----------------------------------------------------------------- scenes and bench helper


def test_scene_ground_truth_is_exact():
    # anti-aliased drawing: the grey sum measures the polygon area exactly
    poly = arch_polygon(angle_deg=23.0)
    img = draw_polygons([poly], fluctuation=0.0)
    covered = (BACKGROUND - img.astype(float)).sum() / (BACKGROUND - OBJECT)
    assert covered == pytest.approx(abs(polygon_signed_area(poly)), rel=2e-3)
    sc = assembly_scene()
    assert len(sc.polygons) == 3 and sc.image.shape == (512, 512)
    hull = convex_hull_polygon(sc.polygons)
    assert all(np.all(_inside_depth(p, hull) >= -1e-6) for p in sc.polygons)


def test_run_on_image_row(arch):
    row = run_on_image(arch.image, arch.truth, arch.initial_points, "length", scene="t")
    assert row["method"] == "report-length" and row["found"]
    assert row["hausdorff_px"] >= row["mean_px"] >= 0
    with pytest.raises(ValueError, match="rule"):
        run_on_image(arch.image, arch.truth, arch.initial_points, "magic")


#: A frame of a random boundary scene (seed 907: an L and a half disc, 16 mm apart), cut
#: round the user's selection: the length rule's point came to rest on the L's end, inside
#: the hull, 16 px off it (the loop's own check refused the contour).
_FRAME_907 = Path(__file__).resolve().parents[1] / "data" / "boundary_seed907_frame.png"


def test_length_rule_does_not_rest_on_a_corner_inside_the_hull():
    image = cv2.imread(str(_FRAME_907), cv2.IMREAD_GRAYSCALE)
    u0, v0, u1, v1 = 14.38, 15.63, 152.82, 247.88  # the selection
    corners = np.array([[u0, v1], [u1, v1], [u1, v0], [u0, v0]])
    start = resample_closed(corners, spacing=4.94)
    res = snake(image, start, rule="length")
    # the objects' hull, from the frame (half way between table and objects)
    mask = (image > 0.5 * (np.median(image) + 230)).astype(np.uint8)
    found, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    hull = cv2.convexHull(np.vstack([c for c in found if cv2.contourArea(c) > 50])).reshape(-1, 2)
    assert res.found
    assert mean_distance(res.points, hull.astype(float)) <= 1.0
    assert hausdorff(res.points, hull.astype(float)) <= 3.0


# ------------------------------------------------------------ corner restoration


def _triangle_37(angle_deg: float) -> np.ndarray:
    """A triangle like the triangle block: a 37° apex, 90 px and 70 px legs."""
    apex = np.array([0.0, 0.0])
    a, b = np.radians(-18.5), np.radians(18.5)
    pts = np.array([apex, apex + 90 * np.array([np.cos(a), np.sin(a)]),
                    apex + 90 * np.array([np.cos(b), np.sin(b)])])
    t = np.radians(angle_deg)
    rot = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    return (pts - pts.mean(axis=0)) @ rot.T + [100.0, 100.0]


def _rounded_square(radius: float, side: float = 70.0, angle_deg: float = 20.0) -> np.ndarray:
    """A square of ``side`` px centred at (100, 100), turned by ``angle_deg``, its corners
    rounded by ``radius``."""
    arc = np.linspace(0.0, np.pi / 2, 40)
    h = side / 2 - radius
    pts = []
    for cu, cv, a0 in [(h, -h, -np.pi / 2), (h, h, 0.0), (-h, h, np.pi / 2), (-h, -h, np.pi)]:
        pts += list(zip(cu + radius * np.cos(a0 + arc), cv + radius * np.sin(a0 + arc),
                        strict=True))
    t = np.radians(angle_deg)
    return np.array(pts) @ np.array([[np.cos(t), np.sin(t)], [-np.sin(t), np.cos(t)]]) + 100.0


def _camera(polygon: np.ndarray, seed: int = 0) -> np.ndarray:
    image = draw_polygons([polygon], shape=(200, 200), seed=seed).astype(np.float32)
    return np.clip(cv2.GaussianBlur(image, (0, 0), 0.7), 0, 255).astype(np.uint8)


_BORDER = resample_closed(np.array([[20.0, 20.0], [180.0, 20.0], [180.0, 180.0],
                                    [20.0, 180.0]]), 5.0)


@pytest.mark.parametrize("angle", [0.0, 33.0, 71.0, 150.0])
def test_combined_snake_reaches_a_sharp_apex(angle):
    # The pixel moves cannot enter the 37° apex: the refined contour cut it by 3.5-7 px in
    # rendered boundary scenes; the two legs' intersection restores it.
    truth = _triangle_37(angle)
    image = _camera(truth, seed=int(angle))
    result = combined_snake(image, _BORDER)
    assert result.found
    assert hausdorff(result.points, truth) <= 1.0
    assert mean_distance(result.points, truth) <= 0.4


@pytest.mark.parametrize("radius", [6.0, 9.0, 12.0])
def test_rounded_corners_stay_round(radius):
    # Between the chamfer and the straight edges' intersection a fillet shows background:
    # squaring it would put the contour radius * (sqrt(2) - 1) px off the part.
    truth = _rounded_square(radius)
    for seed in range(3):
        image = _camera(truth, seed=seed)
        result = combined_snake(image, _BORDER)
        # (the length phase's points slide round a smooth convex part without a refused
        # best neighbour: resting on it counts as meeting its edge; it said "no edge")
        assert result.found, result.message
        assert hausdorff(result.points, truth) <= 1.0
    squared = restore_corners(image, result.points, threshold=1e-3)  # (any grey is object)
    if radius <= 9.0:  # what the image check prevents (a 12 px fillet's arc, 19 px, is
        assert hausdorff(squared, truth) > 1.5  # longer than the chamfers it looks at)


def test_restore_corners_leaves_a_contour_without_corners():
    circle = 100 + 40 * np.column_stack([np.cos(np.linspace(0, 2 * np.pi, 120, endpoint=False)),
                                         np.sin(np.linspace(0, 2 * np.pi, 120, endpoint=False))])
    image = _camera(circle)
    assert np.array_equal(restore_corners(image, circle), circle)
    few = circle[:5]
    assert np.array_equal(restore_corners(image, few), few)
    with pytest.raises(ValueError):
        restore_corners(image[..., None].repeat(3, axis=2), circle)
