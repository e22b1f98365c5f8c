"""The goal's axis from reconstructed points (Fig. 26): the group nearest the task's hint,
a circle of the known radius fitted to it."""

import numpy as np
import pytest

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


def test_goal_from_the_nearest_view_and_the_points_lateral_offsets():
    """With viewpoints, only the nearest view's points place the axis (a far view whose
    points lie 15 mm too near the camera, as flow reconstructs from 0.35 m, does not pull
    the estimate); points bunched at the face's middle place it as well as evenly spread
    ones (each point's lateral offset gives its depth in front of the axis)."""
    rng = np.random.default_rng(1)
    goal = np.array([0.86, 0.01])
    far_eye, near_eye = np.array([0.52, 0.0, 0.46]), np.array([0.66, 0.0, 0.45])
    far = _front_points(goal, 0.03, far_eye, 30, rng)
    far[:, 0] -= 0.015  # the far view's depth bias towards the camera
    near = _front_points(goal, 0.03, near_eye, 30, rng, noise=0.002)
    pts = np.vstack([far, near])
    views = np.vstack([np.tile(far_eye, (30, 1)), np.tile(near_eye, (30, 1))])
    with_views = estimate_goal(pts, [0.86, 0.0], 0.03, viewpoints=views)
    assert with_views.found and with_views.n_points == 30
    assert np.linalg.norm(with_views.xy - goal) < 0.005
    # All points averaged: the far view's bias shows.
    assert np.linalg.norm(estimate_goal(pts, [0.86, 0.0], 0.03).xy - goal) > 0.007
    # Points only within ±25° of the face's middle (no even spread): still the axis.
    a = rng.uniform(-0.45, 0.45, 25) + np.pi
    mid = goal + 0.03 * np.column_stack([np.cos(a), np.sin(a)])
    bunched = np.column_stack([mid + rng.normal(0, 0.001, (25, 2)), np.full(25, 0.36)])
    assert np.linalg.norm(estimate_goal(bunched, [0.86, 0.0], 0.03).xy - goal) < 0.003
    with pytest.raises(ValueError, match="viewpoints"):
        estimate_goal(pts, [0.86, 0.0], 0.03, viewpoints=views[:5])
