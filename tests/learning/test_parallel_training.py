"""Training in parallel (chapter 4: the networks are learned in parallel) gives exactly the
serial result: the IK mixture's slices and the HME's knot networks, on local processes and
on a local Ray."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from kiel_drake.learning.calibration_sim import synthesise_calibration
from kiel_drake.learning.hme import HMEReconstructor
from kiel_drake.learning.ik_mixture import IKMixture
from kiel_drake.learning.parallel import fit_networks, process_map, serial_map


def _arm_samples(n: int, seed: int = 0):
    """A toy 3-joint arm: joint angles → hand position."""
    rng = np.random.default_rng(seed)
    q = rng.uniform([-1.0, 0.2, 0.3], [1.0, 1.0, 1.2], (n, 3))
    r = 0.4 * np.cos(q[:, 1]) + 0.3 * np.cos(q[:, 1] + q[:, 2])
    z = 0.4 * np.sin(q[:, 1]) + 0.3 * np.sin(q[:, 1] + q[:, 2])
    return np.column_stack([r * np.cos(q[:, 0]), r * np.sin(q[:, 0]), z]), q


def _same_networks(a, b) -> None:
    assert len(a) == len(b)
    for na, nb in zip(a, b, strict=True):
        da, db = na.to_dict(), nb.to_dict()
        assert da.keys() == db.keys()
        for key in da:
            assert np.array_equal(np.asarray(da[key]), np.asarray(db[key])), key


@pytest.fixture(scope="module")
def arm():
    return _arm_samples(1500)


def test_ik_mixture_on_a_local_ray_equals_serial(arm, local_ray):
    # (first in this module: on the local Ray the Ray evaluation tests left running)
    from kiel_drake.evaluation.distributed import ray_map

    P, Q = arm
    serial = IKMixture.fit(P, Q, n_slices=3, n_centres=12, seed=5)
    on_ray = IKMixture.fit(P, Q, n_slices=3, n_centres=12, seed=5, map_fn=ray_map)
    _same_networks(serial.networks, on_ray.networks)


def test_ik_mixture_on_processes_equals_serial(arm):
    P, Q = arm
    serial = IKMixture.fit(P, Q, n_slices=4, n_centres=15, seed=3)
    parallel = IKMixture.fit(P, Q, n_slices=4, n_centres=15, seed=3, map_fn=process_map(2))
    _same_networks(serial.networks, parallel.networks)
    probe = P[::7]
    assert np.array_equal(serial.predict(probe), parallel.predict(probe))


def test_hme_on_processes_equals_serial():
    cal = synthesise_calibration(n_steps=4, extent=0.4, seed=1)
    kw = {"image_size": cal.image_size, "grid": (3, 3), "min_knot_samples": 20, "seed": 2}
    serial = HMEReconstructor(**kw).fit(cal.pairs)
    parallel = HMEReconstructor(**kw).fit(cal.pairs, map_fn=process_map(2))
    _same_networks(serial.layer1 + serial.layer2, parallel.layer1 + parallel.layer2)
    p1, p2 = cal.pairs[0].p1, cal.pairs[0].p2
    assert np.array_equal(serial.reconstruct(p1, p2), parallel.reconstruct(p1, p2),
                          equal_nan=True)


def test_a_map_that_loses_jobs_is_an_error(arm):
    P, Q = arm
    jobs = [(P[:50, :2], Q[:50], {"n_centres": 5, "seed": 0})] * 2
    with pytest.raises(RuntimeError, match="1 networks for 2 jobs"):
        fit_networks(jobs, lambda f, items: serial_map(f, items[:1]))
    with pytest.raises(ValueError, match="workers must be at least 1"):
        process_map(0)


_BLAS_THREADS = """
from threadpoolctl import threadpool_info
from kiel_drake.learning.parallel import process_map

def blas_threads(_):
    return max(i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas")

print(blas_threads(0), *process_map(2)(blas_threads, [0, 1]))
"""


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: BLAS has one thread anyway")
def test_process_map_workers_run_blas_on_one_thread():
    # a fresh interpreter without the suite's OPENBLAS_NUM_THREADS=1 (tests/conftest.py)
    env = {k: v for k, v in os.environ.items()
           if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "GOTO_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", _BLAS_THREADS], env=env, capture_output=True,
                         text=True, timeout=120, check=True).stdout.split()
    parent, *workers = (int(n) for n in out)
    assert parent > 1 and workers == [1, 1]
