"""Batched inference: sequences/s of the policy for batch 1 .. 1e6 in float32 and bfloat16, the
fraction of the measured bf16 matmul rate reached, and the accuracy of the bf16 actions.

bf16 runs the network in bf16 (parameters and token features cast); the plant's feature map
(positions relative to the car, angles) stays in float32, since bf16 cannot hold a position of
tens of metres to the centimetre. Batches above ``--micro-batch`` run as a ``lax.map`` over
slices of it inside one program (memory). float32 runs at jax's default matmul precision (TF32 on a GPU
where that is the default; gpu_ceilings.py says which). Accuracy is measured against float32 at
"highest" precision on a seeded set of problems with random horizons: action errors relative to
each input's range, and the open-loop N-step cost V of the actions against V of the reference
actions. Batches grow by ``--factor`` until ``--max-batch`` or the first out-of-memory.
"""
from __future__ import annotations

from pathlib import Path

import _common as c
import jax
import jax.numpy as jnp
import numpy as np


def make_apply(policy, dtype, micro_batch: int | None = None):
    """Jitted batched ``(params, states, references, horizons) -> actions`` with the network in
    ``dtype``; batches above ``micro_batch`` run as a ``lax.map`` over slices of that size in the
    same program (so a batch of 1e6 fits in device memory)."""
    def one(params, x, reference, horizon):
        features = policy.plant.features(x, reference)
        return policy.module.apply(params, *(f.astype(dtype) for f in features), horizon).astype(jnp.float32)
    batched = jax.vmap(one, in_axes=(None, 0, 0, 0))

    def apply(params, states, references, horizons):
        if micro_batch is None or states.shape[0] <= micro_batch:
            return batched(params, states, references, horizons)
        return jax.lax.map(lambda a: one(params, *a), (states, references, horizons), batch_size=micro_batch)
    return jax.jit(apply)


def open_loop_costs(plant, states, references, horizons, actions) -> np.ndarray:
    """V(x, R, N) of each action sequence (float32 at "highest" precision)."""
    from transmpc_mjx.cost import rollout_cost

    def one(x, reference, horizon, u):
        return rollout_cost(plant, plant.embed(x), u, reference, horizon)[0]
    with jax.default_matmul_precision("highest"):
        return np.asarray(jax.jit(jax.vmap(one))(states, references, horizons, jnp.asarray(actions)), float)


def accuracy(policy, params, params_bf16, count: int, seed: int = 7) -> dict:
    """Errors of default-precision f32 and of bf16 actions against f32 at "highest" precision."""
    plant = policy.plant
    states, references = c.random_problems(plant, policy.n_max, count, seed=seed)
    horizons = jax.random.randint(jax.random.PRNGKey(seed + 1), (count,), 1, policy.n_max + 1)
    if policy.fixed_horizon is not None:
        horizons = jnp.full(count, policy.fixed_horizon, jnp.int32)
    with jax.default_matmul_precision("highest"):
        exact = np.asarray(make_apply(policy, jnp.float32)(params, states, references, horizons))
    v_exact = open_loop_costs(plant, states, references, horizons, exact)
    mask = np.arange(policy.n_max)[None, :] < np.asarray(horizons)[:, None]
    span = np.asarray(plant.u_high, float) - np.asarray(plant.u_low, float)
    result = {"problems": count, "seed": seed, "input_range": dict(zip(plant.input_names, span.tolist())),
              "V_reference_mean": float(v_exact.mean())}
    for name, dtype, p in (("f32", jnp.float32, params), ("bf16", jnp.bfloat16, params_bf16)):
        actions = np.asarray(make_apply(policy, dtype)(p, states, references, horizons))
        error = (actions - exact)[mask]
        v = open_loop_costs(plant, states, references, horizons, actions)
        result[name] = {"rel_error": float(np.linalg.norm(error) / np.linalg.norm(exact[mask])),
                        "max_abs_over_range": dict(zip(plant.input_names, (np.abs(error).max(axis=0) / span).tolist())),
                        "mean_abs_over_range": dict(zip(plant.input_names, (np.abs(error).mean(axis=0) / span).tolist())),
                        "V_rel_diff_mean": float(np.mean(np.abs(v - v_exact) / np.maximum(v_exact, 1e-12))),
                        "V_rel_diff_max": float(np.max(np.abs(v - v_exact) / np.maximum(v_exact, 1e-12))),
                        "V_mean_ratio": float(v.mean() / v_exact.mean()),
                        "finite": bool(np.all(np.isfinite(actions)))}
    return result


def problem_sets(policy, size: int) -> list[tuple]:
    """Two seeded sets of ``size`` (states, references, horizons = N_max); batches are prefixes."""
    sets = []
    for seed in (0, 1):
        states, references = c.random_problems(policy.plant, policy.n_max, size, seed)
        sets.append((states, references, jnp.full(size, policy.fixed_horizon or policy.n_max, jnp.int32)))
    return sets


def measure(fn, params, sets, batch: int, repeats: int, budget_s: float) -> dict:
    """Seconds per batch (the two input sets in rotation; repeats cut so the point takes about
    ``budget_s``), sequences/s and XLA's FLOPs per batch."""
    args = [(params, *(a[:batch] for a in s)) for s in sets]
    compiled, cost = c.compile_with_cost(fn, *args[0])
    once = c.median_time(compiled, args, 1, warmup=1)["median_s"]
    timing = c.median_time(compiled, args, int(np.clip(budget_s / once, 3, repeats)), warmup=1)
    return {"seconds": timing["median_s"], "seq_per_s": batch / timing["median_s"], "repeats": timing["repeats"],
            "xla_flops": cost["flops"], "temp_bytes": cost["temp_bytes"]}


def main() -> None:
    p = c.parser("batch_throughput", __doc__.splitlines()[0])
    p.add_argument("--run-dir", type=Path, help="trained run folder (default: random parameters of --preset)")
    p.add_argument("--preset", default="paper", help="model sizes when no --run-dir is given")
    p.add_argument("--max-batch", type=int, default=10 ** 6)
    p.add_argument("--factor", type=int, default=10, help="batch growth factor (10 or 4)")
    p.add_argument("--matmul-n", type=int, default=8192, help="size of the bf16 matmul ceiling measurement")
    p.add_argument("--repeats", type=int, default=20, help="most timed calls per point")
    p.add_argument("--budget", type=float, default=1.0, help="about this many seconds of timed calls per point")
    p.add_argument("--micro-batch", type=int, default=131072,
                   help="larger batches run as a lax.map over slices of this size (0: never)")
    p.add_argument("--accuracy-count", type=int, default=4096, help="seeded problems of the bf16 accuracy check")
    args = c.parse(p, {"preset": "default", "max_batch": 1000, "matmul_n": 256, "repeats": 3,
                       "accuracy_count": 256})
    if args.run_dir:
        from transmpc_mjx import load_controller

        controller = load_controller(args.run_dir)
        policy, params = controller.policy, jax.tree.map(jnp.asarray, controller.params)
    else:
        _, policy, params = c.build_policy(args.preset)
    params_bf16 = jax.tree.map(lambda a: a.astype(jnp.bfloat16), params)
    ceiling = c.matmul_rate(jnp.bfloat16, args.matmul_n, args.repeats)
    hand = c.policy_flops(policy) if policy.name == "transmpc" else None
    sizes = [args.factor ** k for k in range(64) if args.factor ** k <= args.max_batch]
    sets, rows = problem_sets(policy, sizes[-1]), []
    for dtype, p_ in ((jnp.float32, params), (jnp.bfloat16, params_bf16)):
        fn = make_apply(policy, dtype, args.micro_batch or None)
        for batch in sizes:
            row = {"dtype": jnp.dtype(dtype).name, "batch": batch,
                   "micro_batch": args.micro_batch if 0 < args.micro_batch < batch else None}
            try:
                row.update(measure(fn, p_, sets, batch, args.repeats, args.budget))
            except Exception as error:  # noqa: BLE001 -- only out-of-memory is skipped
                if not c.is_out_of_memory(error):
                    raise
                row["skipped"] = "out of memory"
            if "seconds" in row:
                flops = hand * batch if hand else row["xla_flops"]
                row.update(hand_flops=hand and hand * batch, flop_rate=flops / row["seconds"],
                           of_bf16_ceiling=flops / row["seconds"] / ceiling)
            rows.append(row)
            print(row, flush=True)
            if "skipped" in row:
                break
    acc = accuracy(policy, params, params_bf16, args.accuracy_count)
    c.print_table(rows, ["dtype", "batch", "seconds", "seq_per_s", "xla_flops", "hand_flops", "of_bf16_ceiling",
                         "skipped"])
    for name in ("f32", "bf16"):
        a = acc[name]
        print(f"{name} vs f32 highest: relative error {a['rel_error']:.3g}, max |du|/range {a['max_abs_over_range']}, "
              f"mean |du|/range {a['mean_abs_over_range']}, |dV|/V mean {a['V_rel_diff_mean']:.3g} "
              f"max {a['V_rel_diff_max']:.3g}, mean V ratio {a['V_mean_ratio']:.5f}, finite {a['finite']}")
    c.write_json(args.out, args, {"policy": policy.name, "bf16_matmul_flops": ceiling,
                                  "flops_per_sequence_hand": hand, "rows": rows, "accuracy": acc})


if __name__ == "__main__":
    main()
