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
