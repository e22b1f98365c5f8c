"""Training in parallel (chapter 4): the IK mixture (§4.4) and the HME (§4.3) fitted serially
and on Ray workers, with the fitting time and whether the result equals the serial one.

The IK mixture is the fridge behaviour's (12,000 samples of the RX90's analytic kinematics,
16 Z slices of 60 centres); the HME is fitted on a synthetic calibration run of the
eye-in-hand camera (:func:`~kiel_drake.learning.calibration_sim.synthesise_calibration`, the
same data as ``bench rbf``). ``workers`` 1 is the serial fit in this process; more workers
run the independent network fits as Ray tasks on a local Ray with that many CPUs (its start
is timed separately: a cluster started once pays it once). The serial time is the faster
of two fits.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = ["run"]


def _same(a: list, b: list) -> bool:
    if len(a) != len(b):
        return False
    for na, nb in zip(a, b, strict=True):
        da, db = na.to_dict(), nb.to_dict()
        if da.keys() != db.keys() or not all(
                np.array_equal(np.asarray(da[k]), np.asarray(db[k])) for k in da):
            return False
    return True


def run(*, seed: int = 0, workers: Sequence[int] = (1, 2),
        log: Callable[[str], None] = print) -> list[dict[str, Any]]:
    """One row per (model, workers): networks, samples, fit seconds, speedup, identical."""
    from kiel_drake.behaviors.fridge.ik import ik_samples
    from kiel_drake.evaluation.distributed import ray_map, start_ray, stop_ray
    from kiel_drake.learning.calibration_sim import synthesise_calibration
    from kiel_drake.learning.hme import HMEReconstructor
    from kiel_drake.learning.ik_mixture import IKMixture

    log("sampling the RX90's kinematics and a calibration run ...")
    P, Q = ik_samples(12000, seed)
    cal = synthesise_calibration(seed=seed)

    def fit_ik(map_fn):
        return IKMixture.fit(P, Q, n_slices=16, n_centres=60, seed=seed, map_fn=map_fn).networks

    def fit_hme(map_fn):
        hme = HMEReconstructor(image_size=cal.image_size, seed=seed).fit(cal.pairs, map_fn=map_fn)
        return hme.layer1 + hme.layer2

    models = {"IK mixture (§4.4)": (fit_ik, len(P)),
              "HME reconstruction (§4.3)": (fit_hme, int(sum(len(p.p1) for p in cal.pairs)))}
    rows: list[dict[str, Any]] = []
    serial: dict[str, tuple[list, float]] = {}
    for name, (fit, n) in models.items():
        times = []
        for _ in range(2):  # the first fit also pays one-off costs (imports, caches)
            t0 = time.perf_counter()
            nets = fit(None)
            times.append(time.perf_counter() - t0)
        serial[name] = (nets, min(times))
        rows.append({"model": name, "workers": 1, "networks": len(nets), "samples": n,
                     "fit_s": round(serial[name][1], 2), "speedup": 1.0,
                     "identical_to_serial": True, "ray_start_s": 0.0})
        log(f"  {name}: serial {serial[name][1]:.1f} s")
    for k in workers:
        if k <= 1:
            continue
        t0 = time.perf_counter()
        started = start_ray(workers=int(k))
        start_s = time.perf_counter() - t0
        try:
            for name, (fit, n) in models.items():
                t0 = time.perf_counter()
                nets = fit(ray_map)
                secs = time.perf_counter() - t0
                rows.append({"model": name, "workers": int(k), "networks": len(nets),
                             "samples": n, "fit_s": round(secs, 2),
                             "speedup": round(serial[name][1] / secs, 2),
                             "identical_to_serial": _same(nets, serial[name][0]),
                             "ray_start_s": round(start_s, 2)})
                log(f"  {name}: {k} workers {secs:.1f} s")
        finally:
            if started:
                stop_ray()
    rows.sort(key=lambda r: (r["model"], r["workers"]))
    return rows
