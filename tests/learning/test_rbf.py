"""Gaussian RBF network with ISODATA centres and SVD weights (report §4.3–4.4)."""

import json

import numpy as np
import pytest

from kiel_drake.learning.rbf import RBFNetwork
from kiel_drake.store import StoreError


def target(X):
    return np.column_stack([np.sin(2 * X[:, 0]) * np.cos(X[:, 1]), X[:, 0] ** 2 - X[:, 1]])


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (1500, 2))
    Xt = rng.uniform(-0.95, 0.95, (500, 2))
    return X, target(X), Xt, target(Xt)


def test_fits_smooth_map(data):
    X, Y, Xt, Yt = data
    net = RBFNetwork.fit(X, Y, n_centres=30, overlap=3.0)
    err = np.abs(net.predict(Xt) - Yt)
    assert err.mean() < 0.01
    assert net.n_inputs == 2 and net.n_outputs == 2
    assert 10 <= net.n_centres <= 60


def test_more_centres_fit_better(data):
    X, Y, Xt, Yt = data
    e = [np.abs(RBFNetwork.fit(X, Y, n_centres=k).predict(Xt) - Yt).mean() for k in (4, 30)]
    assert e[1] < 0.5 * e[0]


def test_input_scaling_is_invariant(data):
    X, Y, Xt, Yt = data
    a = RBFNetwork.fit(X, Y, n_centres=20).predict(Xt)
    b = RBFNetwork.fit(X * 1000.0 + 5.0, Y, n_centres=20).predict(Xt * 1000.0 + 5.0)
    assert np.allclose(a, b, atol=1e-6)


def test_scalar_output_and_single_input(data):
    X, Y, Xt, _ = data
    net = RBFNetwork.fit(X, Y[:, 0], n_centres=15)
    out = net.predict(Xt)
    assert out.shape == (len(Xt),)
    one = net.predict(Xt[0])
    assert np.ndim(one) == 0 and np.isclose(one, out[0])
    assert net.predict(np.zeros((0, 2))).shape == (0,)


def test_ridge_and_linear_and_kernel_dims(data):
    X, Y, Xt, Yt = data
    net = RBFNetwork.fit(X, Y, n_centres=20, ridge=1e-6, linear=True)
    assert np.abs(net.predict(Xt) - Yt).mean() < 0.02
    # A purely linear dependence on a third input is captured by the linear terms alone.
    Z = np.column_stack([X, np.linspace(-1, 1, len(X))])
    net3 = RBFNetwork.fit(Z, Y + 2.0 * Z[:, 2:3], n_centres=20, linear=True, kernel_dims=2)
    Zt = np.column_stack([Xt, np.full(len(Xt), 0.3)])
    assert net3.centres.shape[1] == 2
    assert np.abs(net3.predict(Zt) - (Yt + 0.6)).mean() < 0.02
    with pytest.raises(ValueError, match="linear=True"):
        RBFNetwork.fit(Z, Y, kernel_dims=2)


def test_batch_of_1000(data):
    X, Y, _, _ = data
    net = RBFNetwork.fit(X, Y, n_centres=40)
    out = net.predict(np.random.default_rng(1).uniform(-1, 1, (1000, 2)))
    assert out.shape == (1000, 2) and np.all(np.isfinite(out))


def test_save_load_roundtrip(tmp_path, data):
    X, Y, Xt, _ = data
    net = RBFNetwork.fit(X, Y, n_centres=12, linear=True)
    path = net.save(tmp_path / "net.json")
    back = RBFNetwork.load(path)
    assert np.array_equal(back.predict(Xt), net.predict(Xt))
    again = RBFNetwork.from_dict(net.to_dict())
    assert np.array_equal(again.predict(Xt), net.predict(Xt))


def test_truncated_or_foreign_file(tmp_path, data):
    X, Y, _, _ = data
    path = RBFNetwork.fit(X, Y, n_centres=5).save(tmp_path / "net.json")
    text = path.read_text()
    path.write_text(text[: len(text) // 2])
    with pytest.raises(StoreError, match="truncated"):
        RBFNetwork.load(path)
    doc = json.loads(text)
    doc["kind"] = "relations"
    path.write_text(json.dumps(doc))
    with pytest.raises(StoreError, match="expected a 'rbf_network'"):
        RBFNetwork.load(path)
    with pytest.raises(StoreError):
        RBFNetwork.load(tmp_path / "missing.json")


def test_bad_arguments(data):
    X, Y, _, _ = data
    with pytest.raises(ValueError, match="same number of rows"):
        RBFNetwork.fit(X, Y[:10])
    with pytest.raises(ValueError, match="NaN"):
        RBFNetwork.fit(np.full((5, 2), np.nan), np.zeros(5))
    with pytest.raises(ValueError):
        RBFNetwork.fit(X, Y, overlap=0.0)
    with pytest.raises(TypeError):
        RBFNetwork.fit(X, Y, n_centres="many")
    net = RBFNetwork.fit(X, Y, n_centres=5)
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        net.predict(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="field 'in_mean': missing"):
        RBFNetwork.from_dict({"centres": [[0.0, 0.0]]})
