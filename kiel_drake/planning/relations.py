"""Spatial relations learned by demonstration and restored (report §1.6, eq. 7–9).

A relation triple (O_g, R, O_t) (eq. 7) names the models of the grasped and the target object
and R = (φ, z, v):

- φ: the angle (rad) the grasped object is rotated relative to the target, θ_g − θ_t, both
  orientations measured against the objects' models;
- z: the vertical offset of the grasped object (0 side by side, the target's height when it
  was put on top), from the gripper heights at release and at grasp;
- v = (x, y): the position of the common centre of area of the two objects relative to the
  target's centre, turned into the target's model frame and divided by the target's contour
  length, so that it is invariant to position, rotation and scale.

Restoring a relation inverts these: from the target's pose and size in a new scene the place
pose of the grasped object follows. Matching candidate pairs against the stored triples uses
d_R = max(d_O(O_g, O_g^r), d_O(O_t, O_t^r)) (eq. 8), minimised over the stored triples
(eq. 9), and a threshold: one number, or the recogniser's acceptance of each model (the
pair matches when both objects would be recognised as the triple's models). Hand-written:
the report's own definitions.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from kiel_drake import store

__all__ = [
    "PlanarPose",
    "Relation",
    "RelationSet",
    "learn_relation",
    "restore_pose",
    "PairMatch",
    "match_pairs",
]

KIND = "relation_set"
VERSION = 1


def _wrap(angle: float) -> float:
    return float(np.arctan2(np.sin(angle), np.cos(angle)))


def _rot(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class PlanarPose:
    """A flat object on the table: centre of area (m), rotation against its model (rad), size."""

    center: np.ndarray
    theta: float
    area: float  # m²
    length: float  # contour length, m


@dataclass(frozen=True)
class Relation:
    """The triple (O_g, R, O_t) of eq. 7 with R = (phi, z, v)."""

    grasped: str
    target: str
    phi: float
    z: float
    v: np.ndarray

    def to_dict(self) -> dict:
        return {"grasped": self.grasped, "target": self.target, "phi": self.phi, "z": self.z,
                "v": np.asarray(self.v, dtype=float)}

    @classmethod
    def from_dict(cls, data: dict) -> Relation:
        v = np.asarray(data["v"], dtype=float)
        if v.shape != (2,) or not np.all(np.isfinite(v)):
            raise ValueError("v must be two finite numbers")
        return cls(str(data["grasped"]), str(data["target"]), float(data["phi"]),
                   float(data["z"]), v)


def learn_relation(grasped: str, target: str, pose_g: PlanarPose, pose_t: PlanarPose,
                   z: float = 0.0) -> Relation:
    """The relation R = (φ, z, v) between the grasped and the target object (eq. 7)."""
    if pose_t.length <= 0 or pose_g.area <= 0 or pose_t.area <= 0:
        raise ValueError("object areas and the target's contour length must be positive")
    common = (pose_g.area * np.asarray(pose_g.center) + pose_t.area * np.asarray(pose_t.center)
              ) / (pose_g.area + pose_t.area)
    v = _rot(-pose_t.theta) @ (common - np.asarray(pose_t.center)) / pose_t.length
    return Relation(grasped, target, _wrap(pose_g.theta - pose_t.theta), float(z), v)


def restore_pose(relation: Relation, pose_t: PlanarPose, area_g: float) -> tuple[np.ndarray, float]:
    """Centre (m) and rotation (rad, against its model) at which to place the grasped object."""
    if area_g <= 0 or pose_t.area <= 0:
        raise ValueError("areas must be positive")
    common = np.asarray(pose_t.center) + pose_t.length * (_rot(pose_t.theta) @ relation.v)
    center = np.asarray(pose_t.center) + (common - np.asarray(pose_t.center)) * (
        (area_g + pose_t.area) / area_g)
    return center, _wrap(pose_t.theta + relation.phi)


class RelationSet:
    """The learned knowledge: the union of triples (eq. 7), saved through ``store``."""

    def __init__(self, relations: Sequence[Relation] = ()):
        self.relations = list(relations)

    def __len__(self) -> int:
        return len(self.relations)

    def add(self, relation: Relation) -> None:
        self.relations.append(relation)

    def save(self, path: str | os.PathLike) -> None:
        store.save(path, KIND, {"relations": [r.to_dict() for r in self.relations]},
                   version=VERSION)

    @classmethod
    def load(cls, path: str | os.PathLike) -> RelationSet:
        """Read a set written by :meth:`save`; every triple is checked (model names
        non-empty strings, φ and z finite, v two finite numbers), else
        :class:`~kiel_drake.store.StoreError` ``"<file>: field '<name>': <reason>"``."""
        record = store.Record(store.load(path, KIND, max_version=VERSION), path)
        return cls([Relation(r.text("grasped"), r.text("target"), r.number("phi"),
                             r.number("z"), r.array("v", shape=(2,)))
                    for r in record.records("relations")])


@dataclass(frozen=True)
class PairMatch:
    """A candidate pair of scene objects matched to a stored relation (eq. 8–9)."""

    grasped_index: int
    target_index: int
    relation: Relation
    distance: float  # d_R of eq. 9


def match_pairs(
    n_objects: int,
    relations: RelationSet,
    distance_to_model: Callable[[int, str], float],
    threshold: float | Callable[[str], float],
) -> list[PairMatch]:
    """All candidate pairs (i, j) whose objects match a stored triple, best (smallest d_R)
    first.

    ``distance_to_model(i, name)`` is d_O between scene object i and the model ``name``
    (eq. 6). d_R of a pair and a triple is the larger of the two object distances (eq. 8);
    each pair keeps its nearest matching triple (eq. 9), the most recently learned one when
    several triples of the same models are equally near. A triple matches when

    - ``threshold`` is a number: d_R < threshold;
    - ``threshold`` is a function of a model name (the recogniser's per-model acceptance,
      :meth:`kiel_drake.vision.recognition.ModelLibrary.threshold`): each object's d_O is
      at most its model's acceptance, the rule by which the recogniser accepts it.

    Ties between pairs are broken deterministically by (d_R, grasped index, target index).
    """
    if callable(threshold):
        accept = threshold

        def matches_triple(dg: float, dt: float, relation: Relation) -> bool:
            return dg <= accept(relation.grasped) and dt <= accept(relation.target)
    else:
        limit = float(threshold)

        def matches_triple(dg: float, dt: float, relation: Relation) -> bool:
            return max(dg, dt) < limit
    matches = []
    for i in range(n_objects):
        for j in range(n_objects):
            if i == j:
                continue
            best = None
            for relation in relations.relations:
                dg = distance_to_model(i, relation.grasped)
                dt = distance_to_model(j, relation.target)
                if not matches_triple(dg, dt, relation):
                    continue
                d = max(dg, dt)
                if best is None or d <= best.distance:  # ties: the latest learned triple
                    best = PairMatch(i, j, relation, float(d))
            if best is not None:
                matches.append(best)
    matches.sort(key=lambda m: (round(m.distance, 9), m.grasped_index, m.target_index))
    return matches
