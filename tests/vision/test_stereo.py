"""Tests of kiel_drake.vision.stereo (report §3.4)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from kiel_drake import store
from kiel_drake.vision.stereo import (
    StereoCalibration,
    calibrate_dlt,
    project,
    reprojection_error,
    triangulate,
)


def _look_at(eye, target, up=(0.0, 0.0, 1.0)):
    eye = np.asarray(eye, float)
    z = np.asarray(target, float) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.vstack([x, y, z])  # rows: camera axes in world
    return R, -R @ eye


def _camera(eye, target=(0.6, 0.0, 0.3), f=900.0, c=(256.0, 256.0)):
    K = np.array([[f, 0.0, c[0]], [0.0, f, c[1]], [0.0, 0.0, 1.0]])
    R, t = _look_at(eye, target)
    return K @ np.c_[R, t]


@pytest.fixture(scope="module")
def rig():
    P1 = _camera((0.0, -0.5, 1.0))
    P2 = _camera((0.0, 0.5, 1.0))
    rng = np.random.default_rng(7)
    world = rng.uniform([0.4, -0.2, 0.1], [0.8, 0.2, 0.5], size=(40, 3))
    return P1, P2, world


def _same_up_to_scale(A, B):
    A = A / np.linalg.norm(A)
    B = B / np.linalg.norm(B)
    return min(np.abs(A - B).max(), np.abs(A + B).max())


def test_dlt_recovers_known_P_up_to_scale(rig):
    P1, _, world = rig
    image = project(P1, world)
    P = calibrate_dlt(world, image)
    assert P.shape == (3, 4)
    assert _same_up_to_scale(P, P1) < 1e-9
    assert np.isclose(np.linalg.norm(P[2, :3]), 1.0)
    # calibration points in front of the camera: positive depth
    assert np.all(world @ P[2, :3] + P[2, 3] > 0)


def test_reprojection_of_noise_free_data_is_zero(rig):
    P1, P2, world = rig
    for Pt in (P1, P2):
        image = project(Pt, world)
        P = calibrate_dlt(world, image)
        err = reprojection_error(P, world, image)
        assert err.shape == (len(world),)
        assert err.max() < 1e-6


def test_dlt_with_noise_stays_close(rig):
    P1, _, world = rig
    rng = np.random.default_rng(1)
    image = project(P1, world) + rng.normal(0, 0.3, size=(len(world), 2))
    P = calibrate_dlt(world, image)
    err = reprojection_error(P, world, image)
    assert np.sqrt(np.mean(err**2)) < 0.5
    test = rng.uniform([0.4, -0.2, 0.1], [0.8, 0.2, 0.5], size=(20, 3))
    assert np.abs(project(P, test) - project(P1, test)).max() < 1.5


def test_dlt_minimum_six_points(rig):
    P1, _, world = rig
    image = project(P1, world)
    P = calibrate_dlt(world[:6], image[:6])
    assert reprojection_error(P, world, image).max() < 1e-5
    with pytest.raises(ValueError, match="at least 6"):
        calibrate_dlt(world[:5], image[:5])


def test_dlt_rejects_degenerate_sets(rig):
    P1, _, _ = rig
    rng = np.random.default_rng(3)
    planar = np.c_[rng.uniform(0.4, 0.8, (12, 2)), np.full(12, 0.3)]
    with pytest.raises(ValueError, match="coplanar"):
        calibrate_dlt(planar, project(P1, planar))
    tilted = planar @ cv2.Rodrigues(np.array([0.3, -0.2, 0.5]))[0].T + 0.1
    with pytest.raises(ValueError, match="coplanar"):
        calibrate_dlt(tilted, project(P1, tilted))
    t = rng.uniform(0, 1, (10, 1))
    line = np.array([0.5, 0.0, 0.2]) + t * np.array([0.1, 0.2, 0.05])
    with pytest.raises(ValueError, match="collinear"):
        calibrate_dlt(line, project(P1, line))
    same = np.tile([0.5, 0.1, 0.2], (8, 1))
    with pytest.raises(ValueError, match="coincide"):
        calibrate_dlt(same, project(P1, same))


def test_dlt_argument_errors(rig):
    P1, _, world = rig
    image = project(P1, world)
    with pytest.raises(ValueError, match="same number of rows"):
        calibrate_dlt(world, image[:-1])
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        calibrate_dlt(world[:, :2], image)
    with pytest.raises(ValueError, match="NaN"):
        bad = world.copy()
        bad[0, 0] = np.nan
        calibrate_dlt(bad, image)
    with pytest.raises(TypeError):
        calibrate_dlt("points", image)
    with pytest.raises(ValueError, match=r"\(3, 4\)"):
        triangulate(np.eye(3), P1, image, image)


def test_triangulation_matches_opencv_noise_free(rig):
    P1, P2, world = rig
    x1, x2 = project(P1, world), project(P2, world)
    X = triangulate(P1, P2, x1, x2)
    h = cv2.triangulatePoints(P1, P2, x1.T.copy(), x2.T.copy())
    X_cv = (h[:3] / h[3]).T
    assert X.shape == (len(world), 3)
    assert np.abs(X - X_cv).max() < 1e-6
    assert np.abs(X - world).max() < 1e-6


def test_triangulation_noisy_close_to_opencv_and_truth(rig):
    P1, P2, world = rig
    rng = np.random.default_rng(11)
    x1 = project(P1, world) + rng.normal(0, 0.5, (len(world), 2))
    x2 = project(P2, world) + rng.normal(0, 0.5, (len(world), 2))
    X = triangulate(P1, P2, x1, x2)
    h = cv2.triangulatePoints(P1, P2, x1.T.copy(), x2.T.copy())
    X_cv = (h[:3] / h[3]).T
    # both close to the truth (0.5 px at ~1 m and f = 900 px is about 0.6 mm)
    assert np.sqrt(np.mean(np.sum((X - world) ** 2, axis=1))) < 3e-3
    assert np.sqrt(np.mean(np.sum((X_cv - world) ** 2, axis=1))) < 3e-3
    assert np.abs(X - X_cv).max() < 2e-3


def test_triangulation_equals_per_point_lstsq(rig):
    """The batched solution is the one np.linalg.lstsq gives for the §3.4 system."""
    P1, P2, world = rig
    rng = np.random.default_rng(5)
    x1 = project(P1, world[:5]) + rng.normal(0, 1.0, (5, 2))
    x2 = project(P2, world[:5]) + rng.normal(0, 1.0, (5, 2))
    X, deltas = triangulate(P1, P2, x1, x2, return_depths=True)
    Q1 = P1 / np.linalg.norm(P1[2, :3])
    Q2 = P2 / np.linalg.norm(P2[2, :3])
    for k in range(5):
        M = np.zeros((6, 5))
        M[:3, :3], M[3:, :3] = Q1[:, :3], Q2[:, :3]
        M[:3, 3] = -np.r_[x1[k], 1.0]
        M[3:, 4] = -np.r_[x2[k], 1.0]
        b = -np.r_[Q1[:, 3], Q2[:, 3]]
        a = np.linalg.lstsq(M, b, rcond=None)[0]
        assert np.allclose(a[:3], X[k], atol=1e-10)
        assert np.allclose(a[3:], deltas[k], atol=1e-10)
    assert np.all(deltas > 0)


def test_triangulation_scale_invariant_and_empty(rig):
    P1, P2, world = rig
    x1, x2 = project(P1, world), project(P2, world)
    assert np.allclose(triangulate(-3.0 * P1, 0.01 * P2, x1, x2), world, atol=1e-6)
    assert triangulate(P1, P2, np.zeros((0, 2)), np.zeros((0, 2))).shape == (0, 3)
    one = triangulate(P1, P2, x1[0], x2[0])
    assert one.shape == (1, 3)
    # identical cameras (zero baseline) are refused; see tests/vision/test_bad_input.py
    with pytest.raises(ValueError, match="zero baseline"):
        triangulate(P1, P1, x1[:3], x1[:3])


def test_stereo_calibration_round_trip(rig, tmp_path):
    P1, P2, world = rig
    cal = StereoCalibration.from_correspondences(world, project(P1, world), project(P2, world))
    assert cal.reprojection_rms < 1e-6
    path = cal.save(tmp_path / "cal.json")
    loaded = StereoCalibration.load(path)
    assert np.allclose(loaded.P1, cal.P1) and np.allclose(loaded.P2, cal.P2)
    assert loaded.reprojection_rms == pytest.approx(cal.reprojection_rms)
    assert np.allclose(loaded.triangulate(project(P1, world), project(P2, world)), world)
    store.save(tmp_path / "other.json", "trajectory_structure", {"a": 1})
    with pytest.raises(store.StoreError):
        StereoCalibration.load(tmp_path / "other.json")
    store.save(tmp_path / "bad.json", "stereo_calibration", {"P1": np.eye(3)})
    with pytest.raises(ValueError):
        StereoCalibration.load(tmp_path / "bad.json")
    with pytest.raises(ValueError):
        StereoCalibration(P1, P2, -1.0)
