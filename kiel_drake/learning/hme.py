"""Reconstruction from optical flow with a hierarchical mixture of RBF networks (§4.3, Fig. 24).

Report §4.3: "Each RBF network of the first layer is trained for a small image area and is
used for reconstructing from the optical flow therein the depth coordinate Z. Each RBF
network in the second layer is trained for a small range of depth ... and is used for
computing the space coordinates X and Y. ... The combination factors are supplied by one
gating network for each layer ..., which are pre-specified in our application."

Implemented here:

* **Layer 1** — a regular grid of knots g_{m,n} over the image plane; one
  :class:`~kiel_drake.learning.rbf.RBFNetwork` per knot, trained on the calibration points
  whose second image position lies in the knot's neighbourhood (the support of its bilinear
  weight, widened by ``knot_radius``), mapping the optical flow (x2 − x1, y2 − y1) to the
  depth Z. For a query the four knots around (x2, y2) are combined with *bilinear* weights
  (the pre-specified gating of layer 1).
* **Layer 2** — one network per camera position (depth slice) of the calibration, mapping
  the image position (x2, y2) to (X, Y); the two slices whose depths bracket the estimated Z
  are combined *linearly in Z* (the pre-specified gating of layer 2). Linear interpolation
  in Z is exact along a viewing ray, since X and Y grow linearly with Z on it; outside the
  calibrated depth range the same line is extrapolated.

Internally the layer-1 networks regress the inverse depth 1/Z (``inverse_depth=True``): for
a camera translating along its axis, 1/(Z − b) is linear in the flow at a fixed image
position, so 1/Z is far smoother than Z; the layer still outputs Z.

Deviation from the report (documented choice): by default a layer-1 network is fed the
image position (x2, y2) as well as the flow. The flow of a point at depth Z grows with its
distance from the focus of expansion, so even inside one grid cell the same depth gives
flows that differ by the cell width times the local expansion rate; with flow alone that
variation appears as noise in the targets. Feeding (x2, y2) lets each network model it and
costs nothing at run time. ``use_position=False`` gives the report's flow-only networks.

Hand-written: no library has the HME of RBF networks with pre-specified gating. The
independent networks of both layers are fitted by a map function
(:mod:`kiel_drake.learning.parallel`): a given ``map_fn`` (e.g. Ray workers), else two local
processes when ``n_jobs > 1`` and the problem is large enough, else serially; the result is
the same.

Also here: :class:`GlobalRBFReconstructor` (one RBF network (x1, y1, x2, y2) → (X, Y, Z),
the baseline without divide-and-conquer) and :func:`pinhole_reconstruct` (pinhole
triangulation for a camera translating along its optical axis, ignoring distortion).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np

from kiel_drake import store
from kiel_drake.learning.parallel import (
    FitJob,
    MapFunction,
    fit_networks,
    process_map,
    serial_map,
)
from kiel_drake.learning.rbf import RBFNetwork

__all__ = [
    "FlowSample",
    "HMEReconstructor",
    "GlobalRBFReconstructor",
    "pinhole_reconstruct",
    "KIND",
    "GLOBAL_KIND",
]

KIND = "hme_reconstructor"
GLOBAL_KIND = "global_rbf_reconstructor"
_VERSION = 1
_PARALLEL_MIN_SAMPLES = 20000


class FlowSample(NamedTuple):
    """Calibration data of one pair of successive camera positions (§4.3 items 2–3).

    Attributes
    ----------
    p1 : ndarray, shape (N, 2)
        Image points (u, v) of the calibration dots in the first image.
    p2 : ndarray, shape (N, 2)
        Image points of the same dots, same order, in the second image.
    xyz : ndarray, shape (N, 3)
        3D positions of the dots relative to the *second* camera (camera frame: X right,
        Y down, Z along the optical axis), metres. All dots of one pair are taken as one
        depth slice of layer 2 (the calibration sheet is normal to the optical axis).
    """

    p1: np.ndarray
    p2: np.ndarray
    xyz: np.ndarray


def _points(name: str, a: Any, cols: int) -> np.ndarray:
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a numeric array of shape (N, {cols})") from None
    if arr.ndim == 1 and arr.size == cols:
        arr = arr[None, :]
    if arr.ndim == 1 and arr.size == 0:
        arr = arr.reshape(0, cols)
    if arr.ndim != 2 or arr.shape[1] != cols:
        raise ValueError(f"{name} must have shape (N, {cols}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return arr


def _as_samples(samples: Any) -> list[FlowSample]:
    if isinstance(samples, FlowSample):
        samples = [samples]
    if not isinstance(samples, Iterable) or isinstance(samples, (str, bytes, Mapping)):
        raise TypeError(
            "samples must be a sequence of FlowSample(p1, p2, xyz) (or 3-tuples / dicts with "
            f"keys 'p1', 'p2', 'xyz'), got {type(samples).__name__}"
        )
    out = []
    for i, s in enumerate(samples):
        if isinstance(s, Mapping):
            try:
                s = (s["p1"], s["p2"], s["xyz"])
            except KeyError as err:
                raise ValueError(f"samples[{i}] lacks key {err}") from None
        if not isinstance(s, Sequence) or len(s) != 3:
            raise TypeError(f"samples[{i}] must be FlowSample(p1, p2, xyz), got {type(s).__name__}")
        p1 = _points(f"samples[{i}].p1", s[0], 2)
        p2 = _points(f"samples[{i}].p2", s[1], 2)
        xyz = _points(f"samples[{i}].xyz", s[2], 3)
        if not (p1.shape[0] == p2.shape[0] == xyz.shape[0]):
            raise ValueError(
                f"samples[{i}]: p1, p2 and xyz must have the same number of rows, got "
                f"{p1.shape[0]}, {p2.shape[0]}, {xyz.shape[0]}"
            )
        if p1.shape[0] and np.any(xyz[:, 2] <= 0):
            raise ValueError(f"samples[{i}].xyz: depths Z must be positive")
        if p1.shape[0]:
            out.append(FlowSample(p1, p2, xyz))
    if not out:
        raise ValueError("samples hold no calibration points")
    return out


def _map_for(n_jobs: int, jobs: list[FitJob]) -> MapFunction:
    """Two local processes when ``n_jobs > 1`` and the problem is large enough, else serial."""
    total = sum(j[0].shape[0] for j in jobs)
    if n_jobs > 1 and len(jobs) > 1 and total >= _PARALLEL_MIN_SAMPLES:
        return process_map(min(int(n_jobs), 2, len(jobs)))
    return serial_map


def _net_kwargs(name: str, value: Mapping | None, default: dict) -> dict:
    if value is None:
        return dict(default)
    if not isinstance(value, Mapping):
        raise TypeError(f"{name} must be a dict of RBFNetwork.fit options")
    out = dict(default)
    out.update(value)
    return out


class HMEReconstructor:
    """Two-layer hierarchical mixture of RBF networks for 3D from optical flow (§4.3, Fig. 24).

    Parameters
    ----------
    grid : (int, int)
        Number of grid *cells* (columns, rows) over the image; there are one more knots
        per axis. Default (8, 8): 81 knots.
    image_size : (width, height), optional
        Image extent the grid spans; default: the bounding box of the training ``p2``.
    use_position : bool
        Feed (x2, y2) to the layer-1 networks besides the flow (default True, see module
        docstring); False gives the report's flow-only networks.
    inverse_depth : bool
        Let the layer-1 networks regress 1/Z and return Z = 1/output (default True).
        For a camera translating along its axis 1/(Z − b) is *linear* in the flow at a
        fixed image position, so 1/Z is far smoother in the flow than Z is and the
        networks fit it with fewer nodes (on the synthetic calibration: 1.0 % instead of
        1.7 % mean depth error). False regresses Z directly, as the report words it.
    knot_radius : float
        A knot's network is trained on points within ``knot_radius`` cells of it (Chebyshev
        distance in cell units; 1.0 is exactly the support of its bilinear weight).
    min_knot_samples : int
        If fewer points lie in a knot's neighbourhood, its nearest points are used instead.
    layer1, layer2 : dict, optional
        Options for :meth:`RBFNetwork.fit` of the layer-1 (flow → Z) and layer-2
        ((x2, y2) → (X, Y)) networks.
    n_jobs : int
        1: train serially; 2: train the independent networks on two processes.
    seed : int
        Seed for the ISODATA initialisations.
    """

    _L1_DEFAULT = {"n_centres": 24, "overlap": 4.0, "linear": True, "rcond": 1e-9}
    _L2_DEFAULT = {"n_centres": 40, "overlap": 3.0, "linear": True, "rcond": 1e-9}

    def __init__(
        self,
        *,
        grid: tuple[int, int] = (8, 8),
        image_size: tuple[int, int] | None = None,
        use_position: bool = True,
        inverse_depth: bool = True,
        knot_radius: float = 1.0,
        min_knot_samples: int = 40,
        layer1: Mapping | None = None,
        layer2: Mapping | None = None,
        n_jobs: int = 1,
        seed: int = 0,
    ) -> None:
        try:
            gu, gv = (int(g) for g in grid)
        except (TypeError, ValueError):
            raise TypeError(f"grid must be a pair of ints, got {grid!r}") from None
        if gu < 1 or gv < 1:
            raise ValueError(f"grid must have at least one cell per axis, got {grid!r}")
        if image_size is not None:
            try:
                w, h = (float(v) for v in image_size)
            except (TypeError, ValueError):
                raise TypeError(f"image_size must be (width, height), got {image_size!r}") from None
            if w <= 1 or h <= 1:
                raise ValueError(f"image_size must be positive, got {image_size!r}")
            image_size = (w, h)
        if not np.isfinite(knot_radius) or knot_radius <= 0:
            raise ValueError(f"knot_radius must be positive, got {knot_radius!r}")
        if int(min_knot_samples) < 3:
            raise ValueError(f"min_knot_samples must be >= 3, got {min_knot_samples!r}")
        if int(n_jobs) < 1:
            raise ValueError(f"n_jobs must be >= 1, got {n_jobs!r}")
        self.grid = (gu, gv)
        self.image_size = image_size
        self.use_position = bool(use_position)
        self.inverse_depth = bool(inverse_depth)
        self.knot_radius = float(knot_radius)
        self.min_knot_samples = int(min_knot_samples)
        self.layer1_options = _net_kwargs("layer1", layer1, self._L1_DEFAULT)
        self.layer2_options = _net_kwargs("layer2", layer2, self._L2_DEFAULT)
        self.n_jobs = int(n_jobs)
        self.seed = int(seed)
        self.knots_u: np.ndarray | None = None
        self.knots_v: np.ndarray | None = None
        self.layer1: list[RBFNetwork] = []
        self.slice_depths: np.ndarray | None = None
        self.layer2: list[RBFNetwork] = []

    # ------------------------------------------------------------------ training
    @property
    def is_fitted(self) -> bool:
        """True once :meth:`fit` or :meth:`load` has provided both layers."""
        return bool(self.layer1) and bool(self.layer2)

    def _l1_inputs(self, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        flow = p2 - p1
        return np.hstack([flow, p2]) if self.use_position else flow

    def fit(self, samples: Sequence[FlowSample], map_fn: MapFunction | None = None
            ) -> HMEReconstructor:
        """Train both layers from a calibration sequence (§4.3 items 2 and 3).

        Parameters
        ----------
        samples : sequence of FlowSample
            One entry per pair of successive camera positions: ``p1`` (N, 2) and ``p2``
            (N, 2) image points of the same dots in the first and second image and ``xyz``
            (N, 3) their positions relative to the second camera. 3-tuples or dicts with
            keys ``p1``, ``p2``, ``xyz`` are accepted too.
        map_fn : MapFunction, optional
            Runs the independent network fits (:mod:`kiel_drake.learning.parallel`, e.g.
            Ray workers); the result is identical to a serial fit. Default: by ``n_jobs``.

        Returns
        -------
        HMEReconstructor
            ``self``, trained.
        """
        pairs = _as_samples(samples)
        P1 = np.vstack([s.p1 for s in pairs])
        P2 = np.vstack([s.p2 for s in pairs])
        XYZ = np.vstack([s.xyz for s in pairs])
        if P1.shape[0] < self.min_knot_samples:
            raise ValueError(
                f"need at least min_knot_samples={self.min_knot_samples} calibration points, "
                f"got {P1.shape[0]}"
            )
        gu, gv = self.grid
        if self.image_size is None:
            lo = P2.min(0)
            hi = P2.max(0)
        else:
            lo = np.zeros(2)
            hi = np.array(self.image_size) - 1.0
        hi = np.maximum(hi, lo + 1.0)
        self.knots_u = np.linspace(lo[0], hi[0], gu + 1)
        self.knots_v = np.linspace(lo[1], hi[1], gv + 1)
        cell = np.array([self.knots_u[1] - self.knots_u[0], self.knots_v[1] - self.knots_v[0]])

        X1 = self._l1_inputs(P1, P2)
        Z = XYZ[:, 2]
        jobs = []
        k = 0
        for kv in self.knots_v:
            for ku in self.knots_u:
                rel = np.abs(P2 - np.array([ku, kv])) / cell
                cheb = rel.max(1)
                idx = np.flatnonzero(cheb <= self.knot_radius)
                if idx.size < self.min_knot_samples:
                    idx = np.argsort(cheb, kind="stable")[: self.min_knot_samples]
                opts = dict(self.layer1_options)
                opts.setdefault("seed", self.seed + k)
                target = 1.0 / Z[idx] if self.inverse_depth else Z[idx]
                jobs.append((X1[idx], target, opts))
                k += 1

        depths = np.array([float(np.median(s.xyz[:, 2])) for s in pairs])
        keys = np.round(depths, 4)
        uniq = np.unique(keys)
        l2_jobs = []
        slice_depths = []
        for j, key in enumerate(uniq):
            members = [s for s, kk in zip(pairs, keys, strict=True) if kk == key]
            p2 = np.vstack([s.p2 for s in members])
            xy = np.vstack([s.xyz[:, :2] for s in members])
            zz = np.concatenate([s.xyz[:, 2] for s in members])
            opts = dict(self.layer2_options)
            opts.setdefault("seed", self.seed + 10000 + j)
            l2_jobs.append((p2, xy, opts))
            slice_depths.append(float(zz.mean()))
        all_jobs = jobs + l2_jobs
        nets = fit_networks(all_jobs, map_fn or _map_for(self.n_jobs, all_jobs))
        self.layer1 = nets[: len(jobs)]
        self.layer2 = nets[len(jobs) :]
        self.slice_depths = np.array(slice_depths)
        return self

    # ------------------------------------------------------------------ application
    def _require_fitted(self) -> None:
        if not self.is_fitted:
            raise ValueError("HMEReconstructor is not trained: call fit() or load() first")

    def depth(self, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        """Layer 1: depth Z from the flow, bilinear over the 4 knots around (x2, y2) (§4.3).

        Parameters
        ----------
        p1, p2 : array_like, shape (N, 2)
            Corresponding image points before and after the camera motion.

        Returns
        -------
        ndarray, shape (N,)
        """
        self._require_fitted()
        p1 = _points("p1", p1, 2)
        p2 = _points("p2", p2, 2)
        if p1.shape != p2.shape:
            raise ValueError(f"p1 and p2 must have the same shape, got {p1.shape} and {p2.shape}")
        n = p1.shape[0]
        if n == 0:
            return np.zeros(0)
        gu, gv = self.grid
        fu = np.clip((p2[:, 0] - self.knots_u[0]) / (self.knots_u[1] - self.knots_u[0]), 0, gu)
        fv = np.clip((p2[:, 1] - self.knots_v[0]) / (self.knots_v[1] - self.knots_v[0]), 0, gv)
        m = np.minimum(np.floor(fu).astype(int), gu - 1)
        r = np.minimum(np.floor(fv).astype(int), gv - 1)
        a = fu - m
        b = fv - r
        stride = gu + 1
        knots = np.stack(
            [r * stride + m, r * stride + m + 1, (r + 1) * stride + m, (r + 1) * stride + m + 1], 1
        )
        weights = np.stack([(1 - a) * (1 - b), a * (1 - b), (1 - a) * b, a * b], 1)
        X1 = self._l1_inputs(p1, p2)
        Z = np.zeros(n)
        flat_k = knots.ravel()
        flat_w = weights.ravel()
        flat_i = np.repeat(np.arange(n), 4)
        use = flat_w > 0
        flat_k, flat_w, flat_i = flat_k[use], flat_w[use], flat_i[use]
        order = np.argsort(flat_k, kind="stable")
        flat_k, flat_w, flat_i = flat_k[order], flat_w[order], flat_i[order]
        bounds = np.flatnonzero(np.diff(flat_k)) + 1
        for ks, ws, ii in zip(
            np.split(flat_k, bounds),
            np.split(flat_w, bounds),
            np.split(flat_i, bounds),
            strict=True,
        ):
            if ks.size == 0:
                continue
            Z[ii] += ws * self.layer1[int(ks[0])].predict(X1[ii])
        if self.inverse_depth:
            with np.errstate(divide="ignore"):
                Z = np.where(Z > 0, 1.0 / np.maximum(Z, 1e-300), np.nan)
        return Z

    def lateral(self, p2: np.ndarray, Z: np.ndarray) -> np.ndarray:
        """Layer 2: (X, Y) from (x2, y2), the two slice networks nearest Z combined in Z.

        Parameters
        ----------
        p2 : array_like, shape (N, 2)
            Image points in the second image.
        Z : array_like, shape (N,)
            Depths (e.g. from :meth:`depth`).

        Returns
        -------
        ndarray, shape (N, 2)
        """
        self._require_fitted()
        p2 = _points("p2", p2, 2)
        try:
            Z = np.asarray(Z, dtype=float).ravel()
        except (TypeError, ValueError):
            raise TypeError(f"Z must be a numeric array of shape (N,), got {type(Z).__name__}"
                            ) from None
        if Z.shape[0] != p2.shape[0]:
            raise ValueError(f"Z must have {p2.shape[0]} entries, got {Z.shape[0]}")
        if not np.all(np.isfinite(Z)):
            raise ValueError("Z contains NaN or infinite values")
        n = p2.shape[0]
        if n == 0:
            return np.zeros((0, 2))
        d = self.slice_depths
        if d.size == 1:
            return self.layer2[0].predict(p2) * (Z / d[0])[:, None]
        k = np.clip(np.searchsorted(d, Z) - 1, 0, d.size - 2)
        w = (Z - d[k]) / (d[k + 1] - d[k])
        XY = np.zeros((n, 2))
        for j in np.unique(np.concatenate([k, k + 1])):
            lo = k == j
            if lo.any():
                XY[lo] += (1 - w[lo])[:, None] * self.layer2[j].predict(p2[lo])
            hi = k + 1 == j
            if hi.any():
                XY[hi] += w[hi][:, None] * self.layer2[j].predict(p2[hi])
        return XY

    def reconstruct(self, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        """3D positions relative to the second camera from corresponding points (§4.3).

        Parameters
        ----------
        p1, p2 : array_like, shape (N, 2)
            Image points (u, v) of the same scene points before and after a camera step of
            the calibrated length along the optical axis.

        Returns
        -------
        ndarray, shape (N, 3)
            (X, Y, Z) in the frame of the second camera, metres (empty for N = 0). A row is
            NaN where layer 1 predicts a non-positive inverse depth, i.e. a flow that no
            calibrated depth explains (e.g. a mismatched correspondence).
        """
        Z = self.depth(p1, p2)
        p2 = _points("p2", p2, 2)
        XY = np.full((Z.size, 2), np.nan)
        ok = np.isfinite(Z)
        if ok.any():
            XY[ok] = self.lateral(p2[ok], Z[ok])
        return np.column_stack([XY, Z])

    # ------------------------------------------------------------------ persistence
    def to_dict(self) -> dict:
        """Plain-dict form for :mod:`kiel_drake.store`."""
        self._require_fitted()
        return {
            "grid": list(self.grid),
            "image_size": None if self.image_size is None else list(self.image_size),
            "use_position": self.use_position,
            "inverse_depth": self.inverse_depth,
            "knot_radius": self.knot_radius,
            "min_knot_samples": self.min_knot_samples,
            "knots_u": self.knots_u,
            "knots_v": self.knots_v,
            "layer1": [n.to_dict() for n in self.layer1],
            "slice_depths": self.slice_depths,
            "layer2": [n.to_dict() for n in self.layer2],
        }

    @classmethod
    def from_record(cls, record: store.Record) -> HMEReconstructor:
        """Rebuild from a checked :class:`kiel_drake.store.Record` of :meth:`to_dict`
        output; every field is checked, a problem raises
        :class:`~kiel_drake.store.StoreError` naming it."""
        grid = record.array("grid", dtype="int", shape=(2,), minimum=1)
        gu, gv = (int(g) for g in grid)
        image_size = record.array("image_size", shape=(2,), greater_than=1.0, optional=True)
        obj = cls(
            grid=(gu, gv),
            image_size=None if image_size is None else tuple(image_size),
            use_position=record.flag("use_position"),
            inverse_depth=record.flag("inverse_depth"),
            knot_radius=record.number("knot_radius", greater_than=0.0),
            min_knot_samples=record.integer("min_knot_samples", minimum=3),
        )
        obj.knots_u = record.array("knots_u", shape=(gu + 1,))
        obj.knots_v = record.array("knots_v", shape=(gv + 1,))
        for name, knots in (("knots_u", obj.knots_u), ("knots_v", obj.knots_v)):
            if not np.all(np.diff(knots) > 0):
                record.fail(name, "must increase strictly")
        n_in = 4 if obj.use_position else 2
        obj.layer1 = []
        for r in record.records("layer1", min_length=(gu + 1) * (gv + 1),
                                max_length=(gu + 1) * (gv + 1)):
            net = RBFNetwork.from_record(r)
            if net.n_inputs != n_in or net.n_outputs != 1:
                r.fail("in_mean", f"a layer-1 network maps {n_in} inputs to 1 output, got "
                                  f"{net.n_inputs} -> {net.n_outputs}")
            obj.layer1.append(net)
        obj.slice_depths = record.array("slice_depths", shape=(None,), greater_than=0.0)
        if obj.slice_depths.size < 1:
            record.fail("slice_depths", "needs at least one depth slice")
        if not np.all(np.diff(obj.slice_depths) > 0):
            record.fail("slice_depths", "must increase strictly")
        obj.layer2 = []
        n = obj.slice_depths.size
        for r in record.records("layer2", min_length=n, max_length=n):
            net = RBFNetwork.from_record(r)
            if net.n_inputs != 2 or net.n_outputs != 2:
                r.fail("in_mean", f"a layer-2 network maps 2 inputs to 2 outputs, got "
                                  f"{net.n_inputs} -> {net.n_outputs}")
            obj.layer2.append(net)
        return obj

    @classmethod
    def from_dict(cls, payload: dict) -> HMEReconstructor:
        """Rebuild from :meth:`to_dict`; ValueError (:class:`~kiel_drake.store.StoreError`)
        naming the field of a malformed record."""
        return cls.from_record(store.Record(payload, "HME record"))

    def save(self, path: str | os.PathLike) -> os.PathLike:
        """Write with :func:`kiel_drake.store.save` (kind ``"hme_reconstructor"``)."""
        return store.save(path, KIND, self.to_dict(), version=_VERSION)

    @classmethod
    def load(cls, path: str | os.PathLike) -> HMEReconstructor:
        """Read a file written by :meth:`save`; StoreError naming the file (and the field)
        on a bad file."""
        return cls.from_record(store.Record(store.load(path, KIND, max_version=_VERSION), path))


class GlobalRBFReconstructor:
    """Baseline: one global RBF network (x1, y1, x2, y2) → (X, Y, Z) (no divide-and-conquer).

    Parameters
    ----------
    n_centres : int
        Hidden nodes of the single network.
    **options
        Further :meth:`RBFNetwork.fit` options.
    """

    def __init__(self, *, n_centres: int = 150, **options: Any) -> None:
        self.options = {"overlap": 3.0, "linear": True, "rcond": 1e-9, **options}
        self.options["n_centres"] = int(n_centres)
        self.network: RBFNetwork | None = None

    def fit(self, samples: Sequence[FlowSample]) -> GlobalRBFReconstructor:
        """Train on the same sample structure as :meth:`HMEReconstructor.fit`."""
        pairs = _as_samples(samples)
        X = np.vstack([np.hstack([s.p1, s.p2]) for s in pairs])
        Y = np.vstack([s.xyz for s in pairs])
        self.network = RBFNetwork.fit(X, Y, **self.options)
        return self

    def reconstruct(self, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        """(X, Y, Z) relative to the second camera, shape (N, 3)."""
        if self.network is None:
            raise ValueError("GlobalRBFReconstructor is not trained: call fit() first")
        p1 = _points("p1", p1, 2)
        p2 = _points("p2", p2, 2)
        if p1.shape != p2.shape:
            raise ValueError(f"p1 and p2 must have the same shape, got {p1.shape} and {p2.shape}")
        if p1.shape[0] == 0:
            return np.zeros((0, 3))
        return self.network.predict(np.hstack([p1, p2]))

    def save(self, path: str | os.PathLike) -> os.PathLike:
        """Write with :func:`kiel_drake.store.save` (kind ``"global_rbf_reconstructor"``)."""
        if self.network is None:
            raise ValueError("GlobalRBFReconstructor is not trained")
        return store.save(path, GLOBAL_KIND, {"network": self.network.to_dict()}, version=_VERSION)

    @classmethod
    def load(cls, path: str | os.PathLike) -> GlobalRBFReconstructor:
        """Read a file written by :meth:`save`."""
        record = store.Record(store.load(path, GLOBAL_KIND, max_version=_VERSION), path)
        network_record = record.record("network")
        network = RBFNetwork.from_record(network_record)
        if network.n_inputs != 4 or network.n_outputs != 3:
            network_record.fail("in_mean", f"the network maps (x1, y1, x2, y2) to (X, Y, Z), "
                                           f"got {network.n_inputs} -> {network.n_outputs}")
        obj = cls()
        obj.network = network
        return obj


def pinhole_reconstruct(
    p1: np.ndarray, p2: np.ndarray, K: np.ndarray, baseline_along_axis: float
) -> np.ndarray:
    """Triangulate for a pinhole camera translating along its optical axis (no distortion).

    The camera moves *backwards* (away from the scene) by ``b = baseline_along_axis``
    between image 1 and image 2, so a point at depth Z2 from camera 2 was at Z1 = Z2 − b
    from camera 1. With normalised coordinates ``n_i = K^-1 (u_i, v_i, 1)``,
    ``n1 (Z2 − b) = n2 Z2`` gives, in least squares over both axes,

        Z2 = b (n1 · (n1 − n2)) / ||n1 − n2||^2,   (X, Y) = n2 Z2.

    A negative ``b`` means the camera moved towards the scene. Points with (almost) no
    flow — at the focus of expansion — have no defined depth and come back as NaN.

    Parameters
    ----------
    p1, p2 : array_like, shape (N, 2)
        Corresponding image points (u, v) in image 1 and image 2.
    K : array_like, shape (3, 3)
        Camera matrix (distortion is ignored — that is the point of this baseline).
    baseline_along_axis : float
        Camera displacement b between the images along the optical axis, metres.

    Returns
    -------
    ndarray, shape (N, 3)
        (X, Y, Z) relative to camera 2; NaN rows where the flow vanishes.
    """
    p1 = _points("p1", p1, 2)
    p2 = _points("p2", p2, 2)
    if p1.shape != p2.shape:
        raise ValueError(f"p1 and p2 must have the same shape, got {p1.shape} and {p2.shape}")
    try:
        K = np.asarray(K, dtype=float)
    except (TypeError, ValueError):
        raise TypeError("K must be a 3x3 numeric matrix") from None
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or abs(np.linalg.det(K)) < 1e-12:
        raise ValueError(f"K must be an invertible finite 3x3 matrix, got shape {K.shape}")
    b = float(baseline_along_axis)
    if not np.isfinite(b) or b == 0:
        raise ValueError(
            f"baseline_along_axis must be a non-zero number, got {baseline_along_axis!r}"
        )
    Kinv = np.linalg.inv(K)
    h1 = np.column_stack([p1, np.ones(len(p1))]) @ Kinv.T
    h2 = np.column_stack([p2, np.ones(len(p2))]) @ Kinv.T
    n1 = h1[:, :2] / h1[:, 2:3]
    n2 = h2[:, :2] / h2[:, 2:3]
    dn = n1 - n2
    denom = (dn * dn).sum(1)
    with np.errstate(divide="ignore", invalid="ignore"):
        Z = np.where(denom > 1e-14, b * (n1 * dn).sum(1) / denom, np.nan)
    return np.column_stack([n2 * Z[:, None], Z])
