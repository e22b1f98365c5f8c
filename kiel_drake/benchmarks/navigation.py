"""``kiel-drake bench navigation``: the refrigerator's planners side by side (issue #14).

On the same seeds of each layout generator (flanking, blocked, cluttered) it evaluates the
navigator with the additions of issue #14 and the report's field as printed
(``navigation.repairs=false``), both with the goal and the obstacles from the camera, and
reads the full-knowledge baseline (OMPL RRT-Connect on the true geometry, shortened) from
the same trials' rows: one table, one row per planner and layout
(:func:`~kiel_drake.behaviors.fridge.entry.comparison_rows`).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from kiel_drake.behaviors.fridge import entry, load_fridge_scenario
from kiel_drake.behaviors.registry import get
from kiel_drake.evaluation import evaluate

__all__ = ["run", "PLANNERS"]

#: The planners evaluated, with the scenario overrides that make them.
PLANNERS = {"navigator + additions (camera)": [],
            "report's field as printed (camera)": ["navigation.repairs=false"]}


def run(*, seed: int = 100, trials: int = 10, log: Callable[[str], None] = print,
        layouts: Sequence[str] = ("flanking", "blocked", "cluttered"),
        out: Path = Path("kiel_out") / "bench_navigation", workers: int | None = None
        ) -> list[dict[str, Any]]:
    """Evaluate every planner on ``trials`` seeds of every layout; the comparison rows."""
    behaviour = get("fridge")
    workers = workers or min(2, os.cpu_count() or 1)
    seeds = list(range(int(seed), int(seed) + int(trials)))
    knowledge_dir = str(Path(out) / "knowledge")
    runs: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for layout in layouts:
        for planner, overrides in PLANNERS.items():
            scenario = entry.with_layouts(load_fridge_scenario(None, overrides), layout)
            tag = "plain" if overrides else "additions"
            log(f"{planner}, layouts {layout}: {len(seeds)} trials on {workers} worker(s)")
            result = evaluate(behaviour, scenario=scenario, seeds=seeds, workers=workers,
                              out=Path(out) / f"{layout}_{tag}", log=log,
                              options={"knowledge_dir": knowledge_dir})
            runs[(planner, layout)] = list(result.rows)
    return entry.comparison_rows(runs)
