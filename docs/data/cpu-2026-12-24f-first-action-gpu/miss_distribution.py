"""How the first action's distance to its one-step Gauss-Newton target is spread over states.

For a trained run folder, on the trainer's 256 held-out reset states (horizons 1..N_max in turn) and
on the 200 open-loop accuracy states (seed 1) at N = 1, 5, 10, 20: the per-state miss
|(u_0 - u_0^GN) / half range| per input, as mean, median, p95, max, and the share of the mean
squared miss (the training term's form) carried by the worst 5% of states; and the first-delta miss at N = 5
split by how far each accuracy state reaches past the training resets (its largest offset from the first
reference row in units of the reset half-width, spread 0.5 x RESET_SPREAD; rv = 5 on `sine`). Usage:
    python docs/data/cpu-2026-12-24f-first-action-gpu/miss_distribution.py RUN [RUN ...]
"""
import sys

import jax
import jax.numpy as jnp
import numpy as np

from transmpc_mjx import refine
from transmpc_mjx.evaluation.accuracy import accuracy_set
from transmpc_mjx.plants.vehicle import DEFAULT_RESET_SPREAD, RESET_SPREAD
from transmpc_mjx.training import build
from transmpc_mjx.training.checkpoint import load_config, load_policy_params


def first_and_target(plant, policy, params, states, references, horizons):
    """The policy's first actions and their one-step Gauss-Newton targets, (n, n_u) each (traceable)."""
    def one(s, r, h):
        x = plant.observe(s)
        plan = policy.apply(params, x, r, h)
        return plan[0], refine.gauss_newton(plant, x, plan, r, h, steps=1)[0]
    return jax.vmap(one)(states, references, horizons)


def misses(plant, policy, params, states, references, horizons):
    """|(u_0 - u_0^GN) / half range| per state and input."""
    first, target = jax.jit(lambda p: first_and_target(plant, policy, p, states, references, horizons))(params)
    return np.asarray(jnp.abs((first - target) / (0.5 * (jnp.asarray(plant.u_high) - jnp.asarray(plant.u_low)))))


def reach_past_resets(seed: int = 1, n: int = 200):
    """Each accuracy state's largest offset in units of the reset half-widths (the draws of
    ``vehicle.accuracy_set``, repeated in its order)."""
    rng = np.random.default_rng(seed)
    rng.uniform(0.0, 20.0, n)  # t0
    offsets = np.stack([rng.uniform(-1.0, 1.0, n), rng.uniform(-1.0, 1.0, n), rng.uniform(-0.3, 0.3, n),
                        rng.uniform(3.0, 7.0, n) - 5.0, rng.uniform(-0.3, 0.3, n), rng.uniform(-0.3, 0.3, n)], axis=1)
    return np.max(np.abs(offsets) / (DEFAULT_RESET_SPREAD * np.asarray(RESET_SPREAD)), axis=1)


def describe(name, m):
    squared = (m ** 2).sum(axis=1)
    worst = np.sort(squared)[::-1][: max(1, len(squared) // 20)]
    cells = " | ".join(f"{label} mean {100 * m[:, j].mean():.2f} med {100 * np.median(m[:, j]):.2f} "
                       f"p95 {100 * np.percentile(m[:, j], 95):.2f} max {100 * m[:, j].max():.2f}"
                       for j, label in enumerate(("ax", "delta")))
    print(f"{name}: {cells} | mean sq {squared.mean():.2e}, worst 5% carry {worst.sum() / squared.sum():.0%}")


def main(runs):
    for run in runs:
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
            m = misses(plant, policy, params, jnp.asarray(acc_states, jnp.float32), jnp.asarray(acc_refs, jnp.float32), h)
            describe(f"accuracy states seed 1, N {n}", m)
            if n == 5:
                reach = reach_past_resets()
                bins = [("inside the resets", reach <= 1), ("1-1.5x", (reach > 1) & (reach <= 1.5)), ("> 1.5x", reach > 1.5)]
                print("  N 5 first delta by reach past the resets (% of the range): " + ", ".join(
                    f"{label} ({mask.sum()} states) {50 * m[mask, 1].mean():.2f}" for label, mask in bins))


if __name__ == "__main__":
    main(sys.argv[1:])
