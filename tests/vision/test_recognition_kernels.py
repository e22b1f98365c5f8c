"""The compiled rotation refinement (:mod:`kiel_drake.vision.recognition_kernels`) against
its numpy/SciPy twin (``recognition._refine_rotations_numpy``)."""

from __future__ import annotations

import numpy as np
import pytest

from kiel_drake.benchmarks.recognition import SHAPES, random_scene, render_scene
from kiel_drake.vision import recognition
from kiel_drake.vision.contours import extract_objects
from kiel_drake.vision.recognition import ModelLibrary, model_from_object, recognise

ITER, MAX_POINTS, TOL = (recognition._REFINE_ITERATIONS, recognition._REFINE_MAX_POINTS,
                         recognition._REFINE_TOLERANCE)


def wrap(a):
    return np.mod(np.asarray(a) + np.pi, 2 * np.pi) - np.pi


def kernels():
    k = recognition._compiled()
    assert k is not None  # numba is a dependency: the fast path runs
    return k


def run_kernel(jobs, iterations=ITER, max_points=MAX_POINTS, tol=TOL):
    """The kernel's rotations (wrapped) and iteration counts, called as the wrapper does."""
    a = [j[0][recognition._subsample(j[0].shape[0], max_points)]
         if j[0].shape[0] > max_points else j[0] for j in jobs]
    b = [j[1] for j in jobs]
    zero = np.zeros((len(jobs), 2))
    phi, steps = kernels().refine_rotations(
        np.concatenate(a), np.r_[0, np.cumsum([x.shape[0] for x in a])].astype(np.int64),
        zero, np.array([j[2] for j in jobs], float), np.concatenate(b),
        np.r_[0, np.cumsum([x.shape[0] for x in b])].astype(np.int64), zero,
        np.array([j[3] for j in jobs], float), iterations, tol)
    return wrap(phi), steps


def star(rng, n_points, radius, harmonics):
    """A random star-shaped closed curve ``(u, v)`` about the origin, counter-clockwise on
    screen, and its radius function."""
    amp = rng.uniform(0.0, 0.12, harmonics) * radius
    phase = rng.uniform(0.0, 2 * np.pi, harmonics)

    def r(theta):
        k = np.arange(2, harmonics + 2)[:, None]
        return radius + (amp[:, None] * np.cos(k * theta + phase[:, None])).sum(axis=0)

    def points(n, offset):
        theta = offset + np.arange(n) * 2 * np.pi / n
        rr = r(theta)
        return np.column_stack((rr * np.cos(theta), -rr * np.sin(theta)))

    return points(n_points, 0.0), points


def random_pairs(seed, n_pairs):
    """Pairs (model points, object points, scale, initial rotation) and the true rotations:
    the object is the model's curve resampled, rotated by the truth, scaled, with noise."""
    rng = np.random.default_rng(seed)
    jobs, truths = [], []
    for _ in range(n_pairs):
        radius = rng.uniform(20.0, 80.0)
        n_model = int(rng.integers(60, 700))  # some above max_points: subsampled
        model, points = star(rng, n_model, radius, int(rng.integers(1, 6)))
        truth = rng.uniform(-np.pi, np.pi)
        scale = rng.uniform(0.8, 1.25)
        obj = points(int(rng.integers(80, 600)), rng.uniform(0, 1)) * scale
        c, s = np.cos(truth), np.sin(truth)
        obj = obj @ np.array([[c, s], [-s, c]]).T  # counter-clockwise on screen
        obj += rng.normal(0.0, 0.05, obj.shape)
        start = truth + rng.choice([-1, 1]) * rng.uniform(0.0, 0.5)  # some hit the cap
        jobs.append((model, obj, scale, float(start)))
        truths.append(truth)
    return jobs, np.array(truths)


@pytest.mark.parametrize("seed", range(6))
def test_kernel_equals_the_numpy_version_on_random_boundaries(seed):
    jobs, truths = random_pairs(seed, 8)
    for iterations in (1, 2, 3, ITER):  # every iteration, not only the converged result
        slow = recognition._refine_rotations_numpy(jobs, iterations, MAX_POINTS, TOL)
        fast = recognition._refine_rotations(jobs, iterations, MAX_POINTS, TOL)
        assert len(fast) == len(slow) == len(jobs)
        assert np.abs(wrap(np.subtract(fast, slow))).max() < 1e-9
        start = np.array([j[3] for j in jobs])
        # one iteration moves every pair (at most 0.05 rad): the kernel does iterate
        moved = np.abs(wrap(np.subtract(fast, start)))
        assert (moved > 1e-6).all() and (moved <= 0.05 * iterations + 1e-12).all()
    _, steps = run_kernel(jobs)
    assert len(set(steps.tolist())) > 1  # the pairs stop at different iterations
    before = np.abs(wrap(np.array([j[3] for j in jobs]) - truths))
    after = np.abs(wrap(np.array(fast) - truths))
    near = before < 0.3
    assert near.any() and (after[near] < before[near]).all()  # towards the truth
    assert np.median(after[near]) < 0.1 * np.median(before[near])


def test_pairs_stop_by_themselves():
    jobs, _ = random_pairs(7, 6)
    _, steps = run_kernel(jobs)
    assert steps.max() == ITER and steps.min() < ITER  # the cap and the tolerance
    alone = [run_kernel([job]) for job in jobs]
    together, _ = run_kernel(jobs)
    np.testing.assert_array_equal(together, [a[0][0] for a in alone])
    np.testing.assert_array_equal(steps, [a[1][0] for a in alone])
    slow = recognition._refine_rotations_numpy(jobs, ITER, MAX_POINTS, TOL)
    assert np.abs(wrap(together - slow)).max() < 1e-9


def test_pair_without_gradient_keeps_its_rotation():
    """den ≤ 0 (every model point at the centre): the pair stops, unchanged, while the
    others go on."""
    jobs, _ = random_pairs(8, 3)
    flat = (np.zeros((5, 2)), jobs[0][1], 1.0, 0.7)
    jobs = [jobs[0], flat, jobs[1], flat, jobs[2]]
    phi, steps = run_kernel(jobs)
    assert phi[1] == phi[3] == pytest.approx(0.7, abs=1e-15)
    assert steps[1] == steps[3] == 1 and steps[[0, 2, 4]].min() >= 1
    slow = recognition._refine_rotations_numpy(jobs, ITER, MAX_POINTS, TOL)
    assert np.abs(wrap(phi - slow)).max() < 1e-9
    assert slow[1] == pytest.approx(0.7, abs=1e-15)
    assert abs(wrap(phi[0] - jobs[0][3])) > 1e-6


def scenes(seed_models, seed_objects):
    names = list(SHAPES) + ["screw_nut"]
    img_m = render_scene(random_scene(np.random.default_rng(seed_models), names),
                         rng=np.random.default_rng(seed_models))
    img_o = render_scene(random_scene(np.random.default_rng(seed_objects), names),
                         rng=np.random.default_rng(seed_objects))
    lib = ModelLibrary()
    for k, o in enumerate(o for o in extract_objects(img_m) if o.whole):
        lib.add(model_from_object(f"model_{k}", o), warn=False)
    return extract_objects(img_o), lib


@pytest.mark.parametrize("seeds", [(3, 4), (5, 6), (1, 1)])
def test_kernel_equals_the_numpy_version_on_rendered_scenes(seeds):
    objs, lib = scenes(*seeds)
    plain = recognise(objs, lib, refine_pose=False)
    jobs = []
    for r in plain:
        if r.accepted:
            m = lib[r.model]
            jobs.append((m.boundary - m.centroid, r.object.boundary - r.centroid, r.scale,
                         r.rotation))
    assert len(jobs) >= 5
    slow = recognition._refine_rotations_numpy(jobs, ITER, MAX_POINTS, TOL)
    fast = recognition._refine_rotations(jobs, ITER, MAX_POINTS, TOL)
    assert np.abs(wrap(np.subtract(fast, slow))).max() < 1e-9
    refined = [r for r in recognise(objs, lib) if r.accepted]
    assert [r.rotation for r in refined] == fast
    if seeds[0] != seeds[1]:  # other poses: the refinement iterates
        _, steps = run_kernel(jobs)
        assert steps.max() > 1
        assert max(abs(wrap(f - j[3])) for f, j in zip(fast, jobs, strict=True)) > 1e-4


def test_recognise_without_numba_is_the_same(monkeypatch):
    objs, lib = scenes(3, 4)
    fast = recognise(objs, lib)
    monkeypatch.setattr(recognition, "_compiled", lambda: None)
    slow = recognise(objs, lib)
    assert [r.model for r in fast] == [r.model for r in slow]
    assert [r.distance for r in fast] == [r.distance for r in slow]
    rot = np.array([r.rotation for r in fast]) - np.array([r.rotation for r in slow])
    assert np.abs(wrap(rot)).max() < 1e-9


@pytest.mark.parametrize("seed", range(4))
def test_grid_search_finds_the_exact_nearest_point(seed):
    """The nearest point (lowest index on ties) of queries near, inside and far outside the
    boundary, including exact ties on an integer lattice."""
    k = kernels()
    rng = np.random.default_rng(seed)
    if seed % 2:  # integer points (with repeats), half-integer queries: ties everywhere
        pts = rng.integers(-20, 20, (300, 2)).astype(float)
        q = rng.integers(-60, 60, (3000, 2)) * 0.5
    else:
        _, points = star(rng, 10, 30.0, 4)
        pts = points(400, 0.3)
        q = np.concatenate((points(1000, 0.1) + rng.normal(0, 2.0, (1000, 2)),
                            rng.uniform(-500, 500, (500, 2)), rng.normal(0, 10, (500, 2))))
    lo = 7  # the grid covers a slice of a longer array
    bx = np.concatenate((np.full(lo, 1e6), pts[:, 0], np.full(3, -1e6)))
    by = np.concatenate((np.full(lo, 1e6), pts[:, 1], np.full(3, -1e6)))
    hi = lo + pts.shape[0]
    perimeter = float(np.hypot(*np.diff(pts, axis=0).T).sum())
    grid = k._build_grid(bx, by, lo, hi, perimeter)
    n_ties = 0
    for qx, qy in q:
        d2 = (qx - pts[:, 0]) ** 2 + (qy - pts[:, 1]) ** 2
        expected = lo + int(d2.argmin())  # the first of the nearest
        n_ties += int((d2 == d2.min()).sum() > 1)
        assert k._nearest(qx, qy, bx, by, *grid) == expected
    if seed % 2:
        assert n_ties > 100


def test_wraps_equal_numpy_mod():
    """recognition._wrap and turning._wrap_angle, in Python floats, are the numpy versions
    they replace, bit for bit."""
    from kiel_drake.vision import turning

    rng = np.random.default_rng(0)
    x = np.concatenate((rng.uniform(-20, 20, 2000), np.arange(-6, 7) * np.pi,
                        [0.0, -0.0, np.pi, -np.pi, np.nextafter(np.pi, 0), 1e-300]))
    for v in x.tolist():
        w = float(np.mod(v + np.pi, 2.0 * np.pi) - np.pi)
        w = w + 2.0 * np.pi if w <= -np.pi else w
        assert recognition._wrap(v) == w
        assert turning._wrap_angle(v) == w
        assert -np.pi < recognition._wrap(v) <= np.pi
