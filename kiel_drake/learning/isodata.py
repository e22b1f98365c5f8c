"""ISODATA clustering (Ball & Hall 1965), used to place the hidden nodes of RBF networks.

Report §4.3 item 2 and §4.4: "The ISODATA clustering algorithm is used for defining the
hidden nodes and a singular value decomposition (SVD) applied for determining the weights."

Hand-written: SciPy (``scipy.cluster.vq.kmeans2``) and OpenCV (``cv2.kmeans``) have k-means,
but neither has ISODATA, whose point is that the number of clusters adapts to the data by
*discarding* clusters with too few members, *splitting* clusters that are too wide and
*merging* clusters whose centres are too close. The procedure follows the classical
formulation of Tou & Gonzalez (*Pattern Recognition Principles*, 1974, §3.3.6):

1. choose ``k_init`` initial centres (k-means++ seeding with a seeded RNG);
2. assign every sample to its nearest centre;
3. discard clusters with fewer than ``min_samples`` members (their samples are reassigned);
4. move every centre to the mean of its members;
5. on odd iterations (or while there are at most ``k_desired / 2`` clusters) split every
   cluster whose largest per-axis standard deviation exceeds ``max_std`` and which is
   wider than average and large enough, or while clusters are too few; the two new
   centres are ``z ± split_factor * sigma_max`` along that axis;
6. on even iterations (or when there are at least ``2 * k_desired`` clusters, or when no
   split happened) merge up to ``max_merges`` pairs of clusters whose centres are closer
   than ``min_distance`` (each cluster takes part in at most one merge per iteration;
   the merged centre is the size-weighted mean);
7. repeat until ``max_iter`` iterations or until nothing changes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["IsodataResult", "isodata"]


@dataclass(frozen=True)
class IsodataResult:
    """Outcome of :func:`isodata`.

    Attributes
    ----------
    centres : ndarray, shape (k, d)
        Cluster centres.
    labels : ndarray of int, shape (N,)
        Index into ``centres`` of the cluster of each sample (every sample is labelled).
    spreads : ndarray, shape (k,)
        Root-mean-square distance of each cluster's members from its centre
        (0 for a single-member cluster).
    sizes : ndarray of int, shape (k,)
        Number of members of each cluster.
    n_iter : int
        Iterations performed.
    """

    centres: np.ndarray
    labels: np.ndarray
    spreads: np.ndarray
    sizes: np.ndarray
    n_iter: int


def _sq_dists(X: np.ndarray, C: np.ndarray) -> np.ndarray:
    d2 = (X * X).sum(1)[:, None] + (C * C).sum(1)[None, :] - 2.0 * X @ C.T
    np.maximum(d2, 0.0, out=d2)
    return d2


def _kmeanspp(X: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    n = X.shape[0]
    first = int(rng.integers(n))
    centres = [X[first]]
    d2 = ((X - X[first]) ** 2).sum(1)
    for _ in range(1, k):
        total = d2.sum()
        if total <= 0.0:
            break
        idx = int(rng.choice(n, p=d2 / total))
        centres.append(X[idx])
        d2 = np.minimum(d2, ((X - X[idx]) ** 2).sum(1))
    return np.array(centres, dtype=float)


def _assign(X: np.ndarray, C: np.ndarray) -> np.ndarray:
    return np.argmin(_sq_dists(X, C), axis=1)


def _compact(
    X: np.ndarray, labels: np.ndarray, k: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centres and sizes of non-empty clusters; labels renumbered 0..k'-1."""
    sizes = np.bincount(labels, minlength=k)
    keep = np.flatnonzero(sizes > 0)
    remap = -np.ones(k, dtype=int)
    remap[keep] = np.arange(keep.size)
    labels = remap[labels]
    sizes = sizes[keep]
    sums = np.zeros((keep.size, X.shape[1]))
    np.add.at(sums, labels, X)
    return sums / sizes[:, None], labels, sizes


def _check_positive(name: str, value: float | None, *, allow_none: bool = True) -> None:
    if value is None and allow_none:
        return
    if not isinstance(value, (int, float, np.integer, np.floating)) or isinstance(value, bool):
        raise TypeError(f"{name} must be a number, got {type(value).__name__}")
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")


def _check_int(name: str, value: int, minimum: int) -> int:
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool):
        raise TypeError(f"{name} must be an int, got {type(value).__name__}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def isodata(
    X: np.ndarray,
    *,
    k_init: int,
    k_desired: int | None = None,
    min_samples: int = 1,
    max_std: float | None = None,
    min_distance: float | None = None,
    max_merges: int = 2,
    max_iter: int = 20,
    split_factor: float = 0.5,
    seed: int = 0,
) -> IsodataResult:
    """Cluster samples with ISODATA (split, merge, discard), report §4.3 item 2.

    Parameters
    ----------
    X : array_like, shape (N, d)
        Samples (finite). A 1-D array is taken as N samples of dimension 1.
    k_init : int
        Number of initial centres (clipped to the number of distinct samples).
    k_desired : int, optional
        Desired number of clusters *K* (Tou & Gonzalez); defaults to ``k_init``.
    min_samples : int
        θ_N: clusters with fewer members are discarded and their samples reassigned.
    max_std : float, optional
        θ_S: a cluster whose largest per-axis standard deviation exceeds this may be split.
        Default: ``1.5 * s / k_desired**(1/d)`` with ``s`` the mean per-axis standard
        deviation of ``X`` (1.5 times the per-axis spread of a cell when ``k_desired``
        clusters tile the data evenly).
    min_distance : float, optional
        θ_C: clusters whose centres are closer than this may be merged.
        Default: ``1.0 * s / k_desired**(1/d)`` (about 0.3 of the even-tiling spacing).
    max_merges : int
        L: maximum number of pairs merged in one iteration.
    max_iter : int
        I: maximum number of iterations.
    split_factor : float
        A split cluster's two new centres are ``z ± split_factor * sigma_max`` (0 < f ≤ 1).
    seed : int
        Seed of the random generator for the initial centres (results are reproducible).

    Returns
    -------
    IsodataResult
        Centres, labels (every sample labelled), RMS spreads, sizes and iteration count.

    Raises
    ------
    TypeError, ValueError
        On a non-numeric, empty or non-finite ``X`` or out-of-range parameters.
    """
    try:
        X = np.asarray(X, dtype=float)
    except (TypeError, ValueError):
        raise TypeError("X must be a numeric array of shape (N, d)") from None
    if X.ndim == 1:
        X = X[:, None]
    if X.ndim != 2 or X.shape[0] == 0 or X.shape[1] == 0:
        raise ValueError(f"X must have shape (N, d) with N, d >= 1, got shape {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError("X contains NaN or infinite values")
    k_init = _check_int("k_init", k_init, 1)
    k_desired = k_init if k_desired is None else _check_int("k_desired", k_desired, 1)
    min_samples = _check_int("min_samples", min_samples, 1)
    max_merges = _check_int("max_merges", max_merges, 0)
    max_iter = _check_int("max_iter", max_iter, 1)
    _check_positive("max_std", max_std)
    _check_positive("min_distance", min_distance)
    _check_positive("split_factor", split_factor, allow_none=False)
    if split_factor > 1:
        raise ValueError(f"split_factor must be in (0, 1], got {split_factor}")
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool):
        raise TypeError(f"seed must be an int, got {type(seed).__name__}")

    n, d = X.shape
    rng = np.random.default_rng(int(seed))
    s = float(X.std(axis=0).mean())
    cell = (s if s > 0 else 1.0) / k_desired ** (1.0 / d)
    theta_s = 1.5 * cell if max_std is None else float(max_std)
    theta_c = 1.0 * cell if min_distance is None else float(min_distance)

    C = _kmeanspp(X, min(k_init, n), rng)
    labels = _assign(X, C)
    n_iter = 0
    for it in range(1, max_iter + 1):
        n_iter = it
        C, labels, sizes = _compact(X, _assign(X, C), C.shape[0])
        # Step 3: discard small clusters (keep at least the largest one).
        small = sizes < min_samples
        if small.any() and not small.all():
            C = C[~small]
            C, labels, sizes = _compact(X, _assign(X, C), C.shape[0])
        if it == max_iter:
            break
        k = C.shape[0]
        diff = X - C[labels]
        dist = np.sqrt((diff * diff).sum(1))
        mean_dist = np.bincount(labels, weights=dist, minlength=k) / sizes
        overall = float((mean_dist * sizes).sum() / n)
        changed = False
        do_split = k <= k_desired / 2 or not (it % 2 == 0 or k >= 2 * k_desired)
        if do_split:
            var = np.zeros((k, d))
            np.add.at(var, labels, diff * diff)
            std = np.sqrt(var / sizes[:, None])
            axis = np.argmax(std, axis=1)
            smax = std[np.arange(k), axis]
            wide = smax > theta_s
            eligible = ((mean_dist > overall) & (sizes > 2 * (min_samples + 1))) | (
                k <= k_desired / 2
            )
            split = np.flatnonzero(wide & eligible & (sizes >= 2))
            if split.size:
                new = []
                for j in split:
                    offset = np.zeros(d)
                    offset[axis[j]] = split_factor * smax[j]
                    new.append(C[j] + offset)
                    C[j] = C[j] - offset
                C = np.vstack([C, np.array(new)])
                changed = True
        if not changed and max_merges > 0 and k > 1:
            dc = np.sqrt(_sq_dists(C, C))
            iu, ju = np.triu_indices(k, 1)
            close = dc[iu, ju] < theta_c
            if close.any():
                order = np.argsort(dc[iu, ju][close], kind="stable")
                pairs = np.stack([iu[close][order], ju[close][order]], 1)
                used = np.zeros(k, dtype=bool)
                drop = []
                merges = 0
                for a, b in pairs:
                    if used[a] or used[b]:
                        continue
                    C[a] = (sizes[a] * C[a] + sizes[b] * C[b]) / (sizes[a] + sizes[b])
                    used[a] = used[b] = True
                    drop.append(b)
                    merges += 1
                    if merges >= max_merges:
                        break
                if drop:
                    C = np.delete(C, drop, axis=0)
                    changed = True
        if not changed:
            new_labels = _assign(X, C)
            if np.array_equal(new_labels, labels):
                break
    C, labels, sizes = _compact(X, _assign(X, C), C.shape[0])
    diff = X - C[labels]
    spreads = np.sqrt(np.bincount(labels, weights=(diff * diff).sum(1)) / sizes)
    return IsodataResult(
        centres=C, labels=labels.astype(np.intp), spreads=spreads, sizes=sizes, n_iter=n_iter
    )
