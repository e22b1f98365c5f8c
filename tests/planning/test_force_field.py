"""Force vector field of attractor and RBF-gradient repellers (report §4.5, eq. 14-16)."""

import numpy as np
import pytest

from kiel_drake.planning.force_field import (
    ForceField,
    Navigator,
    NavigatorState,
    RepellerSet,
    attractor_field,
    choose_senses,
    default_gain,
    explore,
    navigate,
    repeller_field,
    repeller_potential,
    sigma_for_clearance,
)


def test_attractor_eq14():
    G = np.array([1.0, 2.0, 3.0])
    P = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 5.0], [1.0, 2.0, 3.0]])
    F = attractor_field(P, G, alpha=0.5)
    assert np.allclose(np.linalg.norm(F[:2], axis=1), 0.5)
    assert np.allclose(F[1], [0.0, 0.0, -0.5])
    assert np.allclose(F[2], 0.0)  # zero at the goal
    assert attractor_field(P[0], G).shape == (3,)


def test_repeller_is_the_gradient_of_eq15_and_points_away():
    H = np.array([0.1, -0.2, 0.3])
    sigma, gain = 0.05, 1.0
    rng = np.random.default_rng(0)
    P = H + rng.uniform(-0.08, 0.08, (20, 3))
    F = repeller_field(P, H, sigma, gain)
    # Central differences of Phi (eq. 15) give the same vector field.
    eps = 1e-6
    num = np.stack(
        [
            (repeller_potential(P + eps * e, H, sigma) - repeller_potential(P - eps * e, H, sigma))
            / (2 * eps)
            for e in np.eye(3)
        ],
        axis=1,
    )
    assert np.allclose(F, num, rtol=1e-5, atol=1e-6)
    # Repels: every vector points away from H (the printed eq. 16 would point towards it).
    assert np.all(np.einsum("ij,ij->i", F, P - H) > 0)
    printed = 2 * (P - H) * repeller_potential(P, H, sigma)[:, None]
    assert np.all(np.einsum("ij,ij->i", printed, P - H) < 0)


@pytest.mark.parametrize("clearance, inaccuracy, alpha", [(0.05, 0.01, 1.0), (0.1, 0.0, 0.3)])
def test_sigma_for_clearance_balances_alpha_at_distance_D(clearance, inaccuracy, alpha):
    D = clearance + inaccuracy
    gain = default_gain(clearance, inaccuracy, alpha)
    sigma = sigma_for_clearance(clearance, inaccuracy, alpha, gain)
    H = np.zeros(3)
    mag = lambda d: np.linalg.norm(repeller_field([d, 0.0, 0.0], H, sigma, gain))  # noqa: E731
    assert mag(D) == pytest.approx(alpha, rel=1e-9)
    # Stronger than the attractor just inside D, weaker outside (decaying side).
    assert mag(0.9 * D) > alpha and mag(0.6 * D) > alpha and mag(1.1 * D) < alpha
    assert sigma < D


def test_sigma_needs_enough_gain():
    with pytest.raises(ValueError, match="gain .* too small"):
        sigma_for_clearance(0.05, 0.01, 1.0, gain=0.01)
    with pytest.raises(ValueError):
        sigma_for_clearance(-0.05, 0.01, 1.0)


def test_field_step_and_grid():
    ff = ForceField([0.0, 0.0, 0.0], alpha=1.0)
    assert ff.add_repeller([[0.2, 0.0, 0.0], [0.2, 0.0, 0.0]], merge_distance=0.001) == 1
    P = np.array([[0.5, 0.0, 0.0], [0.2 + 0.04, 0.0, 0.0], [0.0, 0.0, 0.0]])
    F = ff.field(P)
    assert F.shape == (3, 3)
    assert F[0, 0] < 0  # far away: towards the goal
    assert F[1, 0] > 0  # inside the clearance behind the obstacle: pushed back
    assert np.allclose(ff.field(P[0]), F[0])
    nxt = ff.step(P[0], 0.01)
    assert np.linalg.norm(nxt - P[0]) == pytest.approx(0.01)
    assert np.allclose(ff.step([0.003, 0.0, 0.0], 0.01), 0.0)  # never overshoots the goal
    pts, vec = ff.sample_grid((-0.5, 0.5), (-0.3, 0.3), n=(11, 7))
    assert pts.shape == (7, 11, 3) and vec.shape == (7, 11, 3)
    assert np.allclose(vec[3, 5], ff.field(pts[3, 5]))


def _min_distance(path, obstacles):
    return np.linalg.norm(path[:, None] - np.asarray(obstacles)[None], axis=2).min()


def test_navigates_around_one_obstacle_keeping_clearance():
    obstacle = np.array([[0.1, 0.0, 0.0]])
    r = navigate(
        [0.5, 0.03, 0.0],
        [-0.3, 0.0, 0.0],
        obstacles=obstacle,
        clearance=0.05,
        inaccuracy=0.01,
        step_length=0.005,
    )
    assert r.reached and r.reason == "goal"
    assert np.allclose(r.path[-1], [-0.3, 0.0, 0.0])
    assert _min_distance(r.path, obstacle) >= 0.05
    assert len(r.virtual_repellers) == 0
    assert np.all(np.linalg.norm(np.diff(r.path, axis=0), axis=1) <= 0.005 + 1e-12)


def test_local_minimum_is_escaped():
    # Start, obstacle and goal on one line: the attractor and the repeller cancel in front of
    # the obstacle (a null vector); a virtual repeller there pushes the hand round.
    obstacle = np.array([[0.1, 0.0, 0.0]])
    r = navigate([0.5, 0.0, 0.0], [-0.3, 0.0, 0.0], obstacles=obstacle, max_steps=3000)
    assert r.reached
    assert len(r.virtual_repellers) >= 1
    assert _min_distance(r.path, obstacle) >= 0.05
    # Without local-minimum handling the hand stays stuck.
    stuck = navigate(
        [0.5, 0.0, 0.0],
        [-0.3, 0.0, 0.0],
        obstacles=obstacle,
        max_steps=400,
        null_threshold=0.0,
        stall_window=0,
    )
    assert not stuck.reached and stuck.reason == "max_steps"
    assert np.linalg.norm(stuck.path[-1] - obstacle[0]) == pytest.approx(0.06, abs=0.005)


def test_gap_between_two_obstacles_and_2d():
    obstacles = np.array([[0.1, 0.04], [0.1, -0.04]])  # gap narrower than twice the clearance
    r = navigate([0.5, 0.0], [-0.3, 0.0], obstacles=obstacles, max_steps=3000)
    assert r.reached and r.path.shape[1] == 2
    assert _min_distance(r.path, obstacles) >= 0.05


def test_concave_trap_is_filled_and_left():
    # A cup of obstacle points opening towards the start: a classic potential-field trap.
    a = np.linspace(-np.pi / 2, np.pi / 2, 9)
    cup = np.column_stack([0.1 * np.cos(a), 0.1 * np.sin(a)])
    r = navigate([-0.3, 0.0], [0.4, 0.0], obstacles=cup, max_steps=5000)
    assert r.reached
    assert len(r.virtual_repellers) >= 3
    assert _min_distance(r.path, cup) >= 0.05


def test_obstacles_seen_incrementally():
    obstacles = np.array([[0.1, 0.02, 0.0], [0.1, -0.03, 0.01], [-0.1, 0.05, 0.0]])
    seen_calls = []

    def sense(P):
        seen_calls.append(P)
        near = np.linalg.norm(obstacles - P, axis=1) < 0.15  # camera range
        return obstacles[near]

    r = navigate([0.5, 0.0, 0.0], [-0.3, 0.0, 0.0], sense=sense, max_steps=3000, seed=1)
    assert r.reached
    assert len(seen_calls) == len(r.path) - 1
    assert len(r.repellers) - len(r.virtual_repellers) == 3  # each obstacle added once
    assert _min_distance(r.path, obstacles) >= 0.05


def test_navigate_is_pure_and_navigator_steps():
    ff = ForceField([0.0, 0.0, 0.0])
    ff.add_repeller([0.2, 0.0, 0.0])
    r = navigate([0.4, 0.01, 0.0], [0.0, 0.0, 0.0], field=ff)
    assert r.reached and len(ff.repellers) == 1  # the given field is untouched
    nav = Navigator(ff.copy(), step_length=0.01)
    P = np.array([0.4, 0.01, 0.0])
    for _ in range(500):
        P = nav.advance(P, obstacles=np.zeros((0, 3)))
        if nav.reached:
            break
    assert nav.reached and np.allclose(P, 0.0)


def _walk(nav, P, steps):
    path = []
    for _ in range(steps):
        P = nav.advance(P)
        path.append(P.copy())
    return P, np.array(path)


def test_navigator_state_round_trip_continues_identically():
    """A navigator restored from another's state value continues exactly as the original."""
    ff = ForceField([0.0, 0.0, 0.0], clearance=0.05)
    # A wall across the way: null vectors and stalls, so virtual repellers and nudges happen.
    ff.add_repeller(np.array([[0.2, y, 0.0] for y in np.linspace(-0.02, 0.02, 3)]))
    nav = Navigator(ff, step_length=0.01, seed=4)
    fresh = nav.state
    P, _ = _walk(nav, np.array([0.45, 0.0, 0.0]), 40)
    saved = nav.state
    assert isinstance(saved, NavigatorState) and len(saved.repellers) > 3  # virtual ones
    twin = nav.restored(saved)
    a, path_a = _walk(nav, P.copy(), 60)
    b, path_b = _walk(twin, P.copy(), 60)
    assert np.array_equal(path_a, path_b) and nav.state == twin.state
    # The value is immutable and the restored navigator did not change the saved state.
    assert saved != nav.state
    with pytest.raises(ValueError):
        saved.repellers.centres[0, 0] = 1.0
    # Restoring the state from before the walk starts over: no repellers of the walk.
    again = nav.restored(fresh)
    assert again.state == fresh and len(again.field.repellers) == 3 and not again.reached
    # A new goal moves the attractor, not the repellers.
    moved = nav.restored(saved, goal=np.array([0.0, 0.1, 0.0]))
    assert np.allclose(moved.field.goal, [0.0, 0.1, 0.0])
    assert np.array_equal(moved.field.repellers, saved.repellers.centres)
    assert np.allclose(nav.field.goal, 0.0)


def test_repeller_set_checks_shapes():
    empty = RepellerSet.empty(3)
    assert len(empty) == 0 and empty.centres.shape == (0, 3)
    with pytest.raises(ValueError, match="sigma"):
        RepellerSet(np.zeros((2, 3)), np.ones(3), np.ones(2), np.zeros(2, bool))
    with pytest.raises(TypeError, match="RepellerSet"):
        ForceField([0.0, 0.0, 0.0]).with_repellers(np.zeros((1, 3)))


def test_bad_arguments():
    with pytest.raises(ValueError, match="goal"):
        ForceField(np.zeros((2, 3)))
    ff = ForceField([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="3 coordinates"):
        ff.field([1.0, 2.0])
    with pytest.raises(ValueError, match="NaN"):
        ff.field([np.nan, 0.0, 0.0])
    with pytest.raises(ValueError, match="step_length"):
        ff.step([1.0, 0.0, 0.0], -1.0)
    with pytest.raises(ValueError, match="goal differs"):
        navigate([1.0, 0.0, 0.0], [0.5, 0.0, 0.0], field=ff)
    with pytest.raises(TypeError, match="sense"):
        navigate([1.0, 0.0, 0.0], [0.0, 0.0, 0.0], sense=3)


def _wall(y0, y1, x, n=9):
    """Obstacle points on a short wall across the way (x fixed), at grasp height."""
    return np.column_stack([np.full(n, x), np.linspace(y0, y1, n), np.full(n, 0.4)])


def test_report_field_stalls_head_on_and_circulation_bypasses():
    """A wall straight across the line start → goal: the report's field balances the
    attractor in front of it (null vectors, virtual repellers); with the circulation and the
    side chosen from the points the hand passes it with the clearance."""
    start, goal = np.array([0.0, 0.0, 0.4]), np.array([0.5, 0.02, 0.4])
    wall = _wall(-0.06, 0.08, 0.25)
    plain = navigate(start, goal, obstacles=wall, clearance=0.05, step_length=0.01,
                     max_steps=150)
    ff = ForceField(goal, clearance=0.05, circulation=1.5, planar=True)
    repaired = navigate(start, goal, obstacles=wall, field=ff, step_length=0.01,
                        max_steps=150, choose_sides=True)
    assert repaired.reached
    d = np.linalg.norm(repaired.path[:, None, :2] - wall[None, :, :2], axis=2).min()
    assert d > 0.04
    # The plain field ran into a null vector in front of the wall (a virtual repeller was
    # needed to get on); the circulation bypasses it without one.
    assert len(plain.virtual_repellers) >= 1
    assert len(repaired.virtual_repellers) == 0


def test_choose_senses_takes_the_side_with_room():
    start, goal = np.array([0.0, 0.0, 0.4]), np.array([0.5, 0.0, 0.4])
    blocker = _wall(-0.02, 0.05, 0.25)  # mostly left of the line: pass it on the right ...
    sense = choose_senses(blocker, start, goal, 0.06)
    assert np.all(sense == 1.0)
    # ... unless a second obstacle on the right leaves no room there.
    right = _wall(-0.14, -0.10, 0.25, n=5)
    both = np.vstack([blocker, right])
    sense = choose_senses(both, start, goal, 0.06, cluster_distance=0.03)
    assert np.all(sense[: len(blocker)] == -1.0)


def test_hand_segment_repeller_keeps_the_body_away():
    """A point beside the hand's segment (behind the tool centre) pushes it sideways only
    when the hand length is set; at the tip the first term acts as before."""
    goal = np.array([1.0, 0.0, 0.4])
    point = np.array([[0.35, 0.05, 0.4]])
    tip_only = ForceField(goal, clearance=0.05)
    tip_only.add_repeller(point)
    body = ForceField(goal, clearance=0.05, hand_length=0.2, hand_clearance=0.05)
    body.add_repeller(point)
    P = np.array([0.45, 0.0, 0.4])  # the point is 10 cm behind the tip, 5 cm beside
    assert abs(tip_only.field(P)[1]) < 0.05
    assert body.field(P)[1] < -0.5  # pushed to −y, away from the point
    assert np.isclose(body.hand_distances(P)[0], 0.05)


def test_explore_builds_one_field_from_several_starts():
    goal = np.array([0.5, 0.0, 0.4])
    ff = ForceField(goal, clearance=0.05)
    ff.add_repeller(_wall(-0.03, 0.03, 0.25, n=7))
    starts = np.array([[0.0, y, 0.4] for y in (-0.1, 0.0, 0.1)])
    out = explore(ff, starts, step_length=0.01, max_steps=300)
    assert len(out.runs) == 3
    assert len(out.field.repellers) >= len(ff.repellers)
    assert len(out.field.repellers) == len(out.runs[-1].repellers)
    assert sum(r.reached for r in out.runs) >= 2
