"""Evaluation: seeded runs, reports, plots, videos."""

from ilkit.eval.evaluate import EvalReport, evaluate_expert, evaluate_policy, summarize

__all__ = ["EvalReport", "evaluate_expert", "evaluate_policy", "summarize"]
