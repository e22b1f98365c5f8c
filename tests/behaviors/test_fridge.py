"""Behaviour 4 (refrigerator, report ch. 4): scene, calibration dots, IK mixture, bad input."""

import json

import numpy as np
import pytest

from kiel_drake import store
from kiel_drake.behaviors import fridge, fridge_calibration, fridge_ik
from kiel_drake.learning.ik_mixture import IKMixture
from kiel_drake.robot.station import build_station, station_plant
from kiel_drake.vision.calibration_dots import detect_dots, find_marker, grid_indices


@pytest.fixture(scope="module")
def ik():
    P, Q = fridge_ik.ik_samples(3000, seed=0)
    return IKMixture.fit(P, Q, n_slices=8, n_centres=30)


def test_layout_moves_objects_in_scenario():
    layout = fridge.Layout(goal=(0.85, 0.02), can_left=(0.80, 0.18), bottle=(0.78, -0.16))
    station = build_station(fridge.fridge_scenario(layout))
    plant = station_plant(station)
    ctx = plant.CreateDefaultContext()
    for model, (x, y) in (("can_left", layout.can_left), ("bottle", layout.bottle),
                          ("goal_can", layout.goal)):
        body = plant.GetBodyByName("body", plant.GetModelInstanceByName(model))
        p = plant.EvalBodyPoseInWorld(ctx, body).translation()
        assert np.allclose(p[:2], (x, y), atol=1e-6)
    # The arm starts at the layout's start TCP position.
    q0 = plant.GetPositions(ctx, plant.GetModelInstanceByName("rx90"))
    assert np.allclose(fridge_ik.tcp_position(q0), layout.start, atol=1e-6)


def test_random_layouts_lie_in_the_trained_workspace(ik):
    rng = np.random.default_rng(3)
    for _ in range(20):
        layout = fridge.random_layout(rng)
        assert ik.contains(layout.goal_position) and ik.contains(np.asarray(layout.start))
        # Obstacles never overlap the goal can; they flank the way in, leaving a feasible gap.
        for obstacle in (layout.can_left, layout.bottle):
            assert np.hypot(obstacle[0] - layout.goal[0], obstacle[1] - layout.goal[1]) > 0.13
            assert 0.02 <= layout.goal[0] - obstacle[0] <= 0.08
            assert abs(obstacle[1] - layout.goal[1]) >= 0.155
        assert layout.can_left[1] > layout.goal[1] > layout.bottle[1]
        # The pre-goal of the straight approach lies in the trained workspace too.
        pre = layout.goal_position - [fridge.APPROACH_DISTANCE, 0.0, 0.0]
        assert ik.contains(pre)


def test_rendered_dot_image_is_associated_with_the_sheet():
    renderer = fridge_calibration.KinematicRenderer("dot_sheet")
    q = fridge_calibration._q_for_camera_down([0.607, -0.004, 0.4])
    image = renderer.image(q)
    assert image.shape == (fridge_calibration.IMAGE_SIZE,) * 2
    centres, areas = detect_dots(image)
    marker = find_marker(centres, areas)
    assert centres.shape[0] > 150 and marker is not None
    X_WC = fridge_calibration.camera_pose(q)
    R_CW = X_WC.rotation().inverse().matrix()
    ids = grid_indices(centres, marker, (R_CW @ [1, 0, 0])[:2], (R_CW @ [0, 1, 0])[:2])
    ok = ids[:, 0] > -10**6
    assert ok.mean() > 0.9
    # Check the association with the forward kinematics and the distorted camera model.
    import cv2

    p_W = fridge_calibration.SHEET_ORIGIN + np.column_stack(
        [ids[ok] * fridge_calibration.SHEET_PITCH, np.zeros(ok.sum())])
    p_C = X_WC.inverse().multiply(p_W.T).T
    uv, _ = cv2.projectPoints(p_C.reshape(-1, 1, 3), np.zeros(3), np.zeros(3),
                              fridge_calibration.K_NOMINAL,
                              np.array([fridge_calibration.K1, fridge_calibration.K2, 0, 0]))
    err = np.linalg.norm(uv.reshape(-1, 2) - centres[ok], axis=1)
    assert np.median(err) < 1.0  # wrong association would be off by a pitch (> 10 px)


def test_ik_mixture_accuracy_and_outside_goal(ik):
    Pt, Qt = fridge_ik.ik_samples(100, seed=5, shrink=0.02)
    Qp = ik.predict(Pt)
    assert np.degrees(np.abs(Qp - Qt)).mean() < 0.5
    assert np.linalg.norm(fridge_ik.tcp_positions(Qp) - Pt, axis=1).mean() < 0.004
    with pytest.raises(ValueError, match="outside the trained workspace"):
        ik.query(np.array([1.3, 0.0, 0.4]))


def test_drake_ik_agrees_with_analytic():
    targets = np.array([[0.7, 0.05, 0.4], [0.85, -0.1, 0.45]])
    Q, secs = fridge_ik.drake_ik(targets)
    assert len(secs) == 2
    assert np.allclose(fridge_ik.tcp_positions(Q), targets, atol=1e-4)


def test_occupied_space_check(ik):
    goal = np.array([0.8, 0.0, 0.4])
    q = ik.query(goal)
    segs = fridge_ik.arm_segments(q)
    on_forearm = 0.5 * (segs[1, 0] + segs[1, 1])
    assert fridge.occupied_space_check(ik, goal, on_forearm[None])
    assert not fridge.occupied_space_check(ik, goal, np.array([[0.8, 0.4, 0.9]]))
    assert not fridge.occupied_space_check(ik, goal, np.zeros((0, 3)))
    # The goal can's own corners (around the tool centre point) are not obstacles.
    own = goal + np.array([[0.02, 0.01, 0.0], [-0.03, -0.02, 0.03]])
    assert fridge.occupied_space_check(ik, goal, own)  # inside the hand segment ...
    kept = fridge._not_goal(np.vstack([own, on_forearm]), goal)
    assert kept.shape == (1, 3) and np.allclose(kept[0], on_forearm)  # ... but filtered out


def test_episode_refuses_goal_outside_workspace(ik):
    knowledge = fridge.FridgeKnowledge(hme=None, ik=ik)
    layout = fridge.Layout(goal=(1.2, 0.0))
    with pytest.raises(ValueError, match="outside the trained IK workspace"):
        fridge.run_episode(knowledge, layout)


def test_truncated_or_foreign_network_file(tmp_path, ik):
    path = tmp_path / "ik.json"
    ik.save(path)
    assert np.allclose(IKMixture.load(path).query([0.7, 0.0, 0.4]), ik.query([0.7, 0.0, 0.4]))
    text = path.read_text()
    path.write_text(text[: len(text) // 2])
    with pytest.raises(store.StoreError):
        IKMixture.load(path)
    with pytest.raises(store.StoreError):
        fridge.check_network_file(path)
    foreign = tmp_path / "foreign.json"
    foreign.write_text(json.dumps({"hello": "world"}))
    with pytest.raises(store.StoreError):
        IKMixture.load(foreign)
    with pytest.raises(store.StoreError):
        fridge.check_network_file(foreign)
