"""ISODATA clustering (report §4.3 item 2): split, merge, discard, reproducibility."""

import numpy as np
import pytest

from kiel_drake.learning.isodata import IsodataResult, isodata

TRUE = np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 5.0], [5.0, 5.0]])


def blobs(seed=1, n=150, spread=0.5):
    rng = np.random.default_rng(seed)
    return np.vstack([c + spread * rng.standard_normal((n, 2)) for c in TRUE])


def match_error(centres):
    d = np.linalg.norm(centres[:, None] - TRUE[None], axis=2)
    return d.min(0).max()


@pytest.mark.parametrize("k_init", [1, 2, 4, 9, 16])
def test_finds_four_blobs_from_any_start(k_init):
    X = blobs()
    r = isodata(X, k_init=k_init, k_desired=4, max_std=1.0, min_distance=2.0, min_samples=10)
    assert isinstance(r, IsodataResult)
    assert r.centres.shape == (4, 2)
    assert match_error(r.centres) < 0.15
    assert r.labels.shape == (X.shape[0],)
    assert set(np.unique(r.labels)) == set(range(4))
    assert np.all(r.sizes == np.bincount(r.labels))
    assert np.allclose(r.spreads, 0.5 * np.sqrt(2), rtol=0.15)


def test_split_from_one_cluster():
    r = isodata(blobs(), k_init=1, k_desired=4, max_std=1.0, min_distance=2.0)
    assert r.centres.shape[0] == 4


def test_merge_overlapping_centres():
    X = blobs()
    r = isodata(X, k_init=16, k_desired=4, max_std=1.0, min_distance=2.0, max_merges=4)
    assert r.centres.shape[0] == 4
    # With merging disabled the extra centres stay.
    r2 = isodata(X, k_init=16, k_desired=4, max_std=1.0, min_distance=2.0, max_merges=0)
    assert r2.centres.shape[0] > 4


def test_discard_small_cluster():
    X = np.vstack([blobs(), [[20.0, 20.0], [20.1, 20.0]]])
    r = isodata(X, k_init=5, k_desired=4, max_std=1.0, min_distance=2.0, min_samples=5)
    # The two outliers do not keep a cluster of their own but are still labelled.
    assert np.linalg.norm(r.centres - [20.0, 20.0], axis=1).min() > 5.0
    assert r.labels.shape == (X.shape[0],)
    # Without the discard rule they do.
    r1 = isodata(X, k_init=5, k_desired=4, max_std=1.0, min_distance=2.0, min_samples=1)
    assert np.linalg.norm(r1.centres - [20.0, 20.0], axis=1).min() < 0.2
    assert r.sizes.min() >= 5


def test_reproducible_with_seed():
    X = np.random.default_rng(3).uniform(size=(500, 3))
    a = isodata(X, k_init=12, seed=7)
    b = isodata(X, k_init=12, seed=7)
    assert np.array_equal(a.centres, b.centres) and np.array_equal(a.labels, b.labels)


def test_degenerate_inputs():
    r = isodata(np.ones((10, 2)), k_init=3)
    assert r.centres.shape == (1, 2) and np.all(r.spreads == 0)
    r = isodata(np.arange(5.0), k_init=10)  # 1-D input, more centres than samples
    assert r.centres.shape[1] == 1 and r.centres.shape[0] <= 5


@pytest.mark.parametrize(
    "kwargs, exc",
    [
        ({"X": np.zeros((0, 2)), "k_init": 2}, ValueError),
        ({"X": [[np.nan, 1.0]], "k_init": 1}, ValueError),
        ({"X": np.zeros((5, 2)), "k_init": 0}, ValueError),
        ({"X": np.zeros((5, 2)), "k_init": 2.5}, TypeError),
        ({"X": np.zeros((5, 2)), "k_init": 2, "max_std": -1.0}, ValueError),
        ({"X": "abc", "k_init": 2}, TypeError),
        ({"X": np.zeros((2, 2, 2)), "k_init": 2}, ValueError),
    ],
)
def test_bad_arguments(kwargs, exc):
    X = kwargs.pop("X")
    with pytest.raises(exc):
        isodata(X, **kwargs)
