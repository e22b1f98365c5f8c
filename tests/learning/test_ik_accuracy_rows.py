"""ik_accuracy_rows (§4.4): the IK mixture's accuracy and speed on held-out samples."""

import numpy as np
import pytest

from kiel_drake.benchmarks.rbf import toy_arm_fk, toy_arm_samples
from kiel_drake.learning.ik_mixture import ik_accuracy_rows


def test_rows_measure_the_toy_arm():
    P, Q = toy_arm_samples(2000, seed=0)
    Pt, Qt = toy_arm_samples(200, seed=1, shrink=0.05)
    (row,) = ik_accuracy_rows(P, Q, toy_arm_fk, test_positions=Pt, test_joints=Qt,
                              name="toy", seed=0)
    assert row["task"] == "ik" and row["source"] == "toy" and row["n_train"] == 2000
    assert row["n_test"] + row["n_test_outside_workspace"] == 200 and row["n_test"] > 150
    assert 0 < row["mean_joint_err_deg"] <= row["max_joint_err_deg"]
    assert 0 < row["mean_pos_err_mm"] < 30 and row["query_us"] > 0
    # Without a test set 20 % of the samples are held out.
    (split,) = ik_accuracy_rows(P, Q, toy_arm_fk, seed=0)
    assert split["n_train"] == 1600


def test_bad_arguments():
    P, Q = toy_arm_samples(100, seed=0)
    with pytest.raises(TypeError, match="fk"):
        ik_accuracy_rows(P, Q, None)
    with pytest.raises(ValueError, match="joints"):
        ik_accuracy_rows(P, Q[:50], toy_arm_fk)
    with pytest.raises(ValueError, match="both"):
        ik_accuracy_rows(P, Q, toy_arm_fk, test_positions=P)
    with pytest.raises(ValueError, match="shape"):
        ik_accuracy_rows(np.zeros((10, 2)), Q[:10], toy_arm_fk)
