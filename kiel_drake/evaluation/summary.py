"""What an evaluation's rows say: the success rate with its Wilson interval, error
statistics, and figures (error histograms, success against the scene parameters)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from kiel_drake.io import write_figure

__all__ = ["wilson_interval", "success_summary", "error_statistics", "write_summary_figures"]


def wilson_interval(successes: int, trials: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval (default 95 %) of a success rate ``successes / trials``."""
    if trials <= 0:
        return (0.0, 1.0)
    if not 0 <= successes <= trials:
        raise ValueError(f"successes must lie in [0, {trials}], got {successes}")
    p = successes / trials
    denominator = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
    # The interval holds p exactly (at p = 0 or 1 the bound meets p only up to rounding).
    return (min(p, max(0.0, centre - half)), max(p, min(1.0, centre + half)))


def success_summary(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Trials, successes, success rate and its 95 % Wilson interval."""
    n = len(rows)
    k = sum(bool(r.get("success")) for r in rows)
    low, high = wilson_interval(k, n)
    return {"trials": n, "succeeded": k, "success_rate": k / n if n else 0.0,
            "wilson_low": low, "wilson_high": high}


def _numbers(rows: Sequence[dict[str, Any]], column: str) -> np.ndarray:
    values = []
    for r in rows:
        v = r.get(column)
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            values.append(float(v))
    return np.asarray(values)


def error_statistics(rows: Sequence[dict[str, Any]], columns: Sequence[str]
                     ) -> list[dict[str, Any]]:
    """One row per error column: count, mean, median, max (finite values only)."""
    out = []
    for column in columns:
        v = _numbers(rows, column)
        out.append({"error": column, "n": int(v.size),
                    "mean": float(v.mean()) if v.size else float("nan"),
                    "median": float(np.median(v)) if v.size else float("nan"),
                    "max": float(v.max()) if v.size else float("nan")})
    return out


def write_summary_figures(rows: Sequence[dict[str, Any]], out: Path, *, title: str,
                          error_columns: Sequence[str], scene_columns: Sequence[str]
                          ) -> list[Path]:
    """Error histograms (successes and failures stacked) and the success rate (with Wilson
    intervals) against each scene parameter in bins; PNGs under ``out``."""
    from matplotlib.figure import Figure

    out = Path(out)
    files: list[Path] = []
    ok = np.array([bool(r.get("success")) for r in rows])
    errors = [c for c in error_columns if _numbers(rows, c).size]
    if errors:
        fig = Figure(figsize=(4.0 * len(errors), 3.2))
        axes = np.atleast_1d(fig.subplots(1, len(errors)))
        for ax, column in zip(axes, errors, strict=True):
            good = _numbers([r for r, s in zip(rows, ok, strict=True) if s], column)
            bad = _numbers([r for r, s in zip(rows, ok, strict=True) if not s], column)
            ax.hist([good, bad], bins=12, stacked=True, color=["tab:green", "tab:red"],
                    label=["success", "failure"])
            ax.set_xlabel(column)
            ax.set_ylabel("trials")
            ax.legend(fontsize=7)
        fig.suptitle(f"{title}: errors over {len(rows)} trials")
        fig.tight_layout()
        files.append(write_figure(out / "error_histograms.png", fig))
    scenes = [c for c in scene_columns if _numbers(rows, c).size >= 2]
    if scenes:
        fig = Figure(figsize=(4.0 * len(scenes), 3.2))
        axes = np.atleast_1d(fig.subplots(1, len(scenes)))
        for ax, column in zip(axes, scenes, strict=True):
            pairs = [(float(r[column]), bool(r.get("success"))) for r in rows
                     if isinstance(r.get(column), (int, float)) and not isinstance(
                         r.get(column), bool) and math.isfinite(r[column])]
            x = np.array([p[0] for p in pairs])
            s = np.array([p[1] for p in pairs])
            edges = np.unique(np.quantile(x, np.linspace(0, 1, min(6, len(x)) + 1)))
            if len(edges) < 2:
                edges = np.array([x.min() - 1e-9, x.max() + 1e-9])
            which = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
            centres, rates, low, high = [], [], [], []
            for b in range(len(edges) - 1):
                m = which == b
                if not m.any():
                    continue
                k, n = int(s[m].sum()), int(m.sum())
                lo, hi = wilson_interval(k, n)
                centres.append(0.5 * (edges[b] + edges[b + 1]))
                rates.append(k / n)
                low.append(max(0.0, k / n - lo))
                high.append(max(0.0, hi - k / n))
            ax.errorbar(centres, rates, yerr=[low, high], fmt="o-", capsize=3)
            ax.scatter(x, s.astype(float), s=8, c=np.where(s, "tab:green", "tab:red"), alpha=0.5)
            ax.set_ylim(-0.05, 1.05)
            ax.set_xlabel(column)
            ax.set_ylabel("success rate (95 % Wilson)")
        fig.suptitle(f"{title}: success against the scene")
        fig.tight_layout()
        files.append(write_figure(out / "success_vs_scene.png", fig))
    return files
