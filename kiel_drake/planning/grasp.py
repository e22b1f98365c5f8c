"""Parallel-jaw grasps of flat objects from their outline (support for report §1.5–1.6).

The report leaves grasping out ("This separate task is complicated and will not be part of
this paper", §1.2). The arrangement behaviour still has to pick objects, so here is the
simplest grasp that holds a flat prism in a parallel-jaw gripper without turning it: one jaw
flat on an edge of the outline's convex hull, the other on the hull vertex farthest from that
edge, where the foot of that vertex on the edge lies well inside the edge (the two contact
forces are then collinear). Among those, the narrowest grasp that fits the gripper wins.

:func:`grasp_candidates` lists all of an outline's grasp axes, best first;
:func:`plan_clear_grasp` takes the first whose finger plates stay clear of the neighbouring
objects both where the object is picked and where it is put (issue 13: a fixed grasp with
100 mm plates rules out many placements beside another object). The plates are rectangles
seen from above (:class:`FingerPlates`): each covers, across the jaw, the stretch from the
object's face to the open plate's outer face, and along the jaw its length; the gripper
comes down vertically, so these footprints at the pick and at the place pose are what it
sweeps at the objects' height. Hand-written: no library plans grasps of 2D outlines.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

from kiel_drake.planning.polygons import polygon_gap

__all__ = ["Grasp", "GraspError", "FingerPlates", "plan_parallel_grasp", "grasp_candidates",
           "plate_footprints", "plan_clear_grasp", "gripper_yaw_for_axis"]


class GraspError(ValueError):
    """No grasp of the object fits the gripper, or none keeps its plates clear."""


@dataclass(frozen=True)
class Grasp:
    """Where to close the jaws: centre (x, y) m, gripper yaw (rad), object width (m)."""

    center: np.ndarray
    yaw: float
    width: float
    axis: np.ndarray  # unit closing direction in the plane


def gripper_yaw_for_axis(axis: np.ndarray) -> float:
    """Gripper yaw whose finger axis, Rz(yaw)·(0, −1), is parallel to ``axis``; in (−π/2, π/2]."""
    yaw = float(np.arctan2(axis[0], -axis[1]))
    return float((yaw + np.pi / 2) % np.pi - np.pi / 2)


def grasp_candidates(
    outline: np.ndarray, *, max_width: float = 0.07, min_width: float = 0.005,
    edge_margin: float = 0.2, flat: float = 2e-4,
) -> list[Grasp]:
    """Every edge–vertex (or edge–edge) grasp of a flat outline (m, any orientation) that
    fits ``max_width``, best first (narrow, opposite contact near the middle of the edge).

    ``edge_margin`` is the fraction of the plate's side kept free at each end for the foot
    of the opposite contact. The plate's side is a hull edge, and the opposite contact the
    farthest hull point(s). When that finds no grasp, the side is taken as the run of hull
    points within ``flat`` (m) of the edge's line and the opposite contact as the points
    within ``flat`` of the farthest: on a sampled boundary (the model's, §1.4.3) a flat
    side is many short hull edges whose points scatter by a fraction of a pixel, and with
    the edge alone a hexagonal nut modelled from one image had no grasp at all (with
    another image it had two). The exact rule comes first because which of a nut's equal
    pairs of flats is taken matters: closing the jaws turns a nut by up to 0.5° one way or
    the other, and with the pair the wider rule picks the nut lying on top was placed
    0.45–0.98° off instead of 0.01–0.4° (evaluate arrange, seeds 100–119).
    Raises :class:`GraspError` when the outline is degenerate.
    """
    points = np.asarray(outline, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2 or len(points) < 3:
        raise GraspError(f"outline must be an (N >= 3, 2) array, got shape {points.shape}")
    if not np.all(np.isfinite(points)):
        raise GraspError("outline must be finite numbers")
    try:
        hull = points[ConvexHull(points).vertices]  # counter-clockwise
    except Exception:
        raise GraspError("outline is degenerate (no area)") from None
    for tolerance in (0.0, float(flat)):
        found = _scored_grasps(hull, max_width, min_width, edge_margin, tolerance)
        if found:
            return found
    return []


def _scored_grasps(hull: np.ndarray, max_width: float, min_width: float, edge_margin: float,
                   flat: float) -> list[Grasp]:
    """:func:`grasp_candidates` on a counter-clockwise hull with side tolerance ``flat``."""
    scored: list[tuple[float, int, Grasp]] = []
    n = len(hull)
    for i in range(n):
        a, b = hull[i], hull[(i + 1) % n]
        edge = b - a
        length = float(np.linalg.norm(edge))
        if length < 1e-6:
            continue
        tangent = edge / length
        inward = np.array([-tangent[1], tangent[0]])  # interior is on the left (ccw)
        depth = (hull - a) @ inward
        width = float(depth.max())
        if not (min_width <= width <= max_width):
            continue
        # The plate's side: the hull points within ``tol`` of the edge's line; the opposite
        # contact: the points within ``tol`` of the farthest (a vertex, or the middle of a
        # parallel side).
        tol = max(flat, 1e-4 * max(width, 1e-3))
        along = (hull - a) @ tangent
        lo, hi = 0.0, length  # the exact rule: the side is the edge
        if flat > 0.0:
            side = along[depth <= tol]
            lo, hi = float(min(side.min(), 0.0)), float(max(side.max(), length))
        opposite = float(np.mean(along[depth >= width - tol]))
        foot = (opposite - lo) / (hi - lo)
        if not (edge_margin <= foot <= 1.0 - edge_margin):
            continue
        # Prefer narrow grasps whose opposite contact falls near the middle of the side.
        score = width * (1.0 + abs(foot - 0.5))
        centre = a + tangent * opposite + inward * width / 2.0
        scored.append((score, i, Grasp(centre, gripper_yaw_for_axis(inward), width, inward)))
    scored.sort(key=lambda item: (item[0], item[1]))
    return [g for _, _, g in scored]


def plan_parallel_grasp(
    outline: np.ndarray, *, max_width: float = 0.07, min_width: float = 0.005,
    edge_margin: float = 0.2,
) -> Grasp:
    """Narrowest edge–vertex (or edge–edge) grasp of a flat outline (m, any orientation)
    (the first of :func:`grasp_candidates`). Raises :class:`GraspError` (a ``ValueError``)
    when no grasp fits ``max_width``."""
    candidates = grasp_candidates(outline, max_width=max_width, min_width=min_width,
                                  edge_margin=edge_margin)
    if not candidates:
        raise GraspError(f"no parallel-jaw grasp of at most {max_width * 1000:.0f} mm fits "
                         "this outline")
    return candidates[0]


@dataclass(frozen=True)
class FingerPlates:
    """The gripper's finger plates seen from above (m): ``length`` along the jaw,
    ``thickness`` across it, ``opening`` the gap between the open plates' inner faces."""

    opening: float
    length: float = 0.10
    thickness: float = 0.010

    def __post_init__(self) -> None:
        for name in ("opening", "length", "thickness"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive length in m, got {value!r}")


def plate_footprints(center: Sequence[float], yaw: float, width: float,
                     plates: FingerPlates) -> list[np.ndarray]:
    """The two rectangles (4, 2) the plates sweep from open to closed on an object
    ``width`` wide, for a grasp at ``center`` with gripper yaw ``yaw``."""
    c = np.asarray(center, dtype=float)
    axis = np.array([np.sin(yaw), -np.cos(yaw)])  # Rz(yaw)·(0, −1): the closing direction
    along = np.array([np.cos(yaw), np.sin(yaw)])
    inner, outer = 0.5 * width, 0.5 * plates.opening + plates.thickness
    half = 0.5 * plates.length
    out = []
    for side in (1.0, -1.0):
        corners = [c + side * s * axis + t * along
                   for s, t in ((inner, -half), (outer, -half), (outer, half), (inner, half))]
        out.append(np.array(corners))
    return out


def _blocking(footprints: list[np.ndarray], obstacles: Sequence[np.ndarray],
              clearance: float) -> tuple[int, float] | None:
    """(index, gap) of the first obstacle closer than ``clearance`` to a footprint."""
    for j, obstacle in enumerate(obstacles):
        gap = min(polygon_gap(f, np.asarray(obstacle, float)) for f in footprints)
        if gap < clearance:
            return j, gap
    return None


def plan_clear_grasp(
    outline: np.ndarray, plates: FingerPlates, *,
    pick_obstacles: Sequence[np.ndarray] = (),
    place_obstacles: Sequence[np.ndarray] = (),
    place_turn: float = 0.0, place_shift: Sequence[float] = (0.0, 0.0),
    clearance: float = 0.003, max_width: float = 0.07, name: str = "object",
) -> Grasp:
    """The best grasp axis of ``outline`` (placed, table m) whose plates keep ``clearance``
    from every polygon of ``pick_obstacles`` where it lies and from every polygon of
    ``place_obstacles`` where it is put: the object turned by ``place_turn`` about the
    origin, then shifted by ``place_shift`` (so a point p goes to R p + shift).

    Raises :class:`GraspError` naming the object and, for each axis, what blocks it.
    """
    if not (np.isfinite(clearance) and clearance >= 0):
        raise ValueError(f"clearance must be a length >= 0 in m, got {clearance!r}")
    max_width = min(max_width, plates.opening - 0.002)
    candidates = grasp_candidates(outline, max_width=max_width)
    if not candidates:
        raise GraspError(f"cannot grasp the {name}: no parallel-jaw grasp of at most "
                         f"{max_width * 1000:.0f} mm fits its outline")
    c, s = np.cos(place_turn), np.sin(place_turn)
    turn = np.array([[c, -s], [s, c]])
    shift = np.asarray(place_shift, dtype=float)
    why = []
    for k, grasp in enumerate(candidates):
        width = grasp.width
        at_pick = plate_footprints(grasp.center, grasp.yaw, width, plates)
        blocked = _blocking(at_pick, pick_obstacles, clearance)
        if blocked is not None:
            why.append(f"axis {k} ({width * 1000:.0f} mm) at the pick: neighbour "
                       f"{blocked[0]} {blocked[1] * 1000:.1f} mm from a plate")
            continue
        at_place = plate_footprints(turn @ grasp.center + shift, grasp.yaw + place_turn, width,
                                    plates)
        blocked = _blocking(at_place, place_obstacles, clearance)
        if blocked is not None:
            why.append(f"axis {k} ({width * 1000:.0f} mm) at the place: neighbour "
                       f"{blocked[0]} {blocked[1] * 1000:.1f} mm from a plate")
            continue
        return grasp
    raise GraspError(f"cannot grasp the {name}: no grasp axis keeps the finger plates "
                     f"{clearance * 1000:.0f} mm clear of the neighbouring objects ("
                     + "; ".join(why) + ")")
