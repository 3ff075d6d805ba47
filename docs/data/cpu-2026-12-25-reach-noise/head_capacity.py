"""Decoder capacity or encoder representation (PLAN.md, fourth step): two heads trained on the checkpoint's encoder
outputs toward its one-Gauss-Newton-step plans, (A) its own decoder from its weights and (B) a wider, deeper one from
scratch, each scored behind the encoder on the seed-1 accuracy states (mean first-action error per N).
    python docs/data/cpu-2026-12-25-reach-noise/head_capacity.py RUN [--steps 3000]    (output: head_capacity.txt)
"""
import argparse

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax

from study_run import load_run, training_resets
from transmpc_mjx.evaluation.accuracy import accuracy_set, ipopt_optima
from transmpc_mjx.mpc import IpoptOptions
from transmpc_mjx.policies.transmpc import squash_to_box
from transmpc_mjx.refine import gauss_newton

p = argparse.ArgumentParser()
p.add_argument("run")
p.add_argument("--steps", type=int, default=3000)
p.add_argument("--batch", type=int, default=4096)
args = p.parse_args()
config, policy, trainer, plant, params = load_run(args.run)
span = jnp.asarray(plant.u_high) - jnp.asarray(plant.u_low)


def encoded(x, r, h):
    """The encoder's output per action token (after the final LayerNorm) and the network's plan."""
    sf, rf = plant.features(x, r)
    plan, captured = policy.module.apply(params, sf, rf, h, capture_intermediates=lambda m, _: m.name == "LayerNorm_0")
    return captured["intermediates"]["LayerNorm_0"]["__call__"][0], plan


@jax.jit
def token_data(s, r, h):
    def one(s, r, h):
        x = plant.observe(s)
        tokens, plan = encoded(x, r, h)
        return tokens, gauss_newton(plant, x, plan, r, h, steps=1)
    return jax.vmap(one)(s, r, h)


def resets(seed, n, chunk=2048):
    s, r, h = training_resets(trainer, seed, n)
    parts = [token_data(s[i:i + chunk], r[i:i + chunk], h[i:i + chunk]) for i in range(0, n, chunk)]
    tokens, targets = (np.concatenate([np.asarray(part[k]) for part in parts]) for k in range(2))
    valid = np.arange(config.n_max)[None, :] < np.asarray(h)[:, None]
    return jnp.asarray(tokens[valid]), jnp.asarray(targets[valid])


class Head(nn.Module):
    widths: tuple

    @nn.compact
    def __call__(self, z):
        for i, width in enumerate(self.widths):
            z = nn.gelu(nn.Dense(width, name="decode_hidden" if len(self.widths) == 1 else f"hidden{i}")(z))
        return squash_to_box(nn.Dense(plant.n_u, name="decode_out")(z), plant.u_low, plant.u_high)


def train(head, head_params, tokens, targets, held_tokens, held_targets):
    schedule = optax.cosine_decay_schedule(3e-4, args.steps, alpha=1e-5 / 3e-4)
    optimizer = optax.adam(schedule)
    state = optimizer.init(head_params)
    loss = lambda hp, t, y: jnp.mean(jnp.sum(((head.apply(hp, t) - y) / span) ** 2, axis=-1))
    miss = jax.jit(lambda hp, t, y: jnp.mean(jnp.abs(head.apply(hp, t) - y) / span, axis=0))

    @jax.jit
    def step(hp, state, key):
        idx = jax.random.randint(key, (args.batch,), 0, len(tokens))
        grads = jax.grad(loss)(hp, tokens[idx], targets[idx])
        updates, state = optimizer.update(grads, state)
        return optax.apply_updates(hp, updates), state

    before = miss(head_params, held_tokens, held_targets)
    for k, key in enumerate(jax.random.split(jax.random.PRNGKey(3), args.steps)):
        head_params, state = step(head_params, state, key)
    return head_params, before, miss(head_params, held_tokens, held_targets)


tokens, targets = resets(11, 8192)
held_tokens, held_targets = resets(12, 2048)
print(f"{len(tokens)} training tokens, {len(held_tokens)} held out; Adam {args.steps} steps of {args.batch} tokens, 3e-4 cosine to 1e-5")
own = Head((config.model["d_ff"],))
own_params = {"params": {"decode_hidden": params["params"]["decode_hidden"], "decode_out": params["params"]["decode_out"]}}
wide = Head((512, 512))
heads = {"A: its own decoder": (own, own_params),
         "B: 256-512-512-2": (wide, wide.init(jax.random.PRNGKey(5), tokens[:1]))}
trained = {}
for name, (head, hp) in heads.items():
    hp, before, after = train(head, hp, tokens, targets, held_tokens, held_targets)
    trained[name] = (head, hp)
    print(f"{name}: held-out tokens, mean |u - u_GN1| / range ax / delta: {100 * before[0]:.3f} / {100 * before[1]:.3f}% "
          f"at the start -> {100 * after[0]:.3f} / {100 * after[1]:.3f}%")

states, references = accuracy_set(plant, 200, 1, config.n_max)
print("seed-1 accuracy states, mean first-action error ax / delta (% of the range) against IPOPT:")
worst = {"the checkpoint": 0.0, **{name: 0.0 for name in trained}}
for n in (1, 5, 10, 15, 20):
    optimum = ipopt_optima(plant, states, references, n, IpoptOptions.tight(), progress=False)["U"][:, 0]
    h = jnp.full(len(states), n, jnp.int32)
    tok, plan = jax.jit(jax.vmap(lambda s, r, h: encoded(plant.observe(s), r, h)))(
        jnp.asarray(states, jnp.float32), jnp.asarray(references, jnp.float32), h)
    firsts = {"the checkpoint": plan[:, 0], **{name: head.apply(hp, tok[:, 0]) for name, (head, hp) in trained.items()}}
    cells = []
    for name, first in firsts.items():
        err = np.mean(np.abs(np.asarray(first) - optimum) / np.asarray(span), axis=0)
        worst[name] = max(worst[name], err.max())
        cells.append(f"{name} {100 * err[0]:.3f} / {100 * err[1]:.3f}")
    print(f"  N = {n:2d}: " + "; ".join(cells))
print("worst cell: " + "; ".join(f"{name} {100 * w:.3f}%" for name, w in worst.items()))
a, b = worst["A: its own decoder"], worst["B: 256-512-512-2"]
print(f"B / A = {b / a:.2f}: " + ("the decoder's capacity limits (<= 0.8)" if b <= 0.8 * a else
      "the encoder's representation limits (0.9-1.1)" if 0.9 <= b / a <= 1.1 else "between the readings"))
