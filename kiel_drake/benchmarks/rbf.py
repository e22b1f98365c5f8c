"""Benchmark of the chapter-4 learning core: HME reconstruction and the IK mixture (§4.3–4.4).

Reconstruction: the HME of RBF networks is trained on a synthetic calibration sequence
(:func:`kiel_drake.learning.calibration_sim.synthesise_calibration`: 4.2 mm wide-angle lens,
barrel distortion, 0.1 px detection noise, 10 steps of 50 mm from 0.2 m) and tested on
*held-out* dots: a second sequence whose sheet lies at the depths half-way between the
training depths (0.225 … 0.675 m as first camera, 0.275 … 0.675 m relative to the second)
and whose grid is shifted by half a pitch. Reported beside it: (a) one global RBF network
(x1, y1, x2, y2) → (X, Y, Z), (b) pinhole triangulation ignoring distortion, and, as the
noise floor, (c) pinhole triangulation after undistorting with the *true* lens model.

IK: given training samples and a forward-kinematics callable (the lead supplies them from
the RX90's analytic kinematics), the mixture's mean joint error, the mean position error of
its answers through the forward kinematics, the time of a single query and of a batch of
1000. Without samples a toy 3-DOF arm with the RX90's shoulder height and link lengths is
used. Figures are measured each run; nothing is hard-coded.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import cv2
import numpy as np

from kiel_drake.learning.calibration_sim import synthesise_calibration
from kiel_drake.learning.hme import GlobalRBFReconstructor, HMEReconstructor, pinhole_reconstruct
from kiel_drake.learning.ik_mixture import ik_accuracy_rows

__all__ = ["run", "print_rows", "toy_arm_fk", "toy_arm_samples"]

_L0, _L1, _L2 = 0.42, 0.45, 0.45
_Q_LO = np.array([-1.2, 0.2, 0.4])
_Q_HI = np.array([1.2, 1.3, 1.9])


def toy_arm_fk(q: np.ndarray) -> np.ndarray:
    """Forward kinematics of a toy 3-DOF arm (yaw, shoulder, elbow), positions (N, 3)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    r = _L1 * np.sin(q[:, 1]) + _L2 * np.sin(q[:, 1] + q[:, 2])
    z = _L0 + _L1 * np.cos(q[:, 1]) + _L2 * np.cos(q[:, 1] + q[:, 2])
    return np.column_stack([r * np.cos(q[:, 0]), r * np.sin(q[:, 0]), z])


def toy_arm_samples(n: int, seed: int = 0, shrink: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Uniform joint samples of the toy arm and their positions: (positions, joints)."""
    rng = np.random.default_rng(seed)
    span = _Q_HI - _Q_LO
    q = rng.uniform(_Q_LO + shrink * span, _Q_HI - shrink * span, (int(n), 3))
    return toy_arm_fk(q), q


def _errors_pct(pred: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    return 100.0 * np.linalg.norm(pred - xyz, axis=1) / xyz[:, 2]


def _stats(method: str, err: np.ndarray, **extra: Any) -> dict:
    finite = np.isfinite(err)
    e = err[finite]
    row = {
        "task": "reconstruction",
        "method": method,
        "mean_err_pct_depth": float(e.mean()) if e.size else float("nan"),
        "median_err_pct_depth": float(np.median(e)) if e.size else float("nan"),
        "p95_err_pct_depth": float(np.percentile(e, 95)) if e.size else float("nan"),
        "n_points": int(err.size),
        "n_undefined": int((~finite).sum()),
    }
    row.update(extra)
    return row


def _reconstruction_rows(seed: int, n_jobs: int) -> list[dict]:
    cal = synthesise_calibration(seed=seed)
    test = synthesise_calibration(
        start_depth=0.225, n_steps=9, offset=(0.0071 + 0.02, -0.0043 + 0.02), seed=seed + 1
    )
    P1 = np.vstack([p.p1 for p in test.pairs])
    P2 = np.vstack([p.p2 for p in test.pairs])
    XYZ = np.vstack([p.xyz for p in test.pairs])
    rows = []
    n_train = int(sum(len(p.p1) for p in cal.pairs))

    t0 = time.perf_counter()
    hme = HMEReconstructor(image_size=cal.image_size, n_jobs=n_jobs, seed=seed).fit(cal.pairs)
    fit_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    pred = hme.reconstruct(P1, P2)
    pred_s = time.perf_counter() - t0
    rows.append(
        _stats(
            "hme",
            _errors_pct(pred, XYZ),
            fit_s=fit_s,
            predict_ms_per_1000=1000.0 * pred_s / len(P1) * 1000.0,
            n_train=n_train,
            networks=len(hme.layer1) + len(hme.layer2),
        )
    )

    t0 = time.perf_counter()
    glob = GlobalRBFReconstructor(seed=seed).fit(cal.pairs)
    fit_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    pred = glob.reconstruct(P1, P2)
    pred_s = time.perf_counter() - t0
    rows.append(
        _stats(
            "global_rbf",
            _errors_pct(pred, XYZ),
            fit_s=fit_s,
            predict_ms_per_1000=1000.0 * pred_s / len(P1) * 1000.0,
            n_train=n_train,
            networks=1,
        )
    )

    pred = pinhole_reconstruct(P1, P2, cal.K, cal.baseline)
    rows.append(_stats("pinhole_ignoring_distortion", _errors_pct(pred, XYZ)))

    dist = np.array([cal.dist[0], cal.dist[1], 0.0, 0.0])
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)

    def undistort(p: np.ndarray) -> np.ndarray:
        out = cv2.undistortPoints(
            p.reshape(-1, 1, 2).astype(np.float64), cal.K, dist, R=None, P=cal.K, criteria=crit
        )
        return out.reshape(-1, 2)

    pred = pinhole_reconstruct(undistort(P1), undistort(P2), cal.K, cal.baseline)
    rows.append(_stats("pinhole_true_distortion_noise_floor", _errors_pct(pred, XYZ)))
    return rows


def _ik_rows(seed: int, ik_samples: Mapping | None) -> list[dict]:
    """The IK rows of :func:`run`: the toy arm by default, else the supplied samples."""
    if ik_samples is None:
        P, Q = toy_arm_samples(6000, seed=seed)
        Pt, Qt = toy_arm_samples(1000, seed=seed + 1, shrink=0.03)
        return ik_accuracy_rows(P, Q, toy_arm_fk, test_positions=Pt, test_joints=Qt,
                                name="toy 3-DOF arm", seed=seed)
    if not isinstance(ik_samples, Mapping):
        raise TypeError(
            "ik_samples must be a mapping with 'positions' (N,3), 'joints' (N,J), 'fk' "
            "(callable joints (M,J) -> positions (M,3)) and optionally 'test_positions', "
            f"'test_joints', 'fit_kwargs', 'name'; got {type(ik_samples).__name__}"
        )
    try:
        P, Q, fk = ik_samples["positions"], ik_samples["joints"], ik_samples["fk"]
    except KeyError as err:
        raise ValueError(f"ik_samples lacks key {err}") from None
    return ik_accuracy_rows(P, Q, fk, test_positions=ik_samples.get("test_positions"),
                            test_joints=ik_samples.get("test_joints"),
                            fit_kwargs=dict(ik_samples.get("fit_kwargs", {})),
                            name=str(ik_samples.get("name", "supplied samples")), seed=seed)


def run(seed: int = 0, ik_samples: Mapping | None = None, *, n_jobs: int = 2) -> list[dict]:
    """Measure reconstruction accuracy (HME vs baselines) and IK-mixture accuracy and speed.

    Parameters
    ----------
    seed : int
        Seed of the synthetic data and of ISODATA.
    ik_samples : mapping, optional
        ``{"positions": (N, 3), "joints": (N, J), "fk": callable (M, J) -> (M, 3)}`` and
        optionally ``"test_positions"``/``"test_joints"`` (else 20 % are held out),
        ``"fit_kwargs"`` for :meth:`IKMixture.fit` and ``"name"``. Default: a toy arm.
    n_jobs : int
        Processes for HME training (1 or 2).

    Returns
    -------
    list of dict
        One row per method (reconstruction) and one IK row.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be an int, got {type(seed).__name__}")
    return _reconstruction_rows(int(seed), int(n_jobs)) + _ik_rows(int(seed), ik_samples)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def print_rows(rows: list[dict]) -> None:
    """Print the rows of :func:`run`, one line each, as ``key=value`` pairs."""
    for row in rows:
        head = f"{row.get('task', '?'):<15} {row.get('method', '?'):<38}"
        rest = "  ".join(f"{k}={_fmt(v)}" for k, v in row.items() if k not in ("task", "method"))
        print(f"{head} {rest}")


if __name__ == "__main__":  # pragma: no cover
    print_rows(run())
