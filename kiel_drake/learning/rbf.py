"""Gaussian radial-basis-function networks: ISODATA hidden nodes, SVD output weights.

Report §4.3 item 2 / item 3 and §4.4: every network of the mixtures is "trained (using
ISODATA and SVD)". A network computes

    y(x) = sum_j w_j exp(-||z - c_j||^2 / (2 sigma_j^2)) + b + A z,   z = (x - mu) / s

with inputs standardised per axis (``mu``, ``s`` from the training data), hidden-node
centres ``c_j`` from :func:`kiel_drake.learning.isodata.isodata`, widths
``sigma_j = overlap * max(spread_j, floor)`` from the cluster spreads, and output weights
``w``, bias ``b`` and optional linear terms ``A`` from one linear least-squares problem
solved by SVD (``numpy.linalg.lstsq`` with a relative ``rcond``; optional ridge).

Hand-written glue around library parts: SciPy has ``scipy.interpolate.RBFInterpolator``
(one centre per sample, no clustering, no width-from-spread rule), so the report's
ISODATA + SVD network is assembled here from :mod:`.isodata` and ``numpy.linalg.lstsq``.
Persistence goes through :mod:`kiel_drake.store` (kind ``"rbf_network"``).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from kiel_drake import store
from kiel_drake.learning.isodata import isodata

__all__ = ["RBFNetwork", "KIND"]

KIND = "rbf_network"
_VERSION = 1


def _as_2d(name: str, a: Any, *, dims: int | None = None) -> np.ndarray:
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a numeric array, got {type(a).__name__}") from None
    if arr.ndim == 1:
        arr = arr[:, None] if dims in (None, 1) else arr[None, :]
    if arr.ndim != 2:
        raise ValueError(f"{name} must have shape (N, d), got shape {arr.shape}")
    if dims is not None and arr.shape[1] != dims:
        raise ValueError(f"{name} must have {dims} columns, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return arr


class RBFNetwork:
    """Gaussian RBF network with ISODATA centres and SVD least-squares weights (§4.3–4.4).

    Build one with :meth:`fit`; evaluate with :meth:`predict` (vectorised over a batch);
    persist with :meth:`save` / :meth:`load` or :meth:`to_dict` / :meth:`from_dict`.

    Attributes
    ----------
    centres : ndarray, shape (M, k)
        Hidden-node centres in *standardised* kernel coordinates.
    widths : ndarray, shape (M,)
        Gaussian widths sigma_j (standardised units).
    weights : ndarray, shape (M [+1] [+d], m)
        Output weights: RBF weights, then the bias row (if ``bias``), then linear rows.
    in_mean, in_scale : ndarray, shape (d,)
        Input standardisation.
    kernel_dims : int
        The Gaussians act on the first ``kernel_dims`` inputs; any further inputs enter
        only through the linear terms.
    """

    def __init__(
        self,
        centres: np.ndarray,
        widths: np.ndarray,
        weights: np.ndarray,
        in_mean: np.ndarray,
        in_scale: np.ndarray,
        *,
        bias: bool = True,
        linear: bool = False,
        kernel_dims: int | None = None,
        scalar_output: bool = False,
    ) -> None:
        self.centres = np.ascontiguousarray(centres, dtype=float)
        self.widths = np.asarray(widths, dtype=float).ravel()
        self.weights = np.asarray(weights, dtype=float)
        self.in_mean = np.asarray(in_mean, dtype=float).ravel()
        self.in_scale = np.asarray(in_scale, dtype=float).ravel()
        self.bias = bool(bias)
        self.linear = bool(linear)
        d = self.in_mean.size
        self.kernel_dims = d if kernel_dims is None else int(kernel_dims)
        self.scalar_output = bool(scalar_output)
        if self.in_scale.size != d or not 1 <= self.kernel_dims <= d:
            raise ValueError("inconsistent input standardisation / kernel_dims")
        if self.centres.ndim != 2 or self.centres.shape[1] != self.kernel_dims:
            raise ValueError(
                f"centres must have shape (M, {self.kernel_dims}), got {self.centres.shape}"
            )
        m = self.centres.shape[0]
        if self.widths.size != m or np.any(self.widths <= 0):
            raise ValueError("widths must be M positive numbers")
        rows = m + int(self.bias) + (d if self.linear else 0)
        if self.weights.ndim != 2 or self.weights.shape[0] != rows:
            raise ValueError(f"weights must have {rows} rows, got shape {self.weights.shape}")
        self._prepare()

    # ------------------------------------------------------------------ internals
    def _prepare(self) -> None:
        self._inv2s2 = 0.5 / self.widths**2
        self._csq = (self.centres * self.centres).sum(1)

    def _design(self, Z: np.ndarray) -> np.ndarray:
        Zk = Z[:, : self.kernel_dims]
        d2 = (Zk * Zk).sum(1)[:, None] + self._csq[None, :] - 2.0 * (Zk @ self.centres.T)
        np.maximum(d2, 0.0, out=d2)
        cols = [np.exp(-d2 * self._inv2s2[None, :])]
        if self.bias:
            cols.append(np.ones((Z.shape[0], 1)))
        if self.linear:
            cols.append(Z)
        return np.hstack(cols) if len(cols) > 1 else cols[0]

    # ------------------------------------------------------------------ public API
    @property
    def n_inputs(self) -> int:
        """Input dimension d."""
        return self.in_mean.size

    @property
    def n_outputs(self) -> int:
        """Output dimension m."""
        return self.weights.shape[1]

    @property
    def n_centres(self) -> int:
        """Number of hidden nodes M."""
        return self.centres.shape[0]

    @classmethod
    def fit(
        cls,
        X: np.ndarray,
        Y: np.ndarray,
        *,
        n_centres: int = 20,
        min_samples: int = 1,
        max_std: float | None = None,
        min_distance: float | None = None,
        max_iter: int = 15,
        overlap: float = 3.0,
        width_floor: float | None = None,
        ridge: float = 0.0,
        rcond: float = 1e-10,
        bias: bool = True,
        linear: bool = False,
        kernel_dims: int | None = None,
        seed: int = 0,
    ) -> RBFNetwork:
        """Train a network on samples ``X -> Y`` (report §4.3 item 2: ISODATA + SVD).

        Parameters
        ----------
        X : array_like, shape (N, d)
            Inputs (a 1-D array is N scalar inputs).
        Y : array_like, shape (N, m) or (N,)
            Targets. With a 1-D ``Y`` :meth:`predict` returns a 1-D array.
        n_centres : int
            Initial and desired number of hidden nodes for ISODATA (clipped to N).
        min_samples, max_std, min_distance, max_iter
            Passed to :func:`~kiel_drake.learning.isodata.isodata` (θ_N, θ_S, θ_C, I),
            in standardised input units.
        overlap : float
            Width factor: ``sigma_j = overlap * max(spread_j, floor)``.
        width_floor : float, optional
            Smallest spread used for a width (standardised units). Default: half the median
            distance between a centre and its nearest other centre (1.0 for one centre).
        ridge : float
            Tikhonov weight λ ≥ 0 on the RBF weights (0: plain SVD least squares).
        rcond : float
            Relative cut-off for small singular values in ``numpy.linalg.lstsq``.
        bias, linear : bool
            Add a constant term / linear terms in the standardised inputs.
        kernel_dims : int, optional
            Let the Gaussians act on the first ``kernel_dims`` inputs only (the rest enter
            linearly; requires ``linear=True``). Default: all inputs.
        seed : int
            Seed for ISODATA's initial centres.

        Returns
        -------
        RBFNetwork
        """
        X = _as_2d("X", X)
        try:
            y_arr = np.asarray(Y, dtype=float)
        except (TypeError, ValueError):
            raise TypeError(f"Y must be a numeric array, got {type(Y).__name__}") from None
        scalar = y_arr.ndim == 1
        Y = _as_2d("Y", y_arr, dims=1 if scalar else None)
        if Y.shape[0] != X.shape[0]:
            raise ValueError(
                f"X and Y must have the same number of rows, got {X.shape[0]} and {Y.shape[0]}"
            )
        if not isinstance(n_centres, (int, np.integer)) or isinstance(n_centres, bool):
            raise TypeError(f"n_centres must be an int, got {type(n_centres).__name__}")
        if n_centres < 1:
            raise ValueError(f"n_centres must be >= 1, got {n_centres}")
        for name, val in (("overlap", overlap), ("rcond", rcond)):
            if not np.isfinite(val) or val <= 0:
                raise ValueError(f"{name} must be a positive number, got {val!r}")
        if not np.isfinite(ridge) or ridge < 0:
            raise ValueError(f"ridge must be >= 0, got {ridge!r}")
        if width_floor is not None and (not np.isfinite(width_floor) or width_floor <= 0):
            raise ValueError(f"width_floor must be a positive number, got {width_floor!r}")
        d = X.shape[1]
        kd = d if kernel_dims is None else int(kernel_dims)
        if not 1 <= kd <= d:
            raise ValueError(f"kernel_dims must be in 1..{d}, got {kernel_dims}")
        if kd < d and not linear:
            raise ValueError("kernel_dims < number of inputs needs linear=True")

        mean = X.mean(0)
        scale = X.std(0)
        scale[scale < 1e-12] = 1.0
        Z = (X - mean) / scale
        res = isodata(
            Z[:, :kd],
            k_init=min(int(n_centres), X.shape[0]),
            k_desired=min(int(n_centres), X.shape[0]),
            min_samples=min_samples,
            max_std=max_std,
            min_distance=min_distance,
            max_iter=max_iter,
            seed=seed,
        )
        C = res.centres
        if width_floor is None:
            if C.shape[0] > 1:
                dc = np.sqrt(
                    np.maximum((C * C).sum(1)[:, None] + (C * C).sum(1)[None, :] - 2 * C @ C.T, 0.0)
                )
                np.fill_diagonal(dc, np.inf)
                width_floor = 0.5 * float(np.median(dc.min(1)))
            else:
                width_floor = 1.0
            width_floor = max(width_floor, 1e-6)
        widths = overlap * np.maximum(res.spreads, width_floor)
        net = cls(
            C,
            widths,
            np.zeros((C.shape[0] + int(bias) + (d if linear else 0), Y.shape[1])),
            mean,
            scale,
            bias=bias,
            linear=linear,
            kernel_dims=kd,
            scalar_output=scalar,
        )
        A = net._design(Z)
        if ridge > 0:
            m = C.shape[0]
            reg = np.zeros((m, A.shape[1]))
            reg[np.arange(m), np.arange(m)] = np.sqrt(ridge)
            A_aug = np.vstack([A, reg])
            Y_aug = np.vstack([Y, np.zeros((m, Y.shape[1]))])
            W = np.linalg.lstsq(A_aug, Y_aug, rcond=rcond)[0]
        else:
            W = np.linalg.lstsq(A, Y, rcond=rcond)[0]
        net.weights = W
        return net

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Evaluate the network (the RBF sum of §4.3) on a batch.

        Parameters
        ----------
        X : array_like, shape (N, d) or (d,)
            Inputs; a single input vector gives a single output.

        Returns
        -------
        ndarray, shape (N, m), (N,) for a scalar-output network, or (m,) / () for one input.

        Raises
        ------
        ValueError
            Wrong shape, or NaN / infinite inputs (never a NaN output for them).
        """
        try:
            arr = np.asarray(X, dtype=float)
        except (TypeError, ValueError):
            raise TypeError(f"X must be a numeric array, got {type(X).__name__}") from None
        single = arr.ndim == 1 and (self.n_inputs > 1 or arr.size == 1)
        if single:
            arr = arr[None, :]
        elif arr.ndim == 1:
            arr = arr[:, None]
        if arr.ndim != 2 or arr.shape[1] != self.n_inputs:
            raise ValueError(f"X must have shape (N, {self.n_inputs}), got shape {np.shape(X)}")
        if not np.all(np.isfinite(arr)):
            bad = int(np.count_nonzero(~np.all(np.isfinite(arr), axis=1)))
            raise ValueError(f"X contains NaN or infinite values ({bad} of {arr.shape[0]} rows)")
        if arr.shape[0] == 0:
            out = np.zeros((0, self.n_outputs))
        else:
            out = self._design((arr - self.in_mean) / self.in_scale) @ self.weights
        if self.scalar_output:
            out = out[:, 0]
        return out[0] if single else out

    __call__ = predict

    # ------------------------------------------------------------------ persistence
    def to_dict(self) -> dict:
        """Plain-dict form (numpy arrays inside) for :mod:`kiel_drake.store`."""
        return {
            "centres": self.centres,
            "widths": self.widths,
            "weights": self.weights,
            "in_mean": self.in_mean,
            "in_scale": self.in_scale,
            "bias": self.bias,
            "linear": self.linear,
            "kernel_dims": self.kernel_dims,
            "scalar_output": self.scalar_output,
        }

    @classmethod
    def from_record(cls, record: store.Record) -> RBFNetwork:
        """Rebuild a network from a checked :class:`kiel_drake.store.Record` of
        :meth:`to_dict` output.

        Every field is checked (finite arrays of consistent shapes, widths and input
        scales > 0, ``1 <= kernel_dims <= d``); a problem raises
        :class:`~kiel_drake.store.StoreError` naming the field.
        """
        in_mean = record.array("in_mean", shape=(None,))
        d = in_mean.size
        if d < 1:
            record.fail("in_mean", "a network needs at least one input")
        in_scale = record.array("in_scale", shape=(d,), greater_than=0.0)
        kernel_dims = record.integer("kernel_dims", minimum=1, maximum=d)
        centres = record.array("centres", shape=(None, kernel_dims))
        m = centres.shape[0]
        if m < 1:
            record.fail("centres", "a network needs at least one centre")
        widths = record.array("widths", shape=(m,), greater_than=0.0)
        bias = record.flag("bias")
        linear = record.flag("linear")
        if kernel_dims < d and not linear:
            record.fail("kernel_dims", f"{kernel_dims} < {d} inputs needs linear terms")
        rows = m + int(bias) + (d if linear else 0)
        weights = record.array("weights", shape=(rows, None))
        if weights.shape[1] < 1:
            record.fail("weights", "a network needs at least one output")
        scalar_output = record.flag("scalar_output")
        if scalar_output and weights.shape[1] != 1:
            record.fail("scalar_output", f"set, but the network has {weights.shape[1]} outputs")
        return cls(centres, widths, weights, in_mean, in_scale, bias=bias, linear=linear,
                   kernel_dims=kernel_dims, scalar_output=scalar_output)

    @classmethod
    def from_dict(cls, payload: dict) -> RBFNetwork:
        """Rebuild a network from :meth:`to_dict` output; ValueError
        (:class:`~kiel_drake.store.StoreError`) naming the field of a malformed dict."""
        return cls.from_record(store.Record(payload, "RBF network record"))

    def save(self, path: str | os.PathLike) -> os.PathLike:
        """Write the network with :func:`kiel_drake.store.save` (kind ``"rbf_network"``)."""
        return store.save(path, KIND, self.to_dict(), version=_VERSION)

    @classmethod
    def load(cls, path: str | os.PathLike) -> RBFNetwork:
        """Read a network written by :meth:`save`; :class:`kiel_drake.store.StoreError`
        on a missing, truncated, foreign or newer file or a malformed field."""
        return cls.from_record(store.Record(store.load(path, KIND, max_version=_VERSION), path))

    def __repr__(self) -> str:
        return (
            f"RBFNetwork(inputs={self.n_inputs}, centres={self.n_centres}, "
            f"outputs={self.n_outputs}, bias={self.bias}, linear={self.linear})"
        )
