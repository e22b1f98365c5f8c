"""The goal's axis from reconstructed points (Fig. 26): the group nearest the task's hint,
a circle of the known radius fitted to it."""

import numpy as np

from kiel_drake.planning.goal_points import estimate_goal


def _front_points(centre, radius, eye, n, rng, noise=0.003):
    view = np.arctan2(eye[1] - centre[1], eye[0] - centre[0])
    a = view + rng.uniform(-1.1, 1.1, n)
    xy = np.asarray(centre) + radius * np.column_stack([np.cos(a), np.sin(a)])
    return np.column_stack([xy + rng.normal(0, noise, (n, 2)), rng.uniform(0.33, 0.39, n)])


def test_goal_from_the_points_of_the_object_nearest_the_hint():
    rng = np.random.default_rng(0)
    eye = np.array([0.56, 0.1, 0.4])
    goal, left, right = np.array([0.865, 0.025]), np.array([0.80, 0.2]), np.array([0.79, -0.17])
    pts = np.vstack([_front_points(c, 0.03, eye, 25, rng) for c in (goal, left, right)])
    est = estimate_goal(pts, [0.86, 0.0], 0.03, viewpoint=eye)
    assert est.found and est.n_points == 25
    assert np.linalg.norm(est.xy - goal) < 0.006  # the axis, not the visible face
    # The camera's axis (+x) as the viewing direction: the same within a few mm.
    assert np.linalg.norm(estimate_goal(pts, [0.86, 0.0], 0.03).xy - goal) < 0.008
    # Nothing near the hint: not found, the hint comes back.
    far = estimate_goal(pts[25:], [0.86, 0.0], 0.03, viewpoint=eye)
    assert not far.found and np.allclose(far.xy, [0.86, 0.0])
    # Points outside the label band are ignored.
    none = estimate_goal(pts, [0.86, 0.0], 0.03, viewpoint=eye, z_band=(0.5, 0.6))
    assert not none.found
