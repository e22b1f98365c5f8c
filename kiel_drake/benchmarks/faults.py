"""``kiel-drake bench faults``: the closed loops under camera faults (issue 18).

For each behaviour (``--behaviour NAME[,NAME]``; default: every registered behaviour with
an evaluation whose scenario has a ``camera_faults`` field) the knowledge is prepared once
with clean cameras (calibration, learning: the operator's set-up), then the behaviour's own
evaluation runner (``make_runner`` / ``run_trial``, the loop built once per fault) runs the
same seeds under each fault of :data:`FAULTS`: none, Gaussian noise σ = 8, 3 %
salt-and-pepper, −25 % brightness, 5 % dropped and 2 % frozen frames, seeded per trial.

One printed row per behaviour and fault: trials, successes (ground truth), declared
successes (what the loop itself said, the rows' ``declared_success``), false successes
(declared a success, ground truth a failure), false failures (the other way round) and the
mean of the behaviour's first error column. Every trial's row is streamed to
``OUT/bench_faults/<behaviour>/<fault>.csv`` (:class:`~kiel_drake.evaluation.ResultsFile`);
a later run with the same scenario continues those files, running only the seeds not yet
in them (so an interrupted bench, or faults run in separate processes, are completed).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from kiel_drake.behaviors.description import Behaviour
from kiel_drake.behaviors.registry import BEHAVIOURS, get
from kiel_drake.evaluation.results import ResultsFile
from kiel_drake.evaluation.shipping import ship
from kiel_drake.robot.faults_config import with_faults

__all__ = ["FAULTS", "fault_behaviours", "fault_rows", "summary_row", "run"]

#: (label, command-line form) of the faults measured, in the printed order.
FAULTS: tuple[tuple[str, str], ...] = (
    ("none", "none"),
    ("noise σ=8", "noise=8"),
    ("saltpepper 3 %", "saltpepper=0.03"),
    ("brightness −25 %", "brightness=-0.25"),
    ("drop 5 %", "drop=0.05"),
    ("freeze 2 %", "freeze=0.02"),
)


def _has_faults(behaviour: Behaviour) -> bool:
    if behaviour.evaluation is None:
        return False
    try:
        scenario = behaviour.load_scenario(None, ())
    except Exception:  # a behaviour whose defaults do not load is not benchmarked here
        return False
    return dataclasses.is_dataclass(scenario) and hasattr(scenario, "camera_faults")


def fault_behaviours(names: str | None = None) -> list[Behaviour]:
    """The behaviours named (comma-separated) or, for None, every one with camera faults;
    ``ValueError`` naming ``--behaviour`` for an unknown one or one without them."""
    if names is None:
        return [b for b in BEHAVIOURS if _has_faults(b)]
    chosen = []
    for name in (n.strip() for n in names.split(",")):
        try:
            behaviour = get(name)
        except (KeyError, ValueError) as err:
            raise ValueError(f"--behaviour {name}: {err}") from None
        if not _has_faults(behaviour):
            raise ValueError(f"--behaviour {name}: its scenario has no camera_faults field "
                             "(or it has no evaluation)")
        chosen.append(behaviour)
    return chosen


def summary_row(behaviour: str, fault: str, rows: Sequence[dict[str, Any]],
                error_column: str | None) -> dict[str, Any]:
    """The printed row of one behaviour under one fault."""
    judged = [r for r in rows if "declared_success" in r]
    errors = [float(r[error_column]) for r in rows if error_column and isinstance(
        r.get(error_column), (int, float)) and not isinstance(r.get(error_column), bool)
        and math.isfinite(float(r[error_column]))]
    return {
        "behaviour": behaviour, "fault": fault, "trials": len(rows),
        "success": sum(bool(r["success"]) for r in rows),
        "declared success": sum(bool(r["declared_success"]) for r in judged)
        if judged else "-",
        "false successes": sum(bool(r["declared_success"]) and not r["success"]
                               for r in judged) if judged else "-",
        "false failures": sum(not r["declared_success"] and bool(r["success"])
                              for r in judged) if judged else "-",
        "error mean": f"{sum(errors) / len(errors):.3f} {error_column}" if errors else "-",
    }


def fault_rows(behaviour: Behaviour, *, seeds: Sequence[int], out: Path,
               faults: Sequence[tuple[str, str]] = FAULTS,
               log: Callable[[str], None] = print, knowledge: Any = None
               ) -> list[dict[str, Any]]:
    """The summary rows of ``behaviour`` under each fault (see the module docstring);
    ``knowledge``: the behaviour's prepared knowledge (default: prepared here, once)."""
    spec = behaviour.evaluation
    assert spec is not None
    scenario = behaviour.load_scenario(None, ())
    folder = Path(out) / "bench_faults" / behaviour.key
    folder.mkdir(parents=True, exist_ok=True)
    prepared = [knowledge]

    def ready() -> Any:  # prepared once, and only if a trial is left to run
        if prepared[0] is None:
            t0 = time.perf_counter()
            prepared[0] = spec.prepare(folder, scenario=scenario, seed=int(seeds[0]), log=log)
            log(f"{behaviour.name}: knowledge ready in {time.perf_counter() - t0:.0f} s")
        return prepared[0]

    error_column = spec.error_columns[0] if spec.error_columns else None
    summary = []
    for label, text in faults:
        faulty = with_faults(scenario, text)
        path = folder / f"{text.replace('=', '_')}.csv"
        results = ResultsFile(path, {"behaviour": behaviour.name,
                                     "scenario": ship(faulty).fingerprint, "options": text},
                              resume=path.exists())
        todo = [int(s) for s in seeds if int(s) not in results.done_seeds]
        start = time.perf_counter()
        if todo:
            runner = spec.make_runner(faulty, ready())
            bar = tqdm(todo, desc=f"{behaviour.name} {label}", unit="trial")
            for seed in bar:
                results.append({"seed": seed, **runner.run_trial(seed)})
                bar.set_postfix_str(f"success {sum(bool(r['success']) for r in results.rows)}"
                                    f"/{len(results.rows)}")
            bar.close()
        wanted = {int(s) for s in seeds}
        rows = [r for r in results.rows if int(r["seed"]) in wanted]
        row = summary_row(behaviour.name, label, rows, error_column)
        log(" | ".join(f"{k} {v}" for k, v in row.items())
            + f" | {len(todo)} trials run in {time.perf_counter() - start:.0f} s")
        summary.append(row)
    return summary


def run(*, seed: int = 0, trials: int = 10, log: Callable[[str], None] = print,
        behaviour: str | None = None, out: Path = Path("kiel_out")) -> list[dict[str, Any]]:
    """The fault rows of every chosen behaviour (seeds 100 + seed ...)."""
    chosen = fault_behaviours(behaviour)
    if not chosen:
        raise ValueError("no registered behaviour has camera faults in its scenario")
    seeds = list(range(100 + int(seed), 100 + int(seed) + int(trials)))
    rows: list[dict[str, Any]] = []
    for b in chosen:
        rows += fault_rows(b, seeds=seeds, out=out, log=log)
    return rows
