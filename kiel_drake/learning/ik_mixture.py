"""Inverse manipulator kinematics by a one-layer mixture of RBF networks (§4.4, Fig. 27–28).

Report §4.4: "We build one layer of RBF networks in which each network is responsible for a
certain range of Z and in consequence of that the dimension of the input space is reduced
into 2D by dropping the Z component. ... In the application phase we determine for an input
vector G those RBF networks whose responsible ranges contain the Z value (e.g. two or more
networks), apply these networks to the (X, Y) tuple, linear combine the respective outputs,
and this gives the vector of rotation angles Ω." And: "it must be checked whether obstacle H
is contained in the virtual manipulator space V_m" — :func:`occupied_space_contains`, with
the links as capsules of known length and diameter (Fig. 28).

Implemented here: ``n_slices`` slice centres c_k evenly spaced over the trained Z range
(spacing h). Slice k's network is trained on the samples with |Z − c_k| ≤ (1 + overlap) h
(its *responsible range*); at a query the gate gives the two slices bracketing Z hat-shaped
weights 1 − |Z − c_k| / h (linear combination, the weights sum to one).

Deviation from the report (documented choice, ``z_linear=True`` by default): each slice
network's Gaussians act on (X, Y) only, as in the report, but the network also has *linear*
terms in (X, Y, Z − c_k). Without them a network must treat the change of the joint angles
across its Z range as noise in its targets; with them that trend is modelled at the price
of three weights per output. ``z_linear=False`` gives the report's pure 2D networks.

A goal outside the trained workspace (the convex hull of the training positions grown by a
small margin; or their bounding box) raises ``ValueError`` instead of returning an
extrapolated joint vector. Single queries (:meth:`IKMixture.query`) use pre-computed arrays
with the input standardisation folded in, so they cost a few small numpy operations.

Hand-written: no library has this mixture. The networks are
:class:`~kiel_drake.learning.rbf.RBFNetwork` (ISODATA + SVD); the hull is
``scipy.spatial.ConvexHull``.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from kiel_drake import store
from kiel_drake.learning.parallel import FitJob, MapFunction, fit_networks
from kiel_drake.learning.rbf import RBFNetwork

__all__ = ["IKMixture", "occupied_space_contains", "ik_accuracy_rows", "KIND"]

KIND = "ik_mixture"
_VERSION = 1


def _array(name: str, a: Any, cols: int | None = None) -> np.ndarray:
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a numeric array, got {type(a).__name__}") from None
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values")
    if cols is not None and (arr.ndim != 2 or arr.shape[1] != cols):
        raise ValueError(f"{name} must have shape (N, {cols}), got shape {arr.shape}")
    return arr


class _FastNet:
    """A slice network with the standardisation folded in, for cheap evaluation."""

    __slots__ = ("cs", "sinv", "inv2s2", "w", "lin", "b", "centre", "c0", "A", "q0", "q1")

    def __init__(self, net: RBFNetwork, centre: float, z_linear: bool) -> None:
        kd = net.kernel_dims
        self.sinv = 1.0 / net.in_scale[:kd]
        # Standardised centre c -> raw centre mu + s c -> scaled raw centre (mu + s c) / s.
        self.cs = np.ascontiguousarray(
            (net.in_mean[:kd] + net.in_scale[:kd] * net.centres) * self.sinv
        )
        self.inv2s2 = 0.5 / net.widths**2
        self.c0 = -self.inv2s2 * (self.cs * self.cs).sum(1)
        self.A = np.ascontiguousarray(2.0 * self.inv2s2[:, None] * self.cs * self.sinv[None, :])
        self.q0 = float(self.sinv[0] ** 2)
        self.q1 = float(self.sinv[1] ** 2)
        m = net.n_centres
        W = net.weights
        self.w = np.ascontiguousarray(W[:m])
        b = W[m].copy() if net.bias else np.zeros(W.shape[1])
        d = net.n_inputs
        lin = np.zeros((3, W.shape[1]))
        if net.linear:
            A = W[m + int(net.bias) : m + int(net.bias) + d] / net.in_scale[:, None]
            b -= net.in_mean @ A
            lin[:d] = A
            if z_linear:
                b -= centre * A[2]  # inputs are (X, Y, Z - c_k)
        self.lin = lin
        self.b = b
        self.centre = centre

    def __call__(self, P: np.ndarray) -> np.ndarray:
        """P: (N, 3) raw positions -> (N, J)."""
        xs = P[:, :2] * self.sinv
        d2 = (xs * xs).sum(1)[:, None] + (self.cs * self.cs).sum(1)[None, :] - 2.0 * xs @ self.cs.T
        np.maximum(d2, 0.0, out=d2)
        return np.exp(-d2 * self.inv2s2) @ self.w + P @ self.lin + self.b

    def one(self, p: np.ndarray) -> np.ndarray:
        # -r^2 / (2 s^2) expanded: c0 + A (x, y) - inv2s2 (q0 x^2 + q1 y^2), few numpy calls.
        x, y = p[0], p[1]
        quad = self.q0 * x * x + self.q1 * y * y
        arg = self.c0 + self.A @ p[:2] - self.inv2s2 * quad
        return np.exp(arg) @ self.w + p @ self.lin + self.b


class IKMixture:
    """Position → joint angles by a layer of Z-slice RBF networks (§4.4).

    Build with :meth:`fit`; evaluate with :meth:`predict` (batch) or :meth:`query` (one
    goal); test goals with :meth:`contains`; persist with :meth:`save` / :meth:`load`.
    """

    def __init__(self) -> None:
        self.networks: list[RBFNetwork] = []
        self.slice_centres: np.ndarray = np.zeros(0)
        self.spacing: float = 1.0
        self.overlap: float = 0.5
        self.z_linear: bool = True
        self.workspace: str = "hull"
        self.margin: float = 0.0
        self.hull_equations: np.ndarray = np.zeros((0, 4))
        self.box: np.ndarray = np.zeros((2, 3))
        self.n_joints: int = 0
        self._fast: list[_FastNet] = []

    # ------------------------------------------------------------------ training
    @classmethod
    def fit(
        cls,
        positions: np.ndarray,
        joints: np.ndarray,
        *,
        n_slices: int = 12,
        overlap: float = 0.0,
        n_centres: int = 40,
        z_linear: bool = True,
        workspace: str = "hull",
        margin: float | None = None,
        seed: int = 0,
        map_fn: MapFunction | None = None,
        **rbf_options: Any,
    ) -> IKMixture:
        """Train the mixture from samples of the forward kinematics (§4.4).

        Parameters
        ----------
        positions : array_like, shape (N, 3)
            Goal positions G = (X, Y, Z), metres (e.g. hand positions from forward
            kinematics of the sampled joint vectors).
        joints : array_like, shape (N, J)
            The joint-angle vectors Ω producing them, radians (any J ≥ 1).
        n_slices : int
            Number of Z slices (networks), ≥ 1.
        overlap : float
            Each network is trained on its responsible range |Z − c_k| ≤ (1 + overlap) h,
            h the slice spacing (overlap ≥ 0). Already with 0 neighbouring ranges overlap by
            half, exactly the support of the hat gate; larger values widen the training
            ranges further (smoother, but more within-slice variation to absorb).
        n_centres : int
            Hidden nodes per network (ISODATA's desired number).
        z_linear : bool
            Add linear terms in (X, Y, Z − c_k) to each network (module docstring).
        workspace : {"hull", "box"}
            Region accepted as the trained workspace: the convex hull or the bounding box of
            the training positions, grown by ``margin``.
        margin : float, optional
            Growth of that region, metres; default 1 % of the bounding-box diagonal.
        seed : int
            Seed for ISODATA (network k uses ``seed + k``).
        map_fn : MapFunction, optional
            Runs the slices' independent fits (:mod:`kiel_drake.learning.parallel`, e.g. on
            Ray workers); the mixture is identical to the serial fit (the default).
        **rbf_options
            Further :meth:`RBFNetwork.fit` options (``overlap`` there is named
            ``width_overlap`` here).

        Returns
        -------
        IKMixture
        """
        P = _array("positions", positions, 3)
        J = _array("joints", joints)
        if J.ndim == 1:
            J = J[:, None]
        if J.ndim != 2 or J.shape[0] != P.shape[0]:
            raise ValueError(
                f"joints must have shape (N, J) with N = {P.shape[0]} rows, got {J.shape}"
            )
        if not isinstance(n_slices, (int, np.integer)) or isinstance(n_slices, bool):
            raise TypeError(f"n_slices must be an int, got {type(n_slices).__name__}")
        if n_slices < 1:
            raise ValueError(f"n_slices must be >= 1, got {n_slices}")
        if not np.isfinite(overlap) or overlap < 0:
            raise ValueError(f"overlap must be >= 0, got {overlap!r}")
        if workspace not in ("hull", "box"):
            raise ValueError(f"workspace must be 'hull' or 'box', got {workspace!r}")
        if P.shape[0] < 10:
            raise ValueError(f"need at least 10 training samples, got {P.shape[0]}")
        opts = {"overlap": 3.0, "linear": True, "rcond": 1e-9}
        if "width_overlap" in rbf_options:
            opts["overlap"] = float(rbf_options.pop("width_overlap"))
        opts.update(rbf_options)

        self = cls()
        self.n_joints = J.shape[1]
        self.z_linear = bool(z_linear)
        self.overlap = float(overlap)
        self.workspace = workspace
        lo, hi = P.min(0), P.max(0)
        self.box = np.vstack([lo, hi])
        diag = float(np.linalg.norm(hi - lo))
        self.margin = 0.01 * diag if margin is None else float(margin)
        if not np.isfinite(self.margin) or self.margin < 0:
            raise ValueError(f"margin must be >= 0, got {margin!r}")
        if workspace == "hull":
            try:
                eq = ConvexHull(P).equations
                if self.margin > 0:
                    # Merge facets flatter than half the margin: far fewer half-spaces to
                    # test per query; keep the result only if it still holds every sample.
                    merged = ConvexHull(P, qhull_options=f"C{0.5 * self.margin:.6g}").equations
                    if (P @ merged[:, :3].T + merged[:, 3]).max() <= 0.5 * self.margin:
                        eq = merged
                self.hull_equations = eq.copy()
            except QhullError as err:
                raise ValueError(
                    "training positions span no 3D volume (convex hull failed); "
                    f"use workspace='box' ({str(err).splitlines()[0]})"
                ) from None
        zlo, zhi = float(lo[2]), float(hi[2])
        if n_slices == 1 or zhi - zlo < 1e-9:
            centres = np.array([(zlo + zhi) / 2.0])
            spacing = max(zhi - zlo, 1e-9)
        else:
            centres = np.linspace(zlo, zhi, int(n_slices))
            spacing = float(centres[1] - centres[0])
        self.slice_centres = centres
        self.spacing = spacing
        half = (1.0 + self.overlap) * spacing
        jobs: list[FitJob] = []
        for k, c in enumerate(centres):
            idx = np.flatnonzero(np.abs(P[:, 2] - c) <= half + 1e-12)
            if idx.size < 10:
                idx = np.argsort(np.abs(P[:, 2] - c), kind="stable")[:10]
            X = P[idx, :2]
            kw = dict(opts)
            if self.z_linear:
                X = np.column_stack([X, P[idx, 2] - c])
                kw["kernel_dims"] = 2
                kw["linear"] = True
            kw.update(n_centres=min(int(n_centres), idx.size), seed=seed + k)
            jobs.append((X, J[idx], kw))
        self.networks = fit_networks(jobs, map_fn)
        self._prepare()
        return self

    def _prepare(self) -> None:
        self._fast = [
            _FastNet(n, float(c), self.z_linear)
            for n, c in zip(self.networks, self.slice_centres, strict=True)
        ]
        self._hull_n = np.ascontiguousarray(self.hull_equations[:, :3])
        self._hull_d = np.ascontiguousarray(self.hull_equations[:, 3])
        self._z0 = float(self.slice_centres[0])
        self._nslices = len(self._fast)

    # ------------------------------------------------------------------ application
    def _require_fitted(self) -> None:
        if not self.networks:
            raise ValueError("IKMixture is not trained: call fit() or load() first")

    def contains(self, positions: np.ndarray) -> np.ndarray | bool:
        """Whether goals lie in the trained workspace (hull or box, grown by ``margin``).

        Parameters
        ----------
        positions : array_like, shape (3,) or (N, 3)

        Returns
        -------
        bool or ndarray of bool, shape (N,)
        """
        self._require_fitted()
        P = _array("positions", positions)
        single = P.ndim == 1
        P2 = P[None, :] if single else P
        if P2.ndim != 2 or P2.shape[1] != 3:
            raise ValueError(f"positions must have shape (3,) or (N, 3), got {P.shape}")
        if self.workspace == "hull":
            inside = (P2 @ self._hull_n.T + self._hull_d).max(1) <= self.margin
        else:
            inside = np.all(
                (P2 >= self.box[0] - self.margin) & (P2 <= self.box[1] + self.margin), axis=1
            )
        return bool(inside[0]) if single else inside

    def predict(self, positions: np.ndarray) -> np.ndarray:
        """Joint angles for a batch of goals (§4.4: gate by Z, combine two networks).

        Parameters
        ----------
        positions : array_like, shape (N, 3)

        Returns
        -------
        ndarray, shape (N, J)

        Raises
        ------
        ValueError
            If any goal lies outside the trained workspace (names how many and the first).
        """
        self._require_fitted()
        P = _array("positions", positions)
        if P.ndim == 1 and P.size == 3:
            return self.query(P)
        if P.ndim != 2 or P.shape[1] != 3:
            raise ValueError(f"positions must have shape (N, 3), got {P.shape}")
        n = P.shape[0]
        if n == 0:
            return np.zeros((0, self.n_joints))
        inside = self.contains(P)
        if not np.all(inside):
            bad = np.flatnonzero(~inside)
            raise ValueError(
                f"outside the trained workspace: {bad.size} of {n} goals, first {P[bad[0]]} "
                "(check with IKMixture.contains)"
            )
        if self._nslices == 1:
            return self._fast[0](P)
        f = (P[:, 2] - self._z0) / self.spacing
        k = np.clip(np.floor(f).astype(int), 0, self._nslices - 2)
        w = np.clip(f - k, 0.0, 1.0)
        out = np.zeros((n, self.n_joints))
        for j in range(self._nslices):
            lo = k == j
            if lo.any():
                out[lo] += (1.0 - w[lo])[:, None] * self._fast[j](P[lo])
            hi = (k + 1) == j
            if hi.any():
                out[hi] += w[hi][:, None] * self._fast[j](P[hi])
        return out

    def query(self, position: np.ndarray) -> np.ndarray:
        """Joint angles for one goal G = (X, Y, Z) — the fast path (§4.4).

        Parameters
        ----------
        position : array_like, shape (3,)

        Returns
        -------
        ndarray, shape (J,)

        Raises
        ------
        ValueError
            If the goal lies outside the trained workspace.
        """
        if not self._fast:
            self._require_fitted()
        try:
            p = np.asarray(position, dtype=float)
        except (TypeError, ValueError):
            raise TypeError(f"position must be a numeric array of shape (3,), got "
                            f"{type(position).__name__}") from None
        if p.shape != (3,):
            raise ValueError(f"position must have shape (3,), got {p.shape}")
        if not (math.isfinite(p[0]) and math.isfinite(p[1]) and math.isfinite(p[2])):
            raise ValueError(f"position contains NaN or infinite values: {p}")
        if self.workspace == "hull":
            out_by = float((self._hull_n @ p + self._hull_d).max()) - self.margin
        else:
            out_by = float(
                max((self.box[0] - self.margin - p).max(), (p - self.box[1] - self.margin).max())
            )
        if not out_by <= 0.0:  # also catches NaN
            raise ValueError(
                f"outside the trained workspace: goal {p} lies {out_by:.4g} m beyond it"
            )
        if self._nslices == 1:
            return self._fast[0].one(p)
        f = (p[2] - self._z0) / self.spacing
        k = min(max(int(f // 1), 0), self._nslices - 2)
        w = min(max(f - k, 0.0), 1.0)
        if w == 0.0:
            return self._fast[k].one(p)
        if w == 1.0:
            return self._fast[k + 1].one(p)
        return (1.0 - w) * self._fast[k].one(p) + w * self._fast[k + 1].one(p)

    # ------------------------------------------------------------------ persistence
    def to_dict(self) -> dict:
        """Plain-dict form for :mod:`kiel_drake.store`."""
        self._require_fitted()
        return {
            "networks": [n.to_dict() for n in self.networks],
            "slice_centres": self.slice_centres,
            "spacing": self.spacing,
            "overlap": self.overlap,
            "z_linear": self.z_linear,
            "workspace": self.workspace,
            "margin": self.margin,
            "hull_equations": self.hull_equations,
            "box": self.box,
            "n_joints": self.n_joints,
        }

    @classmethod
    def from_record(cls, record: store.Record) -> IKMixture:
        """Rebuild from a checked :class:`kiel_drake.store.Record` of :meth:`to_dict`
        output; every field is checked, a problem raises
        :class:`~kiel_drake.store.StoreError` naming it."""
        self = cls()
        self.n_joints = record.integer("n_joints", minimum=1)
        self.z_linear = record.flag("z_linear")
        self.workspace = record.text("workspace", choices=("hull", "box"))
        self.margin = record.number("margin", minimum=0.0)
        self.overlap = record.number("overlap", minimum=0.0)
        self.spacing = record.number("spacing", greater_than=0.0)
        self.slice_centres = record.array("slice_centres", shape=(None,))
        n = self.slice_centres.size
        if n < 1:
            record.fail("slice_centres", "needs at least one slice")
        if n > 1 and not np.allclose(np.diff(self.slice_centres), self.spacing, rtol=1e-6,
                                     atol=0.0):
            record.fail("slice_centres", f"must be evenly spaced by spacing={self.spacing:g}")
        self.box = record.array("box", shape=(2, 3))
        if np.any(self.box[0] > self.box[1]):
            record.fail("box", "its lower corner (row 0) must not exceed the upper (row 1)")
        self.hull_equations = record.array("hull_equations", shape=(None, 4))
        if self.workspace == "hull":
            if self.hull_equations.shape[0] < 4:
                record.fail("hull_equations", "a 3D convex hull has at least 4 facets, got "
                                              f"{self.hull_equations.shape[0]}")
            norms = np.linalg.norm(self.hull_equations[:, :3], axis=1)
            if not np.allclose(norms, 1.0, atol=1e-6):
                record.fail("hull_equations", "facet normals (columns 0-2) must be unit vectors")
        n_in = 3 if self.z_linear else 2
        self.networks = []
        for r in record.records("networks", min_length=n, max_length=n):
            net = RBFNetwork.from_record(r)
            if net.n_inputs != n_in or net.kernel_dims != 2 or net.n_outputs != self.n_joints:
                r.fail("in_mean", f"a slice network maps {n_in} inputs (2 in the Gaussians) "
                                  f"to n_joints={self.n_joints} outputs, got {net.n_inputs} "
                                  f"({net.kernel_dims}) -> {net.n_outputs}")
            self.networks.append(net)
        self._prepare()
        return self

    @classmethod
    def from_dict(cls, payload: dict) -> IKMixture:
        """Rebuild from :meth:`to_dict`; ValueError (:class:`~kiel_drake.store.StoreError`)
        naming the field of a malformed record."""
        return cls.from_record(store.Record(payload, "IK mixture record"))

    def save(self, path: str | os.PathLike) -> os.PathLike:
        """Write with :func:`kiel_drake.store.save` (kind ``"ik_mixture"``)."""
        return store.save(path, KIND, self.to_dict(), version=_VERSION)

    @classmethod
    def load(cls, path: str | os.PathLike) -> IKMixture:
        """Read a file written by :meth:`save`; StoreError naming the file (and the field)
        on a bad file."""
        return cls.from_record(store.Record(store.load(path, KIND, max_version=_VERSION), path))


def occupied_space_contains(
    link_segments: np.ndarray,
    diameters: np.ndarray | float,
    points: np.ndarray,
    *,
    margin: float = 0.0,
) -> bool | np.ndarray:
    """Whether points lie in the space V_m occupied by the manipulator's links (§4.4, Fig. 28).

    Each link i is a capsule (a cylinder with hemispherical caps) around the segment from
    joint position p_i to p_{i+1}, of diameter d_i: a point H is inside when its distance
    to the segment is at most d_i / 2 + ``margin``.

    Parameters
    ----------
    link_segments : array_like, shape (K, 3) or (L, 2, 3)
        Either the chain of joint positions p_1..p_K (giving K − 1 links) or L explicit
        segments (start, end).
    diameters : float or array_like, shape (L,)
        Link diameters d_i, metres (one value for all links, or one per link).
    points : array_like, shape (3,) or (P, 3)
        Obstacle points H.
    margin : float
        Extra clearance added to every radius, metres (≥ 0).

    Returns
    -------
    bool or ndarray of bool, shape (P,)
        For a single point a bool; otherwise one flag per point.
    """
    S = _array("link_segments", link_segments)
    if S.ndim == 2 and S.shape[1] == 3:
        if S.shape[0] < 2:
            raise ValueError(f"a joint chain needs at least 2 positions, got {S.shape[0]}")
        A, B = S[:-1], S[1:]
    elif S.ndim == 3 and S.shape[1:] == (2, 3):
        A, B = S[:, 0], S[:, 1]
    else:
        raise ValueError(f"link_segments must have shape (K, 3) or (L, 2, 3), got shape {S.shape}")
    L = A.shape[0]
    d = _array("diameters", diameters)
    d = np.full(L, float(d)) if d.ndim == 0 else d.ravel()
    if d.size != L:
        raise ValueError(f"diameters must be one value or {L} values, got {d.size}")
    if np.any(d < 0):
        raise ValueError("diameters must be >= 0")
    if not np.isfinite(margin) or margin < 0:
        raise ValueError(f"margin must be >= 0, got {margin!r}")
    H = _array("points", points)
    single = H.ndim == 1
    H2 = H[None, :] if single else H
    if H2.ndim != 2 or H2.shape[1] != 3:
        raise ValueError(f"points must have shape (3,) or (P, 3), got {H.shape}")
    if H2.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    AB = B - A  # (L, 3)
    len2 = (AB * AB).sum(1)
    AH = H2[:, None, :] - A[None, :, :]  # (P, L, 3)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(len2 > 0, (AH * AB[None]).sum(2) / np.where(len2 > 0, len2, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    closest = A[None] + t[..., None] * AB[None]
    dist = np.linalg.norm(H2[:, None, :] - closest, axis=2)
    inside = np.any(dist <= d[None, :] / 2.0 + margin, axis=1)
    return bool(inside[0]) if single else inside


def ik_accuracy_rows(
    positions: np.ndarray,
    joints: np.ndarray,
    fk: Callable[[np.ndarray], np.ndarray],
    *,
    test_positions: np.ndarray | None = None,
    test_joints: np.ndarray | None = None,
    fit_kwargs: dict | None = None,
    name: str = "supplied samples",
    seed: int = 0,
) -> list[dict]:
    """Train an :class:`IKMixture` and measure it: joint and position errors, query speed (§4.4).

    The report: "the approximation errors in the rotation angles ω_i can be reduced to 1°
    in the mean. Applying forward kinematics this results in a mean positioning error of
    about 3 mm". Measured here on held-out samples inside the trained workspace.

    Parameters
    ----------
    positions, joints : array_like, shapes (N, 3) and (N, J)
        Training samples (goal positions and their joint vectors).
    fk : callable
        Forward kinematics, joint vectors (M, J) → positions (M, ≥3).
    test_positions, test_joints : array_like, optional
        Held-out samples; default: 20 % of the training samples, drawn with ``seed``.
    fit_kwargs : dict, optional
        Keyword arguments of :meth:`IKMixture.fit`.
    name : str
        Where the samples come from (the row's ``source``).
    seed : int
        Seed of the split and of the training.

    Returns
    -------
    list of dict
        One row: mean/max joint error (deg), mean/p95 position error (mm), time of one
        :meth:`IKMixture.query` (µs) and of a batch of 1000 (ms), training time, sizes.
    """
    if not callable(fk):
        raise TypeError("fk must be callable joints (M, J) -> positions (M, 3)")
    P = _array("positions", positions, 3)
    Q = _array("joints", joints)
    if Q.ndim != 2 or Q.shape[0] != P.shape[0]:
        raise ValueError(f"joints must have shape ({P.shape[0]}, J), got {Q.shape}")
    if (test_positions is None) != (test_joints is None):
        raise ValueError("give both test_positions and test_joints, or neither")
    if test_positions is None:
        rng = np.random.default_rng(seed)
        perm = rng.permutation(len(P))
        n_test = max(1, len(P) // 5)
        Pt, Qt = P[perm[:n_test]], Q[perm[:n_test]]
        P, Q = P[perm[n_test:]], Q[perm[n_test:]]
    else:
        Pt = _array("test_positions", test_positions, 3)
        Qt = _array("test_joints", test_joints, Q.shape[1])
    t0 = time.perf_counter()
    ik = IKMixture.fit(P, Q, seed=seed, **dict(fit_kwargs or {}))
    fit_s = time.perf_counter() - t0
    inside = np.asarray(ik.contains(Pt))
    if not inside.any():
        raise ValueError("no test sample lies inside the trained workspace")
    Pt_in, Qt_in = Pt[inside], Qt[inside]
    Qp = ik.predict(Pt_in)
    joint_err = np.degrees(np.abs(Qp - Qt_in))
    pos_err = 1000.0 * np.linalg.norm(np.asarray(fk(Qp))[:, :3] - Pt_in, axis=1)
    for _ in range(200):  # warm up
        ik.query(Pt_in[0])
    reps = 3000
    queries = Pt_in[np.arange(reps) % len(Pt_in)]
    t0 = time.perf_counter()
    for q in queries:
        ik.query(q)
    query_us = 1e6 * (time.perf_counter() - t0) / reps
    batch = Pt_in[np.arange(1000) % len(Pt_in)]
    best = np.inf
    for _ in range(7):
        t0 = time.perf_counter()
        ik.predict(batch)
        best = min(best, time.perf_counter() - t0)
    return [{
        "task": "ik",
        "method": "ik_mixture",
        "source": str(name),
        "mean_joint_err_deg": float(joint_err.mean()),
        "max_joint_err_deg": float(joint_err.max()),
        "mean_pos_err_mm": float(pos_err.mean()),
        "p95_pos_err_mm": float(np.percentile(pos_err, 95)),
        "query_us": query_us,
        "batch1000_ms": 1000.0 * best,
        "fit_s": fit_s,
        "n_train": int(len(P)),
        "n_test": int(inside.sum()),
        "n_test_outside_workspace": int((~inside).sum()),
        "slices": len(ik.networks),
    }]
