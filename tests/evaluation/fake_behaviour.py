"""A behaviour with instant trials for testing the evaluation machinery (no Drake loop).

A trial's row is a pure function of the seed. Two markers steer faults: seed 13 kills its
worker process the first time (a file in ``CRASH_DIR`` records it), seed 66 always does (only
when a test sets ``CRASH_DIR``); a
trial whose seed is in ``INTERRUPT_AT`` raises ``KeyboardInterrupt`` (Ctrl-C).
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

import numpy as np

from kiel_drake.behaviors.description import Behaviour, Evaluation, Metric, RunOutcome, Target

#: Where crashes are recorded; ``None`` (the default: in-process runs) never crashes.
CRASH_DIR: Path | None = None
INTERRUPT_AT: set[int] = set()


def _scenario(path, overrides):
    return None


def _run(out, **kwargs) -> RunOutcome:
    return RunOutcome(values={})


class Runner:
    def __init__(self, knowledge: dict) -> None:
        self.knowledge = knowledge
        self.trials = 0

    def run_trial(self, seed: int) -> dict[str, Any]:
        self.trials += 1
        if seed in INTERRUPT_AT:
            raise KeyboardInterrupt
        marker = CRASH_DIR / f"crashed_{seed}" if CRASH_DIR is not None else None
        if marker is not None and (seed == 66 or (seed == 13 and not marker.exists())):
            marker.touch()
            os._exit(3)
        rng = np.random.default_rng(seed)
        error = float(rng.uniform(0, 3)) * self.knowledge["scale"]
        row = {"success": error < 2.0, "reason": "" if error < 2.0 else "too far",
               "error_mm": error, "offset": float(rng.uniform(-1, 1)), "wall_s": 0.001}
        if "squares" in self.knowledge:
            row["squares_sum"] = sum(self.knowledge["squares"])
            row["training_processes"] = self.knowledge["training_processes"]
        if "declare_below" in self.knowledge:  # what the behaviour says of itself
            row["declared_success"] = error < self.knowledge["declare_below"]
        return row


def _square(x: int) -> tuple[int, int]:
    return x * x, os.getpid()


def prepare(out, *, scenario, seed, log, map_fn=None, **options) -> dict:
    knowledge = {"scale": float(options.get("scale", 1.0))}
    if map_fn is not None:  # "training" on the evaluation's workers
        results = map_fn(_square, list(range(8)))
        knowledge["squares"] = [r[0] for r in results]
        knowledge["training_processes"] = len({r[1] for r in results} - {os.getpid()})
    if "declare_below" in options:
        knowledge["declare_below"] = float(options["declare_below"])
    return knowledge


def make_runner(scenario, knowledge, **options) -> Runner:
    return Runner(knowledge)


def summarise(rows):
    errors = [r["error_mm"] for r in rows if "error_mm" in r]
    return {"error_mean_mm": float(np.mean(errors)) if errors else float("nan")}


BEHAVIOUR = Behaviour(
    name="fake", title="fake", section="-", summary="instant trials for tests",
    load_scenario=_scenario, run=_run, metrics=(),
    evaluation=Evaluation(
        prepare=prepare, make_runner=make_runner, summarise=summarise,
        summary_metrics=(Metric(key="success_rate", label="success",
                                target=Target(op=">=", bound=0.5)),
                         Metric(key="error_mean_mm", label="error", unit="mm")),
        scene_columns=("offset",), error_columns=("error_mm",)),
)


#: The same behaviour, whose knowledge is "trained" on the evaluation's workers.
TRAINING_BEHAVIOUR = dataclasses.replace(
    BEHAVIOUR, name="fake-training",
    evaluation=dataclasses.replace(BEHAVIOUR.evaluation, trains_in_parallel=True))
