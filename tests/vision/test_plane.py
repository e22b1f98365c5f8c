import numpy as np
import pytest

from kiel_drake.store import StoreError
from kiel_drake.vision.plane import (
    PlaneCalibration,
    apply_homography,
    fit_plane_calibration,
    rigid_transform_2d,
)

H_TRUE = np.array([[0.0011, 0.00002, 0.32], [-0.00001, -0.00108, 0.28], [1e-6, 2e-6, 1.0]])


def _grid():
    u, v = np.meshgrid([60.0, 250.0, 450.0], [80.0, 260.0, 430.0])
    return np.c_[u.ravel(), v.ravel()]


def test_fit_recovers_homography_and_residuals():
    image = _grid()
    table = apply_homography(H_TRUE, image)
    cal = fit_plane_calibration(image, table)
    assert cal.rms_error_m < 1e-7  # exact data: only rounding left (0.1 micrometre)
    probe = np.array([[123.0, 321.0], [400.0, 90.0]])
    assert np.allclose(cal.image_to_table(probe), apply_homography(H_TRUE, probe), atol=1e-7)
    assert np.allclose(cal.table_to_image(cal.image_to_table(probe)), probe, atol=1e-6)
    rng = np.random.default_rng(0)
    noisy = table + rng.normal(0, 0.0005, table.shape)
    assert 0.0001 < fit_plane_calibration(image, noisy).rms_error_m < 0.001


def test_degenerate_sets_rejected():
    with pytest.raises(ValueError, match="at least 4"):
        fit_plane_calibration(np.zeros((3, 2)), np.zeros((3, 2)))
    line = np.c_[np.linspace(0, 1, 6), np.linspace(0, 1, 6)]
    with pytest.raises(ValueError, match="collinear"):
        fit_plane_calibration(line * 100, line)
    with pytest.raises(ValueError, match="image points but"):
        fit_plane_calibration(np.zeros((5, 2)), np.zeros((4, 2)))


def test_rigid_transform_2d():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(20, 2))
    theta = 0.7
    R = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    b = a @ R.T + [0.3, -0.2]
    t_est, trans = rigid_transform_2d(a, b)
    assert np.isclose(t_est, theta) and np.allclose(trans, [0.3, -0.2])


def test_save_load_and_corrupt_file(tmp_path):
    image = _grid()
    cal = fit_plane_calibration(image, apply_homography(H_TRUE, image))
    path = tmp_path / "cal.json"
    cal.save(path)
    back = PlaneCalibration.load(path)
    assert np.allclose(back.H, cal.H) and back.n_points == 9
    path.write_text(path.read_text()[:40])
    with pytest.raises(StoreError):
        PlaneCalibration.load(path)
