"""The cluster projection of ``bench evaluate`` follows from the measured rows."""

from kiel_drake.benchmarks.scaling import projection_rows


def test_projection_from_the_widest_run():
    rows = [{"behaviour": "b", "workers": 1, "trials": 8, "per_trial_s": 10.0,
             "trials_wall_s": 80.0},
            {"behaviour": "b", "workers": 2, "trials": 8, "per_trial_s": 11.0,
             "trials_wall_s": 50.0}]
    out = projection_rows(rows, trials=1000, machines=(1, 4), cores=16)
    assert [r["machines"] for r in out] == [1, 4]
    assert all(r["per_trial_s"] == 11.0 and r["startup_s"] == 6.0 for r in out)  # 50 - 4 * 11
    # 1000 trials on 16 cores: 63 rounds of 11 s, plus the start-up
    assert out[0]["projected_wall_min"] == round((6 + 63 * 11) / 60, 1)
    assert out[1]["projected_wall_min"] == round((6 + 16 * 11) / 60, 1)
