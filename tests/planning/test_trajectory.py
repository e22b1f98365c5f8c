"""Tests of kiel_drake.planning.trajectory (report §3.5)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kiel_drake import store
from kiel_drake.planning.trajectory import (
    AttractorState,
    TrajectoryStructure,
    attract,
    orientation_direction,
    plane_rotation,
)


def quarter_circle(n: int = 31, radius: float = 0.15, centre=(0.5, 0.0, 0.3)) -> np.ndarray:
    t = np.linspace(0.0, math.pi / 2, n)
    return np.asarray(centre) + radius * np.c_[np.cos(t), np.sin(t), np.zeros(n)]


def distance_to_polyline(p: np.ndarray, nodes: np.ndarray) -> float:
    a, b = nodes[:-1], nodes[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    return float(np.min(np.linalg.norm(a + t[:, None] * ab - p, axis=1)))


# --------------------------------------------------------------------------- §3.5.1
def test_from_points_components():
    pts = quarter_circle(7)
    s = TrajectoryStructure.from_points(pts)
    assert len(s) == 7
    assert np.allclose(s.vectors, pts - pts[0])
    assert np.allclose(s.origin, pts[0])
    assert np.allclose(s.increments[:-1], np.diff(s.vectors, axis=0))
    assert np.allclose(s.increments[-1], 0.0)
    assert np.allclose(np.linalg.norm(s.directions, axis=1), 1.0)
    assert np.all(np.abs(s.directions) <= 1.0)  # the report's [-1, 1]^3
    assert np.allclose(s.directions[-1], s.directions[-2])
    with pytest.raises(ValueError):
        s.vectors[0, 0] = 1.0  # immutable


def test_from_points_errors_and_duplicates():
    with pytest.raises(ValueError, match="at least 2"):
        TrajectoryStructure.from_points(np.zeros((1, 3)))
    with pytest.raises(ValueError, match="distinct"):
        TrajectoryStructure.from_points(np.zeros((4, 3)))
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        TrajectoryStructure.from_points(np.zeros((4, 2)))
    with pytest.raises(TypeError):
        TrajectoryStructure.from_points("abc")
    pts = np.array([[0, 0, 0], [0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 0, 0]], float)
    s = TrajectoryStructure.from_points(pts)
    assert len(s) == 3
    with pytest.raises(ValueError, match="phis"):
        TrajectoryStructure.from_points(pts, phis=np.zeros(2))


def test_phi_is_in_plane_normal_to_tangent_xy():
    s = TrajectoryStructure.from_points(quarter_circle(31))
    assert np.allclose(s.plane_normal, [0, 0, 1])
    assert np.allclose(s.plane_e1, [1, 0, 0]) and np.allclose(s.plane_e2, [0, 1, 0])
    # counter-clockwise circle: tangent angle θ+90°, its normal θ+180° (towards the centre)
    theta = np.linspace(0.0, 90.0, 31)
    expected = np.deg2rad(theta[1:-1] + 180.0)
    assert np.allclose(s.phis[1:-1], expected, atol=1e-9)
    assert np.all((s.phis >= 0) & (s.phis < 2 * math.pi))


def test_phi_for_tilted_3d_plane_is_orthogonal_to_tangent():
    R = plane_rotation(0.3, 0.7, -0.4)
    pts = quarter_circle(15) @ R.T
    s = TrajectoryStructure.from_points(pts)
    normal_world = R @ np.array([0.0, 0.0, 1.0])
    assert abs(abs(s.plane_normal @ normal_world) - 1.0) < 1e-9
    dirs = orientation_direction(s.phis, s.plane_e1, s.plane_e2)
    tangents = np.vstack([s.directions[0], s.directions[:-2] + s.directions[1:-1],
                          s.directions[-1]])
    assert np.allclose(np.einsum("ij,ij->i", dirs, tangents), 0.0, atol=1e-9)
    assert np.allclose(dirs @ s.plane_normal, 0.0, atol=1e-9)


def test_straight_line_has_defined_plane_and_phi():
    pts = np.c_[np.linspace(0, 0.3, 5), np.zeros(5), np.zeros(5)]
    s = TrajectoryStructure.from_points(pts)
    assert np.allclose(s.plane_normal, [0, 0, 1])
    assert np.allclose(s.phis, math.pi / 2)
    vertical = np.c_[np.zeros(4), np.zeros(4), np.linspace(0, 0.3, 4)]
    sv = TrajectoryStructure.from_points(vertical)
    assert abs(sv.plane_normal @ [0, 0, 1]) < 1e-9


# --------------------------------------------------------------------------- §3.5.3
def test_smoothing_reduces_jitter_and_keeps_ends():
    rng = np.random.default_rng(0)
    clean = quarter_circle(31)
    noisy = clean + rng.normal(0.0, 1.5e-3, clean.shape) * [1, 1, 1]
    s = TrajectoryStructure.from_points(noisy)
    smoothed = s.smooth(0.0, 0.5, iterations=3)
    assert np.allclose(smoothed.vectors[0], 0.0)
    assert np.allclose(smoothed.vectors[-1], s.vectors[-1])

    def roughness(v):
        return float(np.sum(np.linalg.norm(v[2:] - 2 * v[1:-1] + v[:-2], axis=1) ** 2))

    assert roughness(smoothed.vectors) < 0.2 * roughness(s.vectors)
    err_before = np.abs(s.vectors + noisy[0] - clean).max()
    err_after = np.abs(smoothed.vectors + noisy[0] - clean).max()
    assert err_after < err_before
    assert len(smoothed) == len(s)


def test_smoothing_rule_single_node():
    pts = np.array([[0, 0, 0], [1, 1, 0], [2, 0, 0]], float)
    s = TrajectoryStructure.from_points(pts)
    # d1 = 2, midpoint (1, 0, 0), d2 = 1 >= eps1 * d1 for eps1 <= 0.5
    one = s.smooth(0.5, 1.0)
    assert np.allclose(one.vectors[1], [1, 0, 0])
    half = s.smooth(0.25, 0.5)
    assert np.allclose(half.vectors[1], [1, 0.5, 0])  # moved towards the midpoint
    none = s.smooth(0.6, 1.0)  # d2 = 1 < 0.6 * 2: no correction
    assert np.allclose(none.vectors, s.vectors)
    assert np.allclose(s.smooth(0.0, 1.0, iterations=0).vectors, s.vectors)


def test_smoothing_report_midpoint_moves_along_incoming_increment():
    pts = np.array([[0, 0, 0], [1, 1, 0], [2, 0, 0]], float)
    s = TrajectoryStructure.from_points(pts)
    out = s.smooth(0.0, 1.0, midpoint="report")
    # x_m = v0 + d1/2 * unit(v1 - v0) = (1, 1)/sqrt2: the node only slides along k_1.d
    assert np.allclose(out.vectors[1], [1 / math.sqrt(2), 1 / math.sqrt(2), 0])


def test_smoothing_argument_errors():
    s = TrajectoryStructure.from_points(quarter_circle(5))
    with pytest.raises(ValueError, match="eps1"):
        s.smooth(1.5, 0.5)
    with pytest.raises(ValueError, match="eps2"):
        s.smooth(0.5, -0.1)
    with pytest.raises(TypeError):
        s.smooth(0.5, 0.5, iterations=1.5)
    with pytest.raises(ValueError, match="midpoint"):
        s.smooth(0.5, 0.5, midpoint="centre")


def test_given_phis_survive_smoothing():
    pts = quarter_circle(6)
    s = TrajectoryStructure.from_points(pts, phis=np.full(6, 0.25))
    assert s.phis_given and np.allclose(s.smooth(0, 0.5).phis, 0.25)


# --------------------------------------------------------------------------- §3.5.2 placing
def test_plane_rotation_conventions():
    x, y, z = np.eye(3)
    q = math.pi / 2
    assert np.allclose(plane_rotation(q, 0, 0) @ x, y)
    assert np.allclose(plane_rotation(0, q, 0) @ x, z)
    assert np.allclose(plane_rotation(0, 0, q) @ y, z)
    a, b, c = 0.3, -1.1, 2.0
    R = plane_rotation(a, b, c)
    expected = plane_rotation(0, 0, c) @ plane_rotation(0, b, 0) @ plane_rotation(a, 0, 0)
    assert np.allclose(R, expected)
    assert np.allclose(R @ R.T, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)


def test_placed_translates_and_rotates_about_start():
    pts = quarter_circle(9)
    s = TrajectoryStructure.from_points(pts)
    start = np.array([0.1, -0.2, 0.4])
    assert np.allclose(s.placed(start), start + s.vectors)
    placed = s.placed(start, math.pi / 2, 0.0, 0.0)
    assert np.allclose(placed[0], start)
    assert np.allclose(placed - start, s.vectors @ plane_rotation(math.pi / 2, 0, 0).T)
    general = s.placed(start, 0.4, -0.3, 1.2)
    d_orig = np.linalg.norm(s.vectors[:, None] - s.vectors[None], axis=2)
    d_new = np.linalg.norm(general[:, None] - general[None], axis=2)
    assert np.allclose(d_orig, d_new)  # congruent
    n, e1, e2 = s.placed_plane(0.4, -0.3, 1.2)
    R = plane_rotation(0.4, -0.3, 1.2)
    assert np.allclose(n, R @ s.plane_normal) and np.allclose(np.cross(n, e1), e2)
    with pytest.raises(ValueError, match=r"\(3,\)"):
        s.placed(np.zeros(2))


# --------------------------------------------------------------------------- persistence
def test_round_trip_through_store(tmp_path):
    s = TrajectoryStructure.from_points(quarter_circle(12)).smooth(0.1, 0.5)
    path = s.save(tmp_path / "traj.json")
    t = TrajectoryStructure.load(path)
    for name in ("vectors", "increments", "directions", "phis", "origin", "plane_normal"):
        assert np.allclose(getattr(t, name), getattr(s, name)), name
    assert t.phis_given == s.phis_given
    d = s.to_dict()
    d["increments"] = d["increments"] + 0.01
    with pytest.raises(ValueError, match="increments"):
        TrajectoryStructure.from_dict(d)
    store.save(tmp_path / "bad.json", "trajectory_structure", {"vectors": np.zeros((1, 3))})
    with pytest.raises(store.StoreError):
        TrajectoryStructure.load(tmp_path / "bad.json")
    store.save(tmp_path / "cal.json", "stereo_calibration", {"P1": 1})
    with pytest.raises(store.StoreError):
        TrajectoryStructure.load(tmp_path / "cal.json")


# --------------------------------------------------------------------------- attraction
def test_plane_test_cases():
    nodes = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]], float)
    phis = np.zeros(4)
    # s < 0: not yet reached
    r = attract(nodes, phis, 1, np.array([0.5, 0.3, 0.0]), tolerance=0.0)
    assert r.target_index == 1 and not r.done
    # s = 0: reached -> next node attracts
    r = attract(nodes, phis, 1, np.array([1.0, 5.0, 0.0]), tolerance=0.0)
    assert r.target_index == 2
    # s > 0 for several planes at once
    r = attract(nodes, phis, 1, np.array([2.5, -1.0, 0.0]), tolerance=0.0)
    assert r.target_index == 3 and np.allclose(r.target_position, nodes[3]) and not r.done
    # the last plane: done
    r = attract(nodes, phis, 2, np.array([3.0, 0.0, 0.0]), tolerance=0.0)
    assert r.target_index == 3 and r.done
    # tolerance before the plane
    r = attract(nodes, phis, 1, np.array([0.9995, 0.0, 0.0]), tolerance=1e-3)
    assert r.target_index == 2


def test_orientation_interpolation_and_wrap():
    nodes = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float)
    phis = np.array([0.2, 0.6, 1.0])
    r = attract(nodes, phis, 1, np.array([0.25, 0.0, 0.0]), tolerance=0.0)
    # dist_v = 0.25, dist_a = 0.75: φ' = (0.75·0.2 + 0.25·0.6)/1
    assert r.phi == pytest.approx(0.3)
    wrap = np.deg2rad([350.0, 10.0, 20.0])
    r = attract(nodes, wrap, 1, np.array([0.5, 0.0, 0.0]), tolerance=0.0)
    assert math.isclose(math.remainder(r.phi, 2 * math.pi), 0.0, abs_tol=1e-12)
    r = attract(nodes, wrap, 1, np.array([0.25, 0.0, 0.0]), tolerance=0.0)
    assert r.phi == pytest.approx(np.deg2rad(355.0))


def test_attract_argument_errors():
    nodes = np.array([[0, 0, 0], [1, 0, 0]], float)
    with pytest.raises(ValueError, match="current_index"):
        attract(nodes, np.zeros(2), 0, np.zeros(3))
    with pytest.raises(ValueError, match="current_index"):
        attract(nodes, np.zeros(2), 2, np.zeros(3))
    with pytest.raises(TypeError, match="current_index"):
        attract(nodes, np.zeros(2), 1.0, np.zeros(3))
    with pytest.raises(ValueError, match="phis"):
        attract(nodes, np.zeros(3), 1, np.zeros(3))
    with pytest.raises(ValueError, match="at least 2"):
        attract(nodes[:1], np.zeros(1), 1, np.zeros(3))
    with pytest.raises(ValueError, match="position"):
        attract(nodes, np.zeros(2), 1, np.zeros(2))


def _follow(state, start, obstacle=None, vmax=2e-3, steps=2000):
    """Point-mass follower: moves at most vmax towards the attractor; cannot enter a sphere."""
    p = np.array(start, float)
    path, indices = [p.copy()], []
    for _ in range(steps):
        r = state.update(p)
        indices.append(r.target_index)
        if r.done:
            break
        step = r.target_position - p
        dist = np.linalg.norm(step)
        if dist > vmax:
            step *= vmax / dist
        p = p + step
        if obstacle is not None:
            c, radius = obstacle
            off = p - c
            if np.linalg.norm(off) < radius:  # held off: pushed back onto the surface
                p = c + radius * off / np.linalg.norm(off)
        path.append(p.copy())
    return np.array(path), indices, r


def test_follower_traverses_placed_trajectory():
    s = TrajectoryStructure.from_points(quarter_circle(31))
    start = np.array([0.2, 0.1, 0.5])
    nodes = s.placed(start, 0.5, 0.2, -0.3)
    state = AttractorState(nodes, s.phis)
    path, indices, last = _follow(state, start)
    assert last.done and last.target_index == len(s) - 1
    assert np.all(np.diff(indices) >= 0)
    assert max(distance_to_polyline(p, nodes) for p in path) < 1e-9
    assert np.linalg.norm(path[-1] - nodes[-1]) < 2e-3


def test_follower_starting_beside_the_start_joins_trajectory():
    """Fig. 22b, left: starting somewhere beside the starting point."""
    s = TrajectoryStructure.from_points(quarter_circle(31))
    nodes = s.placed(np.zeros(3))
    state = AttractorState(nodes, s.phis)
    path, _, last = _follow(state, np.array([0.03, -0.02, 0.01]))
    assert last.done
    tail = path[len(path) // 3:]
    assert max(distance_to_polyline(p, nodes) for p in tail) < 1.5e-3


def test_follower_held_off_a_node_returns_to_trajectory():
    """Fig. 22b: an obstacle keeps the gripper away from node 12; node 13 takes over."""
    s = TrajectoryStructure.from_points(quarter_circle(31))
    nodes = s.placed(np.array([0.4, 0.0, 0.3]))
    j, radius = 12, 0.005
    back = nodes[j] - nodes[j - 1]
    back /= np.linalg.norm(back)
    side = np.cross([0.0, 0.0, 1.0], back)
    centre = nodes[j] - 0.3 * radius * back + 0.5 * radius * side  # node j inside the sphere
    state = AttractorState(nodes, s.phis)
    path, indices, last = _follow(state, nodes[0], obstacle=(centre, radius))
    assert last.done
    assert min(np.linalg.norm(path - nodes[j], axis=1)) > 0.2 * radius  # never reached
    assert max(distance_to_polyline(p, nodes) for p in path) > 0.3 * radius  # deviated
    assert np.all(np.linalg.norm(path - centre, axis=1) >= radius - 1e-12)
    # after the obstacle the follower is back on the learned trajectory
    after = [p for p, i in zip(path[1:], indices, strict=False) if i >= j + 2]
    assert len(after) > 20
    assert max(distance_to_polyline(p, nodes) for p in after[5:]) < 5e-4
    assert np.linalg.norm(path[-1] - nodes[-1]) < 2e-3


def test_node_blocked_head_on_needs_stall_rule():
    s = TrajectoryStructure.from_points(quarter_circle(31))
    nodes = s.placed(np.zeros(3))
    j, radius = 10, 0.005
    obstacle = (nodes[j].copy(), radius)  # centred on the node: its plane is never crossed
    stuck = AttractorState(nodes, s.phis)
    _, indices, last = _follow(stuck, nodes[0], obstacle=obstacle, steps=400)
    assert not last.done and indices[-1] == j
    free = AttractorState(nodes, s.phis, stall_updates=10)
    path, indices, last = _follow(free, nodes[0], obstacle=obstacle)
    assert last.done and free.skipped == [j]
    after = [p for p, i in zip(path[1:], indices, strict=False) if i >= j + 3]
    assert max(distance_to_polyline(p, nodes) for p in after) < 1.5e-3


def test_attractor_state_from_structure_and_reset():
    s = TrajectoryStructure.from_points(quarter_circle(5))
    st = AttractorState.from_structure(s, np.zeros(3), 0.1, 0.0, 0.0)
    r = st.update(st.nodes[-1] + 1.0 * (st.nodes[-1] - st.nodes[-2]))
    assert r.done and st.done
    assert st.update(np.zeros(3)).done
    st.reset()
    assert st.index == 1 and not st.done
    with pytest.raises(TypeError):
        AttractorState.from_structure("x", np.zeros(3))


def test_taubin_smoothing_keeps_a_circle_and_removes_jitter():
    angles = np.radians(3.0) * np.arange(31)
    circle = np.c_[0.17 * np.cos(angles), 0.17 * np.sin(angles), np.zeros(31)]
    exact = TrajectoryStructure.from_points(circle)

    def off_circle(s):
        v = s.origin + s.vectors
        return np.abs(np.hypot(v[:, 0], v[:, 1]) - 0.17).max()

    # the report's smoothing (§3.5.3) shrinks the circle; λ|μ keeps it
    assert off_circle(exact.smooth(0.0, 0.5, 3)) > 4e-4
    assert off_circle(exact.smooth_taubin()) < 1e-4
    rng = np.random.default_rng(0)
    noisy = TrajectoryStructure.from_points(circle + rng.normal(0, 2e-4, circle.shape))
    smoothed = noisy.smooth_taubin()
    assert off_circle(smoothed) < off_circle(noisy)
    assert smoothed.vectors[-1] == pytest.approx(noisy.vectors[-1])
    with pytest.raises(ValueError, match="lam"):
        noisy.smooth_taubin(lam=0.5, mu=-0.4)
    with pytest.raises(ValueError, match="iterations"):
        noisy.smooth_taubin(iterations=-1)


def test_spline_smoothing_smooths_the_end_nodes_too():
    """Noise as a stereo pair looking down measures it (0.3 mm in depth, 0.1 mm across):
    the neighbour rules keep the end nodes' errors, the spline smooths them too."""
    angles = np.radians(3.0) * np.arange(31)
    circle = np.c_[0.17 * np.cos(angles), 0.17 * np.sin(angles), np.full(31, 0.1)]
    rng = np.random.default_rng(1)

    def off_circle(s):
        n = s.origin + s.vectors
        return np.hypot(np.hypot(n[:, 0], n[:, 1]) - 0.17, n[:, 2] - 0.1)

    worst = {"spline": [], "taubin": []}
    ends = {"spline": [], "raw": []}
    for _ in range(30):
        noisy = TrajectoryStructure.from_points(
            circle + rng.normal(0.0, 1.0, circle.shape) * [1e-4, 1e-4, 3e-4])
        spline, taubin = noisy.smooth_spline(), noisy.smooth_taubin()
        worst["spline"].append(off_circle(spline).max())
        worst["taubin"].append(off_circle(taubin).max())
        ends["spline"].append(off_circle(spline)[[0, -1]].max())
        ends["raw"].append(off_circle(noisy)[[0, -1]].max())
    assert np.mean(worst["spline"]) < 0.8 * np.mean(worst["taubin"])
    assert np.mean(ends["spline"]) < 0.9 * np.mean(ends["raw"])
    exact = TrajectoryStructure.from_points(circle).smooth_spline()
    assert off_circle(exact).max() < 5e-5
    # stop numbers with a gap (a stop left out) are allowed, and must increase
    kept = np.r_[0:10, 11:31]
    TrajectoryStructure.from_points(circle[kept]).smooth_spline(kept)
    with pytest.raises(ValueError, match="stops"):
        TrajectoryStructure.from_points(circle).smooth_spline(np.zeros(31))
    with pytest.raises(ValueError, match="5 nodes"):
        TrajectoryStructure.from_points(circle[:4]).smooth_spline()
