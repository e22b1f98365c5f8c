"""Tests of kiel_drake.vision.gripper_tracker (report §3.3, Fig. 12–18)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kiel_drake.vision.gripper_tracker import (
    GripperTracker,
    Line2D,
    draw_synthetic_gripper,
    locate_patch,
    reference_point,
)


def _patches(n, seed=0, shape=(96, 96), openings=(6.0, 40.0), **kw):
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        angle = 2 * math.pi * k / n + rng.uniform(0, 2 * math.pi / n)  # covers 0–360°
        opening = rng.uniform(*openings)
        centre = ((shape[1] - 1) / 2 + rng.uniform(-3, 3), (shape[0] - 1) / 2 + rng.uniform(-3, 3))
        img, true = draw_synthetic_gripper(shape, centre, angle, opening, rng=rng, **kw)
        out.append((img, true, angle, opening))
    return out


def _errors(patches, grasped=False):
    errs = []
    for img, true, _, _ in patches:
        r = reference_point(img, grasped=grasped)
        assert r.found, r.reason
        errs.append(np.linalg.norm(r.point - true))
    return np.array(errs)


# --------------------------------------------------------------------------- §3.3.2
def test_reference_point_all_rotations_and_openings():
    errs = _errors(_patches(36, seed=1))
    assert errs.mean() <= 0.2  # requirement: ≤ 0.5 px mean
    assert errs.max() <= 0.6


@pytest.mark.parametrize(
    "kw",
    [
        dict(noise=5.0, texture=15.0),
        dict(squash=0.75),  # oblique view: parallelograms, corners not at 90°
        dict(finger_width=8.0, finger_length=30.0),
        dict(shape=(160, 160), finger_width=20.0, finger_length=50.0, openings=(10.0, 80.0)),
    ],
)
def test_reference_point_variants(kw):
    errs = _errors(_patches(12, seed=2, **kw))
    assert errs.mean() <= 0.5
    assert errs.max() <= 1.0


def test_reference_point_grasped_object():
    patches = _patches(12, seed=3, object_grey=160.0)
    assert _errors(patches, grasped=True).mean() <= 0.5
    assert _errors(patches, grasped=False).mean() <= 0.5


def test_intermediate_products():
    angle, opening = math.radians(40.0), 20.0
    img, true = draw_synthetic_gripper((96, 96), (50.3, 45.6), angle, opening, rng=4)
    r = reference_point(img)
    assert r.found and r.reason == ""
    axis = np.array([math.cos(angle), math.sin(angle)])
    normal = np.array([-axis[1], axis[0]])
    # two faces, each about 12 × 40 px
    assert len(r.face_labels) == 2 and r.labels.shape == img.shape
    for lab in r.face_labels:
        assert 380 <= np.count_nonzero(r.labels == lab) <= 580
    assert r.face_mask.sum() == sum(np.count_nonzero(r.labels == lab) for lab in r.face_labels)
    # middle line parallel to the fingers, oriented towards the tips, through the gap centre
    assert isinstance(r.middle_line, Line2D)
    assert r.middle_line.direction @ axis > math.cos(math.radians(0.5))
    assert r.middle_line.distance(true[None])[0] < 0.2
    assert len(r.middle_points) > 20
    assert np.allclose(r.axis, r.middle_line.direction)
    # end line perpendicular, through the four tip corners
    assert abs(r.end_line.direction @ axis) < math.sin(math.radians(2.0))
    assert r.end_line_method == "edges" and r.middle_line_method == "edges"
    # both refined lines lie on the true edges: the end edges at the tips, the inner edges
    assert np.abs((r.end_edge_points - true) @ axis).max() < 0.5
    assert np.abs(np.abs((r.inner_edge_points - true) @ normal) - 10.0).max() < 0.5
    true_corners = np.array([true + y * normal for y in (10.0, 22.0, -10.0, -22.0)])
    assert len(r.tip_corners) == 4
    d = np.linalg.norm(r.tip_corners[:, None] - true_corners[None], axis=2)
    assert d.min(axis=1).max() < 0.5 and d.min(axis=0).max() < 0.5
    assert len(r.corner_points) >= 4  # the corners at the body may be found too
    assert r.edges.dtype == bool and r.edges.any()


def test_axis_hint_decides_the_tip_end():
    img, true = draw_synthetic_gripper((96, 96), (47.0, 47.0), 0.0, 20.0, rng=5)
    r = reference_point(img, axis_hint=(1.0, 0.0))
    assert r.found and np.linalg.norm(r.point - true) < 0.3
    wrong = reference_point(img, axis_hint=(-1.0, 0.0))
    assert wrong.axis @ np.array([1.0, 0.0]) < 0  # follows the hint: the base end is used
    assert not wrong.found or np.linalg.norm(wrong.point - true) > 5


def test_empty_and_bad_patches_are_results_not_crashes():
    flat = np.full((64, 64), 80, np.uint8)
    r = reference_point(flat)
    assert not r.found and "contrast" in r.reason and r.point is None
    rng = np.random.default_rng(0)
    noise = rng.integers(0, 256, (64, 64), dtype=np.uint8)
    r = reference_point(noise)  # must not raise; whatever it finds is a result
    assert isinstance(r.found, bool) and (r.found or r.reason)
    one = np.full((64, 64), 70, np.uint8)
    one[10:50, 20:32] = 235  # a single finger face
    r = reference_point(one)
    assert not r.found and r.reason
    assert not reference_point(one, grasped=True).found


def test_reference_point_argument_errors():
    img, _ = draw_synthetic_gripper((64, 64), rng=0)
    with pytest.raises(ValueError, match="uint8"):
        reference_point(img.astype(float))
    with pytest.raises(ValueError, match="2-D"):
        reference_point(np.dstack([img, img, img]))
    with pytest.raises(ValueError, match="16"):
        reference_point(img[:10, :10])
    with pytest.raises(TypeError):
        reference_point([[1, 2], [3, 4]])
    with pytest.raises(ValueError, match="axis_hint"):
        reference_point(img, axis_hint=(0.0, 0.0))
    with pytest.raises(ValueError, match="levels"):
        reference_point(img, levels=1)


# --------------------------------------------------------------------------- §3.3.1
@pytest.fixture(scope="module")
def background():
    img, _ = draw_synthetic_gripper((256, 256), (-400.0, -400.0), 0.0, 20.0, noise=0.0,
                                    texture=12.0, rng=11)
    return img


def _template(img, centre, n=65):
    u0, v0 = int(round(centre[0])) - n // 2, int(round(centre[1])) - n // 2
    return img[v0 : v0 + n, u0 : u0 + n], np.array([u0 + (n - 1) / 2, v0 + (n - 1) / 2])


def test_locate_patch_subpixel_and_expanding(background):
    rng = np.random.default_rng(1)
    first, p0 = draw_synthetic_gripper((256, 256), (100.0, 110.0), 0.4, 20.0,
                                       background=background, rng=rng)
    tmpl, centre0 = _template(first, p0)
    for shift in ([3.4, -2.7], [0.0, 0.0], [-6.2, 4.5]):
        img, p = draw_synthetic_gripper((256, 256), p0 + shift, 0.4, 20.0,
                                        background=background, rng=rng)
        c, score, found = locate_patch(img, tmpl, centre0)
        assert found and score < 0.1
        # the coarse step: sub-pixel, but the static background pulls towards no motion
        assert np.linalg.norm(c - (centre0 + shift)) < 0.75
    # a jump beyond the first search radius: found by growing the window
    img, p = draw_synthetic_gripper((256, 256), p0 + [70.0, 50.0], 0.4, 20.0,
                                    background=background, rng=rng)
    c, score, found = locate_patch(img, tmpl, centre0, (16, 32, None))
    assert found and np.linalg.norm(c - (centre0 + [70.0, 50.0])) < 0.5
    c, score, found = locate_patch(img, tmpl, None)
    assert found and np.linalg.norm(c - (centre0 + [70.0, 50.0])) < 0.5


def test_locate_patch_lost(background):
    first, p0 = draw_synthetic_gripper((256, 256), (100.0, 110.0), 0.4, 20.0,
                                       background=background, rng=2)
    tmpl, centre0 = _template(first, p0)
    c, score, found = locate_patch(background, tmpl, centre0)
    assert not found and score > 0.6
    assert np.allclose(c, centre0)  # the last good position


def test_locate_patch_argument_errors(background):
    tmpl = background[:20, :20]
    with pytest.raises(ValueError, match="larger"):
        locate_patch(tmpl, background)
    with pytest.raises(ValueError, match="search_radii"):
        locate_patch(background, tmpl, (50, 50), (64, 32))
    with pytest.raises(ValueError, match="search_radii"):
        locate_patch(background, tmpl, (50, 50), (None, 32))
    with pytest.raises(ValueError, match="previous_center"):
        locate_patch(background, tmpl, (1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="uint8"):
        locate_patch(background.astype(np.float32), tmpl)


# --------------------------------------------------------------------------- tracking
def _sequence(background, n=16, start=(70.0, 80.0), step=(4.0, 2.5), turn=0.03, seed=0,
              **kw):
    rng = np.random.default_rng(seed)
    frames, truth = [], []
    p, angle = np.array(start), 0.3
    for _ in range(n):
        img, tp = draw_synthetic_gripper(background.shape, p, angle, 24.0,
                                         background=background, rng=rng, **kw)
        frames.append(img)
        truth.append(tp)
        p = p + step
        angle += turn
    return frames, truth


def test_tracker_follows_moving_gripper_and_reports_lost(background):
    frames, truth = _sequence(background)
    tracker = GripperTracker.from_image(frames[0], truth[0] + [2.0, -1.5], patch_size=65)
    assert np.linalg.norm(tracker.position - truth[0]) < 0.3  # refined on the first image
    errs = []
    for img, tp in zip(frames[1:], truth[1:], strict=True):
        res = tracker.update(img)
        assert res.found and not res.lost
        errs.append(np.linalg.norm(res.point - tp))
        assert res.reference is not None and res.reference.found
        assert np.linalg.norm(res.patch_center - tp) < 2.0
    assert np.mean(errs) < 0.3 and np.max(errs) < 0.8
    last = tracker.position.copy()
    gone = tracker.update(background)  # the gripper left the view
    assert gone.lost and not gone.found and tracker.lost
    assert np.allclose(gone.point, last)
    back = tracker.update(frames[-1])
    assert back.found and not back.lost
    assert np.linalg.norm(back.point - truth[-1]) < 0.5


def test_tracker_grasped_object(background):
    frames, truth = _sequence(background, n=8, object_grey=165.0, seed=3)
    tracker = GripperTracker.from_image(frames[0], truth[0], patch_size=65, grasped=True)
    errs = [np.linalg.norm(tracker.update(f).point - t) for f, t in zip(frames[1:], truth[1:],
                                                                       strict=True)]
    assert np.mean(errs) < 0.5


def test_tracker_argument_errors(background):
    with pytest.raises(ValueError, match="patch_size"):
        GripperTracker.from_image(background, (100.0, 100.0), patch_size=8)
    with pytest.raises(TypeError):
        GripperTracker.from_image(background, (100.0, 100.0), patch_size=6.5)
    tracker = GripperTracker(background[:65, :65].copy(), (32.0, 32.0))
    with pytest.raises(ValueError, match="smaller"):
        tracker.update(background[:30, :30])
    with pytest.raises(TypeError):
        tracker.update(None)


def test_synthetic_drawing_is_exact_antialiased():
    """The test images themselves: a face's coverage centroid is where it was drawn."""
    img, true = draw_synthetic_gripper((96, 96), (47.3, 48.6), 0.0, 20.0, noise=0.0,
                                       texture=0.0, body_grey=0.0,
                                       background_grey=0.0, face_grey=200.0)
    weights = img.astype(float) / 200.0
    v, u = np.mgrid[0:96, 0:96]
    # the lower finger face (v > true v): spans u in [true_u - 40, true_u], v in [+10, +22]
    sel = v > true[1] + 2
    cu = (weights * u)[sel].sum() / weights[sel].sum()
    cv = (weights * v)[sel].sum() / weights[sel].sum()
    assert abs(cu - (true[0] - 20.0)) < 0.05 and abs(cv - (true[1] + 16.0)) < 0.05
    assert weights[sel].sum() == pytest.approx(40 * 12, rel=0.01)
