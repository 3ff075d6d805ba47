"""Can the paper model fit the first-action target, and does what it fits carry over?

Adam (1e-4, clip 1, as in training) on the training loss with first_action_weight 1000 on one fixed set of
``--fitted`` training reset states (the trainer's reset distribution, horizons 1..N_max in turn), full batch,
on the CPU. Every ``--every`` steps: the mean squared first-action miss (half-range units, summed over the
inputs) to the one-step Gauss-Newton target on the fitted states, the target's own drift, the miss on 256
other reset states the steps never see, and on the 200 accuracy states of seed 1 at N = 5; V on the
fitted states. It needs the tree of commit ae0f0f5 (``first_action_weight`` was removed after the study's
rule failed). Usage (outputs: fixed_batch-128.txt, fixed_batch-1024.txt):
    python docs/data/cpu-2026-12-24f-first-action-gpu/fixed_batch.py --fitted 128 --steps 200 --every 25
    python docs/data/cpu-2026-12-24f-first-action-gpu/fixed_batch.py --fitted 1024 --steps 50 --every 10
"""
import argparse

import jax
import jax.numpy as jnp
import optax

from transmpc_mjx.evaluation.accuracy import accuracy_set
from transmpc_mjx.training import build
from transmpc_mjx.training.checkpoint import load_config, load_policy_params

from miss_distribution import first_and_target  # this folder's script (sys.path[0] when run as a script)

parser = argparse.ArgumentParser()
parser.add_argument("--fitted", type=int, default=128)
parser.add_argument("--steps", type=int, default=200)
parser.add_argument("--every", type=int, default=25)
args = parser.parse_args()

run = "checkpoints/vehicle-transmpc-paper"
policy, trainer = build(load_config(run).replace(first_action_weight=1000.0))
params = load_policy_params(run, trainer.init(jax.random.PRNGKey(0)).params)
plant = trainer.plant
half = 0.5 * (jnp.asarray(plant.u_high) - jnp.asarray(plant.u_low))


def reset_set(key, n):
    envs = trainer._reset(key, n)
    return envs.states, trainer._windows(envs), 1 + jnp.arange(n, dtype=jnp.int32) % policy.n_max


fitted = reset_set(jax.random.PRNGKey(11), args.fitted)
unseen = reset_set(jax.random.PRNGKey(12), 256)
acc_states, acc_refs = accuracy_set(plant, 200, seed=1, n_max=policy.n_max)
accuracy = (jnp.asarray(acc_states, jnp.float32), jnp.asarray(acc_refs, jnp.float32), jnp.full(200, 5, jnp.int32))


firsts_and_targets = jax.jit(lambda p, batch: first_and_target(plant, policy, p, *batch))


def miss(p, batch, target=None):
    first, current = firsts_and_targets(p, batch)
    return float(jnp.mean(jnp.sum(((first - (current if target is None else target)) / half) ** 2, 1)))


optimizer = optax.chain(optax.clip_by_global_norm(1.0), optax.adam(1e-4))


@jax.jit
def step(p, opt_state):
    (objective, values), grads = jax.value_and_grad(trainer.loss, has_aux=True)(p, *fitted)
    updates, opt_state = optimizer.update(grads, opt_state, p)
    return optax.apply_updates(p, updates), opt_state, values.mean()


initial_target = firsts_and_targets(params, fitted)[1]
p, opt_state = params, optimizer.init(params)
print(f"{args.fitted} fitted reset states, full batch, Adam 1e-4, W = 1000; mean squared miss in half-range units")
print("step | fitted | target drift | 256 unseen reset states | 200 accuracy states, N = 5 | V on fitted (mean)")
for i in range(args.steps + 1):
    if i % args.every == 0:
        _, target = firsts_and_targets(p, fitted)
        drift = float(jnp.mean(jnp.sum(((target - initial_target) / half) ** 2, 1)))
        value = float(trainer.state_costs(p, *fitted).mean())
        print(f"{i} | {miss(p, fitted):.2e} | {drift:.1e} | {miss(p, unseen):.2e} | {miss(p, accuracy):.2e} | {value:.4f}",
              flush=True)
    if i < args.steps:
        p, opt_state, _ = step(p, opt_state)
