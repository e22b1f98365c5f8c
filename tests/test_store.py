import json

import numpy as np
import pytest

from kiel_drake.store import StoreError, load, save


def test_round_trip_with_arrays(tmp_path):
    path = tmp_path / "k" / "rel.json"
    payload = {"a": np.arange(6, dtype=np.float64).reshape(2, 3), "name": "x", "n": 3,
               "nested": [{"b": np.array([1, 2], dtype=np.int32)}]}
    save(path, "relation", payload, version=2)
    back = load(path, "relation", max_version=2)
    assert np.array_equal(back["a"], payload["a"]) and back["a"].dtype == np.float64
    assert back["nested"][0]["b"].dtype == np.int32
    assert back["name"] == "x" and back["n"] == 3


def test_truncated_foreign_newer_and_corrupt_files(tmp_path):
    path = tmp_path / "rel.json"
    save(path, "relation", {"x": 1.0})
    text = path.read_text()
    path.write_text(text[: len(text) // 2])
    with pytest.raises(StoreError, match="truncated"):
        load(path, "relation")
    path.write_text(json.dumps({"hello": 1}))
    with pytest.raises(StoreError, match="not a kiel_drake"):
        load(path, "relation")
    save(path, "relation", {"x": 1.0}, version=3)
    with pytest.raises(StoreError, match="newer"):
        load(path, "relation", max_version=2)
    save(path, "calibration", {"x": 1.0})
    with pytest.raises(StoreError, match="expected a 'relation'"):
        load(path, "relation")
    doc = json.loads(path.read_text())
    doc["payload"]["x"] = 2.0
    path.write_text(json.dumps(doc))
    with pytest.raises(StoreError, match="checksum"):
        load(path, "calibration")
    with pytest.raises(StoreError, match="no such file"):
        load(tmp_path / "missing.json", "relation")


def test_failed_write_keeps_previous_file(tmp_path):
    path = tmp_path / "rel.json"
    save(path, "relation", {"x": 1.0})
    with pytest.raises(StoreError):
        save(path, "relation", {"x": object()})
    assert load(path, "relation") == {"x": 1.0}
    assert [p.name for p in tmp_path.iterdir()] == ["rel.json"]
