"""Benchmark of the gripper tracking of §3.3 on synthetic images with exact ground truth.

The images come from :func:`kiel_drake.vision.gripper_tracker.draw_synthetic_gripper`
(two bright finger faces on a darker body over a textured background, 8×8 area-sampled
anti-aliasing, Gaussian noise), so the true reference point is known exactly.

:func:`run` measures

* the reference-point error of :func:`~kiel_drake.vision.gripper_tracker.reference_point`
  on patches at rotations covering 0–360° and random openings — plain, oblique (squashed
  to 75 % along v), with a grasped object (grasped heuristic), and with strong noise;
* the wall time per patch;
* stereo tracking at 512×512: two :class:`~kiel_drake.vision.gripper_tracker.GripperTracker`
  (left and right camera, different motions) over a sequence in which the gripper moves a
  few pixels and turns a little per frame: stereo pairs per second (time of the two
  ``update`` calls only; the report's target is ≥ 20), tracking error, found fraction, and
  whether removing the gripper is reported as lost.

All figures are measured when :func:`run` is called; nothing is hard-coded.
"""

from __future__ import annotations

import math
import time

import numpy as np

from kiel_drake.vision.gripper_tracker import (
    GripperTracker,
    draw_synthetic_gripper,
    reference_point,
)

__all__ = ["run", "print_rows"]


def _row(metric: str, value: float | int | bool, unit: str, note: str = "") -> dict:
    return {"metric": metric, "value": value, "unit": unit, "note": note}


def _patch_errors(
    n: int, rng: np.random.Generator, grasped: bool = False, **kw: object
) -> tuple[np.ndarray, int, list[float]]:
    errs, times, found = [], [], 0
    for k in range(n):
        angle = 2 * math.pi * (k + rng.uniform()) / n
        opening = rng.uniform(6.0, 40.0)
        centre = (47.5 + rng.uniform(-3, 3), 47.5 + rng.uniform(-3, 3))
        img, true = draw_synthetic_gripper((96, 96), centre, angle, opening, rng=rng, **kw)
        t0 = time.perf_counter()
        res = reference_point(img, grasped=grasped)
        times.append(time.perf_counter() - t0)
        if res.found:
            found += 1
            errs.append(float(np.linalg.norm(res.point - true)))
    return np.array(errs), found, times


def _sequence(
    size: int, n: int, start: np.ndarray, step: np.ndarray, angle0: float, turn: float,
    opening: float, rng: np.random.Generator,
) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    background, _ = draw_synthetic_gripper((size, size), (-1e4, -1e4), 0.0, 20.0, noise=0.0,
                                           texture=12.0, rng=rng)
    frames, truth = [], []
    p, angle = start.astype(float), angle0
    for _ in range(n):
        img, tp = draw_synthetic_gripper((size, size), p, angle, opening, background=background,
                                         rng=rng)
        frames.append(img)
        truth.append(tp)
        p = p + step
        angle += turn
    return frames, truth, background


def run(
    n_patches: int = 72, n_frames: int = 60, size: int = 512, patch_size: int = 65,
    seed: int = 0,
) -> list[dict]:
    """Measure reference-point accuracy and stereo tracking speed (§3.3).

    Parameters
    ----------
    n_patches : int
        Patches per reference-point variant.
    n_frames : int
        Frames of the stereo sequence.
    size : int
        Image size (size × size) of the sequence.
    patch_size : int
        Tracker patch (template) size.
    seed : int
        Random seed of the synthetic data.

    Returns
    -------
    list of dict
        Rows ``{"metric", "value", "unit", "note"}``.
    """
    if n_patches < 1 or n_frames < 3 or size < 2 * patch_size:
        raise ValueError(
            f"need n_patches >= 1, n_frames >= 3, size >= 2*patch_size; got {n_patches}, "
            f"{n_frames}, {size}, {patch_size}"
        )
    rng = np.random.default_rng(seed)
    rows: list[dict] = []
    variants = [
        ("plain", {}, False),
        ("oblique (squash 0.75)", {"squash": 0.75}, False),
        ("grasped object", {"object_grey": 165.0}, True),
        ("noise 6, texture 15", {"noise": 6.0, "texture": 15.0}, False),
    ]
    all_times: list[float] = []
    for name, kw, grasped in variants:
        errs, found, times = _patch_errors(n_patches, rng, grasped=grasped, **kw)
        all_times += times
        note = f"96x96 patches, 0-360 deg, opening 6-40 px, found {found}/{n_patches}"
        if errs.size:
            rows.append(_row(f"ref point error mean [{name}]", float(errs.mean()), "px", note))
            rows.append(_row(f"ref point error p95 [{name}]", float(np.percentile(errs, 95)),
                             "px"))
            rows.append(_row(f"ref point error max [{name}]", float(errs.max()), "px"))
        else:
            rows.append(_row(f"ref point error mean [{name}]", float("nan"), "px", note))
    rows.append(_row("reference_point time (median)", 1e3 * float(np.median(all_times)), "ms",
                     "one 96x96 patch"))

    # ---- stereo tracking at size × size
    centre = np.array([size * 0.3, size * 0.35])
    left, truth_l, bg_l = _sequence(size, n_frames, centre, np.array([4.0, 2.5]), 0.3, 0.02,
                                    24.0, rng)
    right, truth_r, _ = _sequence(size, n_frames, centre + [40.0, -10.0],
                                  np.array([3.0, 3.5]), 0.5, 0.025, 20.0, rng)
    trackers = [
        GripperTracker.from_image(left[0], truth_l[0], patch_size=patch_size),
        GripperTracker.from_image(right[0], truth_r[0], patch_size=patch_size),
    ]
    errs_l, errs_r, found = [], [], 0
    t0 = time.perf_counter()
    for k in range(1, n_frames):
        res_l = trackers[0].update(left[k])
        res_r = trackers[1].update(right[k])
        errs_l.append(np.linalg.norm(res_l.point - truth_l[k]))
        errs_r.append(np.linalg.norm(res_r.point - truth_r[k]))
        found += int(res_l.found and res_r.found)
    elapsed = time.perf_counter() - t0
    pairs = n_frames - 1
    note = f"{size}x{size}, patch {patch_size}, {pairs} pairs, 3-5 px and ~1.3 deg per frame"
    rows.append(_row("stereo tracking rate", pairs / elapsed, "pairs/s", note + "; target >= 20"))
    rows.append(_row("tracking error mean (left)", float(np.mean(errs_l)), "px"))
    rows.append(_row("tracking error mean (right)", float(np.mean(errs_r)), "px"))
    rows.append(_row("tracking error max (both)", float(max(np.max(errs_l), np.max(errs_r))),
                     "px"))
    rows.append(_row("pairs with both points found", found / pairs, "fraction"))
    t1 = time.perf_counter()
    gone = trackers[0].update(bg_l)
    lost_time = time.perf_counter() - t1
    rows.append(_row("gripper removed -> reported lost", bool(gone.lost), "bool",
                     f"score {gone.score:.2f}, full-image search {1e3 * lost_time:.1f} ms"))
    return rows


def print_rows(rows: list[dict]) -> None:
    """Print benchmark rows as an aligned table."""
    print(f"{'metric':46s} {'value':>10s} {'unit':9s} note")
    for r in rows:
        v = r["value"]
        vs = f"{v:10.3f}" if isinstance(v, float) else f"{v!s:>10s}"
        print(f"{r['metric']:46s} {vs} {r['unit']:9s} {r['note']}")


if __name__ == "__main__":  # pragma: no cover
    print_rows(run())
