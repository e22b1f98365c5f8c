"""Object models, the object metric (eq. 6) and recognition (report §1.4.3)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from kiel_drake.benchmarks import recognition as bench
from kiel_drake.benchmarks.recognition import GroundTruth, render_scene
from kiel_drake.store import StoreError, save
from kiel_drake.vision.contours import FlatObject, extract_objects
from kiel_drake.vision.recognition import (
    DEFAULT_THRESHOLD,
    ModelLibrary,
    ObjectModel,
    ResolutionWarning,
    area_term,
    model_from_object,
    object_distance,
    recognise,
    refine_rotation,
)
from kiel_drake.vision.shapes import MODEL_NAMES, SYMMETRY_ORDER
from kiel_drake.vision.turning import turning_distance


def angle_error(a: float, b: float, order: int = 1) -> float:
    period = 2 * np.pi / order
    return abs(float(np.mod(a - b + period / 2, period) - period / 2))


@pytest.fixture(scope="module")
def library() -> ModelLibrary:
    rng = np.random.default_rng(11)
    lib = ModelLibrary()
    for name in MODEL_NAMES:
        img = render_scene([GroundTruth(name, (256.0, 256.0), 0.0)], rng=rng)
        (obj,) = extract_objects(img)
        lib.add(model_from_object(name, obj))
    return lib


def scene(truths, seed=0):
    img = render_scene(truths, rng=np.random.default_rng(seed))
    return extract_objects(img)


def match(objs, truth):
    d = [np.hypot(*(o.centroid - truth.centroid)) for o in objs]
    return int(np.argmin(d))


def test_models_and_distractors_in_a_scene(library):
    truths = [
        GroundTruth("triangle_block", (110.0, 100.0), 2.2, 1.1),
        GroundTruth("arch", (370.0, 110.0), -0.7, 0.9),
        GroundTruth("screw_spanner", (250.0, 260.0), 0.35, 1.0),
        GroundTruth("screw_nut", (90.0, 420.0), 1.3, 1.12),
        GroundTruth("half_circle_block", (410.0, 410.0), -2.9, 0.86),
        GroundTruth("mirrored_triangle", (250.0, 420.0), 0.5, 1.0),
        GroundTruth("disc_distractor", (90.0, 250.0), 0.0, 1.0),
        GroundTruth("l_bracket", (420.0, 270.0), 1.0, 0.9),
    ]
    objs = scene(truths, seed=1)
    recs = recognise(objs, library)
    assert len(recs) == len(objs) == len(truths)
    for t in truths:
        r = recs[match(objs, t)]
        if t.name in library:
            assert r.model == t.name and r.accepted
            assert r.distance <= DEFAULT_THRESHOLD
            order = SYMMETRY_ORDER[t.name]
            assert np.degrees(angle_error(r.rotation, t.rotation, order)) < 0.5
            assert np.hypot(*(r.centroid - t.centroid)) < 0.5
            assert r.scale == pytest.approx(t.scale, rel=0.02)
            assert -np.pi < r.rotation <= np.pi
            # the pose maps the model's boundary onto the object's
            mapped = r.model_to_image(library[t.name].boundary[::5])
            gaps = np.min(np.linalg.norm(mapped[:, None] - r.object.boundary[None], axis=2),
                          axis=1)
            assert np.max(gaps) < 1.0
        else:
            assert r.model is None and not r.accepted
            assert r.distance > DEFAULT_THRESHOLD


def test_mirror_image_rejected_although_circularity_equal(library):
    truths = [GroundTruth("mirrored_triangle", (256.0, 256.0), 0.8, 1.0)]
    (obj,) = scene(truths, seed=2)
    tri = library["triangle_block"]
    assert obj.normalised_area == pytest.approx(tri.normalised_area, rel=0.05)
    (r,) = recognise([obj], library)
    assert r.model is None
    assert object_distance(tri, obj) > 0.3


@pytest.mark.parametrize("scale", [0.8, 1.2])
def test_scale_of_20_percent_is_still_recognised(library, scale):
    truths = [GroundTruth("arch", (256.0, 256.0), 1.0, scale),
              GroundTruth("triangle_block", (120.0, 420.0), -1.0, scale)]
    objs = scene(truths, seed=3)
    recs = recognise(objs, library)
    for t in truths:
        r = recs[match(objs, t)]
        assert r.model == t.name
        assert r.scale == pytest.approx(scale, rel=0.02)


def test_scale_invariant_drops_the_area_term(library):
    objs = scene([GroundTruth("arch", (256.0, 256.0), 0.3, 1.4)], seed=4)
    (r_area,) = recognise(objs, library, omega=1.0)
    (r_shape,) = recognise(objs, library, omega=1.0, scale_invariant=True)
    assert r_area.model is None  # 40 % larger: eq. 6 with a heavy ω rejects
    assert r_shape.model == "arch"
    assert r_shape.distance == pytest.approx(r_shape.shape_distance)


def test_empty_library_and_empty_scene(library):
    objs = scene([GroundTruth("arch", (256.0, 256.0), 0.3)], seed=5)
    recs = recognise(objs, ModelLibrary())
    assert len(recs) == 1 and recs[0].model is None and recs[0].candidate is None
    assert recs[0].distance == np.inf
    with pytest.raises(ValueError, match="no candidate"):
        recs[0].model_to_image(np.zeros((3, 2)))
    assert recognise([], library) == []
    assert recognise(objs, [])[0].model is None


def test_circularity_preselection(library):
    objs = scene([GroundTruth("screw_nut", (256.0, 256.0), 0.3)], seed=6)
    (r,) = recognise(objs, library, circularity_tolerance=1e-6)
    assert r.candidate is None and r.model is None
    (r,) = recognise(objs, library, circularity_tolerance=float("inf"))
    assert r.model == "screw_nut"


def test_partial_objects_skipped_unless_asked(library):
    truths = [GroundTruth("arch", (30.0, 256.0), 0.0, 1.0)]  # cut by the left border
    objs = scene(truths, seed=7)
    assert not objs[0].whole
    assert recognise(objs, library)[0].candidate is None
    r = recognise(objs, library, skip_partial=False)[0]
    assert r.candidate is not None


def test_object_distance_eq6(library):
    arch, tri = library["arch"], library["triangle_block"]
    assert object_distance(arch, arch) == pytest.approx(0.0, abs=1e-9)
    d2 = object_distance(arch, tri, omega=0.0)
    r = arch.area / tri.area
    expected = np.hypot(d2, 0.5 * (abs(r - 1) + abs(1 / r - 1)))
    assert object_distance(arch, tri, omega=0.5) == pytest.approx(expected)
    assert object_distance(arch, tri) == pytest.approx(object_distance(tri, arch))
    assert area_term(2.0, 1.0, 1.0) == pytest.approx(1.5)
    assert area_term(1.0, 1.0, 3.0) == 0.0


def test_bad_arguments(library):
    objs = scene([GroundTruth("arch", (256.0, 256.0), 0.3)], seed=8)
    with pytest.raises(TypeError, match="FlatObject"):
        recognise(objs[0], library)
    with pytest.raises(TypeError, match="objects"):
        recognise(["not an object"], library)
    with pytest.raises(TypeError, match="library"):
        recognise(objs, [1, 2])
    with pytest.raises(ValueError, match="threshold"):
        recognise(objs, library, threshold=-1.0)
    with pytest.raises(ValueError, match="omega"):
        recognise(objs, library, omega=float("nan"))
    with pytest.raises(TypeError, match="name"):
        model_from_object("", objs[0])
    with pytest.raises(TypeError, match="FlatObject"):
        model_from_object("x", "y")
    with pytest.raises(ValueError, match="area_1"):
        area_term(0.0, 1.0, 1.0)
    with pytest.raises(ValueError):
        refine_rotation(np.zeros((2, 2)), np.zeros((5, 2)), 1.0, 0.0)


def test_model_needs_whole_object_and_valid_polygon():
    cut = scene([GroundTruth("arch", (30.0, 256.0), 0.0, 1.0)], seed=9)[0]
    with pytest.raises(ValueError, match="border"):
        model_from_object("arch", cut)
    bad = FlatObject(
        polygon=np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]), area=1.0, length=3.0,
        normalised_area=0.1, centroid=np.zeros(2), whole=True,
        contour=np.zeros((3, 2), np.int64), boundary=np.zeros((3, 2)),
    )
    with pytest.raises(ValueError, match="unusable contour"):
        model_from_object("line", bad)
    (r,) = recognise([bad], ModelLibrary())
    assert r.model is None


def test_library_save_load_roundtrip(library, tmp_path):
    path = tmp_path / "models.json"
    library.save(path)
    loaded = ModelLibrary.load(path)
    assert loaded.names == library.names
    for a in library:
        b = loaded[a.name]
        assert isinstance(b, ObjectModel)
        np.testing.assert_allclose(b.turning.breakpoints, a.turning.breakpoints)
        np.testing.assert_allclose(b.turning.angles, a.turning.angles)
        assert b.area == pytest.approx(a.area)
        np.testing.assert_allclose(b.centroid, a.centroid)
    objs = scene([GroundTruth("screw_spanner", (256.0, 256.0), 2.0, 0.9)], seed=10)
    (r1,), (r2,) = recognise(objs, library), recognise(objs, loaded)
    assert r1.model == r2.model == "screw_spanner"
    assert r1.rotation == pytest.approx(r2.rotation, abs=1e-12)


def test_library_errors(library, tmp_path):
    with pytest.raises(ValueError, match="already"):
        library.add(library["arch"])
    with pytest.raises(KeyError, match="no model"):
        library["nothing"]
    with pytest.raises(TypeError):
        ModelLibrary([1])
    other = tmp_path / "other.json"
    save(other, "relations", {"x": 1})
    with pytest.raises(StoreError, match="model_library"):
        ModelLibrary.load(other)
    broken = tmp_path / "broken.json"
    save(broken, "model_library", {"models": [{"name": "a"}]})
    with pytest.raises(StoreError, match=r"broken.json: field 'models\[0\].polygon': missing"):
        ModelLibrary.load(broken)
    with pytest.raises(StoreError):
        ModelLibrary.load(tmp_path / "missing.json")


def test_benchmark_core_runs_on_a_tiny_set():
    images, model_images = bench.synthetic_benchmark(n_scenes=1, seed=3)
    rows = bench.run(images=images, model_images=model_images, speed=False)
    by = {(r["metric"], r["method"]): r["value"] for r in rows}
    n_models = sum(t.name in MODEL_NAMES for _, truths in images for t in truths)
    assert by[("model instances", "-")] == n_models >= 3
    assert by[("correct model", "turning d_O (defaults)")] == 100.0
    assert by[("false accepts", "turning d_O (defaults)")] == 0
    # one rotation row per model seen, their instances adding up to the models recognised
    per_model = [r for r in rows if r["metric"].startswith("rotation error mean, ")]
    assert per_model and {r["metric"][len("rotation error mean, "):] for r in per_model} <= set(
        MODEL_NAMES)
    assert sum(int(r["note"].split("; ")[1].split()[0]) for r in per_model) == n_models
    overall = next(r for r in rows if r["metric"] == "rotation error mean")
    assert max(float(r["note"].split()[1].rstrip(";")) for r in per_model) == pytest.approx(
        float(overall["note"].split()[1]), abs=1e-3)
    with pytest.raises(ValueError, match="model_images"):
        bench.run(images=images)
    # ground truth may also be given as plain tuples
    plain = [(img, [(t.name, t.centroid, t.rotation) for t in truths]) for img, truths in images]
    rows2 = bench.run(images=plain, model_images=model_images, speed=False)
    assert rows2[3]["value"] == rows[3]["value"]


# ------------------------------------------------------- pruned search, ties, tolerance
def exhaustive(obj, models, omega, tol, scale_invariant):
    """Best (d_O, name) over every model passing the circularity test, in library order."""
    best = None
    for m in models:
        if abs(obj.normalised_area - m.normalised_area) > tol * m.normalised_area:
            continue
        d2 = turning_distance(m.turning, obj.plane_polygon).distance
        size = 0.0 if scale_invariant else area_term(m.area, obj.area, omega)
        d = float(np.hypot(d2, size))
        if best is None or d < best[0]:
            best = (d, m.name)
    return best


def test_skipping_by_lower_bound_gives_the_exhaustive_result(library, monkeypatch):
    import kiel_drake.vision.recognition as recognition

    calls = []

    def counted(a, b):
        calls.append(1)
        return turning_distance(a, b)

    monkeypatch.setattr(recognition, "turning_distance", counted)
    rng = np.random.default_rng(21)
    models = list(library)
    for name in MODEL_NAMES:  # the same outlines at other sizes and poses: close rivals
        for k, sc in enumerate((0.8, 1.25)):
            img = render_scene([GroundTruth(name, (256.0, 256.0), 0.7 * k - 0.3, sc)], rng=rng)
            (o,) = extract_objects(img)
            models.append(model_from_object(f"{name}_{k}", o))
    with pytest.warns(ResolutionWarning, match="cannot be told apart"):  # 20 % size steps
        lib = ModelLibrary(models)
    truths = [
        GroundTruth("triangle_block", (110.0, 100.0), 2.2, 1.1),
        GroundTruth("arch", (370.0, 110.0), -0.7, 0.9),
        GroundTruth("screw_spanner", (250.0, 260.0), 0.35, 1.0),
        GroundTruth("screw_nut", (90.0, 420.0), 1.3, 1.12),
        GroundTruth("half_circle_block", (410.0, 410.0), -2.9, 0.86),
        GroundTruth("mirrored_triangle", (250.0, 420.0), 0.5, 1.0),
        GroundTruth("disc_distractor", (90.0, 250.0), 0.0, 1.0),
        GroundTruth("l_bracket", (420.0, 270.0), 1.0, 0.9),
    ]
    objs = scene(truths, seed=22)
    for omega, tol, si in ((0.1, 0.2, False), (1.0, float("inf"), False), (0.1, 0.5, True)):
        calls.clear()
        recs = recognise(objs, lib, omega=omega, circularity_tolerance=tol, scale_invariant=si)
        compared = len(calls)
        for o, r in zip(objs, recs, strict=True):
            ref = exhaustive(o, lib, omega, tol, si)
            assert r.candidate == ref[1]
            assert r.distance == pytest.approx(ref[0], abs=1e-12)
        preselected = sum(
            abs(o.normalised_area - m.normalised_area) <= tol * m.normalised_area
            for o in objs for m in lib
        )
        assert compared < preselected  # models were skipped


def test_equal_models_first_in_library_order_wins(library):
    arch = library["arch"]
    twin = dataclasses.replace(arch, name="arch_twin")
    objs = scene([GroundTruth("arch", (256.0, 256.0), 0.4, 1.05)], seed=23)
    with pytest.warns(ResolutionWarning, match="'arch_twin' and 'arch' cannot be told apart"):
        first = ModelLibrary([arch, twin, library["triangle_block"]])
    (r,) = recognise(objs, first, threshold=DEFAULT_THRESHOLD)
    assert r.model == "arch"
    with pytest.warns(ResolutionWarning):
        second = ModelLibrary([library["triangle_block"], twin, arch])
    (r,) = recognise(objs, second, threshold=DEFAULT_THRESHOLD)
    assert r.model == "arch_twin"
    # with the per-model acceptance two equal models refuse what they cannot tell apart
    (r,) = recognise(objs, second)
    assert r.model is None and r.candidate == "arch_twin"
    assert second.threshold("arch") == second.threshold("arch_twin") == 0.0
    assert r.refusal == "d_O above its acceptance 0.000"


def test_rotation_refinement_tolerance(library):
    objs = scene([GroundTruth("screw_spanner", (256.0, 256.0), 1.1, 0.95)], seed=24)
    (r,) = recognise(objs, library, refine_pose=False)
    m = library["screw_spanner"]
    args = (m.boundary - m.centroid, r.object.boundary - r.centroid, r.scale, r.rotation)
    tight = refine_rotation(*args, tolerance=1e-10, iterations=50)
    default = refine_rotation(*args)
    assert abs(default - tight) < np.radians(0.02)
    assert angle_error(tight, 1.1) < np.radians(0.2)
    with pytest.raises(ValueError, match="tolerance"):
        refine_rotation(*args, tolerance=0.0)
    bad = args[1].copy()
    bad[3, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        refine_rotation(args[0], bad, args[2], args[3])


def test_gap_threshold_is_midway_between_accepted_and_rejected():
    rows = [(0.10, "a", "a", True), (0.20, "b", "b", True), (0.40, "a", "x", False),
            (0.50, "b", "y", False), (np.inf, None, "z", False)]
    assert bench.gap_threshold(rows) == pytest.approx((0.30, 0.20, 0.40))
    # a model instance nearest to a wrong model has to be rejected as well
    rows.append((0.36, "a", "b", True))
    assert bench.gap_threshold(rows) == pytest.approx((0.28, 0.20, 0.36))
    # overlapping classes: the middle of the largest gap inside the overlap
    over = [(0.1, "a", "a", True), (0.45, "a", "a", True), (0.2, "a", "x", False),
            (0.25, "a", "x", False), (0.4, "a", "x", False)]
    assert bench.gap_threshold(over)[0] == pytest.approx(0.325)
    assert np.isnan(bench.gap_threshold(rows[:2])[0])


def test_default_threshold_separates_the_synthetic_benchmark():
    images, model_images = bench.synthetic_benchmark(n_scenes=2, seed=5)
    rows = bench.run(images=images, model_images=model_images, speed=False)
    by = {(r["metric"], r["method"]): r["value"] for r in rows}
    assert by[("largest d_O, model instance", "turning d_O")] < DEFAULT_THRESHOLD
    assert by[("smallest d_O, distractor", "turning d_O")] > DEFAULT_THRESHOLD
    assert by[("threshold from the data", "turning d_O")] == pytest.approx(
        0.5 * (by[("largest d_O, model instance", "turning d_O")]
               + by[("smallest d_O, distractor", "turning d_O")])
    )


def test_rotations_refined_together_as_one_by_one(library):
    truths = [
        GroundTruth("triangle_block", (110.0, 100.0), 2.2, 1.1),
        GroundTruth("arch", (370.0, 110.0), -0.7, 0.9),
        GroundTruth("screw_spanner", (250.0, 260.0), 0.35, 1.0),
        GroundTruth("screw_nut", (90.0, 420.0), 1.3, 1.12),
        GroundTruth("half_circle_block", (410.0, 410.0), -2.9, 0.86),
    ]
    objs = scene(truths, seed=25)
    together = recognise(objs, library)
    plain = recognise(objs, library, refine_pose=False)
    for r, p in zip(together, plain, strict=True):
        assert r.accepted and r.turning_rotation == p.rotation
        m = library[r.model]
        alone = refine_rotation(m.boundary - m.centroid, r.object.boundary - r.centroid,
                                r.scale, p.rotation)
        assert r.rotation == pytest.approx(alone, abs=1e-12)


def test_chiral_set_of_the_benchmark_on_two_scenes():
    rows = bench.chiral_rows(n_scenes=2, seed=4)
    by = {(r["metric"], r["method"]): r["value"] for r in rows}
    assert by[("chiral set: model instances", "-")] >= 12
    assert by[("chiral set: distractor instances", "-")] >= 8
    assert by[("chiral set: false accepts", "per-model + negatives")] == 0
    assert by[("chiral set: correct model", "per-model + negatives")] >= 90.0
    assert by[("chiral set: false accepts", f"one threshold {DEFAULT_THRESHOLD}")] > 0
    for name in ("chiral_quad", "chiral_pentagon", "chiral_hexagon"):
        tau = by[(f"chiral set: acceptance {name}", "per-model")]
        assert 0.1 < tau < 0.34  # from their 0.24-0.34 to the mirror, less the spread
    exact = {k: turning_distance(bench.CHIRAL_SHAPES[k],
                                 bench.CHIRAL_SHAPES["mirrored_" + k.split("_", 1)[1]]).distance
             for k in ("chiral_quad", "chiral_pentagon", "chiral_hexagon")}
    assert all(0.2 <= d <= 0.35 for d in exact.values())
