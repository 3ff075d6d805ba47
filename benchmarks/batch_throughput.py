"""Batched inference: sequences/s of the policy for batch 1 .. 1e6 in float32 and bfloat16, the
fraction of the measured bf16 matmul rate reached, and the accuracy of the bf16 actions.

bf16 runs the network in bf16 (parameters and token features cast); the plant's feature map
(positions relative to the car, angles) stays in float32, since bf16 cannot hold a position of
tens of metres to the centimetre. Accuracy is measured against float32 at HIGHEST matmul
precision (on a GPU the default float32 matmul may use TF32).
"""
from __future__ import annotations

from pathlib import Path

import _common as c
import jax
import jax.numpy as jnp
import numpy as np


def make_apply(policy, dtype):
    """Jitted batched ``(params, states, references, horizons) -> actions`` with the network in ``dtype``."""
    def one(params, x, reference, horizon):
        features = policy.plant.features(x, reference)
        return policy.module.apply(params, *(f.astype(dtype) for f in features), horizon).astype(jnp.float32)
    return jax.jit(jax.vmap(one, in_axes=(None, 0, 0, 0)))


def accuracy(policy, params, params_bf16, count: int) -> dict:
    """Errors of default-precision f32 and of bf16 actions against f32 at HIGHEST precision (fresh inputs)."""
    states, references = c.random_problems(policy.plant, policy.n_max, count, seed=7)
    horizons = jax.random.randint(jax.random.PRNGKey(8), (count,), 1, policy.n_max + 1)
    with jax.default_matmul_precision("highest"):
        exact = np.asarray(make_apply(policy, jnp.float32)(params, states, references, horizons))
    mask = np.arange(policy.n_max)[None, :] < np.asarray(horizons)[:, None]
    result = {}
    for name, dtype, p in (("f32", jnp.float32, params), ("bf16", jnp.bfloat16, params_bf16)):
        actions = np.asarray(make_apply(policy, dtype)(p, states, references, horizons))
        error = (actions - exact)[mask]
        result[name] = {"rel_error": float(np.linalg.norm(error) / np.linalg.norm(exact[mask])),
                        "max_abs_error": dict(zip(policy.plant.input_names, np.abs(error).max(axis=0).tolist())),
                        "finite": bool(np.all(np.isfinite(actions)))}
    return result


def measure(policy, fn, params, batch: int, repeats: int) -> dict:
    """Seconds per batch (two input sets in rotation), sequences/s and XLA's FLOPs per batch."""
    sets = []
    for seed in (0, 1):
        states, references = c.random_problems(policy.plant, policy.n_max, batch, seed)
        sets.append((params, states, references, jnp.full(batch, policy.n_max, jnp.int32)))
    compiled, cost = c.compile_with_cost(fn, *sets[0])
    timing = c.median_time(compiled, sets, repeats)
    return {"seconds": timing["median_s"], "seq_per_s": batch / timing["median_s"], "flops": cost["flops"],
            "flop_rate": cost["flops"] / timing["median_s"]}


def main() -> None:
    p = c.parser("batch_throughput", __doc__.splitlines()[0])
    p.add_argument("--run-dir", type=Path, help="trained run folder (default: random parameters of --preset)")
    p.add_argument("--preset", default="paper", help="model sizes when no --run-dir is given")
    p.add_argument("--max-batch", type=int, default=10 ** 6)
    p.add_argument("--matmul-n", type=int, default=8192, help="size of the bf16 matmul ceiling measurement")
    p.add_argument("--repeats", type=int, default=20)
    p.add_argument("--accuracy-count", type=int, default=4096, help="fresh problems of the bf16 accuracy check")
    args = c.parse(p, {"preset": "default", "max_batch": 1000, "matmul_n": 256, "repeats": 3, "accuracy_count": 256})
    if args.run_dir:
        from transmpc_mjx import load_controller

        controller = load_controller(args.run_dir)
        policy, params = controller.policy, controller.params
    else:
        _, policy, params = c.build_policy(args.preset)
    params_bf16 = jax.tree.map(lambda a: a.astype(jnp.bfloat16), params)
    ceiling = c.matmul_rate(jnp.bfloat16, args.matmul_n, args.repeats)
    hand = c.policy_flops(policy)
    rows = []
    for dtype, p_ in ((jnp.float32, params), (jnp.bfloat16, params_bf16)):
        fn = make_apply(policy, dtype)
        batch = 1
        while batch <= args.max_batch:
            row = {"dtype": jnp.dtype(dtype).name, "batch": batch}
            try:
                row.update(measure(policy, fn, p_, batch, args.repeats))
                row.update(of_bf16_ceiling=row["flop_rate"] / ceiling, hand_flops=hand * batch)
            except Exception as error:  # noqa: BLE001 -- only out-of-memory is skipped
                if not c.is_out_of_memory(error):
                    raise
                row["skipped"] = "out of memory"
            rows.append(row)
            print(row, flush=True)
            batch *= 10
    acc = accuracy(policy, params, params_bf16, args.accuracy_count)
    c.print_table(rows, ["dtype", "batch", "seconds", "seq_per_s", "flops", "hand_flops", "of_bf16_ceiling",
                         "skipped"])
    for name, a in acc.items():
        print(f"{name}: relative error {a['rel_error']:.3g}, max abs error {a['max_abs_error']}, "
              f"finite {a['finite']}")
    c.write_json(args.out, args, {"bf16_matmul_flops": ceiling, "rows": rows, "accuracy": acc})


if __name__ == "__main__":
    main()
