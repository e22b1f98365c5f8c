"""Bad inputs to the trained networks' predictions (issue 18): NaN/inf never give NaN output.

Each row is one bad input tried: the call, the exception class and a pattern the message
must match (it names the argument).
"""

from __future__ import annotations

import numpy as np
import pytest

from kiel_drake.learning.calibration_sim import synthesise_calibration
from kiel_drake.learning.hme import GlobalRBFReconstructor, HMEReconstructor
from kiel_drake.learning.ik_mixture import IKMixture
from kiel_drake.learning.rbf import RBFNetwork

RNG = np.random.default_rng(0)
X = RNG.uniform(-1, 1, (200, 2))
NET = RBFNetwork.fit(X, np.c_[np.sin(X[:, 0]), X[:, 1] ** 2], n_centres=8)
SCALAR = RBFNetwork.fit(X[:, :1], np.cos(X[:, 0]), n_centres=5)

_Q = RNG.uniform([-1.2, 0.2, 0.4], [1.2, 1.3, 1.9], (600, 3))
_R = 0.45 * np.sin(_Q[:, 1]) + 0.45 * np.sin(_Q[:, 1] + _Q[:, 2])
_P = np.c_[_R * np.cos(_Q[:, 0]), _R * np.sin(_Q[:, 0]),
           0.42 + 0.45 * np.cos(_Q[:, 1]) + 0.45 * np.cos(_Q[:, 1] + _Q[:, 2])]
IK = IKMixture.fit(_P, _Q, n_slices=3, n_centres=8)
GOAL = _P[0]

_CAL = synthesise_calibration(seed=0, n_steps=3)
HME = HMEReconstructor(image_size=_CAL.image_size, grid=(2, 2), layer1={"n_centres": 6},
                       layer2={"n_centres": 6}).fit(_CAL.pairs)
GLOBAL = GlobalRBFReconstructor(n_centres=8).fit(_CAL.pairs)
P1 = _CAL.pairs[0].p1[:5]
P2 = _CAL.pairs[0].p2[:5]


def with_value(a, index, value):
    a = np.array(a, dtype=float)
    a[index] = value
    return a


NAN, INF = float("nan"), float("inf")

CASES = [
    ("rbf: NaN in a row", lambda: NET.predict(with_value(X[:4], (2, 0), NAN)), ValueError,
     r"X contains NaN or infinite values \(1 of 4 rows\)"),
    ("rbf: +inf", lambda: NET.predict(with_value(X[:4], (0, 1), INF)), ValueError,
     "X contains NaN"),
    ("rbf: -inf", lambda: NET.predict(with_value(X[:4], (3, 1), -INF)), ValueError,
     "X contains NaN"),
    ("rbf: single NaN vector", lambda: NET.predict([NAN, 0.0]), ValueError, "X contains NaN"),
    ("rbf: scalar net, NaN", lambda: SCALAR.predict([NAN]), ValueError, "X contains NaN"),
    ("rbf: scalar net, inf batch", lambda: SCALAR.predict([0.1, INF]), ValueError,
     "X contains NaN"),
    ("rbf: all NaN", lambda: NET.predict(np.full((3, 2), NAN)), ValueError, "3 of 3 rows"),
    ("rbf: 3 columns", lambda: NET.predict(np.zeros((4, 3))), ValueError,
     r"X must have shape \(N, 2\)"),
    ("rbf: 3-D array", lambda: NET.predict(np.zeros((2, 2, 2))), ValueError, "X must have"),
    ("rbf: strings", lambda: NET.predict([["a", "b"]]), TypeError, "X must be a numeric"),
    ("rbf: None", lambda: NET.predict(None), ValueError, "X must have shape"),
    ("ik predict: NaN", lambda: IK.predict(with_value(_P[:3], (1, 2), NAN)), ValueError,
     "positions contains NaN"),
    ("ik predict: inf", lambda: IK.predict(with_value(_P[:3], (0, 0), INF)), ValueError,
     "positions contains NaN"),
    ("ik predict: (N, 2)", lambda: IK.predict(_P[:3, :2]), ValueError, "positions must have"),
    ("ik query: NaN", lambda: IK.query(with_value(GOAL, 0, NAN)), ValueError,
     "position contains NaN"),
    ("ik query: -inf", lambda: IK.query(with_value(GOAL, 2, -INF)), ValueError,
     "position contains NaN"),
    ("ik query: (2,)", lambda: IK.query(GOAL[:2]), ValueError, r"position must have shape"),
    ("ik query: string", lambda: IK.query("goal"), TypeError, "position must be a numeric"),
    ("ik contains: NaN", lambda: IK.contains(with_value(GOAL, 1, NAN)), ValueError,
     "positions contains NaN"),
    ("hme depth: NaN p1", lambda: HME.depth(with_value(P1, (0, 0), NAN), P2), ValueError,
     "p1 contains NaN"),
    ("hme depth: inf p2", lambda: HME.depth(P1, with_value(P2, (1, 1), INF)), ValueError,
     "p2 contains NaN"),
    ("hme lateral: NaN Z", lambda: HME.lateral(P2, with_value(np.ones(5), 3, NAN)),
     ValueError, "Z contains NaN"),
    ("hme lateral: Z too short", lambda: HME.lateral(P2, np.ones(4)), ValueError,
     "Z must have 5 entries"),
    ("hme lateral: Z strings", lambda: HME.lateral(P2, ["a"] * 5), TypeError,
     "Z must be a numeric"),
    ("hme reconstruct: NaN", lambda: HME.reconstruct(with_value(P1, (2, 1), NAN), P2),
     ValueError, "p1 contains NaN"),
    ("hme reconstruct: shapes differ", lambda: HME.reconstruct(P1, P2[:3]), ValueError,
     "same shape"),
    ("global reconstruct: inf", lambda: GLOBAL.reconstruct(P1, with_value(P2, (0, 0), INF)),
     ValueError, "p2 contains NaN"),
]


@pytest.mark.parametrize("what, call, error, match", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_refused(what, call, error, match):
    with pytest.raises(error, match=match) as info:
        call()
    assert type(info.value) is error
    assert "\n" not in str(info.value)


def test_good_inputs_still_give_finite_results():
    assert np.all(np.isfinite(NET.predict(X[:10])))
    assert np.all(np.isfinite(IK.query(GOAL)))
    assert np.all(np.isfinite(GLOBAL.reconstruct(P1, P2)))
    xyz = HME.reconstruct(P1, P2)
    assert xyz.shape == (5, 3) and np.all(np.isfinite(xyz))


def test_hme_reconstruct_keeps_its_documented_nan_rows_for_impossible_flow():
    """A flow no calibrated depth explains is a NaN row (documented), not a crash; the
    lateral layer is evaluated only for the rows that have a depth."""
    reversed_flow = P2 - 5.0 * (P2 - P1)  # as if the camera had moved towards the scene
    p2 = np.r_[P2[:2], reversed_flow[2:]]
    xyz = HME.reconstruct(P1, p2)
    assert np.all(np.isfinite(xyz[:2]))
    assert np.all(np.isnan(xyz[2:]))
