"""Models and recognition from a user's own images; per-model acceptance and mirror images.

The images are drawn here (tests/drawn_parts.py: lighting gradient, blur, noise), not
rendered by the station.
"""

from __future__ import annotations

import warnings

import cv2
import numpy as np
import pytest
from drawn_parts import PENTAGON, RECTANGLE, TRIANGLE, draw_parts, place

from kiel_drake import store
from kiel_drake.vision.contours import FlatObject
from kiel_drake.vision.image_files import read_image
from kiel_drake.vision.image_recognition import (
    as_grey,
    draw_recognitions,
    figure_to_rgb,
    find_objects,
    model_figure,
    model_from_image,
    recognise_image,
    segment,
)
from kiel_drake.vision.recognition import (
    DEFAULT_THRESHOLD,
    ModelLibrary,
    ResolutionWarning,
    mirror_model,
    model_from_object,
    model_spread,
    recognise,
)
from kiel_drake.vision.shapes import polygon_area, polygon_centroid
from kiel_drake.vision.turning import turning_distance

SIZE = (480, 640)
SCALE = 1.6  # the pentagon about 140 px across


@pytest.fixture(scope="module")
def pentagon_image() -> np.ndarray:
    return draw_parts([place(PENTAGON, (320, 240), 0.3, SCALE)], size=SIZE)


@pytest.fixture(scope="module")
def pentagon(pentagon_image):
    return model_from_image("pentagon", pentagon_image)


@pytest.fixture(scope="module")
def library(pentagon) -> ModelLibrary:
    triangle = model_from_image(
        "triangle", draw_parts([place(TRIANGLE, (250, 200), -0.4, 1.5)], size=SIZE, seed=3))
    with warnings.catch_warnings():
        warnings.simplefilter("error", ResolutionWarning)  # these two are told apart
        return ModelLibrary([pentagon, triangle])


# ---------------------------------------------------------------- arrays in
def test_as_grey_accepts_grey_colour_and_other_dtypes():
    grey = np.arange(48, dtype=np.uint8).reshape(6, 8) * 5
    np.testing.assert_array_equal(as_grey(grey), grey)
    np.testing.assert_array_equal(as_grey(grey[:, :, None]), grey)
    rgb = np.dstack([grey, grey, grey])
    np.testing.assert_array_equal(as_grey(rgb), grey)
    red = np.zeros((4, 4, 3), np.uint8)
    red[..., 0] = 255
    assert as_grey(red)[0, 0] == round(0.299 * 255)  # RGB order, not OpenCV's BGR
    clear = np.zeros((4, 4, 4), np.uint8)  # fully transparent: composited over white
    assert (as_grey(clear) == 255).all()
    np.testing.assert_array_equal(as_grey(grey.astype(np.uint16) * 257), grey)
    np.testing.assert_array_equal(as_grey(grey / 255.0), grey)
    assert as_grey(grey > 100).max() == 255


@pytest.mark.parametrize("bad, error, match", [
    (np.zeros((0, 5), np.uint8), ValueError, "empty image"),
    (np.zeros((5, 5, 2), np.uint8), ValueError, "shape"),
    (np.zeros((2, 2), np.uint8), ValueError, "3 × 3"),
    (np.full((5, 5), 2.0), ValueError, r"\[0, 1\]"),
    (np.full((5, 5), np.nan), ValueError, "NaN"),
    (np.zeros((5, 5), np.int32), ValueError, "dtype"),
    ([[1, 2, 3]], TypeError, "numpy array"),
])
def test_as_grey_rejects_bad_images(bad, error, match):
    with pytest.raises(error, match=match):
        as_grey(bad)


def test_otsu_finds_a_dark_part_under_a_strong_lighting_gradient():
    polygon = place(TRIANGLE, (320, 240), 0.2, 1.2)
    image = draw_parts([polygon], size=SIZE, gradient=100.0, seed=4)
    # the table varies by 150 grey levels: Otsu's threshold of the raw image cuts it up
    blurred = cv2.GaussianBlur(image, (0, 0), 1.0)
    _, raw = cv2.threshold(blurred, 0, 255, cv2.THRESH_BINARY_INV + cv2.THRESH_OTSU)
    n_raw, labels = cv2.connectedComponents(raw)
    assert np.count_nonzero(raw) > 20 * 3978  # far more than the part
    seg = segment(image)
    assert seg.otsu and seg.polarity == "dark-on-light"
    (obj,) = seg.objects  # once the lighting is flattened
    assert obj.whole and len(obj.polygon) == 3
    assert obj.area == pytest.approx(0.5 * 85 * 65 * 1.2**2, rel=0.04)
    assert np.hypot(*(obj.centroid - polygon.mean(axis=0))) < 0.5  # triangle: vertex mean


def test_light_parts_on_a_dark_table_and_a_given_threshold():
    polygon = place(RECTANGLE, (300, 250), 0.5, 1.3)
    image = draw_parts([polygon], size=SIZE, dark_on_light=False, seed=5)
    auto = segment(image)
    assert auto.polarity == "light-on-dark"
    given = segment(image, threshold=160.0, polarity="light-on-dark")  # table up to 145
    assert not given.otsu and given.threshold == 160.0
    area = 90 * 40 * 1.3**2
    for seg in (auto, given):
        (obj,) = seg.objects
        # the extractor's boundary lies outward by about 0.5 px at a 1.2 px blur
        assert obj.area == pytest.approx(area, rel=0.05)
    # the wrong polarity sees the table around the part, which touches the border
    wrong = segment(image, threshold=160.0, polarity="dark-on-light")
    assert all(not o.whole for o in wrong.objects)


def test_a_part_filling_most_of_the_view_is_still_one_part():
    big = place(RECTANGLE, (160, 120), 0.0, 3.2)  # 288 × 128 px in 320 × 240: 48 %
    image = draw_parts([big], size=(240, 320), seed=6)
    (obj,) = find_objects(image)
    assert obj.whole and obj.area == pytest.approx(288 * 128, rel=0.02)


def test_uniform_and_noise_images_have_no_object():
    assert find_objects(np.full((60, 80), 128, np.uint8)) == []
    noise = np.clip(np.random.default_rng(0).normal(128, 5, (60, 80)), 0, 255).astype(np.uint8)
    assert find_objects(noise) == []


@pytest.mark.parametrize("kwargs, match", [
    ({"threshold": 300}, "between 0 and 255"),
    ({"threshold": "dark"}, "grey level"),
    ({"polarity": "dark"}, "polarity"),
])
def test_bad_segmentation_parameters(pentagon_image, kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        segment(pentagon_image, **kwargs)


def test_model_from_image(pentagon):
    drawn = place(PENTAGON, (320, 240), 0.3, SCALE)
    assert pentagon.area == pytest.approx(abs(polygon_area(drawn)), rel=0.04)  # see above
    assert len(pentagon.polygon) == 5
    assert np.hypot(*(pentagon.centroid - polygon_centroid(drawn))) < 0.3


@pytest.mark.parametrize("image, match", [
    (np.full((100, 100), 200, np.uint8), "uniform"),
    (np.clip(np.random.default_rng(1).normal(128, 4, (100, 100)), 0, 255).astype(np.uint8),
     "contrast"),
    (draw_parts([place(PENTAGON, (150, 150), 0.0), place(PENTAGON, (350, 200), 1.0)]),
     "2 objects found where one is expected"),
    (draw_parts([place(PENTAGON, (15, 150), 0.0)]), "touches the image border"),
])
def test_model_from_image_bad_input(image, match):
    with pytest.raises(ValueError, match=match):
        model_from_image("x", image)


def test_model_from_image_with_a_threshold_that_leaves_nothing(pentagon_image):
    with pytest.raises(ValueError, match="no object found"):
        model_from_image("x", pentagon_image, threshold=20.0)


def test_specks_are_not_a_second_object():
    image = draw_parts([place(PENTAGON, (240, 180), 0.0, SCALE)], size=(360, 480))
    cv2.circle(image, (40, 40), 6, 60, -1)  # 113 px², 1.2 % of the part
    model = model_from_image("pentagon", image)
    assert model.area > 9000


# ---------------------------------------------------------------- mirror images, acceptance
def test_mirror_model_is_the_reflection(pentagon):
    mirror = mirror_model(pentagon)
    assert mirror.name == "pentagon (mirror image)"
    assert mirror.area == pentagon.area
    np.testing.assert_allclose(mirror.centroid, pentagon.centroid)
    reflected = pentagon.turning.vertices * [-1.0, 1.0]
    assert turning_distance(mirror.turning, reflected).distance < 1e-9
    assert turning_distance(mirror.turning, pentagon.turning).distance == pytest.approx(
        turning_distance(PENTAGON, PENTAGON * [-1, 1]).distance, abs=0.03)


def test_acceptance_from_the_nearest_distance_and_the_spread(library):
    rows = {r["model"]: r for r in library.acceptance_rows()}
    pent, tri = library.acceptance("pentagon"), library.acceptance("triangle")
    # the pentagon: 0.16 from its mirror image, its nearest; that less its spread
    assert pent.chiral and rows["pentagon"]["mirror"] == "negative"
    assert pent.nearest == "the mirror image of 'pentagon'"
    assert 0.13 < pent.mirror_distance < 0.19
    expected = min(DEFAULT_THRESHOLD, max(0.5 * pent.mirror_distance,
                                          pent.mirror_distance - pent.spread))
    assert pent.threshold == pytest.approx(expected)
    assert 0.5 * pent.mirror_distance <= pent.threshold < pent.mirror_distance
    assert rows["pentagon"]["acceptance"] == pent.threshold
    assert library.threshold("pentagon") == pent.threshold
    # the triangle: 0.25 from its mirror
    assert tri.chiral and tri.threshold == pytest.approx(min(DEFAULT_THRESHOLD, max(
        0.5 * tri.nearest_distance, tri.nearest_distance - tri.spread)))
    assert tri.threshold < DEFAULT_THRESHOLD
    assert {n.name for n in library.negatives} == {"pentagon (mirror image)",
                                                   "triangle (mirror image)"}
    assert 0 < pent.spread < 0.08  # measured on redrawn views
    assert library.confusions() == []


def test_a_symmetric_part_has_no_negative_and_the_cap_applies():
    rect = model_from_image("plate", draw_parts([place(RECTANGLE, (240, 180), 0.7, 1.4)]))
    lib = ModelLibrary([rect])
    a = lib.acceptance("plate")
    assert not a.chiral and lib.negatives == []
    assert a.mirror_distance < a.spread
    assert a.threshold == DEFAULT_THRESHOLD and a.nearest is None
    assert lib.acceptance_rows()[0]["mirror"] == "symmetric"


def pentagon_scenes(n: int):
    """Scenes with two pentagons and two mirrored ones each (sizes within ±3 %)."""
    for k in range(n):
        rng = np.random.default_rng(k)
        rot = rng.uniform(-np.pi, np.pi, 4)
        sc = SCALE * rng.uniform(0.97, 1.03, 4)
        polygons = [place(PENTAGON, (160, 120), rot[0], sc[0]),
                    place(PENTAGON, (480, 360), rot[1], sc[1]),
                    place(PENTAGON, (480, 120), rot[2], sc[2], mirrored=True),
                    place(PENTAGON, (160, 360), rot[3], sc[3], mirrored=True)]
        yield draw_parts(polygons, size=SIZE, seed=10 + k, gradient=90.0)


def test_mirrored_pentagons_are_refused(pentagon):
    """The case of the issue: a chiral part 0.16 from its mirror image."""
    library = ModelLibrary([pentagon])
    genuine = mirrored = accepted_by_one_threshold = 0
    for image in pentagon_scenes(5):
        recs = recognise_image(image, library)
        assert len(recs) == 4
        for r in recs:
            is_mirrored = (r.centroid[0] > 320) == (r.centroid[1] < 240)
            assert r.candidate == "pentagon"
            if is_mirrored:
                mirrored += r.accepted
                assert r.refusal == f"nearer its mirror image (d_O {r.refusal[-6:-1]})"
            else:
                genuine += r.accepted
                assert r.acceptance == library.threshold("pentagon")
        # one threshold of 0.33 and no negatives takes the mirror images for the part
        one = recognise([r.object for r in recs], [pentagon], threshold=DEFAULT_THRESHOLD)
        accepted_by_one_threshold += sum(r.accepted for r in one)
    assert mirrored == 0
    assert genuine >= 9  # of 10
    assert accepted_by_one_threshold == 20


def test_a_global_threshold_still_refuses_what_is_nearer_a_negative(pentagon):
    library = ModelLibrary([pentagon])
    image = next(pentagon_scenes(1))
    recs = recognise_image(image, library, acceptance=DEFAULT_THRESHOLD)
    assert sum(r.accepted for r in recs) == 2
    assert all(r.acceptance == DEFAULT_THRESHOLD for r in recs)


def test_colour_image_gives_the_same_recognition(library):
    polygons = [place(PENTAGON, (200, 200), 2.0, SCALE), place(TRIANGLE, (470, 300), 1.0, 1.5)]
    grey = draw_parts(polygons, size=SIZE, seed=8)
    colour = draw_parts(polygons, size=SIZE, seed=8, colour=True)
    a, b = recognise_image(grey, library), recognise_image(colour, library)
    assert [r.model for r in a] == [r.model for r in b] == ["pentagon", "triangle"]
    for ra, rb in zip(a, b, strict=True):
        assert np.hypot(*(ra.centroid - rb.centroid)) < 0.3
    rotations = {r.model: r.rotation for r in a}
    assert abs(np.degrees(rotations["pentagon"] - (2.0 - 0.3))) < 1.0
    assert abs(np.degrees(rotations["triangle"] - (1.0 + 0.4))) < 1.0


def test_two_parts_the_camera_cannot_tell_apart_warn(pentagon):
    twin = model_from_image("pentagon_b", draw_parts(
        [place(PENTAGON, (300, 200), -1.0, SCALE * 1.02)], size=SIZE, seed=9))
    library = ModelLibrary([pentagon])
    with pytest.warns(ResolutionWarning,
                      match="models 'pentagon_b' and 'pentagon' cannot be told apart"):
        library.add(twin)
    assert library.threshold("pentagon") < 0.03
    assert len(library.confusions()) == 1


def test_a_part_near_its_mirror_at_this_resolution_warns(pentagon):
    """The spread given: 0.10 puts the mirror (0.16) beyond 1.5 spreads (a negative) but
    within two; 0.12 within 1.5 (not kept as a negative)."""
    d = ModelLibrary([pentagon]).acceptance("pentagon").mirror_distance
    lib = ModelLibrary()
    with pytest.warns(ResolutionWarning, match="'pentagon' and its mirror image cannot be "
                                               "told apart.*mirrored parts are refused"):
        lib.add(pentagon, spread=d / 1.7)
    assert lib.acceptance("pentagon").chiral
    lib = ModelLibrary()
    with pytest.warns(ResolutionWarning, match="not kept as a negative"):
        lib.add(pentagon, spread=d / 1.3)
    assert not lib.acceptance("pentagon").chiral
    assert lib.threshold("pentagon") == DEFAULT_THRESHOLD
    lib = ModelLibrary()
    with warnings.catch_warnings():
        warnings.simplefilter("error", ResolutionWarning)
        lib.add(pentagon, spread=d / 0.9)  # the mirror within the spread: symmetric here
        lib.add(mirror_model(pentagon, "other"), spread=0.0, warn=False)


def test_a_mirror_image_that_is_a_model_is_not_a_negative(pentagon):
    other = mirror_model(pentagon, "pentagon_left")
    lib = ModelLibrary([pentagon, other])
    assert lib.negatives == []
    assert lib.acceptance("pentagon").nearest == "'pentagon_left'"
    recs = recognise_image(next(pentagon_scenes(1)), lib)
    assert sorted(r.model for r in recs) == ["pentagon", "pentagon", "pentagon_left",
                                             "pentagon_left"]


def test_model_spread_measures_resolution(pentagon):
    small = model_from_image("small", draw_parts([place(PENTAGON, (240, 180), 0.3, 0.35)]))
    assert model_spread(small) > 2 * model_spread(pentagon)
    assert model_spread(pentagon) == model_spread(pentagon)  # deterministic
    with pytest.raises(ValueError, match="views"):
        model_spread(pentagon, views=0)


# ---------------------------------------------------------------- pictures
def test_annotated_image_and_model_figure(library, pentagon, pentagon_image):
    image = next(pentagon_scenes(1))
    recs = recognise_image(image, library)
    drawn = draw_recognitions(image, recs, library)
    assert drawn.shape == SIZE + (3,) and drawn.dtype == np.uint8
    red = (drawn[..., 0] > 180) & (drawn[..., 1] < 80)
    green = (drawn[..., 1] > 150) & (drawn[..., 0] < 80)
    assert red.sum() > 100 and green.sum() > 100  # refused and accepted parts
    fig = model_figure(pentagon, pentagon_image, library)
    assert len(fig.axes) == 2
    assert "acceptance" in fig.axes[1].get_title()
    rgb = figure_to_rgb(fig)
    assert rgb.ndim == 3 and rgb.shape[2] == 3 and rgb.std() > 10


# ---------------------------------------------------------------- files
def test_read_image_files(tmp_path):
    grey = draw_parts([place(TRIANGLE, (100, 80), 0.0)], size=(160, 200))
    cv2.imwrite(str(tmp_path / "grey.png"), grey)
    np.testing.assert_array_equal(read_image(tmp_path / "grey.png"), grey)
    rgb = np.zeros((20, 30, 3), np.uint8)
    rgb[..., 0] = 250  # red
    cv2.imwrite(str(tmp_path / "red.jpg"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    back = read_image(tmp_path / "red.jpg")
    assert back.shape == (20, 30, 3) and back[..., 0].mean() > 200 > back[..., 2].mean() + 150
    cv2.imwrite(str(tmp_path / "deep.png"), grey.astype(np.uint16) * 257)
    assert read_image(tmp_path / "deep.png").dtype == np.uint16
    rgba = np.dstack([rgb, np.full((20, 30), 255, np.uint8)])
    cv2.imwrite(str(tmp_path / "alpha.png"), cv2.cvtColor(rgba, cv2.COLOR_RGBA2BGRA))
    assert read_image(tmp_path / "alpha.png").shape == (20, 30, 4)


def test_read_image_bad_files(tmp_path):
    (tmp_path / "text.png").write_text("not an image")
    (tmp_path / "empty.png").write_bytes(b"")
    for name, match in (("text.png", "not an image file"), ("empty.png", "empty file"),
                        ("missing.png", "no such file"), (".", "is a directory")):
        with pytest.raises(ValueError, match=match) as err:
            read_image(tmp_path / name)
        assert str(tmp_path) in str(err.value)


def test_a_damaged_png_is_refused_without_opencvs_own_log(tmp_path, capfd):
    # a PNG signature followed by garbage: OpenCV's decoder logged "[ERROR:0@0.7] global
    # grfmt_png.cpp ..." on the process's stderr before the error
    (tmp_path / "damaged.png").write_bytes(b"\x89PNG\r\n\x1a\nthe rest is not a PNG")
    with pytest.raises(ValueError, match="not an image file, or a damaged one"):
        read_image(tmp_path / "damaged.png")
    assert capfd.readouterr().err == ""


def test_a_photo_of_8_megapixels_is_segmented_and_a_larger_image_refused_by_its_size():
    # a quarter-side margin around 2600 x 3300 would pass the 16.8 Mpx limit: the margin is
    # then the least one that leaves the background most of the pixels
    h, w = 2600, 3300
    img = np.full((h, w), 210, np.uint8)
    corners = np.array([[900, 700], [2300, 800], [2100, 1900], [1300, 1800], [1000, 1500]])
    cv2.fillPoly(img, [corners.astype(np.int32)], 50)
    big = model_from_image("photo", img)
    small = model_from_image("small", cv2.resize(img, (w // 5, h // 5),
                                                 interpolation=cv2.INTER_AREA))
    assert len(big.polygon) == 5
    assert turning_distance(big.polygon, small.polygon).distance < 0.02
    with pytest.raises(ValueError, match=r"image is 4097 × 4097 = 16785409 pixels"):
        segment(np.zeros((4097, 4097), np.uint8))


# ---------------------------------------------------------------- library files
def test_library_round_trip_keeps_spreads_and_acceptance(library, tmp_path):
    path = tmp_path / "models.json"
    library.save(path)
    back = ModelLibrary.load(path)
    assert back.names == library.names
    for name in library.names:
        assert back.acceptance(name) == library.acceptance(name)


def test_version_1_library_still_loads(library, tmp_path):
    path = tmp_path / "v1.json"
    entries = [{"name": m.name, "polygon": m.polygon, "area": m.area, "centroid": m.centroid,
                "boundary": m.boundary} for m in library]
    store.save(path, "model_library", {"models": entries}, version=1)
    back = ModelLibrary.load(path)  # spreads measured again
    for name in library.names:
        assert back.spread(name) == pytest.approx(library.spread(name), abs=1e-12)
        assert back.threshold(name) == pytest.approx(library.threshold(name), abs=1e-12)


def _v2(library) -> dict:
    return {"n_models": len(library), "models": [
        {"name": m.name, "polygon": m.polygon.copy(), "area": m.area,
         "centroid": m.centroid.copy(), "boundary": m.boundary.copy(), "spread": 0.03}
        for m in library]}


def _with(payload: dict, field: str, value) -> dict:
    if field in payload:
        return {**payload, field: value}
    entry = dict(payload["models"][1])
    if value is KeyError:
        del entry[field]
    else:
        entry[field] = value
    return {**payload, "models": [payload["models"][0], entry]}


@pytest.mark.parametrize("field, value, match", [
    ("n_models", 3, r"field 'n_models': expected 2"),
    ("models", {}, r"field 'models': expected a list"),
    ("polygon", KeyError, r"field 'models\[1\].polygon': missing"),
    ("polygon", np.zeros((5, 2), np.int64), r"models\[1\].polygon': expected float"),
    ("polygon", np.zeros((5, 3)), r"models\[1\].polygon': expected shape \(N, 2\)"),
    ("polygon", np.array([[0.0, 0], [1, 1], [0, 1], [1, 0]]), r"polygon': edges .* intersect"),
    ("boundary", np.full((5, 2), np.nan), r"models\[1\].boundary': not finite"),
    ("boundary", np.full((5, 2), 1e200), r"models\[1\].boundary': coordinates too large"),
    ("centroid", np.zeros(3), r"models\[1\].centroid': expected 2 finite floats"),
    ("area", -1.0, r"models\[1\].area': expected a finite number > 0"),
    ("area", "big", r"models\[1\].area'"),
    ("spread", KeyError, r"models\[1\].spread': missing"),
    ("spread", -0.1, r"models\[1\].spread': expected a number >= 0"),
    ("name", "pentagon", r"models\[1\].name': model 'pentagon' appears twice"),
    ("name", "", r"models\[1\].name': expected a non-empty string"),
])
def test_library_fields_are_validated(library, tmp_path, field, value, match):
    path = tmp_path / "models.json"
    store.save(path, "model_library", _with(_v2(library), field, value), version=2)
    with pytest.raises(store.StoreError, match=match) as err:
        ModelLibrary.load(path)
    assert str(path) in str(err.value)


def test_library_of_another_kind_or_a_newer_version(library, tmp_path):
    path = tmp_path / "models.json"
    store.save(path, "model_library", _v2(library), version=3)
    with pytest.raises(store.StoreError, match="version 3 is newer than this kiel_drake "
                                               r"reads \(2\)"):
        ModelLibrary.load(path)
    store.save(path, "relation_set", {"relations": []})
    with pytest.raises(store.StoreError, match="holds a 'relation_set'"):
        ModelLibrary.load(path)


def test_huge_coordinates_are_named_not_degenerate():
    square = np.array([[0, 0], [-1, 0], [-1, 1], [0, 1]], float) * 1e200
    obj = FlatObject(polygon=square, area=1e400, length=4e200, normalised_area=0.06,
                     centroid=np.zeros(2), whole=True, contour=np.zeros((4, 2), np.int64),
                     boundary=square)
    with pytest.raises(ValueError, match="coordinates too large") as err:
        model_from_object("huge", obj)
    assert "degenerate" not in str(err.value)
