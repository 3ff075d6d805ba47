"""Where the network's plan error lies in V's curvature, at IPOPT's optimum (reviewer's check, 2026-12-25): for the
200 accuracy states of seed 0 (cached IPOPT optima) and N = 2, 5, 10, the Hessian H of V with respect to the action
sequence in range units; per state the condition number, the share of the error energy in the bottom and the top
quarter of H's spectrum, and over the states the correlation of the first and second steering errors (medians).
    python docs/data/cpu-2026-12-25-reach-noise/hessian_miss.py [RUN]        (output: hessian_miss.txt)
"""
import sys

import jax
import jax.numpy as jnp
import numpy as np

from transmpc_mjx.cli.eval import load_learned, resolve_plant
from transmpc_mjx.cost import rollout_cost
from transmpc_mjx.evaluation.accuracy import accuracy_set, batch_actions, ipopt_optima
from transmpc_mjx.mpc import IpoptOptions

run = sys.argv[1] if len(sys.argv) > 1 else "checkpoints/vehicle-transmpc-paper"
learned = load_learned([run])
plant, _ = resolve_plant(None, learned)
controller = next(iter(learned.values()))
states, references = accuracy_set(plant, 200, 0, 20)
span = np.asarray(plant.u_high) - np.asarray(plant.u_low)
print(f"{run}, seed-0 accuracy states: N, median condition number of H, median share of the error energy in the "
      "bottom / top quarter of H's spectrum, corr(first, second steering error)")
for n in (2, 5, 10):
    optima = ipopt_optima(plant, states, references, n, IpoptOptions.tight(), progress=False)
    errors = (batch_actions(controller, states, references, n) - optima["U"]) / span

    def cost(u, x, r, n=n):
        plan = jnp.zeros((20, 2)).at[:n].set(u.reshape(n, 2) * span)
        return rollout_cost(plant, plant.embed(jnp.asarray(x)), plan, jnp.asarray(r), n)[0]

    hessians = np.asarray(jax.jit(jax.vmap(jax.hessian(cost)))(
        jnp.asarray(optima["U"] / span).reshape(200, -1), jnp.asarray(states), jnp.asarray(references)))
    low, high, condition = [], [], []
    for h, e in zip(hessians, errors):
        w, q = np.linalg.eigh(0.5 * (h + h.T))
        c = q.T @ e.ravel()
        k = max(1, len(w) // 4)
        low.append((c[:k] ** 2).sum() / (c ** 2).sum())
        high.append((c[-k:] ** 2).sum() / (c ** 2).sum())
        condition.append(w[-1] / w[0])
    print(f"N = {n:2d}: condition {np.median(condition):.1f}, bottom quarter {np.median(low):.2f}, "
          f"top quarter {np.median(high):.2f}, corr {np.corrcoef(errors[:, 0, 1], errors[:, 1, 1])[0, 1]:+.2f}")
