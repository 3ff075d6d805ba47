"""Is the first steering hard everywhere, or only on the accuracy states? The checkpoint's first action against its
one-Gauss-Newton-step target (within 0.03% of IPOPT on the accuracy states) on 2 048 training resets of its own task
(seed 12) at fixed N, beside the same on the 200 accuracy states of seed 1; mean |u - u_GN1| / range.
    python docs/data/cpu-2026-12-25-reach-noise/first_token_on_resets.py RUN     (output: first_token_on_resets.txt)
"""
import sys

import jax
import jax.numpy as jnp
import numpy as np

from study_run import load_run, training_resets
from transmpc_mjx.evaluation.accuracy import accuracy_set
from transmpc_mjx.refine import gauss_newton

run = sys.argv[1]
config, policy, trainer, plant, params = load_run(run)
span = np.asarray(plant.u_high) - np.asarray(plant.u_low)


@jax.jit
def first_miss(s, r, h):
    def one(s, r, h):
        x = plant.observe(s)
        plan = policy.apply(params, x, r, h)
        return plan[0] - gauss_newton(plant, x, plan, r, h, steps=1)[0]
    return jax.vmap(one)(s, r, h)


reset_states, reset_refs, _ = training_resets(trainer, 12, 2048)
acc_states, acc_refs = accuracy_set(plant, 200, 1, config.n_max)
acc_states = jax.vmap(plant.embed)(jnp.asarray(acc_states, jnp.float32))
print(f"{run}: first action's mean |u - u_GN1| / range, ax / delta (%)")
for n in (1, 2, 5, 10, 20):
    cells = []
    for label, s, r in (("training resets", reset_states, reset_refs), ("accuracy states", acc_states, jnp.asarray(acc_refs, jnp.float32))):
        m = np.mean(np.abs(np.asarray(first_miss(s, r, jnp.full(len(s), n, jnp.int32)))) / span, axis=0)
        cells.append(f"{label} {100 * m[0]:.3f} / {100 * m[1]:.3f}")
    print(f"N = {n:2d}: " + "; ".join(cells))
