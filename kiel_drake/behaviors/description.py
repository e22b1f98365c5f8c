"""What a behaviour is, as data: its entry points, its options and its targets.

Every behaviour package (``kiel_drake/behaviors/<name>/``) describes itself with one
:class:`Behaviour`; :mod:`kiel_drake.behaviors.registry` lists them, and the command line,
the demo and the evaluation read everything from there: names, the report section, the
entry points, the options a behaviour accepts and the targets its figures are held to.
Nothing is discovered by import tricks or file names.

Entry points have ordinary keyword signatures:

``load_scenario(path, overrides) -> scenario``
    Read the behaviour's scenario (the shipped defaults, then the user's file ``path``,
    then ``overrides`` of the form ``key=value``); raises ``ValueError`` naming the file,
    the field and the reason. Called before any work starts.
``run(out, *, scenario, seed, meshcat, log, **options) -> RunOutcome``
    Learn what the behaviour needs and run it once on ``scenario``; write figures under
    ``out``; return the measured values keyed as in :attr:`Behaviour.metrics`.
``Evaluation.prepare(out, *, scenario, seed, log, [map_fn,] **options) -> knowledge``
    Learn or load the behaviour's knowledge once (picklable: it is shipped to workers);
    ``map_fn`` (given when ``Evaluation.trains_in_parallel`` and the trials run on Ray)
    runs independent network fits on the workers.
``Evaluation.make_runner(scenario, knowledge, **options) -> TrialRunner``
    Build the closed-loop diagram once; ``runner.run_trial(seed)`` resets its Context and
    runs one trial, a pure function of (scenario, knowledge, seed).
``bench(*, seed, trials, log) -> list[dict]``
    Benchmark rows to print.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Protocol

__all__ = [
    "Target",
    "Metric",
    "Measurement",
    "Option",
    "RunOutcome",
    "TrialRunner",
    "Evaluation",
    "Behaviour",
    "measurements",
    "format_value",
    "format_table",
]

Value = float | int | bool | str


def format_value(value: Any) -> str:
    """A measured value as printed in tables (floats to 3 decimals)."""
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return f"{value:.3f}" if abs(value) < 1e4 else f"{value:.3g}"
    return str(value)


def format_table(rows: Sequence[Mapping[str, Any]], width: int = 110) -> str:
    """Rows as an aligned text table (columns from all rows' keys, in order of appearance).

    A table wider than ``width`` characters is split into several narrower ones, each
    repeating the first column, so that every line fits a terminal.
    """
    if not rows:
        return "  (no rows)"
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    cells = {c: [format_value(r.get(c, "")) for r in rows] for c in columns}
    widths = {c: max(len(c), *(len(v) for v in cells[c])) for c in columns}
    text = {c: any(isinstance(r.get(c), str) for r in rows) for c in columns}

    def cell(c: str, v: str) -> str:
        return v.ljust(widths[c]) if text[c] else v.rjust(widths[c])

    blocks: list[list[str]] = []
    first, rest = columns[0], columns[1:]
    block: list[str] = [first]
    for k_col, c in enumerate(rest):
        # A text column at the end may run long (the terminal wraps it); others split.
        last_text = k_col == len(rest) - 1 and text[c]
        need = 0 if last_text else widths[c]
        if sum(widths[k] + 2 for k in block) + need > width and len(block) > 1:
            blocks.append(block)
            block = [first]
        block.append(c)
    blocks.append(block)
    lines: list[str] = []
    for k, cols in enumerate(blocks):
        if k:
            lines.append("")
        lines.append("  ".join(cell(c, c) for c in cols).rstrip())
        for i in range(len(rows)):
            lines.append("  ".join(cell(c, cells[c][i]) for c in cols).rstrip())
    return "\n".join(lines)


@dataclass(frozen=True, kw_only=True)
class Target:
    """A bound a measured value must meet: ``value op bound``.

    ``op`` is ``"<="``, ``">="``, ``"=="`` or ``"within"`` (``bound`` is ``(low, high)``).
    A NaN or missing value never meets a target.
    """

    op: Literal["<=", ">=", "==", "within"]
    bound: float | int | bool | str | tuple[float, float]

    def __post_init__(self) -> None:
        if self.op not in ("<=", ">=", "==", "within"):
            raise ValueError(f"unknown target operator {self.op!r}")
        if self.op == "within" and not (isinstance(self.bound, tuple) and len(self.bound) == 2):
            raise ValueError("a 'within' target needs bound=(low, high)")

    def met(self, value: Any) -> bool:
        """Whether ``value`` meets the target."""
        if value is None:
            return False
        if self.op == "==":
            return value == self.bound
        try:
            x = float(value)
        except (TypeError, ValueError):
            return False
        if math.isnan(x):
            return False
        if self.op == "<=":
            return x <= float(self.bound)  # type: ignore[arg-type]
        if self.op == ">=":
            return x >= float(self.bound)  # type: ignore[arg-type]
        low, high = self.bound  # type: ignore[misc]
        return float(low) <= x <= float(high)

    def text(self, unit: str = "") -> str:
        """The target as people write it: ``<= 2 mm``, ``within 88..92 deg``."""
        unit = f" {unit}" if unit else ""

        def short(v: Any) -> str:
            return f"{v:g}" if isinstance(v, float) else str(v)

        if self.op == "within":
            low, high = self.bound  # type: ignore[misc]
            return f"{short(low)}..{short(high)}{unit}"
        return f"{self.op} {short(self.bound)}{unit}"


@dataclass(frozen=True, kw_only=True)
class Metric:
    """One measured quantity of a behaviour: its key, what it is, the report's value, and
    the target it is held to (``None``: reported, not judged)."""

    key: str
    label: str
    unit: str = ""
    report: str = "-"
    target: Target | None = None
    #: A required metric with a target and no value fails the run; optional ones (e.g. the
    #: figures of a relation the user did not ask for) are left out when absent.
    required: bool = True


@dataclass(frozen=True, kw_only=True)
class Measurement:
    """A value measured for a :class:`Metric`."""

    metric: Metric
    value: Any

    @property
    def ok(self) -> bool | None:
        """Whether the target is met (``None`` when the metric has no target)."""
        return None if self.metric.target is None else self.metric.target.met(self.value)

    def row(self, report_column: bool = True) -> dict[str, str]:
        """A table row: metric, measured (with unit), [report,] target, ok."""
        unit = f" {self.metric.unit}" if self.metric.unit and not isinstance(
            self.value, (bool, str)) else ""
        row = {"metric": self.metric.label, "measured": format_value(self.value) + unit}
        if report_column:
            row["report"] = self.metric.report
        target = self.metric.target
        row["target"] = target.text(self.metric.unit) if target is not None else "-"
        row["ok"] = {None: "-", True: "yes", False: "NO"}[self.ok]
        return row


def measurements(metrics: Sequence[Metric], values: Mapping[str, Any]) -> list[Measurement]:
    """The measurements of ``values`` in the order of ``metrics``.

    Every required metric with a target must have a value (a missing one is measured as
    ``None`` and fails: a defect of the behaviour, not a pass); other metrics without a
    value are left out.
    Values whose key no metric defines raise ``KeyError`` (every figure is described).
    """
    known = {m.key for m in metrics}
    unknown = sorted(set(values) - known)
    if unknown:
        raise KeyError(f"values without a metric definition: {', '.join(unknown)}")
    out = []
    for metric in metrics:
        if metric.key in values:
            out.append(Measurement(metric=metric, value=values[metric.key]))
        elif metric.target is not None and metric.required:
            out.append(Measurement(metric=metric, value=None))
    return out


@dataclass(frozen=True, kw_only=True)
class Option:
    """A behaviour-specific command-line option (``--name``), passed to the entry points
    as the keyword argument ``name`` with ``-`` turned into ``_``."""

    name: str
    help: str
    default: Any = None
    type: Callable[[str], Any] = str
    choices: tuple[str, ...] | None = None
    flag: bool = False  # a switch without a value (store_true)
    commands: tuple[str, ...] = ("run", "evaluate")

    @property
    def dest(self) -> str:
        return self.name.replace("-", "_")


@dataclass(kw_only=True)
class RunOutcome:
    """What :attr:`Behaviour.run` returns.

    ``values`` are keyed as the behaviour's :attr:`Behaviour.metrics`; ``figures`` are the
    files written (under ``out``), in the order a page shows them; ``tables`` are detail
    tables (one row per item: seed, scene, node ...) to print and put on the page;
    ``results`` the typed result objects of the episodes (for notebooks and tests).
    """

    values: dict[str, Any]
    figures: list[Path] = field(default_factory=list)
    tables: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    results: list[Any] = field(default_factory=list)


class TrialRunner(Protocol):
    """A built closed loop that runs trial after trial (see :class:`Evaluation`)."""

    def run_trial(self, seed: int) -> dict[str, Any]:
        """Reset the Context, set up the scene of ``seed``, run one trial and return its
        row: flat scalars with at least ``seed``, ``success`` (bool, from ground truth),
        ``reason`` (why it failed, ``""`` if it did not) and ``wall_s`` (seconds spent in
        ``Simulator.AdvanceTo``: the evaluation's own overhead is measured against it).
        ``declared_success`` (what the behaviour itself said: its own checks, from its
        cameras) is checked against ``success`` when present."""
        ...


@dataclass(frozen=True, kw_only=True)
class Evaluation:
    """How a behaviour is evaluated over random trials (see the module docstring)."""

    prepare: Callable[..., Any]
    make_runner: Callable[..., TrialRunner]
    summarise: Callable[[list[dict[str, Any]]], dict[str, Any]]
    summary_metrics: tuple[Metric, ...]
    scene_columns: tuple[str, ...] = ()
    error_columns: tuple[str, ...] = ()
    default_trials: int = 20
    #: ``prepare`` accepts ``map_fn`` (:mod:`kiel_drake.learning.parallel`): when the
    #: evaluation runs on Ray, the knowledge's independent network fits run on the same
    #: workers (chapter 4's parallel learning), with the serial fit's result.
    trains_in_parallel: bool = False


@dataclass(frozen=True, kw_only=True)
class Behaviour:
    """One behaviour: name, report section, entry points, options and targets."""

    name: str  # command-line name, e.g. "pick-place"
    title: str
    section: str  # e.g. "chapter 1", "§1.3"
    summary: str  # one line for --help
    load_scenario: Callable[[Path | None, Sequence[str]], Any]
    run: Callable[..., RunOutcome]
    metrics: tuple[Metric, ...]
    options: tuple[Option, ...] = ()
    evaluation: Evaluation | None = None
    bench: Callable[..., list[dict[str, Any]]] | None = None
    bench_summary: str = ""
    #: Optional packages the bench needs (installed by the ``bench`` extra).
    bench_requires: tuple[str, ...] = ()

    @property
    def key(self) -> str:
        """The name as an identifier and folder name, e.g. ``pick_place``."""
        return self.name.replace("-", "_")

    def options_for(self, command: str) -> tuple[Option, ...]:
        return tuple(o for o in self.options if command in o.commands)

    def judge(self, values: Mapping[str, Any]) -> tuple[list[Measurement], bool]:
        """Measurements of a run's ``values`` and whether every target is met."""
        rows = measurements(self.metrics, values)
        return rows, all(m.ok is not False for m in rows)

    def judge_summary(self, values: Mapping[str, Any]) -> tuple[list[Measurement], bool]:
        """Measurements of an evaluation summary and whether every target is met."""
        if self.evaluation is None:
            raise ValueError(f"behaviour '{self.name}' has no evaluation")
        rows = measurements(self.evaluation.summary_metrics, values)
        return rows, all(m.ok is not False for m in rows)
