"""Evaluation in this process: rows, results file, resume, Ctrl-C, summary (no Ray)."""

from __future__ import annotations

import csv

import fake_behaviour as fake
import pytest

from kiel_drake.evaluation import evaluate
from kiel_drake.evaluation.results import ResultsError, ResultsFile, read_results
from kiel_drake.evaluation.summary import wilson_interval


def _run(tmp_path, seeds, **kwargs):
    return evaluate(fake.BEHAVIOUR, scenario=None, out=tmp_path / "out", seeds=seeds,
                    progress=False, log=lambda m: None, **kwargs)


def test_rows_summary_and_figures(tmp_path):
    result = _run(tmp_path, list(range(10)))
    assert [r["seed"] for r in result.rows] == list(range(10))
    assert all(r["worker"] == "local" for r in result.rows)
    k = sum(r["success"] for r in result.rows)
    assert result.summary["succeeded"] == k and result.summary["trials"] == 10
    low, high = wilson_interval(k, 10)
    assert result.summary["wilson_low"] == pytest.approx(low) and low < k / 10 < high
    assert result.ok == (k / 10 >= 0.5)
    assert {f.name for f in result.figures} == {"error_histograms.png", "success_vs_scene.png"}
    meta, rows = read_results(result.results_path)
    assert meta["behaviour"] == "fake" and len(rows) == 10
    assert rows[3]["error_mm"] == pytest.approx(result.rows[3]["error_mm"])


def test_resume_skips_done_seeds_and_refuses_another_evaluation(tmp_path):
    path = tmp_path / "results.csv"
    _run(tmp_path, [0, 1, 2], results_path=path)
    with pytest.raises(ResultsError, match="exists"):
        _run(tmp_path, [0, 1, 2], results_path=path)
    before = path.read_bytes()
    with pytest.raises(ResultsError, match="another evaluation"):
        _run(tmp_path, [0, 1, 2, 3], results_path=path, resume=True, options={"scale": 2.0})
    assert path.read_bytes() == before  # nothing overwritten
    result = _run(tmp_path, [0, 1, 2, 3, 4], results_path=path, resume=True)
    assert [r["seed"] for r in result.rows] == [0, 1, 2, 3, 4]
    with open(path) as handle:
        assert sum(1 for _ in handle) == 2 + 5  # header lines + one line per trial


def test_ctrl_c_leaves_a_readable_file_with_the_finished_trials(tmp_path):
    path = tmp_path / "results.csv"
    fake.INTERRUPT_AT.add(4)
    try:
        with pytest.raises(KeyboardInterrupt):
            _run(tmp_path, list(range(8)), results_path=path)
    finally:
        fake.INTERRUPT_AT.clear()
    _, rows = read_results(path)
    assert [r["seed"] for r in rows] == [0, 1, 2, 3]
    # a line cut off by a crash is dropped when reading
    with open(path, "a") as handle:
        handle.write("9,True,")
    _, rows = read_results(path)
    assert len(rows) == 4


def test_parquet_results(tmp_path):
    path = tmp_path / "results.parquet"
    _run(tmp_path, [0, 1, 2], results_path=path)
    meta, rows = read_results(path)
    assert meta["behaviour"] == "fake" and [r["seed"] for r in rows] == [0, 1, 2]


def test_bad_results_files(tmp_path):
    with pytest.raises(ResultsError, match=".csv or .parquet"):
        ResultsFile(tmp_path / "r.txt", {})
    with pytest.raises(ResultsError, match="does not exist"):
        ResultsFile(tmp_path / "missing" / "r.csv", {})
    foreign = tmp_path / "foreign.csv"
    with open(foreign, "w", newline="") as handle:
        csv.writer(handle).writerows([["seed", "x"], [1, 2]])
    with pytest.raises(ResultsError, match="not a kiel_drake results file"):
        ResultsFile(foreign, {"behaviour": "fake"}, resume=True)


def test_no_trials_and_no_workers_are_refused(tmp_path):
    with pytest.raises(ValueError, match="--trials"):
        _run(tmp_path, [])
    with pytest.raises(ValueError, match="--workers"):
        _run(tmp_path, [0], workers=0)


def test_wilson_interval_bounds():
    assert wilson_interval(0, 0) == (0.0, 1.0)
    low, high = wilson_interval(19, 20)
    assert 0.76 < low < 0.77 and 0.99 < high <= 1.0
    with pytest.raises(ValueError):
        wilson_interval(5, 4)
    for n in range(1, 60):  # the interval holds the rate itself, rounding included
        for k in (0, n // 2, n):
            low, high = wilson_interval(k, n)
            assert low <= k / n <= high


def test_success_figure_with_every_trial_succeeded(tmp_path):
    from kiel_drake.evaluation.summary import write_summary_figures

    rows = [{"success": True, "offset": 0.01 * k, "error_mm": 0.1 * k} for k in range(19)]
    files = write_summary_figures(rows, tmp_path, title="all good", scene_columns=("offset",),
                                  error_columns=("error_mm",))
    assert any(f.name == "success_vs_scene.png" and f.stat().st_size > 0 for f in files)


def test_declared_success_is_checked_against_ground_truth(tmp_path):
    honest = _run(tmp_path / "a", list(range(30)), options={"declare_below": 2.0})
    assert honest.summary["false_successes"] == 0 and honest.summary["false_failures"] == 0
    boastful = _run(tmp_path / "b", list(range(30)), options={"declare_below": 2.6})
    wrong = [r for r in boastful.rows if r["declared_success"] and not r["success"]]
    assert wrong and boastful.summary["false_successes"] == len(wrong)
    assert not boastful.ok
    failed = [m for m in boastful.measurements if m.ok is False]
    assert [m.metric.key for m in failed] == ["false_successes"]
