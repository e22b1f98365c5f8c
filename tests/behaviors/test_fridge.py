"""Behaviour 4 (refrigerator, report ch. 4): scene, objects, calibration dots, IK mixture,
knowledge files."""

import json
import pickle

import cv2
import numpy as np
import pytest

from kiel_drake import store
from kiel_drake.behaviors import fridge
from kiel_drake.behaviors.fridge import calibration, ik, objects, scene
from kiel_drake.learning.hme import HMEReconstructor
from kiel_drake.learning.ik_mixture import IKMixture
from kiel_drake.robot.station import build_station, station_plant
from kiel_drake.robot.tool_point import arm_segments, tcp_positions
from kiel_drake.vision.calibration_dots import detect_dots, find_marker, grid_indices


@pytest.fixture(scope="module")
def mixture(fridge_ik):
    return fridge_ik  # tests/conftest.py: fitted once for the fridge modules


@pytest.fixture(scope="module")
def scenario():
    return fridge.load_fridge_scenario()


def test_default_scenario_is_fig25(scenario):
    """The defaults hold the old module's constants: the middle can, a can on the left, the
    bottle on the right, the hand in front of the cabinet at grasp height."""
    a = fridge.scenario_arrangement(scenario)
    assert (a.goal.kind, a.goal.x, a.goal.y) == ("goal_can", 0.86, 0.0)
    assert [(o.kind, o.x, o.y) for o in a.obstacles] == [("can", 0.80, 0.15),
                                                         ("bottle", 0.79, -0.15)]
    assert a.start == (0.56, 0.0, 0.375)
    assert np.allclose(scene.goal_position(scenario, a), [0.86, 0.0, 0.375])
    assert np.allclose(scene.pre_goal_position(scenario, a), [0.74, 0.0, 0.375])


def test_station_stands_the_arrangement_on_the_shelf_and_parks_the_rest(scenario):
    a = fridge.Arrangement(goal=fridge.Placement(kind="goal_can", x=0.85, y=0.02),
                           obstacles=(fridge.Placement(kind="carton", x=0.80, y=0.18, yaw=0.4),
                                      fridge.Placement(kind="can", x=0.78, y=-0.16)),
                           start=(0.56, 0.0, 0.375))
    plant = station_plant(build_station(objects.station_scenario(scenario, a)))
    context = plant.CreateDefaultContext()
    placed = objects.assign_pool(scenario, a)
    assert placed["goal_can_0"][0] == "goal" and placed["carton_0"][0] == "obstacles[0]"
    assert placed["can_0"][0] == "obstacles[1]" and placed["can_1"] is None
    for index, (_, model) in enumerate(objects.pool_models(scenario)):
        body = plant.GetBodyByName(objects.BODY, plant.GetModelInstanceByName(model))
        assert body.is_floating_base_body()
        X = plant.EvalBodyPoseInWorld(context, body)
        if placed[model] is None:
            assert np.allclose(X.translation(), objects.parking_position(scenario, index))
            assert X.translation()[0] < 0  # behind the robot
        else:
            p = placed[model][1]
            assert np.allclose(X.translation()[:2], (p.x, p.y), atol=1e-9)
            assert abs(X.translation()[2] - scenario.shelf.top) < 0.001
    carton = plant.GetBodyByName(objects.BODY, plant.GetModelInstanceByName("carton_0"))
    yaw = np.arctan2(*plant.EvalBodyPoseInWorld(context, carton).rotation().matrix()[[1, 0], 0])
    assert abs(yaw - 0.4) < 1e-9
    with pytest.raises(ValueError, match="no free 'bottle'"):
        objects.assign_pool(scenario, fridge.Arrangement(
            goal=a.goal, obstacles=(fridge.Placement(kind="bottle", x=0.8, y=0.15),) * 2,
            start=a.start))


def test_label_patches_become_one_box_mesh_per_colour(scenario):
    patch = ((0.1, 0.0, 0.05), np.pi / 2, (0.002, 0.02, 0.01), (0.1, 0.1, 0.1, 1.0))
    lines = objects.patches_obj([patch]).splitlines()
    v = np.array([[float(x) for x in ln.split()[1:]] for ln in lines if ln.startswith("v ")])
    assert len(v) == 24 and sum(ln.startswith("f ") for ln in lines) == 6
    # turned by 90 degrees: thickness along y, width along x
    np.testing.assert_allclose(v.min(axis=0), [0.09, -0.001, 0.045], atol=1e-9)
    np.testing.assert_allclose(v.max(axis=0), [0.11, 0.001, 0.055], atol=1e-9)
    for kind in scenario.kinds:
        patches = (objects._cylinder_labels(kind) if kind.shape == "cylinder"
                   else objects._box_labels(kind))
        assert len(patches) >= 24 and len({p[3] for p in patches}) == 2


def test_object_models_have_labels_mass_and_collision(scenario):
    for kind in scenario.kinds:
        text = objects.object_sdf(kind)
        assert text.count("<collision") == (2 if kind.neck else 1)
        assert text.count('name="label_') == 2  # the printed checker band: a mesh per colour
        assert text.count('<mesh><uri>file:') == 2
        assert f"<mass>{kind.mass}</mass>" in text
    assert objects.model_url(scenario.kind("can")) == objects.model_url(scenario.kind("can"))
    assert objects.model_url(scenario.kind("can")).startswith("file://")


def test_random_layouts_flank_the_way_in(scenario, mixture):
    for seed in range(20):
        a = fridge.random_arrangement(scenario, seed)
        assert a == fridge.random_arrangement(scenario, seed)  # a function of the seed
        goal = scene.goal_position(scenario, a)
        assert mixture.contains(goal) and mixture.contains(np.asarray(a.start))
        assert mixture.contains(scene.pre_goal_position(scenario, a))
        left, right = a.obstacles
        for obstacle in (left, right):
            assert 0.02 <= a.goal.x - obstacle.x <= 0.08
            assert abs(obstacle.y - a.goal.y) >= 0.155
        assert left.y > a.goal.y > right.y
        # ... so they stand beside the straight line from the start to the goal.
        assert min(abs(o) for o in scene.line_offsets(scenario, a)) > 0.1
    assert fridge.random_arrangement(scenario, 1) != fridge.random_arrangement(scenario, 2)


def test_rendered_dot_image_is_associated_with_the_sheet():
    renderer = calibration.KinematicRenderer("dot_sheet")
    q = calibration.q_for_camera_down([0.607, -0.004, 0.4])
    image = renderer.image(q)
    assert image.shape == (calibration.IMAGE_SIZE,) * 2
    centres, areas = detect_dots(image)
    marker = find_marker(centres, areas)
    assert centres.shape[0] > 150 and marker is not None
    X_WC = calibration.camera_pose(q)
    R_CW = X_WC.rotation().inverse().matrix()
    ids = grid_indices(centres, marker, (R_CW @ [1, 0, 0])[:2], (R_CW @ [0, 1, 0])[:2])
    ok = ids[:, 0] > -10**6
    assert ok.mean() > 0.9
    # Check the association with the forward kinematics and the distorted camera model.
    p_W = calibration.SHEET_ORIGIN + np.column_stack(
        [ids[ok] * calibration.SHEET_PITCH, np.zeros(ok.sum())])
    p_C = X_WC.inverse().multiply(p_W.T).T
    uv, _ = cv2.projectPoints(p_C.reshape(-1, 1, 3), np.zeros(3), np.zeros(3),
                              calibration.K_NOMINAL,
                              np.array([calibration.K1, calibration.K2, 0, 0]))
    err = np.linalg.norm(uv.reshape(-1, 2) - centres[ok], axis=1)
    assert np.median(err) < 1.0  # wrong association would be off by a pitch (> 10 px)


def test_ik_mixture_accuracy_and_outside_goal(mixture):
    Pt, Qt = ik.ik_samples(100, seed=5, shrink=0.02)
    Qp = mixture.predict(Pt)
    assert np.degrees(np.abs(Qp - Qt)).mean() < 0.5
    assert np.linalg.norm(tcp_positions(Qp) - Pt, axis=1).mean() < 0.004
    with pytest.raises(ValueError, match="outside the trained workspace"):
        mixture.query(np.array([1.3, 0.0, 0.4]))


def test_drake_ik_agrees_with_analytic():
    targets = np.array([[0.7, 0.05, 0.4], [0.85, -0.1, 0.45]])
    Q, secs = ik.drake_ik(targets)
    assert len(secs) == 2
    assert np.allclose(tcp_positions(Q), targets, atol=1e-4)


def test_occupied_space_check(mixture):
    goal = np.array([0.8, 0.0, 0.4])
    segs = arm_segments(mixture.query(goal))
    on_forearm = 0.5 * (segs[1, 0] + segs[1, 1])
    assert fridge.occupied_space_check(mixture, goal, on_forearm[None])
    assert not fridge.occupied_space_check(mixture, goal, np.array([[0.8, 0.4, 0.9]]))
    assert not fridge.occupied_space_check(mixture, goal, np.zeros((0, 3)))
    # The goal can's own corners (around the tool centre point) are not obstacles.
    own = goal + np.array([[0.02, 0.01, 0.0], [-0.03, -0.02, 0.03]])
    assert fridge.occupied_space_check(mixture, goal, own)  # inside the hand segment ...
    from kiel_drake.behaviors.fridge.measurement import not_goal

    kept = not_goal(np.vstack([own, on_forearm]), goal, 0.10)
    assert kept.shape == (1, 3) and np.allclose(kept[0], on_forearm)  # ... but filtered out


def test_knowledge_is_saved_loaded_and_picklable(tmp_path, mixture):
    seq = calibration.record_calibration(n_steps=3)
    hme = calibration.train_reconstructor(seq)
    hme.save(tmp_path / "hme.json")
    mixture.save(tmp_path / "ik_mixture.json")
    knowledge = fridge.prepare(tmp_path, log=lambda m: None)  # loads both files
    assert knowledge.folder == str(tmp_path)
    copy = pickle.loads(pickle.dumps(knowledge))
    p = np.array([0.7, 0.0, 0.4])
    assert np.array_equal(copy.ik.query(p), mixture.query(p))
    pair = seq.pairs[0]
    assert np.allclose(copy.hme.reconstruct(pair.p1, pair.p2),
                       hme.reconstruct(pair.p1, pair.p2), equal_nan=True)
    with pytest.raises(TypeError, match="HMEReconstructor"):
        fridge.FridgeKnowledge(hme=HMEReconstructor(image_size=(320, 320)), ik=mixture)


def test_truncated_or_foreign_network_file(tmp_path, mixture):
    path = tmp_path / "ik.json"
    mixture.save(path)
    assert np.allclose(IKMixture.load(path).query([0.7, 0.0, 0.4]),
                       mixture.query([0.7, 0.0, 0.4]))
    text = path.read_text()
    path.write_text(text[: len(text) // 2])
    with pytest.raises(store.StoreError):
        IKMixture.load(path)
    with pytest.raises(store.StoreError):
        fridge.check_network_file(path)
    foreign = tmp_path / "foreign.json"
    foreign.write_text(json.dumps({"hello": "world"}))
    with pytest.raises(store.StoreError):
        fridge.check_network_file(foreign)
    with pytest.raises(store.StoreError, match="no such knowledge file"):
        fridge.load_knowledge(tmp_path / "nothing")
