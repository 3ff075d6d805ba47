"""Open-loop V (per step) of fine-tunes and their source on the wheel-frame MJX plant, on training resets drawn
with a narrow and a wide reset spread: which states did the fine-tune improve, which did it worsen?
    PYTHONPATH=. python docs/data/gpu-2026-12-25g/v_by_spread.py RUN [RUN ...]      (output: v_by_spread.txt)
"""
import sys

import jax
import jax.numpy as jnp
import numpy as np

from transmpc_mjx.training import build, checkpoint, run_folder

runs = sys.argv[1:]
base = run_folder.load_config(runs[0])
for spread in (0.05, 0.2, 1.0):
    config = base.replace(task={**base.task, "reset_spread": spread}, physics={"tyre_frame": "wheel"})
    policy, trainer = build(config)
    states, refs, _ = trainer.sample_problems(jax.random.PRNGKey(11), 256)
    horizons = jnp.full(256, 10, jnp.int32)
    template = jax.eval_shape(policy.init, jax.random.PRNGKey(0))
    cost = jax.jit(trainer.state_costs)
    row = []
    for run in runs:
        params = checkpoint.load_policy_params(run, template)
        v = np.asarray(cost(params, states, refs, horizons)) / 10
        row.append(f"{run.split('/')[-1]} {v.mean():.5f}")
    print(f"reset spread {spread}: N = 10 mean V/N: " + " | ".join(row), flush=True)
