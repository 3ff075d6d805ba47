"""The training log's closed-loop validation (every validation path at N = 5, 10, 15, 20, in the run's own plant:
here MJX) run on this machine for the given run folders: the PLAN's score (``val_score_mean``, the mean J / J_IPOPT
over the cells at N >= 10) and guard (``val_score``, their worst).
    python docs/data/gpu-2026-12-25c/mjx_validation.py RUN [RUN ...]        (output: mjx_validation.txt)
"""
import sys

import jax

from transmpc_mjx.training import load_run

for run in sys.argv[1:]:
    _, trainer, params = load_run(run)
    metrics = trainer.evaluate(params)
    scored = sum(int(label.rsplit("/N", 1)[1]) >= 10 for label in trainer.validation.labels)
    print(f"{run} ({jax.devices()[0].platform}): {scored} cells at N >= 10, mean {float(metrics['val_score_mean']):.4f}, "
          f"worst {float(metrics['val_score']):.4f}")
