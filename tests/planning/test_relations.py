import numpy as np
import pytest

from kiel_drake.planning.relations import (
    PlanarPose,
    Relation,
    RelationSet,
    learn_relation,
    match_pairs,
    restore_pose,
)
from kiel_drake.store import StoreError


def _rot(t):
    return np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])


def test_learned_relation_is_invariant_and_restores_the_pose():
    g = PlanarPose(np.array([0.70, 0.06]), -1.2, 0.0024, 0.24)
    t = PlanarPose(np.array([0.60, 0.08]), 0.35, 0.0032, 0.23)
    rel = learn_relation("tri", "half", g, t)
    # The same arrangement moved, turned and scaled gives the same relation.
    theta, shift, scale = 1.1, np.array([-0.2, 0.1]), 1.3
    def move(p):
        return PlanarPose(_rot(theta) @ p.center * scale + shift, p.theta + theta,
                          p.area * scale**2, p.length * scale)
    rel2 = learn_relation("tri", "half", move(g), move(t))
    assert np.isclose(rel2.phi, rel.phi) and np.allclose(rel2.v, rel.v)
    # Restoring against the moved target gives the moved grasped pose.
    centre, angle = restore_pose(rel, move(t), g.area * scale**2)
    assert np.allclose(centre, move(g).center)
    assert np.isclose(np.cos(angle - move(g).theta), 1.0)


def test_match_pairs_threshold_and_deterministic_ties():
    rels = RelationSet([Relation("a", "b", 0.1, 0.0, np.array([0.1, 0.0]))])
    # objects 0 and 2 both look like "a", object 1 like "b": two equally good pairs.
    table = {(0, "a"): 0.05, (2, "a"): 0.05, (1, "b"): 0.02}
    matches = match_pairs(3, rels, lambda i, n: table.get((i, n), 1.0), threshold=0.2)
    assert [(m.grasped_index, m.target_index) for m in matches] == [(0, 1), (2, 1)]
    assert matches[0].distance == pytest.approx(0.05)
    assert match_pairs(3, rels, lambda i, n: table.get((i, n), 1.0), threshold=0.04) == []


def test_relation_set_round_trip_and_corrupt_file(tmp_path):
    path = tmp_path / "rel.json"
    RelationSet([Relation("a", "b", 0.1, 0.015, np.array([0.1, -0.2]))]).save(path)
    back = RelationSet.load(path)
    assert len(back) == 1 and back.relations[0].z == pytest.approx(0.015)
    text = path.read_text()
    path.write_text(text.replace('"phi"', '"phu"'))
    with pytest.raises(StoreError):
        RelationSet.load(path)


def test_latest_triple_of_the_same_models_wins():
    old = Relation("a", "b", 0.1, 0.0, np.array([0.1, 0.0]))
    new = Relation("a", "b", -0.5, 0.0, np.array([0.0, 0.2]))
    table = {(0, "a"): 0.05, (1, "b"): 0.02}
    matches = match_pairs(2, RelationSet([old, new]), lambda i, n: table.get((i, n), 1.0), 0.2)
    assert matches[0].relation is new


def test_match_pairs_with_a_per_model_acceptance():
    rels = RelationSet([Relation("a", "b", 0.1, 0.0, np.array([0.1, 0.0]))])
    table = {(0, "a"): 0.15, (1, "b"): 0.05, (2, "a"): 0.05}
    acceptance = {"a": 0.2, "b": 0.04}.get
    # object 1 is 0.05 from "b", beyond b's acceptance 0.04: no pair, whatever d_R
    assert match_pairs(3, rels, lambda i, n: table.get((i, n), 1.0), acceptance) == []
    acceptance = {"a": 0.1, "b": 0.3}.get
    matches = match_pairs(3, rels, lambda i, n: table.get((i, n), 1.0), acceptance)
    # object 0 (0.15 from "a") is beyond a's 0.1; object 2 is within
    assert [(m.grasped_index, m.target_index) for m in matches] == [(2, 1)]
    assert matches[0].distance == pytest.approx(0.05)
    # a relation whose model is unknown is never matched (acceptance -1)
    other = RelationSet([Relation("x", "b", 0.0, 0.0, np.zeros(2))])
    assert match_pairs(3, other, lambda i, n: table.get((i, n), float("inf")),
                       {"x": -1.0, "b": 0.3}.get) == []
