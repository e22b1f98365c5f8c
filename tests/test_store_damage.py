"""Damaged knowledge files: every kind, many damages, each a one-line StoreError naming the
file and the field (issue 18: "every field of every knowledge file is checked").

The files in tests/data/knowledge/ were written by the code before these checks (main at
15fd488, and two from a demo run of arrange); they must still load. Each damage below edits
the payload of one of them and, unless the damage is to the envelope itself, recomputes the
checksum, so the refusal comes from the schema check and not from the checksum.
"""

from __future__ import annotations

import copy
import hashlib
import json
import re
from pathlib import Path

import numpy as np
import pytest

from kiel_drake import store
from kiel_drake.learning.hme import GlobalRBFReconstructor, HMEReconstructor
from kiel_drake.learning.ik_mixture import IKMixture
from kiel_drake.learning.rbf import RBFNetwork
from kiel_drake.planning.relations import RelationSet
from kiel_drake.planning.trajectory import TrajectoryStructure
from kiel_drake.store import StoreError
from kiel_drake.vision.plane import PlaneCalibration
from kiel_drake.vision.stereo import StereoCalibration

DATA = Path(__file__).parent / "data" / "knowledge"

READERS = {
    "plane_calibration": PlaneCalibration,
    "plane_calibration_height": PlaneCalibration,
    "arrange_plane_calibration": PlaneCalibration,
    "stereo_calibration": StereoCalibration,
    "trajectory_structure": TrajectoryStructure,
    "relation_set": RelationSet,
    "arrange_relations": RelationSet,
    "rbf_network": RBFNetwork,
    "hme_reconstructor": HMEReconstructor,
    "global_rbf_reconstructor": GlobalRBFReconstructor,
    "ik_mixture": IKMixture,
    "ik_mixture_box": IKMixture,
}


@pytest.mark.parametrize("name", sorted(READERS))
def test_files_of_the_current_versions_still_load(name):
    assert isinstance(READERS[name].load(DATA / f"{name}.json"), READERS[name])


# --------------------------------------------------------------------------- damage helpers
def _get(payload, where):
    """The JSON value at ``where`` ("a.b[2].c") inside the payload."""
    node = payload
    for part in re.findall(r"[^.\[\]]+|\[\d+\]", where):
        node = node[int(part[1:-1])] if part.startswith("[") else node[part]
    return node


def _parent(payload, where):
    head, _, last = where.rpartition(".")
    if "[" in last:
        raise AssertionError("use a key, not an index, as the last part")
    return (_get(payload, head) if head else payload), last


def put(where, value):
    def damage(p):
        parent, key = _parent(p, where)
        parent[key] = value
    return damage


def drop(where):
    def damage(p):
        parent, key = _parent(p, where)
        del parent[key]
    return damage


def arr(where, data, *, dtype=None):
    """Replace the stored array at ``where`` by ``data`` (shape declared consistently)."""
    def damage(p):
        node = _get(p, where)
        node["__ndarray__"] = data
        node["shape"] = list(np.shape(data))
        if dtype is not None:
            node["dtype"] = dtype
    return damage


def edit(where, fn):
    """Replace the stored array at ``where`` by ``fn(array)`` (a float64 numpy array)."""
    def damage(p):
        node = _get(p, where)
        new = fn(np.asarray(node["__ndarray__"], dtype=float))
        node["__ndarray__"] = new.tolist()
        node["shape"] = list(new.shape)
    return damage


def key(where, field, value):
    """Set one key of the stored-array record at ``where`` (dtype, shape, __ndarray__)."""
    def damage(p):
        _get(p, where)[field] = value
    return damage


def nan_at(index):
    def fn(a):
        a = a.copy()
        a[index] = np.nan
        return a
    return fn


def inf_at(index):
    def fn(a):
        a = a.copy()
        a[index] = np.inf
        return a
    return fn


# Array-encoding damages, applied to one array of one file (the decoder is shared).
ENCODING = [
    ("dtype object", key("H", "dtype", "object"), "H", "unknown array dtype"),
    ("dtype foo", key("H", "dtype", "foo"), "H", "unknown array dtype"),
    ("dtype a number", key("H", "dtype", 5), "H", "unknown array dtype"),
    ("dtype complex", key("H", "dtype", "complex128"), "H", "unknown array dtype"),
    ("shape not matching the data", key("H", "shape", [2, 3]), "H", "does not match"),
    ("shape with more elements", key("H", "shape", [3, 4]), "H", "does not match"),
    ("negative shape", key("H", "shape", [-3, 3]), "H", "integers >= 0"),
    ("shape a string", key("H", "shape", "3x3"), "H", "integers >= 0"),
    ("shape with true", key("H", "shape", [True, 3]), "H", "integers >= 0"),
    ("data a string", key("H", "__ndarray__", "abc"), "H", r"\(nested\) list of numbers"),
    ("data ragged", key("H", "__ndarray__", [[1, 2, 3], [1, 2], [1]]), "H", "ragged"),
    ("data with a string", key("H", "__ndarray__", [[1, 2, "x"], [1, 2, 3], [1, 2, 3]]), "H",
     "must be numbers"),
    ("data with null", key("H", "__ndarray__", [[1, 2, None], [1, 2, 3], [1, 2, 3]]), "H",
     "must be numbers"),
    ("extra key", key("H", "units", "m"), "H", "exactly the keys"),
    ("int dtype, float data", key("H", "dtype", "int64"), "H", "must be integers"),
    ("bool dtype, float data", key("H", "dtype", "bool"), "H", "true/false"),
    ("uint8 overflow", arr("H", [[300, 0, 0], [0, 1, 0], [0, 0, 1]], dtype="uint8"), "H",
     "do not fit"),
]

PLANE = [
    ("H all zero", arr("H", [[0.0] * 3] * 3), "H", "singular"),
    ("H rank 2", edit("H", lambda a: np.vstack([a[0], a[0], a[2]])), "H", "singular"),
    ("H NaN", edit("H", nan_at((0, 0))), "H", "NaN or infinity"),
    ("H Infinity", edit("H", inf_at((1, 2))), "H", "NaN or infinity"),
    ("H 2x3", edit("H", lambda a: a[:2]), "H", r"shape \(3, 3\)"),
    ("H flat 9", edit("H", lambda a: a.ravel()), "H", r"shape \(3, 3\)"),
    ("H missing", drop("H"), "H", "missing"),
    ("H null", put("H", None), "H", "missing"),
    ("H a number", put("H", 5), "H", r"shape \(3, 3\)"),
    ("H a string", put("H", "eye"), "H", "array of numbers"),
    ("H bool array", arr("H", [[True] * 3] * 3, dtype="bool"), "H", "must hold numbers"),
    ("rms NaN", put("rms_error_m", float("nan")), "rms_error_m", "finite"),
    ("rms Infinity", put("rms_error_m", float("inf")), "rms_error_m", "finite"),
    ("rms negative", put("rms_error_m", -1.0), "rms_error_m", ">= 0"),
    ("rms a string", put("rms_error_m", "small"), "rms_error_m", "a number"),
    ("rms true", put("rms_error_m", True), "rms_error_m", "a number"),
    ("rms a list", put("rms_error_m", [0.1]), "rms_error_m", "a number"),
    ("rms missing", drop("rms_error_m"), "rms_error_m", "missing"),
    ("max below rms", put("max_error_m", 1e-9), "max_error_m", "below rms"),
    ("max -Infinity", put("max_error_m", float("-inf")), "max_error_m", "finite"),
    ("n_points -3", put("n_points", -3), "n_points", ">= 4"),
    ("n_points 3", put("n_points", 3), "n_points", ">= 4"),
    ("n_points 9.0", put("n_points", 9.0), "n_points", "an integer"),
    ("n_points true", put("n_points", True), "n_points", "an integer"),
    ("n_points '9'", put("n_points", "9"), "n_points", "an integer"),
    ("n_points missing", drop("n_points"), "n_points", "missing"),
]

PLANE_HEIGHT = [
    ("camera (2,)", edit("camera", lambda a: a[:2]), "camera", r"shape \(3,\)"),
    ("camera D = 0", edit("camera", lambda a: np.r_[a[:2], 0.0]), "camera", "D must be > 0"),
    ("camera D < 0", edit("camera", lambda a: np.r_[a[:2], -1.0]), "camera", "D must be > 0"),
    ("camera NaN", edit("camera", nan_at(0)), "camera", "NaN"),
    ("height rms missing", drop("height_rms_error_m"), "height_rms_error_m", "missing"),
    ("height rms NaN", put("height_rms_error_m", float("nan")), "height_rms_error_m",
     "finite"),
    ("height points 1", put("height_n_points", 1), "height_n_points", ">= 2"),
]

STEREO = [
    ("P1 all zero", arr("P1", [[0.0] * 4] * 3), "P1", "third row"),
    ("P1 rank 2", edit("P1", lambda a: np.vstack([a[0], a[0] * 2, a[2]])), "P1", "rank"),
    ("P2 = P1 (no baseline)", lambda p: p.__setitem__("P2", copy.deepcopy(p["P1"])), "P2",
     "same camera centre"),
    ("P2 = 3 P1 (no baseline)", lambda p: edit("P2", lambda _: 3 * np.asarray(
        p["P1"]["__ndarray__"]))(p), "P2", "same camera centre"),
    ("P1 NaN", edit("P1", nan_at((2, 3))), "P1", "NaN"),
    ("P1 3x3", edit("P1", lambda a: a[:, :3]), "P1", r"shape \(3, 4\)"),
    ("P2 missing", drop("P2"), "P2", "missing"),
    ("rms negative", put("reprojection_rms", -0.1), "reprojection_rms", ">= 0"),
    ("rms NaN", put("reprojection_rms", float("nan")), "reprojection_rms", "finite"),
]

TRAJECTORY = [
    ("one node", edit("vectors", lambda a: a[:1]), "vectors", "at least 2 nodes"),
    ("first node not zero", edit("vectors", lambda a: a + 0.1), "vectors", "first row"),
    ("repeated node", edit("vectors", lambda a: np.vstack([a[:2], a[1:]])), "vectors",
     "coincide"),
    ("vectors NaN", edit("vectors", nan_at((1, 0))), "vectors", "NaN"),
    ("vectors (n, 2)", edit("vectors", lambda a: a[:, :2]), "vectors", r"shape \(n, 3\)"),
    ("phis too few", edit("phis", lambda a: a[:-1]), "phis", "shape"),
    ("phis Infinity", edit("phis", inf_at(0)), "phis", "NaN or infinity"),
    ("phis missing", drop("phis"), "phis", "missing"),
    ("origin (2,)", edit("origin", lambda a: a[:2]), "origin", r"shape \(3,\)"),
    ("phis_given 'yes'", put("phis_given", "yes"), "phis_given", "true or false"),
    ("increments changed", edit("increments", lambda a: a + 0.01), "increments",
     "does not match"),
    ("directions (n, 2)", edit("directions", lambda a: a[:, :2]), "directions", "shape"),
]

RELATIONS = [
    ("relations an object", put("relations", {"a": 1}), "relations", "a list"),
    ("relations missing", drop("relations"), "relations", "missing"),
    ("a relation a number", lambda p: p["relations"].__setitem__(0, 5), "relations[0]",
     "an object"),
    ("grasped missing", drop("relations[0].grasped"), "relations[0].grasped", "missing"),
    ("grasped empty", put("relations[0].grasped", ""), "relations[0].grasped", "empty"),
    ("target a number", put("relations[1].target", 7), "relations[1].target", "a string"),
    ("phi NaN", put("relations[0].phi", float("nan")), "relations[0].phi", "finite"),
    ("z Infinity", put("relations[1].z", float("inf")), "relations[1].z", "finite"),
    ("z a string", put("relations[0].z", "high"), "relations[0].z", "a number"),
    ("v (3,)", edit("relations[0].v", lambda a: np.r_[a, 0.0]), "relations[0].v",
     r"shape \(2,\)"),
    ("v NaN", edit("relations[1].v", nan_at(1)), "relations[1].v", "NaN"),
]


def rbf_damages(prefix):
    """Damages of one RBF network record at ``prefix`` ("" or "layer1[0]." ...)."""
    f = prefix
    return [
        ("weights NaN", edit(f"{f}weights", nan_at((0, 0))), f"{f}weights", "NaN"),
        ("weights Infinity", edit(f"{f}weights", inf_at((-1, 0))), f"{f}weights", "NaN"),
        ("weights a row short", edit(f"{f}weights", lambda a: a[:-1]), f"{f}weights",
         "shape"),
        ("widths zero", edit(f"{f}widths", lambda a: 0 * a), f"{f}widths", "> 0"),
        ("widths negative", edit(f"{f}widths", lambda a: -a), f"{f}widths", "> 0"),
        ("centres a column short", edit(f"{f}centres", lambda a: a[:, :-1]), f"{f}centres",
         "shape"),
        ("centres none", edit(f"{f}centres", lambda a: a[:0]), f"{f}centres",
         "at least one centre"),
        ("centres NaN", edit(f"{f}centres", nan_at((0, 0))), f"{f}centres", "NaN"),
        ("in_scale zero", edit(f"{f}in_scale", lambda a: 0 * a), f"{f}in_scale", "> 0"),
        ("in_mean NaN", edit(f"{f}in_mean", nan_at(0)), f"{f}in_mean", "NaN"),
        ("kernel_dims 0", put(f"{f}kernel_dims", 0), f"{f}kernel_dims", ">= 1"),
        ("kernel_dims 99", put(f"{f}kernel_dims", 99), f"{f}kernel_dims", "<= "),
        ("kernel_dims true", put(f"{f}kernel_dims", True), f"{f}kernel_dims", "an integer"),
        ("bias 'yes'", put(f"{f}bias", "yes"), f"{f}bias", "true or false"),
        ("linear missing", drop(f"{f}linear"), f"{f}linear", "missing"),
    ]


RBF = rbf_damages("") + [
    ("scalar_output with 2 outputs", put("scalar_output", True), "scalar_output",
     "2 outputs"),
]

HME = [
    ("grid [0, 1]", put("grid", [0, 1]), "grid", ">= 1"),
    ("grid [1.5, 1]", put("grid", [1.5, 1]), "grid", "integers"),
    ("grid 3 numbers", put("grid", [1, 1, 1]), "grid", r"shape \(2,\)"),
    ("knots_u too many", edit("knots_u", lambda a: np.r_[a, a[-1] + 1]), "knots_u", "shape"),
    ("knots_u decreasing", edit("knots_u", lambda a: a[::-1].copy()), "knots_u",
     "increase"),
    ("layer1 one network short", lambda p: p["layer1"].pop(), "layer1", "at least"),
    ("layer2 a network too many", lambda p: p["layer2"].append(p["layer2"][0]), "layer2",
     "at most"),
    ("slice_depths negative", edit("slice_depths", lambda a: -a), "slice_depths", "> 0"),
    ("slice_depths NaN", edit("slice_depths", nan_at(0)), "slice_depths", "NaN"),
    ("knot_radius 0", put("knot_radius", 0.0), "knot_radius", "> 0"),
    ("min_knot_samples 2", put("min_knot_samples", 2), "min_knot_samples", ">= 3"),
    ("use_position 'true'", put("use_position", "true"), "use_position", "true or false"),
    ("use_position flipped", put("use_position", False), "layer1[0].in_mean",
     "layer-1 network maps 2 inputs"),
    ("image_size (1,)", put("image_size", [640.0]), "image_size", "shape"),
] + [(f"layer1[0] {d}", fn, f, m) for d, fn, f, m in rbf_damages("layer1[0].")[:6]] + [
    (f"layer2[0] {d}", fn, f, m) for d, fn, f, m in rbf_damages("layer2[0].")[3:5]]

GLOBAL = [
    ("network missing", drop("network"), "network", "missing"),
    ("network a list", put("network", [1, 2]), "network", "an object"),
    ("network weights Infinity", edit("network.weights", inf_at((0, 0))), "network.weights",
     "NaN or infinity"),
]

IK = [
    ("n_joints 0", put("n_joints", 0), "n_joints", ">= 1"),
    ("n_joints 7 (networks have 3)", put("n_joints", 7), "networks[0].in_mean",
     "n_joints=7"),
    ("workspace 'sphere'", put("workspace", "sphere"), "workspace", "one of"),
    ("margin -1", put("margin", -1.0), "margin", ">= 0"),
    ("overlap NaN", put("overlap", float("nan")), "overlap", "finite"),
    ("spacing 0", put("spacing", 0.0), "spacing", "> 0"),
    ("slice_centres uneven", edit("slice_centres", lambda a: a * np.r_[1.0, 1.5]),
     "slice_centres", "evenly spaced"),
    ("box lower > upper", edit("box", lambda a: a[::-1].copy()), "box", "lower corner"),
    ("hull all zero", edit("hull_equations", lambda a: 0 * a), "hull_equations",
     "unit vectors"),
    ("hull 2 facets", edit("hull_equations", lambda a: a[:2]), "hull_equations",
     "at least 4 facets"),
    ("networks one short", lambda p: p["networks"].pop(), "networks", "at least"),
    ("networks[1].centres NaN", edit("networks[1].centres", nan_at((0, 0))),
     "networks[1].centres", "NaN"),
    ("z_linear flipped", put("z_linear", False), "networks[0].in_mean", "maps 2 inputs"),
]

CASES = (
    [("plane_calibration", *c) for c in ENCODING + PLANE]
    + [("plane_calibration_height", *c) for c in PLANE_HEIGHT]
    + [("stereo_calibration", *c) for c in STEREO]
    + [("trajectory_structure", *c) for c in TRAJECTORY]
    + [("relation_set", *c) for c in RELATIONS]
    + [("rbf_network", *c) for c in RBF]
    + [("hme_reconstructor", *c) for c in HME]
    + [("global_rbf_reconstructor", *c) for c in GLOBAL]
    + [("ik_mixture", *c) for c in IK]
)


def _write(path: Path, document: dict) -> None:
    payload = document["payload"]
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    document["sha256"] = hashlib.sha256(text.encode()).hexdigest()
    path.write_text(json.dumps(document))


@pytest.mark.parametrize("name, what, damage, field, reason", CASES,
                         ids=[f"{c[0]}: {c[1]}" for c in CASES])
def test_damaged_payload_is_refused_naming_file_and_field(tmp_path, name, what, damage,
                                                          field, reason):
    document = json.loads((DATA / f"{name}.json").read_text())
    damage(document["payload"])
    path = tmp_path / f"{name}.json"
    _write(path, document)
    with pytest.raises(StoreError) as info:
        READERS[name].load(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: field '{field}': "), message
    assert re.search(reason, message), message


# --------------------------------------------------------------------------- the envelope
def _envelope(change):
    def damage(text):
        document = json.loads(text)
        change(document)
        return json.dumps(document)
    return damage


def _set(k, v):
    return _envelope(lambda d: d.__setitem__(k, v))


ENVELOPE = [
    ("version 0", _set("version", 0), r"field 'version': must be a positive integer, got 0"),
    ("version -5", _set("version", -5), r"field 'version': .* got -5"),
    ("version true", _set("version", True), r"field 'version': .* got true"),
    ("version false", _set("version", False), r"field 'version': .* got false"),
    ("version '1'", _set("version", "1"), r"field 'version': .* got '1'"),
    ("version 1.0", _set("version", 1.0), r"field 'version': .* got 1\.0"),
    ("version null", _set("version", None), r"field 'version': .* got null"),
    ("version missing", _envelope(lambda d: d.pop("version")), r"field 'version': missing"),
    ("version newer", _set("version", 99), r"version 99 is newer than this kiel_drake reads"),
    ("format missing", _envelope(lambda d: d.pop("format")), "not a kiel_drake"),
    ("format other", _set("format", "other"), "not a kiel_drake"),
    ("kind other", _set("kind", "stereo_calibration"), "expected a 'relation_set'"),
    ("kind a list", _set("kind", [1]), "expected a 'relation_set'"),
    ("sha256 missing", _envelope(lambda d: d.pop("sha256")), r"field 'sha256': missing"),
    ("payload edited", _envelope(lambda d: d["payload"]["relations"][0].__setitem__(
        "phi", 1.0)), "checksum mismatch"),
    ("truncated", lambda t: t[: len(t) // 2], "truncated"),
    ("empty file", lambda t: "", "truncated"),
    ("a JSON list", lambda t: "[1, 2]", "not a kiel_drake"),
    ("nested 100000 deep", lambda t: "[" * 100000 + "]" * 100000, "not a kiel_drake"),
]


@pytest.mark.parametrize("what, damage, reason", ENVELOPE, ids=[e[0] for e in ENVELOPE])
def test_damaged_envelope_is_refused(tmp_path, what, damage, reason):
    path = tmp_path / "relations.json"
    path.write_text(damage((DATA / "relation_set.json").read_text()))
    with pytest.raises(StoreError) as info:
        RelationSet.load(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{path}: "), message
    assert re.search(reason, message), message


def test_payload_not_an_object_not_utf8_folder_and_missing(tmp_path):
    path = tmp_path / "r.json"
    document = json.loads((DATA / "relation_set.json").read_text())
    document["payload"] = [1, 2]
    _write(path, document)
    with pytest.raises(StoreError, match=r"r\.json: field 'payload': must be an object"):
        RelationSet.load(path)
    path.write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(StoreError, match=r"r\.json: not a kiel_drake .*UTF-8"):
        RelationSet.load(path)
    with pytest.raises(StoreError, match=r": is a folder, not a knowledge file"):
        RelationSet.load(tmp_path)
    with pytest.raises(StoreError, match=r"missing\.json: no such file"):
        RelationSet.load(tmp_path / "missing.json")


def test_save_refuses_bad_versions_kinds_and_values_naming_the_field(tmp_path):
    path = tmp_path / "x.json"
    for version in (0, -5, True, 1.5, "2"):
        with pytest.raises(StoreError, match="version must be a positive integer"):
            store.save(path, "k", {}, version=version)
    with pytest.raises(StoreError, match="kind must be a non-empty string"):
        store.save(path, "", {})
    with pytest.raises(StoreError, match=r"field 'a\.b\[1\]': cannot store a value of type"):
        store.save(path, "k", {"a": {"b": [1, object()]}})
    with pytest.raises(StoreError, match=r"field 'm': arrays of dtype object"):
        store.save(path, "k", {"m": np.array([None])})
    with pytest.raises(StoreError, match=r"field 'm': arrays of dtype complex128"):
        store.save(path, "k", {"m": np.zeros(2, complex)})
    with pytest.raises(StoreError, match="max_version must be a positive integer"):
        store.load(path, "k", max_version=True)
    assert not path.exists()


def test_require_helpers_for_other_readers(tmp_path):
    """The declarative helpers the other knowledge readers (e.g. the model library) use."""
    payload = {"points": np.zeros((4, 2)), "n": 3, "name": "block", "scale": 0.5,
               "on": True, "plain": [[1, 2], [3, 4]]}
    path = tmp_path / "lib.json"
    assert store.require(payload, path, "points", kind="array", dtype="float",
                         shape=(None, 2), finite=True).shape == (4, 2)
    assert store.require_int(payload, path, "n", minimum=1) == 3
    assert store.require_float(payload, path, "scale", greater_than=0.0) == 0.5
    assert store.require_str(payload, path, "name", choices=("block", "nut")) == "block"
    assert store.require_bool(payload, path, "on") is True
    plain = store.require_array(payload, path, "plain", dtype="int", shape=(2, 2))
    assert plain.dtype == np.int64
    assert store.require(payload, path, "absent", kind="float", optional=True,
                         default=1.0) == 1.0
    with pytest.raises(StoreError, match=r"lib\.json: field 'n': must be >= 4, got 3$"):
        store.require_int(payload, path, "n", minimum=4)
    with pytest.raises(StoreError, match=r"field 'points': must be an array of shape \(n, 3\)"):
        store.require(payload, path, "points", shape=(None, 3))
    with pytest.raises(StoreError, match=r"field 'name': must be one of 'nut'"):
        store.require_str(payload, path, "name", choices=("nut",))
    with pytest.raises(ValueError, match="kind must be one of"):
        store.require(payload, path, "n", kind="complex")
    record = store.Record({"outer": {"inner": [{"x": float("nan")}]}}, path)
    inner = record.record("outer").records("inner")[0]
    with pytest.raises(StoreError, match=r"field 'outer\.inner\[0\]\.x': must be finite"):
        inner.number("x")


def test_every_kind_is_damaged_many_ways():
    counts = {}
    for case in CASES:
        counts[READERS[case[0]].__name__] = counts.get(READERS[case[0]].__name__, 0) + 1
    assert set(counts) == {cls.__name__ for cls in READERS.values()}
    assert min(counts.values()) >= 3, counts
