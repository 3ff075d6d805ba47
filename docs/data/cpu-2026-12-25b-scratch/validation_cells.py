"""The training log's validation closed loop (``Trainer.evaluate``: every validation path at N = 5, 10, 15, 20, one
compiled float32 scan) on this machine's CPU, for the given run folders: ``val_score`` (worst J / J_IPOPT at N >= 10),
``val_ratio`` (mean over all cells), ``val_score_mean`` (mean at N >= 10), and every cell's ratio. A run is named by
its folder, or by ``NAME=FOLDER``.
    python docs/data/cpu-2026-12-25b-scratch/validation_cells.py [NAME=]RUN ...   (output: validation_cells.txt)
"""
import sys
from pathlib import Path

import jax
import numpy as np

from transmpc_mjx.training import load_run
from transmpc_mjx.training.validation import ipopt_reference

HORIZONS = ("N5", "N10", "N15", "N20")

for argument in sys.argv[1:]:
    name, _, run = argument.rpartition("=")
    _, trainer, params = load_run(run)
    metrics = trainer.evaluate(params)
    ipopt = ipopt_reference(trainer.config.plant)
    ratios = {}
    for key, cost in metrics.items():
        if key.startswith("val_J/"):
            _, path, n = key.split("/")
            ratios.setdefault(path, {})[n] = float(cost) / ipopt[path][n[1:]]
    print(f"{name or Path(run).name} ({jax.devices()[0].platform}): val_score {float(metrics['val_score']):.4f}, "
          f"val_ratio {float(metrics['val_ratio']):.4f}, val_score_mean {float(metrics['val_score_mean']):.4f}")
    for path, cells in ratios.items():
        print(f"  {path:14s}" + "  ".join(f"{n} {cells[n]:.4f}" for n in HORIZONS))
    print("  mean          " + "  ".join(f"{n} {np.mean([c[n] for c in ratios.values()]):.4f}" for n in HORIZONS))
