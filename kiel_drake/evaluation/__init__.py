"""Evaluating a behaviour over many random trials (in-process here; Ray: see ``runner``)."""

from kiel_drake.evaluation.runner import EvaluationResult, evaluate

__all__ = ["EvaluationResult", "evaluate"]
