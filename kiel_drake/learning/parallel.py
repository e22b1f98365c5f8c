"""Fitting independent networks in parallel, with the same result as one after another.

The report trained its networks on a four-processor workstation (chapter 4: "the learning
of the networks ... can be done in parallel"): the Z-slice networks of the IK mixture
(§4.4) and the knot networks of the HME (§4.3) are independent least-squares fits. Here a
*map function* runs such fits: :func:`serial_map` in this process, :func:`process_map` on
local processes, or ``kiel_drake.evaluation.distributed.ray_map`` on Ray workers (local or
a cluster). Every job carries its own seed and is fitted by the same code, and the networks
travel as their exact arrays (:meth:`RBFNetwork.to_dict`), so the fitted model is
bit-identical whichever map ran it (tests/learning/test_parallel_training.py).

:func:`process_map`'s workers each run BLAS on one thread (``threadpoolctl``). Forked from a
process whose OpenBLAS had one thread per core, two workers' spinning BLAS threads took
each other's cores: on this 2-core machine the fridge-sized HME fit took 0.48-0.69 s on two
processes (0.21-0.29 s in one), the IK mixture's 0.23-0.50 s (0.05-0.07 s in one); with one
BLAS thread a worker 0.26-0.30 s and 0.14-0.16 s. At these sizes forking and shipping the
arrays still cost as much as the fits save.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any, TypeVar

import numpy as np

from kiel_drake.learning.rbf import RBFNetwork

__all__ = ["MapFunction", "FitJob", "serial_map", "process_map", "fit_networks"]

T = TypeVar("T")
R = TypeVar("R")

#: ``map_fn(function, items) -> [function(item) for item in items]``, results in order.
MapFunction = Callable[[Callable[[Any], Any], Sequence[Any]], list[Any]]

#: One independent fit: inputs (N, d), targets (N,) or (N, k), :meth:`RBFNetwork.fit` options.
FitJob = tuple[np.ndarray, np.ndarray, dict]


def serial_map(function: Callable[[T], R], items: Sequence[T]) -> list[R]:
    """The map of this process: ``[function(x) for x in items]``."""
    return [function(x) for x in items]


def process_map(workers: int) -> MapFunction:
    """A map over ``workers`` local processes (``workers`` ≥ 1; 1 means in this process)."""
    if int(workers) < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")

    def run(function: Callable[[T], R], items: Sequence[T]) -> list[R]:
        if int(workers) == 1 or len(items) < 2:
            return serial_map(function, items)
        chunk = max(1, len(items) // (4 * int(workers)))
        with ProcessPoolExecutor(max_workers=min(int(workers), len(items)),
                                 initializer=_one_blas_thread) as pool:
            return list(pool.map(function, items, chunksize=chunk))

    return run


def _one_blas_thread() -> None:
    """A pool worker's BLAS on one thread: the workers share the cores (module docstring)."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")


def fit_job(job: FitJob) -> dict:
    """Fit one network; its exact arrays (picklable, identical in any process)."""
    X, Y, kwargs = job
    return RBFNetwork.fit(X, Y, **kwargs).to_dict()


def fit_networks(jobs: Sequence[FitJob], map_fn: MapFunction | None = None) -> list[RBFNetwork]:
    """Fit independent networks with ``map_fn`` (default :func:`serial_map`), in job order."""
    dicts = (map_fn or serial_map)(fit_job, list(jobs))
    if len(dicts) != len(jobs):
        raise RuntimeError(f"the map returned {len(dicts)} networks for {len(jobs)} jobs")
    return [RBFNetwork.from_dict(d) for d in dicts]
