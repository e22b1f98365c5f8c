import numpy as np
import pytest

from kiel_drake.planning.grasp import (
    FingerPlates,
    GraspError,
    grasp_candidates,
    gripper_yaw_for_axis,
    plan_clear_grasp,
    plan_parallel_grasp,
    plate_footprints,
)
from kiel_drake.planning.polygons import polygon_gap
from kiel_drake.vision.shapes import SHAPES


def test_triangle_grasped_on_hypotenuse_and_right_angle():
    grasp = plan_parallel_grasp(SHAPES["triangle_block"])
    assert grasp.width == pytest.approx(0.048, abs=1e-6)  # the altitude 80*60/100 mm
    # the closing axis is perpendicular to the hypotenuse (direction (-80, 60))
    assert abs(np.dot(grasp.axis, np.array([-0.8, 0.6]))) < 1e-9


def test_parallel_edges_and_rotation_invariance():
    rect = np.array([[-0.05, -0.02], [0.05, -0.02], [0.05, 0.02], [-0.05, 0.02]])
    grasp = plan_parallel_grasp(rect)
    assert grasp.width == pytest.approx(0.04) and np.allclose(grasp.center, 0, atol=1e-12)
    t = 0.6
    R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    turned = plan_parallel_grasp(rect @ R.T + [0.5, 0.1])
    assert np.allclose(turned.center, [0.5, 0.1])
    assert np.isclose(np.sin(turned.yaw - grasp.yaw - t), 0.0, atol=1e-9)


def test_yaw_convention_and_too_wide():
    assert gripper_yaw_for_axis(np.array([0.0, 1.0])) == pytest.approx(0.0)
    with pytest.raises(ValueError, match="no parallel-jaw grasp"):
        plan_parallel_grasp(np.array([[0, 0], [0.2, 0], [0.2, 0.2], [0, 0.2]]))


# --------------------------------------------------------------------------- clear grasps
PLATES = FingerPlates(opening=0.075)
RECT = np.array([[-0.05, -0.02], [0.05, -0.02], [0.05, 0.02], [-0.05, 0.02]])


def _box(cx, cy, hx, hy):
    return np.array([[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy],
                     [cx - hx, cy + hy]])


def _sampled_hexagon(across_flats: float, step: float, jitter: float, seed: int,
                     turn: float) -> np.ndarray:
    """A hexagon's boundary sampled every ``step`` m with ``jitter`` m of scatter (a model's
    sub-pixel boundary), its corners rounded as a contour's are."""
    rng = np.random.default_rng(seed)
    r = across_flats / np.sqrt(3.0)
    corners = np.array([[r * np.cos(turn + k * np.pi / 3), r * np.sin(turn + k * np.pi / 3)]
                        for k in range(6)])
    points = []
    for a, b in zip(corners, np.roll(corners, -1, axis=0), strict=True):
        n = int(np.linalg.norm(b - a) / step)
        for t in np.linspace(0.08, 0.92, n):
            points.append(a + t * (b - a))
    points = np.asarray(points)
    return points + rng.normal(0.0, jitter, points.shape)


@pytest.mark.parametrize("seed", range(8))
def test_a_sampled_hexagon_boundary_always_has_a_grasp(seed):
    """Sub-pixel scatter on a flat side must not leave a nut without a grasp (it did: every
    hull edge's farthest point was one boundary point near a corner of the opposite side);
    where the edge rule finds none, the side rule grasps it across its flats."""
    from scipy.spatial import ConvexHull

    from kiel_drake.planning.grasp import _scored_grasps

    turn = float(np.random.default_rng(100 + seed).uniform(0, np.pi))
    boundary = _sampled_hexagon(0.017, 0.0006, 0.00003, seed, turn)
    candidates = grasp_candidates(boundary)
    assert candidates, "no grasp of a 17 mm nut"
    assert all(0.0165 <= g.width <= 0.0200 for g in candidates)  # across flats or corners
    hull = boundary[ConvexHull(boundary).vertices]
    wide = _scored_grasps(hull, 0.07, 0.005, 0.2, 2e-4)
    assert wide[0].width == pytest.approx(0.017, abs=0.0003)
    assert np.linalg.norm(wide[0].center) < 0.001  # across the middle
    if not _scored_grasps(hull, 0.07, 0.005, 0.2, 0.0):
        assert candidates[0].width == wide[0].width


def test_the_edge_rule_comes_first_on_polygons():
    """On a polygon the side rule is not needed and not used: the candidates are those of
    the edge rule (the rectangle's two narrow axes, centred)."""
    candidates = grasp_candidates(RECT, max_width=0.07)
    assert [round(g.width, 6) for g in candidates] == [0.04, 0.04]
    assert all(np.linalg.norm(g.center) < 1e-9 for g in candidates)


def test_candidates_best_first_and_footprints_sweep_beside_the_object():
    candidates = grasp_candidates(RECT, max_width=0.07)
    assert candidates[0].width == pytest.approx(0.04)
    assert all(a.width <= b.width + 1e-12 for a, b in zip(candidates[:-1], candidates[1:],
                                                             strict=True))
    g = candidates[0]
    prints = plate_footprints(g.center, g.yaw, g.width, PLATES)
    # the plates lie beside the 40 mm faces, from 20 mm to 47.5 mm off the centre line
    ys = sorted(float(np.mean(p[:, 1])) for p in prints)
    assert ys == pytest.approx([-0.03375, 0.03375])
    assert all(polygon_gap(p, RECT) == pytest.approx(0.0, abs=1e-9) for p in prints)
    assert all(np.ptp(p[:, 0]) == pytest.approx(0.10) for p in prints)


def test_a_neighbour_beside_the_narrow_axis_makes_the_planner_take_another_axis():
    square = _box(0.0, 0.0, 0.02, 0.02)  # two axes, both 40 mm wide
    clear = plan_clear_grasp(square, PLATES)
    # a neighbour 10 mm beside the face the first axis closes on blocks its plates
    first = grasp_candidates(square)[0]
    side = first.axis * 0.04
    neighbour = _box(side[0], side[1], 0.01, 0.01)
    chosen = plan_clear_grasp(square, PLATES, pick_obstacles=[neighbour])
    assert abs(np.dot(chosen.axis, first.axis)) < 1e-9  # the other axis
    assert abs(np.dot(clear.axis, first.axis)) == pytest.approx(1.0)
    for p in plate_footprints(chosen.center, chosen.yaw, chosen.width, PLATES):
        assert polygon_gap(p, neighbour) >= 0.003


def test_the_place_is_checked_too_and_none_clear_is_refused_with_what_blocks():
    square = _box(0.0, 0.0, 0.02, 0.02)
    ring = [_box(0.045, 0.0, 0.01, 0.06), _box(-0.045, 0.0, 0.01, 0.06),
            _box(0.0, 0.045, 0.06, 0.01), _box(0.0, -0.045, 0.06, 0.01)]
    # clear where it lies, but put 0.5 m away into a ring of neighbours: refused
    moved = [r + [0.5, 0.0] for r in ring]
    with pytest.raises(GraspError, match=r"cannot grasp the nut: no grasp axis keeps the "
                       r"finger plates 3 mm clear.*at the place"):
        plan_clear_grasp(square, PLATES, place_obstacles=moved, place_shift=(0.5, 0.0),
                         name="nut")
    # the same neighbours around the pick: refused at the pick
    with pytest.raises(GraspError, match="at the pick"):
        plan_clear_grasp(square, PLATES, pick_obstacles=ring)
    # turned by 90 degrees at the place, with neighbours only along x there: the axis that
    # closes along y at the pick closes along x at the place and is blocked; the other is not
    beside_x = [_box(0.5 + 0.045, 0.0, 0.01, 0.01), _box(0.5 - 0.045, 0.0, 0.01, 0.01)]
    chosen = plan_clear_grasp(square, PLATES, place_obstacles=beside_x,
                              place_turn=np.pi / 2, place_shift=(0.5, 0.0))
    turned_axis = np.array([[0.0, -1.0], [1.0, 0.0]]) @ chosen.axis
    assert abs(turned_axis[0]) < 1e-9  # closes along y at the place


def test_too_wide_is_refused():
    with pytest.raises(GraspError, match="no parallel-jaw grasp"):
        plan_clear_grasp(_box(0, 0, 0.1, 0.1), PLATES)
