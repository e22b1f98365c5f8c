"""Impulse noise is detected and median-filtered out; a clean image is left alone."""

import cv2
import numpy as np
import pytest

from kiel_drake.vision.contours import extract_objects
from kiel_drake.vision.impulse import impulse_fraction, suppress_impulses


def _scene() -> np.ndarray:
    image = np.full((200, 200), 92, np.uint8)
    cv2.fillPoly(image, [np.array([[40, 40], [120, 40], [40, 100]], np.int32)], 230)
    cv2.rectangle(image, (130, 120), (180, 170), 153, -1)
    return cv2.GaussianBlur(image, (3, 3), 0.8)


def _salt_pepper(image: np.ndarray, fraction: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    noisy = image.copy()
    hit = rng.random(image.shape) < fraction
    noisy[hit] = np.where(rng.random(int(hit.sum())) < 0.5, 0, 255)
    return noisy


def test_clean_image_is_left_alone():
    clean = _scene()
    assert impulse_fraction(clean) < 0.002
    assert suppress_impulses(clean) is clean or np.array_equal(suppress_impulses(clean), clean)


def test_three_percent_salt_and_pepper_is_removed_and_the_objects_survive():
    clean = _scene()
    noisy = _salt_pepper(clean, 0.03)
    assert impulse_fraction(noisy) > 0.01
    filtered = suppress_impulses(noisy)
    assert impulse_fraction(filtered) < 0.002
    found = [o for o in extract_objects(filtered) if o.whole]
    truth = [o for o in extract_objects(clean) if o.whole]
    assert len(found) == len(truth) == 2
    for a, b in zip(sorted(found, key=lambda o: o.area), sorted(truth, key=lambda o: o.area),
                    strict=True):
        assert a.area == pytest.approx(b.area, rel=0.03)
        assert np.linalg.norm(np.subtract(a.centroid, b.centroid)) < 0.5


def test_bad_arguments():
    with pytest.raises(ValueError, match="min_fraction"):
        suppress_impulses(_scene(), min_fraction=2.0)
    with pytest.raises(ValueError, match="jump"):
        impulse_fraction(_scene(), jump=0.0)
