"""The training log's closed-loop validation (every validation path at N = 5, 10, 15, 20, in the run's own plant:
here MJX) run on this machine for the given run folders: the PLAN's score (mean J / J_IPOPT over the cells at
N >= 10) and guard (their worst).
    python docs/data/gpu-2026-12-25c/mjx_validation.py RUN [RUN ...]        (output: mjx_validation.txt)
"""
import sys

import jax
import numpy as np

from transmpc_mjx.training import build
from transmpc_mjx.training.checkpoint import load_config, load_policy_params
from transmpc_mjx.training.validation import ipopt_reference

for run in sys.argv[1:]:
    config = load_config(run)
    policy, trainer = build(config)
    params = load_policy_params(run, trainer.init(jax.random.PRNGKey(0)).params)
    metrics = trainer.evaluate(params)
    reference = ipopt_reference("vehicle")
    ratios = [float(v) / reference[k.split("/")[1]][k.split("/")[2][1:]] for k, v in metrics.items()
              if k.startswith("val_J/") and int(k.split("/")[2][1:]) >= 10]
    print(f"{run} ({jax.devices()[0].platform}): {len(ratios)} cells at N >= 10, mean {np.mean(ratios):.4f}, "
          f"worst {max(ratios):.4f}")
