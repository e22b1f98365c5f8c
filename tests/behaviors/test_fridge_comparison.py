"""The refrigerator's planners in one table (issue #14 item 4): navigator, the report's
field as printed, and RRT-Connect on the true geometry, on the same layouts."""

from types import SimpleNamespace

import pytest

from kiel_drake.behaviors.fridge import entry
from kiel_drake.benchmarks import navigation
from kiel_drake.benchmarks.catalog import BENCHMARKS


def _row(seed, reached, collided, path, clearance, rrt=0.3, message=""):
    return {"seed": seed, "reached": str(reached), "collided": str(collided), "path_m": path,
            "min_clearance_mm": clearance, "message": message, "rrt_length": rrt,
            "rrt_clearance_mm": 25.0}


def test_comparison_rows_count_reached_collisions_and_read_the_baseline_once_per_layout():
    runs = {("navigator", "blocked"): [_row(1, True, False, 0.40, 12.0),
                                       _row(2, False, True, 0.50, -3.0, message="stopped: x")],
            ("plain", "blocked"): [_row(1, False, True, 0.35, -8.0), _row(2, True, False,
                                                                        0.45, 11.0)]}
    rows = entry.comparison_rows(runs)
    planners = [r["planner"] for r in rows]
    assert planners.count("RRT-Connect (OMPL, true geometry)") == 1
    nav = next(r for r in rows if r["planner"] == "navigator")
    assert (nav["trials"], nav["reached"], nav["collisions"], nav["stopped_msg"]) == (2, 1, 1, 1)
    assert nav["path_m_mean"] == pytest.approx(0.40)  # over the reached trials only
    assert nav["min_clearance_mm"] == pytest.approx(-3.0)
    rrt = next(r for r in rows if r["planner"].startswith("RRT"))
    assert rrt["reached"] == 2 and rrt["path_m_mean"] == pytest.approx(0.3)


def test_bench_navigation_runs_both_fields_on_the_same_seeds_of_every_layout(monkeypatch,
                                                                            tmp_path):
    calls = []

    def fake_evaluate(behaviour, *, scenario, seeds, workers, out, log, options):
        calls.append((scenario.layouts.generator, scenario.navigation.repairs, tuple(seeds)))
        return SimpleNamespace(rows=[_row(s, True, False, 0.31, 15.0) for s in seeds])

    monkeypatch.setattr(navigation, "evaluate", fake_evaluate)
    rows = navigation.run(seed=100, trials=2, out=tmp_path, log=lambda *_: None, workers=1)
    assert sorted(calls) == sorted((layout, repairs, (100, 101))
                                   for layout in ("flanking", "blocked", "cluttered")
                                   for repairs in (True, False))
    assert len(rows) == 3 * 3  # two fields and the baseline per layout
    assert "navigation" in BENCHMARKS
