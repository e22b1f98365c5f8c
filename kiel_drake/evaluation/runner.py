"""Trials of a behaviour over seeds: knowledge once, one built loop, a Context reset per trial.

The behaviour's :class:`~kiel_drake.behaviors.description.Evaluation` says how: ``prepare``
learns or loads the knowledge once, ``make_runner`` builds the closed loop once, and
``runner.run_trial(seed)`` runs one trial from a reset Context. Every trial is a pure
function of (scenario, knowledge, seed).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from kiel_drake.behaviors.description import Behaviour, Measurement

__all__ = ["EvaluationResult", "evaluate"]


@dataclass(kw_only=True)
class EvaluationResult:
    """Rows (one per trial), the summary values and their judged measurements."""

    behaviour: str
    rows: list[dict[str, Any]]
    summary: dict[str, Any]
    measurements: list[Measurement] = field(default_factory=list)
    ok: bool = False
    wall_time: float = 0.0


def evaluate(behaviour: Behaviour, *, scenario: Any, out: Path, seeds: Sequence[int],
             log: Callable[[str], None] = print, progress: bool = True,
             **options: Any) -> EvaluationResult:
    """Run ``behaviour``'s evaluation over ``seeds`` in this process."""
    spec = behaviour.evaluation
    if spec is None:
        raise ValueError(f"behaviour '{behaviour.name}' has no evaluation")
    if len(seeds) == 0:
        raise ValueError("--trials must be at least 1")
    start = time.perf_counter()
    knowledge = spec.prepare(Path(out), scenario=scenario, seed=int(seeds[0]), log=log,
                             **options)
    runner = spec.make_runner(scenario, knowledge, **options)
    rows: list[dict[str, Any]] = []
    bar = tqdm(seeds, desc=f"evaluate {behaviour.name}", unit="trial", disable=not progress)
    for seed in bar:
        t0 = time.perf_counter()
        row = {"seed": int(seed), **runner.run_trial(int(seed))}
        row.setdefault("wall_s", time.perf_counter() - t0)
        row["worker"] = "local"
        rows.append(row)
        done = sum(bool(r["success"]) for r in rows)
        bar.set_postfix_str(f"success {done}/{len(rows)}")
    summary = spec.summarise(rows)
    measurements, ok = behaviour.judge_summary(summary)
    return EvaluationResult(behaviour=behaviour.name, rows=rows, summary=summary,
                            measurements=measurements, ok=ok,
                            wall_time=time.perf_counter() - start)
