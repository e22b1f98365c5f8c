"""Flat technical objects (report §1.2 premises, Fig. 4, 9, 23): a 2D outline extruded to a height.

A :class:`FlatObjectSpec` turns an outline (metres, counter-clockwise seen from above, centred on
its centre of area) into

- an extruded, watertight OBJ mesh built in memory (flat-shaded, with vertex normals, which the
  VTK renderer requires) for rendering and for the mass properties, and
- collision geometry that works for grasping: the extrusion itself where the outline is convex,
  otherwise one ``Convex`` prism per piece of a convex decomposition of the outline, and
- the points it stands on (:meth:`FlatObjectSpec.contact_feet`): small spheres under the
  corners of its convex hull, for point contact with the table (see
  :mod:`kiel_drake.robot.station`).

Drake has no polygon triangulation or convex decomposition, so ear clipping and a
Hertel–Mehlhorn merge of the ear-clipped triangles are written here by hand; OpenCV's
Douglas–Peucker simplifies the collision outline.

The outlines of the report's objects (triangle block, half-circle block, arch, screw spanner,
screw nut and distractors) live in :mod:`kiel_drake.vision.shapes`, free of Drake.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from pydrake.common import MemoryFile
from pydrake.geometry import Convex, InMemoryMesh, Mesh
from pydrake.multibody.tree import CalcSpatialInertia, SpatialInertia
from scipy.spatial import ConvexHull

__all__ = [
    "FlatObjectSpec",
    "triangulate_polygon",
    "convex_decomposition",
    "polygon_area",
    "extruded_obj",
    "simplified_outline",
]


def polygon_area(polygon: np.ndarray) -> float:
    """Signed area (shoelace); positive when the outline runs counter-clockwise."""
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _validated_outline(outline: np.ndarray) -> np.ndarray:
    poly = np.asarray(outline, dtype=float)
    if poly.ndim != 2 or poly.shape[1] != 2 or poly.shape[0] < 3:
        raise ValueError(f"an outline must be an (N >= 3, 2) array, got shape {poly.shape}")
    if not np.all(np.isfinite(poly)):
        raise ValueError("the outline contains NaN or infinity")
    keep = np.linalg.norm(poly - np.roll(poly, -1, axis=0), axis=1) > 1e-12
    poly = poly[keep]
    if poly.shape[0] < 3 or abs(polygon_area(poly)) < 1e-12:
        raise ValueError("the outline is degenerate (fewer than 3 distinct points or no area)")
    if polygon_area(poly) < 0:
        poly = poly[::-1].copy()
    return poly


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def triangulate_polygon(polygon: np.ndarray) -> list[tuple[int, int, int]]:
    """Ear-clipping triangulation of a simple counter-clockwise polygon (vertex indices)."""
    poly = np.asarray(polygon, dtype=float)
    remaining = list(range(len(poly)))
    triangles: list[tuple[int, int, int]] = []
    guard = 0
    while len(remaining) > 3:
        guard += 1
        if guard > 10 * len(poly) ** 2:
            raise ValueError("the outline is not a simple polygon (triangulation failed)")
        n = len(remaining)
        for k in range(n):
            i0, i1, i2 = remaining[(k - 1) % n], remaining[k], remaining[(k + 1) % n]
            a, b, c = poly[i0], poly[i1], poly[i2]
            if _cross(a, b, c) <= 1e-15:
                continue
            inside = False
            for j in remaining:
                if j in (i0, i1, i2):
                    continue
                p = poly[j]
                if _cross(a, b, p) >= 0 and _cross(b, c, p) >= 0 and _cross(c, a, p) >= 0:
                    inside = True
                    break
            if not inside:
                triangles.append((i0, i1, i2))
                remaining.pop(k)
                break
        else:
            raise ValueError("the outline is not a simple polygon (no ear found)")
    triangles.append(tuple(remaining))  # type: ignore[arg-type]
    return triangles


def _is_convex(poly: np.ndarray) -> bool:
    n = len(poly)
    return all(_cross(poly[i - 1], poly[i], poly[(i + 1) % n]) >= -1e-12 for i in range(n))


def convex_decomposition(polygon: np.ndarray) -> list[np.ndarray]:
    """Convex pieces (counter-clockwise outlines) covering a simple polygon (Hertel–Mehlhorn)."""
    poly = _validated_outline(polygon)
    if _is_convex(poly):
        return [poly]
    pieces = [list(t) for t in triangulate_polygon(poly)]
    merged = True
    while merged:
        merged = False
        for a in range(len(pieces)):
            for b in range(a + 1, len(pieces)):
                pa, pb = pieces[a], pieces[b]
                shared = None
                for i in range(len(pa)):
                    u, v = pa[i], pa[(i + 1) % len(pa)]
                    if u in pb and v in pb:
                        j = pb.index(v)
                        if pb[(j + 1) % len(pb)] == u:
                            shared = (i, j)
                            break
                if shared is None:
                    continue
                i, j = shared
                # Walk pa from v (index i+1) round to u (index i), then pb beyond u to before v.
                ring = pa[i + 1 :] + pa[: i + 1]
                pb_rot = pb[j:] + pb[:j]  # starts at v, next is u
                candidate = ring + pb_rot[2:]
                if _is_convex(poly[candidate]):
                    pieces[a] = candidate
                    pieces.pop(b)
                    merged = True
                    break
            if merged:
                break
    return [poly[p] for p in pieces]


def extruded_obj(outline: np.ndarray, height: float) -> str:
    """Wavefront OBJ text of the outline extruded from z = 0 to z = height, with normals."""
    poly = _validated_outline(outline)
    n = len(poly)
    lines = ["# extruded flat object, generated by kiel_drake"]
    verts: list[str] = []
    normals: list[str] = []
    faces: list[str] = []

    def add_vertex(x: float, y: float, z: float) -> int:
        verts.append(f"v {x:.9g} {y:.9g} {z:.9g}")
        return len(verts)

    tris = triangulate_polygon(poly)
    for z, normal_index, flip in ((height, 1, False), (0.0, 2, True)):
        base = [add_vertex(p[0], p[1], z) for p in poly]
        for t in tris:
            a, b, c = (base[i] for i in t)
            if flip:
                b, c = c, b
            faces.append(f"f {a}//{normal_index} {b}//{normal_index} {c}//{normal_index}")
    normals += ["vn 0 0 1", "vn 0 0 -1"]
    for i in range(n):
        p, q = poly[i], poly[(i + 1) % n]
        edge = q - p
        nx, ny = edge[1], -edge[0]
        length = float(np.hypot(nx, ny))
        normals.append(f"vn {nx / length:.9g} {ny / length:.9g} 0")
        k = len(normals)
        a = add_vertex(p[0], p[1], 0.0)
        b = add_vertex(q[0], q[1], 0.0)
        c = add_vertex(q[0], q[1], height)
        d = add_vertex(p[0], p[1], height)
        faces.append(f"f {a}//{k} {b}//{k} {c}//{k}")
        faces.append(f"f {a}//{k} {c}//{k} {d}//{k}")
    return "\n".join(lines + verts + normals + faces) + "\n"


def simplified_outline(outline: np.ndarray, tolerance: float) -> np.ndarray:
    """The outline with vertices dropped while it stays within ``tolerance`` (m) of itself."""
    poly = _validated_outline(outline)
    if tolerance <= 0:
        return poly
    scale = 1e5  # approxPolyDP works in float32 pixels; metres are too small for it
    simple = cv2.approxPolyDP((poly * scale).astype(np.float32).reshape(-1, 1, 2),
                              tolerance * scale, True).reshape(-1, 2) / scale
    if len(simple) < 3 or abs(polygon_area(simple)) < 0.5 * abs(polygon_area(poly)):
        return poly
    return _validated_outline(simple.astype(float))


@dataclass
class FlatObjectSpec:
    """A flat object: an outline (m, centred on its centre of area) extruded to ``height`` (m)."""

    name: str
    outline: np.ndarray
    height: float = 0.02
    density: float = 700.0  # wood-like; a 80x60x20 mm triangle block weighs about 35 g

    def __post_init__(self) -> None:
        self.outline = _validated_outline(self.outline)
        if not (np.isfinite(self.height) and self.height > 0):
            raise ValueError(f"height must be positive, got {self.height}")
        if self.density <= 0:
            raise ValueError(f"density must be positive, got {self.density}")

    def visual_mesh(self) -> Mesh:
        """The extruded outline as an in-memory mesh for the renderer."""
        text = extruded_obj(self.outline, self.height)
        return Mesh(InMemoryMesh(mesh_file=MemoryFile(text, ".obj", f"{self.name}.obj")))

    def collision_pieces(self, tolerance: float = 0.0005, lift: float = 0.0) -> list[Convex]:
        """Convex prisms covering the object (one when the outline is convex).

        The outline is first simplified to within ``tolerance`` (m) by Douglas–Peucker
        (``cv2.approxPolyDP``): a disc of 72 vertices becomes about 18, which keeps the
        hydroelastic contact computation several times cheaper at no visible cost. With
        ``lift`` > 0 each prism spans ``lift`` .. ``height`` (its bottom clear of what the
        object lies on, which then touches only the :meth:`contact_feet`).
        """
        if not 0.0 <= lift < self.height:
            raise ValueError(f"lift must be in [0, height), got {lift}")
        shapes = []
        for k, piece in enumerate(self._collision_outlines(tolerance)):
            text = extruded_obj(piece, self.height - lift)
            memory = MemoryFile(text, ".obj", f"{self.name}_piece{k}.obj")
            shapes.append(Convex(InMemoryMesh(mesh_file=memory)))
        return shapes

    def contact_feet(self, radius: float, tolerance: float = 0.0005,
                     most: int = 8) -> np.ndarray:
        """(K, 3) centres of spheres of ``radius`` (m) the object stands on: at the corners
        of the convex hull of the simplified outline (what a flat object lying on a plane
        is supported by), at most ``most`` of them spread out by farthest-point sampling,
        each moved ``radius`` towards the hull's vertex mean, at height ``radius`` (so the
        spheres touch z = 0). Every foot is a contact for the solver: a disc's 18 hull
        corners would cost three times a triangle's without standing it any better."""
        if not 0.0 < radius < self.height:
            raise ValueError(f"foot radius must be in (0, height), got {radius}")
        if most < 3:
            raise ValueError(f"an object needs at least 3 feet, got most={most}")
        outline = simplified_outline(self.outline, tolerance)
        hull = outline[ConvexHull(outline).vertices]
        if len(hull) > most:  # farthest-point sampling, from the vertex farthest out
            centre = hull.mean(axis=0)
            chosen = [int(np.argmax(np.linalg.norm(hull - centre, axis=1)))]
            gap = np.linalg.norm(hull - hull[chosen[0]], axis=1)
            while len(chosen) < most:
                chosen.append(int(np.argmax(gap)))
                gap = np.minimum(gap, np.linalg.norm(hull - hull[chosen[-1]], axis=1))
            hull = hull[sorted(chosen)]
        toward = hull.mean(axis=0) - hull
        toward /= np.linalg.norm(toward, axis=1, keepdims=True)
        corners = hull + radius * toward
        return np.column_stack((corners, np.full(len(corners), radius)))

    def _collision_outlines(self, tolerance: float) -> list[np.ndarray]:
        return convex_decomposition(simplified_outline(self.outline, tolerance))

    def spatial_inertia(self) -> SpatialInertia:
        """Mass properties of the solid extrusion about the body origin (outline origin, z = 0)."""
        return CalcSpatialInertia(self.visual_mesh(), self.density)

    @property
    def mass(self) -> float:
        return abs(polygon_area(self.outline)) * self.height * self.density
