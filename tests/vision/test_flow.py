"""Sparse optical flow between successive images (report §4.2–4.3)."""

import cv2
import numpy as np
import pytest

from kiel_drake.vision.flow import track_points


def textured(size=(240, 320), seed=0):
    rng = np.random.default_rng(seed)
    base = rng.uniform(0, 255, (size[0] // 8, size[1] // 8)).astype(np.float32)
    img = cv2.resize(base, (size[1], size[0]), interpolation=cv2.INTER_CUBIC)
    return np.clip(cv2.GaussianBlur(img, (0, 0), 1.5), 0, 255).astype(np.uint8)


def shift(img, dx, dy):
    M = np.float32([[1, 0, dx], [0, 1, dy]])
    return cv2.warpAffine(
        img, M, (img.shape[1], img.shape[0]), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT
    )


def test_translation_is_recovered():
    img1 = textured()
    img2 = shift(img1, 3.4, -2.2)
    pts = np.array([[u, v] for u in range(60, 280, 40) for v in range(50, 200, 40)], float)
    p1, p2, ok = track_points(img1, img2, pts)
    assert ok.mean() > 0.9
    assert np.array_equal(p1, pts)
    flow = p2[ok] - p1[ok]
    assert np.allclose(flow, [3.4, -2.2], atol=0.1)


def test_expansion_flow():
    img1 = textured()
    centre = (160.0, 120.0)
    M = cv2.getRotationMatrix2D(centre, 0.0, 1.05)
    img2 = cv2.warpAffine(img1, M, (320, 240), borderMode=cv2.BORDER_REFLECT)
    pts = np.array([[100.0, 80.0], [220.0, 160.0], [160.0, 120.0]])
    p1, p2, ok = track_points(img1, img2, pts)
    assert ok.all()
    expected = np.array(centre) + 1.05 * (pts - centre)
    assert np.allclose(p2, expected, atol=0.3)


def test_forward_backward_check_rejects_changed_content():
    img1 = textured()
    img2 = shift(img1, 2.0, 1.0)
    img2[:, 200:] = textured(seed=5)[:, 200:]  # right part replaced by other content
    pts = np.array([[100.0, 120.0], [260.0, 120.0], [280.0, 60.0], [250.0, 180.0]])
    _, _, ok = track_points(img1, img2, pts, fb_threshold=0.5)
    assert ok[0]
    assert not ok[1:].all()


def test_points_outside_and_empty():
    img = textured()
    p1, p2, ok = track_points(img, img, np.array([[-5.0, 10.0], [1000.0, 5.0], [50.0, 60.0]]))
    assert ok.tolist() == [False, False, True]
    assert np.all(np.isnan(p2[:2]))
    p1, p2, ok = track_points(img, img, np.zeros((0, 2)))
    assert p1.shape == (0, 2) and p2.shape == (0, 2) and ok.shape == (0,)


def test_bad_arguments():
    img = textured()
    with pytest.raises(ValueError, match="same shape"):
        track_points(img, img[:100], np.zeros((1, 2)))
    with pytest.raises(ValueError, match="2-D grey"):
        track_points(np.dstack([img] * 3), img, np.zeros((1, 2)))
    with pytest.raises(ValueError, match="uint8"):
        track_points(img.astype(float), img.astype(float), np.zeros((1, 2)))
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        track_points(img, img, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="win_size"):
        track_points(img, img, np.zeros((1, 2)), win_size=2)
