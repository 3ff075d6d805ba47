"""How the first action's distance to its one-step Gauss-Newton target is spread over states.

For a trained run folder, on the trainer's 256 held-out reset states (horizons 1..N_max in turn) and
on the 200 open-loop accuracy states (seed 1) at N = 1, 5, 10, 20: the per-state miss
|(u_0 - u_0^GN) / half range| per input, as mean, median, p95, max, and the share of the mean
squared miss (the training term's form) carried by the worst 5% of states. Usage:
    python docs/data/cpu-2026-12-24f-first-action-gpu/miss_distribution.py RUN [RUN ...]
"""
import sys

import jax
import jax.numpy as jnp
import numpy as np

from transmpc_mjx import refine
from transmpc_mjx.evaluation.accuracy import accuracy_set
from transmpc_mjx.training import build
from transmpc_mjx.training.checkpoint import load_config, load_policy_params


def misses(plant, policy, params, states, references, horizons):
    half = 0.5 * (jnp.asarray(plant.u_high) - jnp.asarray(plant.u_low))

    def one(s, r, h):
        x = plant.observe(s)
        plan = policy.apply(params, x, r, h)
        target = refine.gauss_newton(plant, x, plan, r, h, steps=1)
        return jnp.abs((plan[0] - target[0]) / half)
    return np.asarray(jax.jit(jax.vmap(one))(states, references, horizons))


def describe(name, m):
    squared = (m ** 2).sum(axis=1)
    worst = np.sort(squared)[::-1][: max(1, len(squared) // 20)]
    cells = " | ".join(f"{label} mean {100 * m[:, j].mean():.2f} med {100 * np.median(m[:, j]):.2f} "
                       f"p95 {100 * np.percentile(m[:, j], 95):.2f} max {100 * m[:, j].max():.2f}"
                       for j, label in enumerate(("ax", "delta")))
    print(f"{name}: {cells} | mean sq {squared.mean():.2e}, worst 5% carry {worst.sum() / squared.sum():.0%}")


for run in sys.argv[1:]:
    config = load_config(run)
    policy, trainer = build(config)
    params = load_policy_params(run, trainer.init(jax.random.PRNGKey(0)).params)
    plant = trainer.plant
    print(f"== {run} (in % of the half range)")
    states, references, horizons = trainer.evaluation_set
    describe("held-out reset states, N 1..20", misses(plant, policy, params, states, references, horizons))
    acc_states, acc_refs = accuracy_set(plant, 200, seed=1, n_max=policy.n_max)
    for n in (1, 5, 10, 20):
        h = jnp.full(len(acc_states), n, jnp.int32)
        describe(f"accuracy states seed 1, N {n}", misses(plant, policy, params, jnp.asarray(acc_states, jnp.float32),
                                                          jnp.asarray(acc_refs, jnp.float32), h))
