"""Evaluating a behaviour over many random trials, in this process or on Ray (a local Ray
with K workers, or a cluster): results table, resume, summary and figures."""

from kiel_drake.evaluation.runner import TIMING_COLUMNS, EvaluationResult, evaluate

__all__ = ["EvaluationResult", "evaluate", "TIMING_COLUMNS"]
