"""The training log's validation closed loop (``Trainer.evaluate``: every validation path at N = 5, 10, 15, 20,
one compiled float32 scan) run on this machine's CPU for the given run folders: ``val_score`` (worst J / J_IPOPT
at N >= 10) and ``val_ratio``, to set beside the same evaluator's numbers in the GPU runs' logs.
    python docs/data/cpu-2026-12-24f-first-action-gpu/validation_on_cpu.py RUN [RUN ...]   (output: validation_on_cpu.txt)
"""
import sys

import jax

from transmpc_mjx.training import build
from transmpc_mjx.training.checkpoint import load_config, load_policy_params

for run in sys.argv[1:]:
    policy, trainer = build(load_config(run))
    params = load_policy_params(run, trainer.init(jax.random.PRNGKey(0)).params)
    metrics = trainer.evaluate(params)
    print(f"{run} ({jax.devices()[0].platform}): val_score {float(metrics['val_score']):.4f}, "
          f"val_ratio {float(metrics['val_ratio']):.4f}, lane-change N = 10 J {float(metrics['val_J/lane-change/N10']):.4f}")
