import numpy as np
import pytest

from kiel_drake.robot.objects import (
    FlatObjectSpec,
    convex_decomposition,
    extruded_obj,
    polygon_area,
    triangulate_polygon,
)

ARCH = np.array([[-0.06, -0.035], [-0.025, -0.035], [-0.025, 0.0], [0.025, 0.0],
                 [0.025, -0.035], [0.06, -0.035], [0.06, 0.035], [-0.06, 0.035]])


def test_triangulation_covers_area():
    tris = triangulate_polygon(ARCH)
    assert len(tris) == len(ARCH) - 2
    total = sum(abs(polygon_area(ARCH[list(t)])) for t in tris)
    assert np.isclose(total, polygon_area(ARCH))


def test_convex_decomposition_of_arch():
    pieces = convex_decomposition(ARCH)
    assert 2 <= len(pieces) <= 4
    assert np.isclose(sum(polygon_area(p) for p in pieces), polygon_area(ARCH))
    for piece in pieces:
        assert polygon_area(piece) > 0


def test_clockwise_outline_is_normalised():
    spec = FlatObjectSpec("a", ARCH[::-1], 0.02)
    assert polygon_area(spec.outline) > 0


def test_obj_has_normals_and_is_closed():
    text = extruded_obj(ARCH, 0.02)
    assert "vn " in text
    faces = [line for line in text.splitlines() if line.startswith("f ")]
    assert len(faces) == 2 * (len(ARCH) - 2) + 2 * len(ARCH)


def test_mass_properties():
    spec = FlatObjectSpec("box", np.array([[-0.03, -0.02], [0.03, -0.02], [0.03, 0.02],
                                           [-0.03, 0.02]]), 0.02, density=1000.0)
    inertia = spec.spatial_inertia()
    assert np.isclose(inertia.get_mass(), 0.06 * 0.04 * 0.02 * 1000.0)
    assert np.allclose(inertia.get_com(), [0, 0, 0.01], atol=1e-12)
    assert len(spec.collision_pieces()) == 1


@pytest.mark.parametrize("outline", [np.zeros((2, 2)), np.array([[0, 0], [1, 1], [2, 2.0]])])
def test_degenerate_outline_rejected(outline):
    with pytest.raises(ValueError):
        FlatObjectSpec("bad", outline, 0.02)


def test_contact_feet_stand_under_the_corners_of_the_hull():
    spec = FlatObjectSpec("arch", ARCH, 0.02)
    radius = 0.0005
    feet = spec.contact_feet(radius)
    assert np.allclose(feet[:, 2], radius)  # the spheres touch z = 0
    # the arch's hull is its outer rectangle: one foot radius inside each corner
    (x0, y0), (x1, y1) = spec.outline.min(axis=0), spec.outline.max(axis=0)
    corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    assert len(feet) == 4
    for corner in corners:
        assert np.min(np.linalg.norm(feet[:, :2] - corner, axis=1)) == pytest.approx(radius,
                                                                            rel=1e-4)
    with pytest.raises(ValueError, match="foot radius"):
        spec.contact_feet(0.03)
    with pytest.raises(ValueError, match="at least 3 feet"):
        spec.contact_feet(radius, most=2)


def test_a_disc_stands_on_a_few_feet_spread_around_it():
    angles = np.linspace(0, 2 * np.pi, 72, endpoint=False)
    disc = FlatObjectSpec("disc", 0.04 * np.c_[np.cos(angles), np.sin(angles)], 0.015)
    feet = disc.contact_feet(0.0005, most=8)
    assert len(feet) == 8
    gaps = np.linalg.norm(feet[:, None, :2] - feet[None, :, :2], axis=2)
    gaps[np.diag_indices(8)] = np.inf
    assert gaps.min() > 0.8 * 2 * 0.04 * np.sin(np.pi / 8)  # nearly evenly spread
    assert np.allclose(np.linalg.norm(feet[:, :2], axis=1), 0.04 - 0.0005, atol=2e-4)


def test_lifted_collision_pieces_are_shorter_by_the_lift():
    spec = FlatObjectSpec("box", np.array([[-0.03, -0.02], [0.03, -0.02], [0.03, 0.02],
                                           [-0.03, 0.02]]), 0.02)
    (piece,) = spec.collision_pieces(lift=0.001)  # the station poses it at z = lift
    hull = piece.GetConvexHull()
    z = np.array([hull.vertex(i)[2] for i in range(hull.num_vertices())])
    assert np.isclose(z.min(), 0.0) and np.isclose(z.max(), 0.019)
    with pytest.raises(ValueError, match="lift"):
        spec.collision_pieces(lift=0.02)
