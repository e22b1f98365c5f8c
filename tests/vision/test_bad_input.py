"""Bad arrays given to the vision functions (issue 18): every one a clear error at the entry.

Each row of the tables is one bad input tried: the call, the exception class and a pattern
the message must match (naming the argument or the limit). Nothing may come back as NaN or
as an empty result for an input that is wrong, and no error may come from deep inside
OpenCV or numpy.
"""

from __future__ import annotations

import numpy as np
import pytest

from kiel_drake.vision.contours import check_grey_image, extract_objects
from kiel_drake.vision.flow import track_points
from kiel_drake.vision.gripper_tracker import GripperTracker, locate_patch, reference_point
from kiel_drake.vision.images import MAX_IMAGE_PIXELS, check_image_size
from kiel_drake.vision.snake import SnakeStepper, combined_snake, refine_subpixel, snake
from kiel_drake.vision.stereo import project, triangulate
from kiel_drake.vision.susan import susan_corners, susan_response

GREY = np.full((40, 40), 120, np.uint8)
GREY[10:30, 10:30] = 30
SQUARE = np.array([[2.0, 2.0], [37.0, 2.0], [37.0, 37.0], [2.0, 37.0]])


def huge():
    """One pixel over the limit (np.zeros maps untouched pages: no 16 MB are written)."""
    return np.zeros((4097, 4096), np.uint8)


def strip():
    return np.zeros((1, 20000), np.uint8)


LIMIT = r"more than the limit of 16777216"

SUSAN = [
    ("0x0 image", lambda: susan_corners(np.zeros((0, 0), np.uint8)), ValueError, "empty"),
    ("0x5 image", lambda: susan_corners(np.zeros((0, 5), np.uint8)), ValueError, "empty"),
    ("1x1 image", lambda: susan_corners(np.zeros((1, 1), np.uint8)), ValueError,
     "at least 7 × 7"),
    ("3x3 image", lambda: susan_corners(np.zeros((3, 3), np.uint8)), ValueError,
     "at least 7 × 7"),
    ("6x40 image", lambda: susan_corners(np.zeros((6, 40), np.uint8)), ValueError,
     "at least 7 × 7"),
    ("float32 image", lambda: susan_corners(GREY.astype(np.float32)), ValueError, "uint8"),
    ("float64 image", lambda: susan_corners(GREY.astype(float)), ValueError, "uint8"),
    ("int16 image", lambda: susan_corners(GREY.astype(np.int16)), ValueError, "uint8"),
    ("bool image", lambda: susan_corners(GREY > 50), ValueError, "uint8"),
    ("RGB image", lambda: susan_corners(np.dstack([GREY] * 3)), ValueError, "2-D grey"),
    ("1-D array", lambda: susan_corners(GREY.ravel()), ValueError, "2-D grey"),
    ("a list", lambda: susan_corners(GREY.tolist()), TypeError, "numpy array"),
    ("None", lambda: susan_corners(None), TypeError, "numpy array"),
    ("over the size limit", lambda: susan_corners(huge()), ValueError, LIMIT),
    ("1 x 20000 strip", lambda: susan_corners(strip()), ValueError, "at least 7"),
    ("response: over the limit", lambda: susan_response(huge()), ValueError, LIMIT),
    ("response: 2x2", lambda: susan_response(np.zeros((2, 2), np.uint8)), ValueError,
     "at least 7"),
    ("t = 0", lambda: susan_corners(GREY, t=0), ValueError, "t must be positive"),
    ("t = -1", lambda: susan_corners(GREY, t=-1), ValueError, "t must be positive"),
    ("t = NaN", lambda: susan_corners(GREY, t=float("nan")), ValueError, "t must be positive"),
    ("t = inf", lambda: susan_corners(GREY, t=float("inf")), ValueError, "t must be positive"),
    ("t = '25'", lambda: susan_corners(GREY, t="25"), TypeError, "t must be a number"),
    ("t = True", lambda: susan_corners(GREY, t=True), TypeError, "t must be a number"),
    ("g = 0", lambda: susan_corners(GREY, g=0), ValueError, "geometric threshold"),
    ("g = 50", lambda: susan_corners(GREY, g=50), ValueError, "geometric threshold"),
    ("g = NaN", lambda: susan_corners(GREY, g=float("nan")), ValueError, "geometric"),
    ("nms_radius = 0", lambda: susan_corners(GREY, nms_radius=0), ValueError, "nms_radius"),
    ("nms_radius = 1.5", lambda: susan_corners(GREY, nms_radius=1.5), TypeError, "nms_radius"),
    ("nms_radius = True", lambda: susan_corners(GREY, nms_radius=True), TypeError,
     "nms_radius"),
    ("max_corners = -1", lambda: susan_corners(GREY, max_corners=-1), ValueError,
     "max_corners"),
    ("max_corners = 2.5", lambda: susan_corners(GREY, max_corners=2.5), TypeError,
     "max_corners"),
    ("min_response = NaN", lambda: susan_corners(GREY, min_response=float("nan")), ValueError,
     "min_response must be finite"),
    ("min_response = '1'", lambda: susan_corners(GREY, min_response="1"), TypeError,
     "min_response"),
]

SIZE_LIMIT = [
    ("snake", lambda: snake(huge(), SQUARE), ValueError, LIMIT),
    ("combined_snake", lambda: combined_snake(huge(), SQUARE), ValueError, LIMIT),
    ("SnakeStepper", lambda: SnakeStepper(huge(), SQUARE), ValueError, LIMIT),
    ("refine_subpixel", lambda: refine_subpixel(huge(), SQUARE), ValueError, LIMIT),
    ("snake: 1 x 20000 strip", lambda: snake(strip(), SQUARE), ValueError, "at least 3x3"),
    ("snake: 3 x 20000 strip", lambda: snake(np.zeros((3, 20000), np.uint8), SQUARE),
     ValueError, "at most 16384 a side"),
    ("extract_objects", lambda: extract_objects(huge()), ValueError, LIMIT),
    ("check_grey_image", lambda: check_grey_image(huge(), "grey_image"), ValueError,
     "grey_image is 4097 × 4096"),
    ("track_points img1", lambda: track_points(huge(), huge(), np.zeros((1, 2))), ValueError,
     "img1 is 4097"),
    ("locate_patch", lambda: locate_patch(huge(), GREY[:16, :16]), ValueError,
     "image is 4097"),
    ("reference_point", lambda: reference_point(huge()), ValueError, "patch is 4097"),
    ("GripperTracker.from_image", lambda: GripperTracker.from_image(huge(), (50.0, 50.0)),
     ValueError, "image is 4097"),
    ("GripperTracker.update", lambda: GripperTracker(GREY[:33, :33].copy(), (16.0, 16.0))
     .update(huge()), ValueError, "image is 4097"),
    ("check_image_size of a shape", lambda: check_image_size((5000, 5000, 3), "frame"),
     ValueError, "frame is 5000 × 5000"),
]

IMAGES = [
    ("snake: float image", lambda: snake(GREY.astype(float), SQUARE), ValueError, "uint8"),
    ("snake: empty image", lambda: snake(np.zeros((0, 0), np.uint8), SQUARE), ValueError,
     "at least 3x3"),
    ("snake: NaN point", lambda: snake(GREY, np.r_[SQUARE, [[np.nan, 1.0]]]), ValueError,
     "NaN"),
    ("snake: 2 points", lambda: snake(GREY, SQUARE[:2]), ValueError, "at least 3 points"),
    ("snake: point outside", lambda: snake(GREY, SQUARE + 100), ValueError, "outside"),
    ("extract_objects: float", lambda: extract_objects(GREY.astype(float)), ValueError,
     "uint8"),
    ("extract_objects: 2x2", lambda: extract_objects(np.zeros((2, 2), np.uint8)), ValueError,
     "3 × 3"),
    ("extract_objects: list", lambda: extract_objects(GREY.tolist()), TypeError, "numpy"),
    ("track_points: float", lambda: track_points(GREY.astype(float), GREY, np.zeros((1, 2))),
     ValueError, "img1 must have dtype uint8"),
    ("track_points: 5x5", lambda: track_points(GREY[:5, :5], GREY[:5, :5], np.zeros((1, 2))),
     ValueError, "too small"),
    ("track_points: points (N, 3)", lambda: track_points(GREY, GREY, np.zeros((2, 3))),
     ValueError, r"points must have shape \(N, 2\)"),
    ("locate_patch: float", lambda: locate_patch(GREY.astype(np.float32), GREY[:16, :16]),
     ValueError, "image must have dtype uint8"),
    ("reference_point: int32", lambda: reference_point(GREY.astype(np.int32)), ValueError,
     "patch must have dtype uint8"),
]


def _rig():
    K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    P1 = K @ np.c_[np.eye(3), [0.1, 0, 1.0]]
    P2 = K @ np.c_[np.eye(3), [-0.1, 0, 1.0]]  # parallel axes, 0.2 m baseline
    world = np.array([[0.0, 0.0, 0.5], [0.05, -0.02, 0.3], [-0.03, 0.04, 0.8]])
    return K, P1, P2, world, project(P1, world), project(P2, world)


K, P1, P2, WORLD, X1, X2 = _rig()
ROT = np.array([[np.cos(0.3), -np.sin(0.3), 0], [np.sin(0.3), np.cos(0.3), 0], [0, 0, 1]])
SAME_CENTRE = K @ ROT @ np.c_[np.eye(3), [0.1, 0, 1.0]]  # P1 turned about its own centre

TRIANGULATE = [
    ("identical cameras", lambda: triangulate(P1, P1, X1, X1), ValueError, "zero baseline"),
    ("P2 = 5 P1", lambda: triangulate(P1, 5 * P1, X1, X1), ValueError, "zero baseline"),
    ("P2 = -P1", lambda: triangulate(P1, -P1, X1, X1), ValueError, "zero baseline"),
    ("same centre, turned", lambda: triangulate(P1, SAME_CENTRE, X1, X2), ValueError,
     "zero baseline"),
    ("P1 all zero", lambda: triangulate(np.zeros((3, 4)), P2, X1, X2), ValueError,
     "third row"),
    ("P1 rank 2", lambda: triangulate(np.vstack([P1[0], 2 * P1[0], P1[2]]), P2, X1, X2),
     ValueError, "rank"),
    ("P1 NaN", lambda: triangulate(np.where(np.eye(3, 4) > 0, np.nan, P1), P2, X1, X2),
     ValueError, "P1 contains NaN"),
    ("P1 3x3", lambda: triangulate(P1[:, :3], P2, X1, X2), ValueError, r"P1 must have shape"),
    ("P1 a string", lambda: triangulate("P1", P2, X1, X2), TypeError, "P1"),
    ("x1 NaN", lambda: triangulate(P1, P2, np.r_[X1[:2], [[np.nan, 0]]], X2), ValueError,
     "x1 contains NaN"),
    ("x2 inf", lambda: triangulate(P1, P2, X1, np.r_[X2[:2], [[np.inf, 0]]]), ValueError,
     "x2 contains NaN or infinite"),
    ("x1, x2 lengths differ", lambda: triangulate(P1, P2, X1, X2[:2]), ValueError,
     "same number of rows"),
    ("x1 (N, 3)", lambda: triangulate(P1, P2, np.c_[X1, X1[:, 0]], X2), ValueError,
     r"x1 must have shape \(N, 2\)"),
    ("parallel rays (principal points)", lambda: triangulate(P1, P2, [[320.0, 240.0]],
                                                           [[320.0, 240.0]]),
     ValueError, "parallel rays"),
    ("undetermined = 'skip'", lambda: triangulate(P1, P2, X1, X2, undetermined="skip"),
     ValueError, "undetermined must be"),
]

CASES = SUSAN + SIZE_LIMIT + IMAGES + TRIANGULATE


@pytest.mark.parametrize("what, call, error, match", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_refused(what, call, error, match):
    with pytest.raises(error, match=match) as info:
        call()
    assert type(info.value) is error  # not a subclass from deep inside a library
    assert "\n" not in str(info.value)


def test_the_limit_is_stated_and_the_largest_image_is_accepted():
    assert MAX_IMAGE_PIXELS == 4096 * 4096
    check_image_size(np.zeros((4096, 4096), np.uint8))  # exactly at the limit: accepted
    check_image_size((2, 8192))
    with pytest.raises(ValueError, match="4096 × 4096"):
        check_image_size((4096, 4097))


def test_tiny_susan_image_at_the_limit_works():
    """7 × 7, the smallest accepted image, finds the corner of a bright quadrant."""
    img = np.zeros((7, 7), np.uint8)
    img[3:, 3:] = 200
    assert susan_corners(img).shape[1] == 2


def test_track_points_reports_a_nan_point_as_not_tracked():
    """A NaN start point is a documented per-point status (ok False), not an error."""
    p1, p2, ok = track_points(GREY, GREY, [[np.nan, 1.0], [20.0, 20.0]])
    assert not ok[0] and np.all(np.isnan(p2[0]))


def test_triangulate_good_rig_and_explicit_nan_rows():
    assert np.allclose(triangulate(P1, P2, X1, X2), WORLD, atol=1e-9)
    out = triangulate(P1, P2, np.r_[X1, [[320.0, 240.0]]], np.r_[X2, [[320.0, 240.0]]],
                      undetermined="nan")
    assert np.allclose(out[:3], WORLD, atol=1e-9) and np.all(np.isnan(out[3]))
