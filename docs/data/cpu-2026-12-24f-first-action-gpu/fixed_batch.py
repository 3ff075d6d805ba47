"""Can the paper model fit the first-action target at all? Adam (1e-4, clip 1) on the training loss with
first_action_weight 1000 on one fixed batch of 128 held-out reset states, 200 steps on the CPU: the mean
squared miss to the current and to the initial target, how far the target itself moves, and the miss on
128 other held-out states the steps never see (does fitting one batch carry over?).
    python docs/data/cpu-2026-12-24f-first-action-gpu/fixed_batch.py   (output: fixed_batch.txt)
It needs the tree of commit ae0f0f5 (``first_action_weight`` was removed after the study's rule failed).
"""
import jax, jax.numpy as jnp, numpy as np, optax, time
from transmpc_mjx import refine
from transmpc_mjx.training import build
from transmpc_mjx.training.checkpoint import load_config, load_policy_params
run = "checkpoints/vehicle-transmpc-paper"
config = load_config(run).replace(first_action_weight=1000.0)
policy, trainer = build(config)
params = load_policy_params(run, trainer.init(jax.random.PRNGKey(0)).params)
plant = trainer.plant
states, refs, hs = trainer.evaluation_set
other = (states[128:], refs[128:], hs[128:])
states, refs, hs = states[:128], refs[:128], hs[:128]
half = 0.5 * (jnp.asarray(plant.u_high) - jnp.asarray(plant.u_low))
def firsts(p, batch=(states, refs, hs)):
    return jax.vmap(lambda s, r, h: policy.apply(p, plant.observe(s), r, h)[0])(*batch)
def targets(p, batch=(states, refs, hs)):
    return jax.vmap(lambda s, r, h: refine.gauss_newton(plant, plant.observe(s), policy.apply(p, plant.observe(s), r, h), r, h, steps=1)[0])(*batch)
firsts, targets = jax.jit(firsts), jax.jit(targets)
other_miss = lambda p: float(jnp.mean(jnp.sum(((firsts(p, other) - targets(p, other)) / half) ** 2, 1)))  # noqa: E731
t0 = targets(params)
opt = optax.chain(optax.clip_by_global_norm(1.0), optax.adam(1e-4))
st = opt.init(params)
@jax.jit
def step(p, st):
    (l, v), g = jax.value_and_grad(trainer.loss, has_aux=True)(p, states, refs, hs)
    u, st = opt.update(g, st, p)
    return optax.apply_updates(p, u), st, l, v.mean()
p = params
for i in range(201):
    if i % 25 == 0:
        f = firsts(p); t = targets(p)
        print(i, "miss to current target %.2e" % float(jnp.mean(jnp.sum(((f - t) / half) ** 2, 1))),
              "to initial target %.2e" % float(jnp.mean(jnp.sum(((f - t0) / half) ** 2, 1))),
              "target drift %.2e" % float(jnp.mean(jnp.sum(((t - t0) / half) ** 2, 1))),
              "unseen states %.2e" % other_miss(p), flush=True)
    p, st, l, v = step(p, st)
    if i % 25 == 0: print("   objective %.4f V %.4f" % (float(l), float(v)), flush=True)
