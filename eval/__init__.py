"""``python -m eval``: the evaluation CLI (accuracy, closed loop, run time, full report)."""
