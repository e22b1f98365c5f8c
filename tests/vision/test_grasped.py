import cv2
import numpy as np
import pytest

from kiel_drake.vision.grasped import grasped_object_index, gripper_hull


def _scene(finger_gap: int) -> np.ndarray:
    image = np.full((200, 200), 90, np.uint8)
    cv2.rectangle(image, (90, 80), (110, 120), 230, -1)  # the object under the gripper
    cv2.rectangle(image, (20, 20), (50, 40), 230, -1)  # another object
    for side in (-1, 1):  # two bright finger plates moving towards the object
        x = 100 + side * finger_gap
        cv2.rectangle(image, (x - 3, 70), (x + 3, 130), 250, -1)
    return image


def test_hull_of_closing_fingers_selects_the_grasped_object():
    hull = gripper_hull(_scene(30), _scene(14))
    assert hull.found
    assert hull.difference.max() > 100
    polygons = [np.array([[20, 20], [50, 20], [50, 40], [20, 40]], float),
                np.array([[90, 80], [110, 80], [110, 120], [90, 120]], float)]
    assert grasped_object_index(hull.hull, polygons, (200, 200)) == 1


def test_nothing_moved_gives_empty_hull():
    hull = gripper_hull(_scene(20), _scene(20))
    assert not hull.found
    assert grasped_object_index(hull.hull, [np.zeros((3, 2))], (200, 200)) is None


def test_object_far_from_the_hull_is_not_grasped():
    hull = gripper_hull(_scene(30), _scene(14))
    far = [np.array([[178, 178], [199, 178], [199, 199], [178, 199]], float)]
    assert grasped_object_index(hull.hull, far, (200, 200)) is None


def test_bad_images_rejected():
    with pytest.raises(ValueError):
        gripper_hull(np.zeros((10, 10), np.uint8), np.zeros((10, 12), np.uint8))
    with pytest.raises(ValueError):
        gripper_hull(np.zeros((10, 10), np.float32), np.zeros((10, 10), np.float32))


def test_partly_hidden_fingers_still_name_the_nearest_object():
    # Only the plate ends moved (the wrist hid the rest): the hull lies beside the object.
    hull = np.array([[120, 60], [130, 60], [130, 70], [120, 70]], float)
    near = np.array([[90, 80], [110, 80], [110, 120], [90, 120]], float)
    far = np.array([[20, 150], [50, 150], [50, 180], [20, 180]], float)
    assert grasped_object_index(hull, [far, near], (200, 200)) == 1
    assert grasped_object_index(hull, [far, near], (200, 200), margin=0, max_gap=0) is None


def _noisy(image: np.ndarray, rng: np.random.Generator, sigma: float = 8.0) -> np.ndarray:
    return np.clip(image + rng.normal(0.0, sigma, image.shape), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("seed", range(3))
def test_sensor_noise_does_not_stretch_the_hull_over_a_neighbour(seed):
    """σ = 10 noise on both frames: a few 2 × 2 specks survive the opening all over a
    512² image; they are dropped as regions far smaller than the fingers', so the hull stays
    on the gripper and names the object it closes on."""
    rng = np.random.default_rng(seed)
    big = np.full((512, 512), 90, np.uint8)
    big[100:300, 100:300] = _scene(30)  # the fingers close from 30 to 14 px
    after = np.full((512, 512), 90, np.uint8)
    after[100:300, 100:300] = _scene(14)
    a, b = _noisy(big, rng, 10.0), _noisy(after, rng, 10.0)
    polygons = [np.array([[120, 120], [150, 120], [150, 140], [120, 140]], float),
                np.array([[190, 180], [210, 180], [210, 220], [190, 220]], float),
                np.array([[330, 20], [380, 20], [380, 60], [330, 60]], float)]  # far away
    hull = gripper_hull(a, b)
    lo, hi = hull.hull.min(axis=0), hull.hull.max(axis=0)
    assert (lo >= (160, 160)).all() and (hi <= (240, 240)).all(), (lo, hi)
    assert grasped_object_index(hull.hull, polygons, a.shape) == 1
    unfiltered = gripper_hull(a, b, min_blob=0)  # the report's rule: every changed pixel
    assert cv2.contourArea(unfiltered.hull.astype(np.float32)) > 4 * cv2.contourArea(
        hull.hull.astype(np.float32))


def test_min_blob_must_be_a_whole_number():
    with pytest.raises(ValueError, match="min_blob"):
        gripper_hull(_scene(30), _scene(14), min_blob=-1)
    with pytest.raises(ValueError, match="min_blob"):
        gripper_hull(_scene(30), _scene(14), min_blob=2.5)
