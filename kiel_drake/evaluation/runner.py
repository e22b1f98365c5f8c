"""Trials of a behaviour over seeds: knowledge once, one built loop per worker, a Context
reset per trial — in this process (``workers=1``) or on Ray (:mod:`.distributed`).

The behaviour's :class:`~kiel_drake.behaviors.description.Evaluation` says how: ``prepare``
learns or loads the knowledge once, ``make_runner`` builds the closed loop once, and
``runner.run_trial(seed)`` runs one trial from a reset Context. Every trial is a pure
function of (scenario, knowledge, seed), so the same seeds give the same rows with 1 or K
workers (apart from the timing and worker columns). Rows stream to a results file as they
finish (:mod:`.results`); ``resume`` skips the seeds already there.
"""

from __future__ import annotations

import json
import resource
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from kiel_drake.behaviors.description import Behaviour, Measurement, Metric, Target
from kiel_drake.behaviors.description import measurements as measurements_of
from kiel_drake.evaluation.results import ResultsFile
from kiel_drake.evaluation.shipping import ship
from kiel_drake.evaluation.summary import (
    error_statistics,
    success_summary,
    write_summary_figures,
)

__all__ = ["EvaluationResult", "evaluate", "TIMING_COLUMNS"]

#: Columns that differ between runs of the same trial (wall-clock timings, where it ran and
#: the peak memory of the process that ran it, MB).
TIMING_COLUMNS = ("wall_s", "trial_s", "reset_s", "rrt_s", "worker", "worker_mb", "retried")
#: A behaviour reports ``declared_success`` (what it said of itself) beside ``success``
#: (ground truth); neither may contradict the other.
HONESTY_METRICS = (
    Metric(key="false_successes", label="trials the behaviour called a success, ground truth "
           "a failure", target=Target(op="==", bound=0)),
    Metric(key="false_failures", label="trials the behaviour called a failure, ground truth "
           "a success", target=Target(op="==", bound=0)),
)


@dataclass(kw_only=True)
class EvaluationResult:
    """Rows (one per trial, by seed), the summary values and their judged measurements."""

    behaviour: str
    rows: list[dict[str, Any]]
    summary: dict[str, Any]
    measurements: list[Measurement] = field(default_factory=list)
    ok: bool = False
    statistics: list[dict[str, Any]] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    results_path: Path | None = None
    wall_time: float = 0.0
    prepare_time: float = 0.0
    workers: int = 1


def _local_trials(behaviour: Behaviour, scenario: Any, knowledge: Any, seeds: Sequence[int],
                  options: dict[str, Any]) -> Iterator[dict[str, Any]]:
    assert behaviour.evaluation is not None
    runner = behaviour.evaluation.make_runner(scenario, knowledge, **options)
    for seed in seeds:
        start = time.perf_counter()
        row = {"seed": int(seed), **runner.run_trial(int(seed))}
        row["trial_s"] = time.perf_counter() - start
        row["worker"] = "local"
        row["worker_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        yield row


def evaluate(behaviour: Behaviour, *, scenario: Any, out: Path, seeds: Sequence[int],
             workers: int = 1, ray_address: str | None = None,
             results_path: Path | None = None, resume: bool = False,
             log: Callable[[str], None] = print, progress: bool = True,
             options: dict[str, Any] | None = None) -> EvaluationResult:
    """Run ``behaviour``'s evaluation over ``seeds`` (see the module docstring)."""
    spec = behaviour.evaluation
    if spec is None:
        raise ValueError(f"behaviour '{behaviour.name}' has no evaluation")
    if len(seeds) == 0:
        raise ValueError("--trials must be at least 1")
    if int(workers) < 1:
        raise ValueError(f"--workers must be at least 1, got {workers}")
    options = dict(options or {})
    out = Path(out)
    shipped = ship(scenario)
    meta = {"behaviour": behaviour.name, "scenario": shipped.fingerprint,
            "options": json.dumps(options, sort_keys=True, default=str)}
    if results_path is not None:  # checked before anything is created
        results = ResultsFile(results_path, meta, resume=resume)
        out.mkdir(parents=True, exist_ok=True)
    else:
        out.mkdir(parents=True, exist_ok=True)
        results = ResultsFile(out / "results.csv", meta, resume=resume, overwrite=True)
    todo = [int(s) for s in seeds if int(s) not in results.done_seeds]
    if resume:
        log(f"resuming {results.path}: {len(seeds) - len(todo)} of {len(seeds)} trials done")
    start = time.perf_counter()
    distributed = ray_address is not None or int(workers) > 1
    started_ray = False
    prepare_time = 0.0
    try:
        if todo:
            if distributed:
                from kiel_drake.evaluation.distributed import run_trials, start_ray

                started_ray = start_ray(workers=None if ray_address else int(workers),
                                        address=ray_address)
            t0 = time.perf_counter()
            training: dict[str, Any] = {}
            if distributed and spec.trains_in_parallel:
                from kiel_drake.evaluation.distributed import ray_map

                training["map_fn"] = ray_map
            knowledge = spec.prepare(out, scenario=scenario, seed=int(seeds[0]), log=log,
                                     **training, **options)
            prepare_time = time.perf_counter() - t0
            if distributed:
                rows = run_trials(behaviour, shipped, knowledge, todo, options,
                                  workers=None if ray_address else int(workers))
            else:
                rows = _local_trials(behaviour, scenario, knowledge, todo, options)
            bar = tqdm(total=len(todo), desc=f"evaluate {behaviour.name}", unit="trial",
                       disable=not progress)
            succeeded = 0
            for row in rows:
                results.append(row)
                succeeded += bool(row.get("success"))
                bar.update(1)
                bar.set_postfix_str(f"success {succeeded}/{bar.n}")
            bar.close()
    finally:
        if started_ray:
            from kiel_drake.evaluation.distributed import stop_ray

            stop_ray()
    wanted = {int(s) for s in seeds}
    rows_by_seed = sorted((r for r in results.rows if int(r["seed"]) in wanted),
                          key=lambda r: int(r["seed"]))
    summary = {**success_summary(rows_by_seed), **spec.summarise(rows_by_seed)}
    measurements, ok = behaviour.judge_summary(
        {k: v for k, v in summary.items() if k in {m.key for m in spec.summary_metrics}})
    judged = [r for r in rows_by_seed if "declared_success" in r]
    if judged:  # what the behaviour said about itself, checked against ground truth
        summary["false_successes"] = sum(bool(r["declared_success"]) and not r["success"]
                                         for r in judged)
        summary["false_failures"] = sum(not r["declared_success"] and bool(r["success"])
                                        for r in judged)
        honesty = measurements_of(HONESTY_METRICS,
                                  {m.key: summary[m.key] for m in HONESTY_METRICS})
        measurements += honesty
        ok = ok and all(m.ok is not False for m in honesty)
    figures = write_summary_figures(rows_by_seed, out, title=f"evaluate {behaviour.name}",
                                    error_columns=spec.error_columns,
                                    scene_columns=spec.scene_columns)
    return EvaluationResult(
        behaviour=behaviour.name, rows=rows_by_seed, summary=summary,
        measurements=measurements, ok=ok,
        statistics=error_statistics(rows_by_seed, spec.error_columns), figures=figures,
        results_path=results.path, wall_time=time.perf_counter() - start,
        prepare_time=prepare_time, workers=int(workers))
