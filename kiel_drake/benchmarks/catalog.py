"""Every benchmark ``kiel-drake bench NAME`` runs: the behaviours' own (from the registry)
and the stage benchmarks of this package, with what each needs installed."""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from kiel_drake.behaviors import registry

__all__ = ["Benchmark", "BENCHMARKS", "MissingExtraError", "get"]


class MissingExtraError(ValueError):
    """A benchmark needs an optional package that is not installed."""


@dataclass(frozen=True, kw_only=True)
class Benchmark:
    """One benchmark: what it measures, how to run it, which optional packages it needs
    (and the pip extra that installs them)."""

    name: str
    summary: str
    run: Callable[..., list[dict[str, Any]]]  # run(*, seed, trials, log) -> rows
    requires: tuple[str, ...] = ()
    extra: str = "bench"
    #: ``--trials`` when not given.
    default_trials: int = 1

    def check_requirements(self) -> None:
        missing = [m for m in self.requires if importlib.util.find_spec(m) is None]
        if missing:
            raise MissingExtraError(
                f"bench {self.name} needs {', '.join(missing)}: install the '{self.extra}' "
                f"extra (python3 -m pip install 'kiel-drake[{self.extra}]')")


def _recognition_synthetic(*, seed: int = 0, trials: int = 1, log=print) -> list[dict]:
    from kiel_drake.benchmarks import recognition

    return recognition.run(seed=seed)


def _recognition_rendered(*, seed: int = 0, trials: int = 1, log=print) -> list[dict]:
    from kiel_drake.benchmarks import recognition_rendered

    return recognition_rendered.run(seed=seed)


def _snake_rendered(*, seed: int = 0, trials: int = 1, log=print) -> list[dict]:
    from kiel_drake.benchmarks import snake_rendered

    return snake_rendered.run(seed=seed, log=log)


def _snake_synthetic(*, seed: int = 0, trials: int = 1, log=print) -> list[dict]:
    from kiel_drake.benchmarks import snake

    return snake.run(seed=seed)


def _rbf(*, seed: int = 0, trials: int = 1, log=print) -> list[dict]:
    from kiel_drake.benchmarks import rbf

    return rbf.run(seed=seed)


def _scaling(*, seed: int = 0, trials: int = 8, log=print, behaviour: str | None = None
             ) -> list[dict]:
    from kiel_drake.benchmarks import scaling

    names = ([n.strip() for n in behaviour.split(",") if n.strip()] if behaviour
             else ["arrange", "fridge"])
    return scaling.run(seed=100 + seed, trials=trials, log=log, behaviours=names)


def _navigation(*, seed: int = 0, trials: int = 10, log=print) -> list[dict]:
    from kiel_drake.benchmarks import navigation

    return navigation.run(seed=100 + seed, trials=trials, log=log)


def _sim(*, seed: int = 0, trials: int = 1, log=print) -> list[dict]:
    from kiel_drake.behaviors.description import format_table
    from kiel_drake.benchmarks import sim

    rows, top = sim.run(seed=seed, log=log)
    log("slowest Python callbacks (cumulative, nested work included)\n" + format_table(top))
    return rows


def _training(*, seed: int = 0, trials: int = 1, log=print) -> list[dict]:
    from kiel_drake.benchmarks import training

    return training.run(seed=seed, log=log)


def _tracking(*, seed: int = 0, trials: int = 1, log=print) -> list[dict]:
    from kiel_drake.benchmarks import tracking

    return tracking.run(seed=seed)


_STAGES = (
    Benchmark(name="sim", summary="real-time factor of every behaviour's closed loop and where "
              "the time goes (target: pick-place >= 3.0, others >= 1.5)", run=_sim),
    Benchmark(name="recognition", summary="recogniser vs Hu moments on Drake-rendered "
              "overhead images", run=_recognition_rendered),
    Benchmark(name="recognition-synthetic", summary="the same on synthetic images (no Drake)",
              run=_recognition_synthetic),
    Benchmark(name="snake", summary="snake rules vs scikit-image on Drake-rendered scenes (the "
              "boundary behaviour's) and synthetic images", run=_snake_rendered,
              requires=("skimage",)),
    Benchmark(name="snake-synthetic", summary="snake rules vs scikit-image on synthetic images",
              run=_snake_synthetic, requires=("skimage",)),
    Benchmark(name="rbf", summary="HME reconstruction and IK mixture (synthetic calibration)",
              run=_rbf),
    Benchmark(name="training", summary="IK mixture and HME fitted serially and on 2 Ray "
              "workers: time, speedup, identical result", run=_training),
    Benchmark(name="tracking", summary="gripper tracking rate and reference-point accuracy",
              run=_tracking),
    Benchmark(name="evaluate", summary="evaluation wall time with 1 and 2 workers (arrange, "
              "fridge): speedup, overhead per trial, memory", run=_scaling, default_trials=8),
    Benchmark(name="navigation", summary="refrigerator: navigator with the additions, the "
              "report's field as printed and RRT-Connect on the true geometry, on the same "
              "flanking/blocked/cluttered layouts", run=_navigation, default_trials=10),
    Benchmark(name="faults", summary="closed loops under camera faults (--behaviour NAME): success, declared success, false successes/failures", run=lambda **kw: importlib.import_module("kiel_drake.benchmarks.faults").run(**kw), default_trials=10),  # noqa: E501
)

#: All benchmarks by name: the behaviours' (named like the behaviour) and the stages'.
BENCHMARKS: dict[str, Benchmark] = {
    **{b.name: Benchmark(name=b.name, summary=b.bench_summary, run=b.bench,
                         requires=b.bench_requires)
       for b in registry.BEHAVIOURS if b.bench is not None},
    **{b.name: b for b in _STAGES},
}


def get(name: str) -> Benchmark:
    """The benchmark ``name``; ``ValueError`` listing the known ones otherwise."""
    if name not in BENCHMARKS:
        raise ValueError(f"unknown benchmark '{name}' (known: {', '.join(BENCHMARKS)})")
    return BENCHMARKS[name]
