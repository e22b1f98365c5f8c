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


# --------------------------------------------------------------------------- height model
CAMERA = np.array([0.61, -0.02, 1.085])  # centre over the calibrated plane (x, y, height)
F = 940.0


def _project(points_xy: np.ndarray, height: float) -> np.ndarray:
    """A pinhole camera looking straight down from CAMERA (u along x, v along -y)."""
    d = CAMERA[2] - height
    u = 256.0 + F * (points_xy[:, 0] - CAMERA[0]) / d
    v = 256.0 - F * (points_xy[:, 1] - CAMERA[1]) / d
    return np.c_[u, v]


def _plane_calibration() -> PlaneCalibration:
    x, y = np.meshgrid([0.46, 0.6, 0.74], [-0.16, 0.0, 0.16])
    table = np.c_[x.ravel(), y.ravel()]
    return fit_plane_calibration(_project(table, 0.0), table)


RAISED = np.array([[0.46, -0.19], [0.75, -0.19], [0.75, 0.19], [0.46, 0.19]])


def test_height_model_recovers_the_camera_centre_and_maps_raised_points():
    from kiel_drake.vision.plane import fit_height_model

    cal = _plane_calibration()
    seen = _project(RAISED, 0.015)
    # without the height model a raised point is displaced away from the nadir
    flat_error = np.linalg.norm(cal.image_to_table(seen) - RAISED, axis=1)
    assert np.all(flat_error > 0.002)
    fitted = fit_height_model(cal, seen, RAISED, np.full(4, 0.015))
    assert np.allclose(fitted.camera, CAMERA, atol=1e-6)
    assert fitted.height_rms_error_m < 1e-8 and fitted.height_n_points == 4
    probe = np.array([[0.52, 0.07], [0.7, -0.1]])
    for h in (0.015, 0.03):
        assert np.allclose(fitted.image_to_table(_project(probe, h), h), probe, atol=1e-8)
        assert np.allclose(fitted.table_to_image(probe, h), _project(probe, h), atol=1e-6)
    assert np.allclose(fitted.image_to_table(_project(probe, 0.0)), probe, atol=1e-8)


def test_height_model_errors_and_store_round_trip(tmp_path):
    from kiel_drake.vision.plane import fit_height_model

    cal = _plane_calibration()
    with pytest.raises(ValueError, match="no height model"):
        cal.image_to_table(np.array([[100.0, 100.0]]), 0.015)
    seen = _project(RAISED, 0.015)
    with pytest.raises(ValueError, match="at least 2"):
        fit_height_model(cal, seen[:1], RAISED[:1], [0.015])
    with pytest.raises(ValueError, match="must match"):
        fit_height_model(cal, seen, RAISED[:3], np.full(4, 0.015))
    with pytest.raises(ValueError, match="height of at least"):
        fit_height_model(cal, seen, RAISED, np.zeros(4))
    with pytest.raises(ValueError, match="within 5 cm"):
        fit_height_model(cal, seen[[0, 0]], RAISED[[0, 0]], [0.015, 0.015])
    with pytest.raises(ValueError, match="not positive"):  # "raised" points seen too far away
        fit_height_model(cal, _project(RAISED, -0.015), RAISED, np.full(4, 0.015))
    fitted = fit_height_model(cal, seen, RAISED, np.full(4, 0.015))
    with pytest.raises(ValueError, match="not below the camera"):
        fitted.image_to_table(seen, 2.0)
    path = tmp_path / "cal.json"
    fitted.save(path)
    back = PlaneCalibration.load(path)
    assert np.allclose(back.camera, fitted.camera) and back.height_n_points == 4
    cal.save(path)  # without a height model: still reads, camera None
    assert PlaneCalibration.load(path).camera is None
