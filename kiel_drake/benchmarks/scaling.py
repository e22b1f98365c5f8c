"""``kiel-drake bench evaluate``: how evaluations scale with workers (report ch. 4 trained on
a four-processor workstation; here trials and fits run on Ray).

For each behaviour (default: arrange and fridge) the same seeds are evaluated with 1 worker
(in this process) and with 2 workers (a local Ray), knowledge prepared once beforehand.
Printed per run: wall time of the trials, speedup, the overhead per trial beyond the
simulation itself (trial time minus the episode's wall time, and minus the baseline
planner's time where a trial plans one: the fridge's RRT-Connect on the true geometry,
printed beside it as ``planner_s``), the memory of one worker, and whether both runs gave
the same rows (timing columns aside).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from kiel_drake.behaviors.registry import get
from kiel_drake.evaluation import TIMING_COLUMNS, evaluate

__all__ = ["run", "scaling_rows", "projection_rows"]


def _comparable(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


def scaling_rows(name: str, *, trials: int = 8, seed: int = 100, out: Path,
                 log: Callable[[str], None] = print, workers: Sequence[int] = (1, 2)
                 ) -> list[dict[str, Any]]:
    """One row per worker count for behaviour ``name``."""
    behaviour = get(name)
    scenario = behaviour.load_scenario(None, ())
    seeds = list(range(seed, seed + trials))
    out = Path(out) / f"scaling_{behaviour.key}"
    out.mkdir(parents=True, exist_ok=True)  # knowledge may be kept beside it
    # Learn the knowledge once (saved under out), so that both runs only load it.
    assert behaviour.evaluation is not None
    t0 = time.perf_counter()
    behaviour.evaluation.prepare(out, scenario=scenario, seed=seed, log=log)
    log(f"{name}: knowledge ready in {time.perf_counter() - t0:.0f} s")
    rows, reference = [], None
    for k in workers:
        result = evaluate(behaviour, scenario=scenario, out=out, seeds=seeds, workers=k,
                          log=log, progress=True)
        trial = np.array([r.get("trial_s", np.nan) for r in result.rows], dtype=float)
        sim = np.array([r.get("wall_s", np.nan) for r in result.rows], dtype=float)
        planner = np.array([r.get("rrt_s", 0.0) or 0.0 for r in result.rows], dtype=float)
        same = reference is None or _comparable(result.rows) == _comparable(reference)
        reference = reference or result.rows
        rows.append({
            "behaviour": name, "workers": k, "trials": len(result.rows),
            "succeeded": result.summary["succeeded"],
            "wall_s": round(result.wall_time, 1),
            "trials_wall_s": round(result.wall_time - result.prepare_time, 1),
            "per_trial_s": round(float(np.nanmean(trial)), 2),
            "overhead_per_trial_s": round(float(np.nanmean(trial - sim - planner)), 3),
            "planner_s": round(float(np.nanmean(planner)), 2),
            # the peak resident memory of a process that ran trials (the driver for 1 worker)
            "worker_memory_mb": round(max((float(r.get("worker_mb") or 0.0)
                                           for r in result.rows), default=0.0)),
            "same_rows_as_1": same,
        })
    base = rows[0]["trials_wall_s"]
    for row in rows:
        row["speedup"] = round(base / row["trials_wall_s"], 2) if row["trials_wall_s"] else 0
    return rows


def projection_rows(rows: Sequence[dict[str, Any]], *, trials: int = 1000,
                    machines: Sequence[int] = (1, 4, 16), cores: int = 16
                    ) -> list[dict[str, Any]]:
    """A projection on paper: ``trials`` trials on N machines of ``cores`` cores each.

    From the run with the most workers: its time per trial (with every core busy, so memory
    and cache contention included) and its start-up (the trials' wall time minus
    ``ceil(trials / workers)`` trial times: Ray actors started, loops built, knowledge
    shipped). Wall time ≈ start-up + ceil(trials / (N · cores)) · time per trial; it assumes
    trials of the same length, one worker per core, and a start-up that does not grow with N.
    """
    out = []
    for name in dict.fromkeys(r["behaviour"] for r in rows):
        widest = max((r for r in rows if r["behaviour"] == name), key=lambda r: r["workers"])
        per_trial = float(widest["per_trial_s"])
        rounds = -(-int(widest["trials"]) // int(widest["workers"]))
        startup = max(0.0, float(widest["trials_wall_s"]) - rounds * per_trial)
        for n in machines:
            wall = startup + -(-int(trials) // (n * cores)) * per_trial
            out.append({"behaviour": name, "machines": n, "cores": n * cores,
                        "trials": int(trials), "per_trial_s": per_trial,
                        "startup_s": round(startup, 1), "projected_wall_min": round(wall / 60, 1)})
    return out


def run(*, seed: int = 100, trials: int = 8, log: Callable[[str], None] = print,
        behaviours: Sequence[str] = ("arrange", "fridge"), out: Path = Path("kiel_out")
        ) -> list[dict[str, Any]]:
    """The scaling rows of each behaviour in ``behaviours``."""
    from kiel_drake.behaviors.description import format_table

    rows = []
    for name in behaviours:
        rows += scaling_rows(name, trials=trials, seed=seed, out=out, log=log)
    log("projection for 1,000 trials on N 16-core machines (from the 2-worker run)\n"
        + format_table(projection_rows(rows)))
    return rows
