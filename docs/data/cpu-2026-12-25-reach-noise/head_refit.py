"""A linear probe of the decoder's last hidden features, as a least-squares refit of the output layer (PLAN.md,
third step). On training resets of the run's own task (its reset spread and reference family; seed 7, horizons
1..N_max), the targets are the run's plans after one Gauss-Newton step; `decode_out` (shared by all action tokens)
is fitted to them on every valid token by weighted least squares in the action's units (the tanh linearised at the
current output, three passes). Writes a run folder with the refitted parameters (config copied) for the study's
scoring, and prints the fit's residual on the training states.
    python docs/data/cpu-2026-12-25-reach-noise/head_refit.py RUN OUT [--states 16384]
"""
import argparse
import shutil
from pathlib import Path

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from study_run import load_run, training_resets
from transmpc_mjx.refine import gauss_newton
from transmpc_mjx.training.checkpoint import save_policy

p = argparse.ArgumentParser()
p.add_argument("run")
p.add_argument("out")
p.add_argument("--states", type=int, default=16384)
p.add_argument("--chunk", type=int, default=2048)
args = p.parse_args()

config, policy, trainer, plant, params = load_run(args.run)
states, references, horizons = training_resets(trainer, 7, args.states)
half = 0.5 * (jnp.asarray(plant.u_high) - jnp.asarray(plant.u_low))
mid = 0.5 * (jnp.asarray(plant.u_high) + jnp.asarray(plant.u_low))


@jax.jit
def features_and_targets(s, r, h):
    def one(s, r, h):
        x = plant.observe(s)
        sf, rf = plant.features(x, r)
        plan, captured = policy.module.apply(params, sf, rf, h, capture_intermediates=lambda m, _: m.name == "decode_hidden")
        hidden = nn.gelu(captured["intermediates"]["decode_hidden"]["__call__"][0])
        return hidden, plan, gauss_newton(plant, x, plan, r, h, steps=1)
    return jax.vmap(one)(s, r, h)


parts = [features_and_targets(states[i:i + args.chunk], references[i:i + args.chunk], horizons[i:i + args.chunk])
         for i in range(0, args.states, args.chunk)]
hidden, plans, targets = (np.concatenate([np.asarray(part[k]) for part in parts]) for k in range(3))
valid = np.arange(config.n_max)[None, :] < np.asarray(horizons)[:, None]
H, U, T = hidden[valid].astype(np.float64), plans[valid], targets[valid]  # (rows, d_ff), (rows, n_u) x 2
X = np.concatenate([H, np.ones((len(H), 1))], axis=1)
decode = params["params"]["decode_out"]
W = np.concatenate([np.asarray(decode["kernel"]), np.asarray(decode["bias"])[None]], axis=0).astype(np.float64)
half_, mid_ = np.asarray(half, np.float64), np.asarray(mid, np.float64)


def miss(W):
    u = mid_ + half_ * np.tanh(X @ W)
    return np.mean(np.abs(u - T) / (2 * half_), axis=0)


print(f"{len(H)} tokens from {args.states} training resets; mean |u - u_GN1| / range before: ax {100 * miss(W)[0]:.3f}%, "
      f"delta {100 * miss(W)[1]:.3f}% (the network's plan: {100 * np.mean(np.abs(U - T) / (2 * half_), axis=0)}%)")
for sweep in range(3):
    z = X @ W
    slope = half_ * (1 - np.tanh(z) ** 2)
    target_z = z + (np.clip(T, mid_ - half_ * 0.999, mid_ + half_ * 0.999) - (mid_ + half_ * np.tanh(z))) / np.maximum(slope, 1e-6)
    for j in range(W.shape[1]):
        w = slope[:, j] ** 2
        A = X.T @ (X * w[:, None]) + 1e-6 * np.eye(X.shape[1])
        W[:, j] = np.linalg.solve(A, X.T @ (w * target_z[:, j]))
    print(f"pass {sweep + 1}: mean |u - u_GN1| / range: ax {100 * miss(W)[0]:.3f}%, delta {100 * miss(W)[1]:.3f}%")

out = Path(args.out)
out.mkdir(parents=True, exist_ok=True)
shutil.copy(Path(args.run) / "config.json", out / "config.json")
decode_out = {"kernel": jnp.asarray(W[:-1], jnp.float32), "bias": jnp.asarray(W[-1], jnp.float32)}
save_policy(out, {**params, "params": {**params["params"], "decode_out": decode_out}})
print(f"written: {out}")
