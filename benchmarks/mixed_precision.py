"""How much bfloat16 matmuls (model dtype "bfloat16") change TransMPC's training loss and gradient.

On a trained run's parameters and two disjoint minibatches of its training distribution (each
state with its own N ~ U[1, N_max]), the loss and gradient of the mean N-step cost in float32
and in mixed precision. The gradient error is put beside minibatch noise: the angle between the
float32 gradients of the two minibatches. If bfloat16 moves the gradient far less than drawing
another minibatch does, it cannot change what Adam learns by much.

    python benchmarks/mixed_precision.py --run-dir checkpoints/vehicle-transmpc-paper --batch 512
"""
from __future__ import annotations

from pathlib import Path

import _common as c
import jax
import jax.numpy as jnp
import numpy as np


def flat(tree):
    return np.concatenate([np.ravel(np.asarray(x, np.float64)) for x in jax.tree.leaves(tree)])


def cosine(a, b):
    return float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))


def main():
    p = c.parser("mixed_precision", __doc__.split("\n")[0])
    p.add_argument("--run-dir", default="checkpoints/vehicle-transmpc-paper")
    p.add_argument("--batch", type=int, default=512, help="states per minibatch")
    args = c.parse(p, {"batch": 32})
    from transmpc_mjx import load_controller
    from transmpc_mjx.training import build
    from transmpc_mjx.training.run_folder import load_config

    config = load_config(Path(args.run_dir))
    params = load_controller(args.run_dir).params
    trainers = {dtype: build(config.replace(model={**config.model, "dtype": dtype}))[1]
                for dtype in ("float32", "bfloat16")}
    envs = trainers["float32"]._reset(jax.random.PRNGKey(11), 2 * args.batch)
    states, references = envs.states, trainers["float32"]._windows(envs)
    horizons = jax.random.randint(jax.random.PRNGKey(12), (2 * args.batch,), 1, config.n_max + 1)
    halves = [slice(0, args.batch), slice(args.batch, None)]
    results = {}
    for dtype, trainer in trainers.items():
        value_and_grad = jax.jit(jax.value_and_grad(lambda p, s, r, h: trainer.loss(p, s, r, h)[0]))
        results[dtype] = [value_and_grad(params, states[h], references[h], horizons[h]) for h in halves]
    (loss32, g32), (loss32_b, g32_b) = [(float(v), flat(g)) for v, g in results["float32"]]
    loss16, g16 = float(results["bfloat16"][0][0]), flat(results["bfloat16"][0][1])
    row = {"run_dir": args.run_dir, "batch": args.batch, "parameters": int(g32.size),
           "loss_f32": loss32, "loss_bf16": loss16, "loss_rel_diff": abs(loss16 - loss32) / abs(loss32),
           "grad_cosine_bf16_vs_f32": cosine(g16, g32),
           "grad_rel_error_bf16": float(np.linalg.norm(g16 - g32) / np.linalg.norm(g32)),
           "grad_cosine_minibatch_a_vs_b": cosine(g32, g32_b),
           "grad_rel_difference_minibatch_a_vs_b": float(np.linalg.norm(g32_b - g32) / np.linalg.norm(g32)),
           "loss_f32_minibatch_b": loss32_b}
    c.print_table([row], ["batch", "loss_f32", "loss_bf16", "loss_rel_diff", "grad_cosine_bf16_vs_f32",
                          "grad_rel_error_bf16", "grad_cosine_minibatch_a_vs_b"])
    c.write_json(args.out, args, row)


if __name__ == "__main__":
    main()
