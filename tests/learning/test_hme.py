"""HME of RBF networks for reconstruction from optical flow (report §4.3, Fig. 24)."""

import numpy as np
import pytest

from kiel_drake.learning import hme as hme_module
from kiel_drake.learning.calibration_sim import project_points, synthesise_calibration
from kiel_drake.learning.hme import (
    FlowSample,
    GlobalRBFReconstructor,
    HMEReconstructor,
    pinhole_reconstruct,
)
from kiel_drake.store import StoreError


@pytest.fixture(scope="module")
def calibration():
    return synthesise_calibration(seed=0)


@pytest.fixture(scope="module")
def held_out():
    # Sheet half-way between the training depths, grid shifted by half a pitch.
    test = synthesise_calibration(start_depth=0.225, n_steps=9, offset=(0.027, 0.016), seed=1)
    P1 = np.vstack([p.p1 for p in test.pairs])
    P2 = np.vstack([p.p2 for p in test.pairs])
    XYZ = np.vstack([p.xyz for p in test.pairs])
    return P1, P2, XYZ


@pytest.fixture(scope="module")
def trained(calibration):
    return HMEReconstructor(image_size=calibration.image_size).fit(calibration.pairs)


def pct_error(pred, xyz):
    return 100.0 * np.linalg.norm(pred - xyz, axis=1) / xyz[:, 2]


def test_synthetic_calibration_is_realistic(calibration):
    cal = calibration
    assert len(cal.pairs) == 10 and len(cal.image_points) == 11
    assert np.allclose(cal.depths[[0, -1]], [0.2, 0.7])
    assert cal.K[0, 0] == pytest.approx(256 / np.tan(np.radians(37.5)), rel=1e-9)
    for pts in cal.image_points:
        assert np.all((pts > -1) & (pts < 513))
    # Barrel distortion pulls outer points towards the centre.
    uv_d, _ = project_points(np.array([[0.3, 0.0, 0.5]]), cal.K, cal.dist)
    uv_p, _ = project_points(np.array([[0.3, 0.0, 0.5]]), cal.K, (0.0, 0.0))
    assert uv_d[0, 0] < uv_p[0, 0] - 10
    for pair in cal.pairs:
        assert pair.p1.shape == pair.p2.shape and pair.xyz.shape == (len(pair.p1), 3)
        # Camera backs away: points move towards the image centre.
        c = cal.K[:2, 2]
        assert (
            np.median(np.linalg.norm(pair.p2 - c, axis=1) / np.linalg.norm(pair.p1 - c, axis=1)) < 1
        )


def test_hme_beats_baselines_on_held_out_points(calibration, trained, held_out):
    P1, P2, XYZ = held_out
    assert XYZ[:, 2].min() >= 0.27 and XYZ[:, 2].max() <= 0.7
    err = pct_error(trained.reconstruct(P1, P2), XYZ)
    assert err.mean() <= 2.0
    pin = pct_error(pinhole_reconstruct(P1, P2, calibration.K, calibration.baseline), XYZ)
    assert np.nanmean(pin) > 3 * err.mean()
    # Accurate over the whole depth range, not just on average.
    for lo, hi in [(0.2, 0.45), (0.45, 0.7)]:
        band = (XYZ[:, 2] >= lo) & (XYZ[:, 2] < hi)
        assert err[band].mean() <= 2.0


def test_global_rbf_baseline_is_worse(calibration, trained, held_out):
    P1, P2, XYZ = held_out
    glob = GlobalRBFReconstructor(n_centres=60).fit(calibration.pairs)
    g = pct_error(glob.reconstruct(P1, P2), XYZ).mean()
    h = pct_error(trained.reconstruct(P1, P2), XYZ).mean()
    assert h < g


def test_pinhole_is_exact_without_distortion():
    from kiel_drake.learning.calibration_sim import intrinsics

    K = intrinsics()
    rng = np.random.default_rng(0)
    xyz2 = np.column_stack([rng.uniform(-0.2, 0.2, (50, 2)), rng.uniform(0.3, 0.8, 50)])
    b = 0.05
    xyz1 = xyz2 - [0.0, 0.0, b]  # camera 1 was b nearer the scene
    p1, _ = project_points(xyz1, K)
    p2, _ = project_points(xyz2, K)
    assert np.allclose(pinhole_reconstruct(p1, p2, K, b), xyz2, atol=1e-9)
    # No flow at the focus of expansion: undefined depth, not a crash.
    centre = K[:2, 2][None, :]
    assert np.all(np.isnan(pinhole_reconstruct(centre, centre, K, b)))


def test_layers_separately(trained, calibration):
    pair = calibration.pairs[4]
    Z = trained.depth(pair.p1, pair.p2)
    assert np.median(np.abs(Z - pair.xyz[:, 2]) / pair.xyz[:, 2]) < 0.02
    XY = trained.lateral(pair.p2, pair.xyz[:, 2])
    assert np.mean(np.linalg.norm(XY - pair.xyz[:, :2], axis=1)) < 0.002
    assert len(trained.layer1) == 81 and len(trained.layer2) == 10
    assert np.allclose(trained.slice_depths, calibration.depths[1:])


def test_empty_and_bad_input(trained):
    assert trained.reconstruct(np.zeros((0, 2)), np.zeros((0, 2))).shape == (0, 3)
    with pytest.raises(ValueError, match="same shape"):
        trained.reconstruct(np.zeros((3, 2)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        trained.reconstruct(np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="not trained"):
        HMEReconstructor().reconstruct(np.zeros((1, 2)), np.zeros((1, 2)))
    with pytest.raises(TypeError, match="FlowSample"):
        HMEReconstructor().fit("calibration")
    with pytest.raises(ValueError, match="same number of rows"):
        HMEReconstructor().fit([FlowSample(np.zeros((5, 2)), np.zeros((5, 2)), np.ones((4, 3)))])
    with pytest.raises(ValueError, match="no calibration points"):
        HMEReconstructor().fit([])


def test_save_load_roundtrip(tmp_path, trained, held_out):
    P1, P2, _ = held_out
    path = trained.save(tmp_path / "hme.json")
    back = HMEReconstructor.load(path)
    assert np.array_equal(
        back.reconstruct(P1[:200], P2[:200]), trained.reconstruct(P1[:200], P2[:200])
    )
    text = path.read_text()
    path.write_text(text[:-100])
    with pytest.raises(StoreError):
        HMEReconstructor.load(path)


def test_parallel_training_matches_serial(monkeypatch, calibration):
    pairs = [FlowSample(p.p1[::6], p.p2[::6], p.xyz[::6]) for p in calibration.pairs]
    kw = {"grid": (2, 2), "image_size": calibration.image_size}
    serial = HMEReconstructor(n_jobs=1, **kw).fit(pairs)
    monkeypatch.setattr(hme_module, "_PARALLEL_MIN_SAMPLES", 0)
    parallel = HMEReconstructor(n_jobs=2, **kw).fit(pairs)
    p = calibration.pairs[3]
    assert np.allclose(serial.reconstruct(p.p1, p.p2), parallel.reconstruct(p.p1, p.p2))
