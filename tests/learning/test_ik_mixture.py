"""Inverse kinematics by a mixture of Z-slice RBF networks, occupied space (report §4.4)."""

import numpy as np
import pytest

from kiel_drake.learning.ik_mixture import IKMixture, occupied_space_contains
from kiel_drake.store import StoreError

L0, L1, L2 = 0.42, 0.45, 0.45
Q_LO = np.array([-1.2, 0.2, 0.4])
Q_HI = np.array([1.2, 1.3, 1.9])


def fk(q):
    """Toy 3-DOF arm (base yaw, shoulder, elbow) with the RX90's link lengths."""
    q = np.atleast_2d(q)
    r = L1 * np.sin(q[:, 1]) + L2 * np.sin(q[:, 1] + q[:, 2])
    z = L0 + L1 * np.cos(q[:, 1]) + L2 * np.cos(q[:, 1] + q[:, 2])
    return np.column_stack([r * np.cos(q[:, 0]), r * np.sin(q[:, 0]), z])


def joints_chain(q):
    a = np.array([0.0, 0.0, L0])
    b = a + L1 * np.array([np.sin(q[1]) * np.cos(q[0]), np.sin(q[1]) * np.sin(q[0]), np.cos(q[1])])
    s = q[1] + q[2]
    c = b + L2 * np.array([np.sin(s) * np.cos(q[0]), np.sin(s) * np.sin(q[0]), np.cos(s)])
    return np.array([[0.0, 0.0, 0.0], a, b, c])


@pytest.fixture(scope="module")
def samples():
    rng = np.random.default_rng(0)
    Q = rng.uniform(Q_LO, Q_HI, (5000, 3))
    span = Q_HI - Q_LO
    Qt = rng.uniform(Q_LO + 0.05 * span, Q_HI - 0.05 * span, (500, 3))
    return fk(Q), Q, fk(Qt), Qt


@pytest.fixture(scope="module")
def mixture(samples):
    P, Q, _, _ = samples
    return IKMixture.fit(P, Q)


def test_accuracy_like_the_report(mixture, samples):
    _, _, Pt, Qt = samples
    assert np.all(mixture.contains(Pt))
    Qp = mixture.predict(Pt)
    assert Qp.shape == (500, 3)
    joint_err = np.degrees(np.abs(Qp - Qt)).mean()
    pos_err = np.linalg.norm(fk(Qp) - Pt, axis=1).mean()
    assert joint_err < 1.0  # report: about 1 degree in the mean
    assert pos_err < 0.006  # report: about 3 mm for the RX90


def test_query_equals_batch(mixture, samples):
    _, _, Pt, _ = samples
    batch = mixture.predict(Pt[:50])
    single = np.array([mixture.query(p) for p in Pt[:50]])
    assert np.allclose(batch, single, atol=1e-10)
    assert mixture.query(Pt[0]).shape == (3,)


def test_fast_path_matches_networks(mixture, samples):
    _, _, Pt, _ = samples
    p = Pt[7]
    k = int(
        np.clip((p[2] - mixture.slice_centres[0]) // mixture.spacing, 0, len(mixture.networks) - 2)
    )
    w = (p[2] - mixture.slice_centres[k]) / mixture.spacing

    def x(j):
        return np.array([p[0], p[1], p[2] - mixture.slice_centres[j]])

    ref = (1 - w) * mixture.networks[k].predict(x(k)) + w * mixture.networks[k + 1].predict(
        x(k + 1)
    )
    assert np.allclose(mixture.query(p), ref, atol=1e-10)


def test_pure_2d_networks_work_but_are_less_accurate(samples, mixture):
    P, Q, Pt, Qt = samples
    flat = IKMixture.fit(P, Q, z_linear=False)
    e_flat = np.abs(flat.predict(Pt) - Qt).mean()
    e_lin = np.abs(mixture.predict(Pt) - Qt).mean()
    assert e_lin < e_flat < np.radians(5)


def test_outside_workspace_raises(mixture):
    with pytest.raises(ValueError, match="outside the trained workspace"):
        mixture.query([0.0, 0.0, 3.0])
    with pytest.raises(ValueError, match="outside the trained workspace"):
        mixture.predict(np.array([[0.5, 0.0, 0.8], [5.0, 5.0, 5.0]]))
    assert mixture.contains([5.0, 5.0, 5.0]) is False
    with pytest.raises(ValueError, match="NaN or infinite"):
        mixture.query([np.nan, 0.0, 0.5])


def test_box_workspace(samples):
    P, Q, Pt, _ = samples
    ik = IKMixture.fit(P, Q, workspace="box", n_slices=4)
    lo, hi = P.min(0), P.max(0)
    assert ik.contains(lo) and ik.contains(hi)
    assert not ik.contains(hi + 2 * ik.margin + 0.01)


def test_any_joint_dimension(samples):
    P, Q, Pt, Qt = samples
    extra = np.column_stack([Q, Q[:, 1] + Q[:, 2], np.cos(Q[:, 0])])  # J = 5
    ik = IKMixture.fit(P, extra, n_slices=6)
    out = ik.predict(Pt)
    assert out.shape == (len(Pt), 5)
    assert np.abs(out[:, 4] - np.cos(Qt[:, 0])).mean() < 0.01


def test_save_load_roundtrip(tmp_path, mixture, samples):
    _, _, Pt, _ = samples
    path = mixture.save(tmp_path / "ik.json")
    back = IKMixture.load(path)
    assert np.array_equal(back.predict(Pt), mixture.predict(Pt))
    path.write_text(path.read_text()[:50])
    with pytest.raises(StoreError):
        IKMixture.load(path)


def test_bad_arguments(samples):
    P, Q, _, _ = samples
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        IKMixture.fit(P[:, :2], Q)
    with pytest.raises(ValueError, match="rows"):
        IKMixture.fit(P, Q[:10])
    with pytest.raises(ValueError, match="n_slices"):
        IKMixture.fit(P, Q, n_slices=0)
    with pytest.raises(ValueError, match="convex hull"):
        IKMixture.fit(np.column_stack([P[:, :2], np.zeros(len(P))]), Q)
    with pytest.raises(ValueError, match="not trained"):
        IKMixture().predict(P[:2])
    with pytest.raises(ValueError):
        IKMixture.fit(P, Q, n_slices=2).query([0.1, 0.2])


def test_occupied_space():
    q = np.array([0.0, 0.6, 0.9])
    chain = joints_chain(q)
    assert np.allclose(chain[-1], fk(q)[0])
    mid = 0.5 * (chain[2] + chain[3])
    inside = mid + np.array([0.0, 0.04, 0.0])  # 4 cm off the forearm axis
    far = mid + np.array([0.0, 0.3, 0.0])
    assert occupied_space_contains(chain, 0.1, inside) is True
    assert occupied_space_contains(chain, 0.1, far) is False
    # Per-link diameters: with a thin (6 cm) forearm the point 4 cm off its axis is free.
    flags = occupied_space_contains(chain, [0.2, 0.12, 0.06], np.array([inside, far, chain[1]]))
    assert flags.tolist() == [False, False, True]
    assert occupied_space_contains(chain, [0.2, 0.12, 0.06], inside, margin=0.02)
    # Caps: beyond the end of the last link within the radius counts as occupied.
    tip = chain[-1] + 0.02 * (chain[3] - chain[2]) / np.linalg.norm(chain[3] - chain[2])
    assert occupied_space_contains(chain, 0.06, tip)
    segments = np.stack([chain[:-1], chain[1:]], axis=1)
    assert occupied_space_contains(segments, 0.1, inside)
    assert occupied_space_contains(chain, 0.1, np.zeros((0, 3))).shape == (0,)
    with pytest.raises(ValueError, match="diameters"):
        occupied_space_contains(chain, [0.1, 0.1], inside)
    with pytest.raises(ValueError, match="link_segments"):
        occupied_space_contains(np.zeros((3, 2)), 0.1, inside)
