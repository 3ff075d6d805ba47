"""The two ceilings (matmul rate, copy bandwidth), the FLOPs and bytes of one learning step and of
one batched inference (XLA cost analysis, with a hand count of the matmul FLOPs), their floors,
and measured time over floor."""
from __future__ import annotations

import _common as c
import jax
import jax.numpy as jnp
from jax import lax


def workloads(preset: str, infer_batch: int):
    """(name, jitted function, args, hand-counted FLOPs) of one learning step and one batched inference."""
    from transmpc_mjx.training import build, preset_config

    config = preset_config(preset)
    policy, trainer = build(config)
    state = trainer.init(jax.random.PRNGKey(0))
    forward = c.policy_flops(policy)
    learn = jax.jit(trainer._learn_phase)
    learn_args = (state.params, state.opt_state, state.buffer, jax.random.PRNGKey(1))
    states, references = c.random_problems(policy.plant, config.n_max, infer_batch, seed=2)
    horizons = jnp.full(infer_batch, config.n_max, jnp.int32)
    infer = jax.jit(jax.vmap(policy.apply, in_axes=(None, 0, 0, 0)))
    # backward through the matmuls costs twice the forward pass
    return [("learning step", learn, learn_args, 3 * forward * config.batch_size, config.batch_size),
            ("batched inference", infer, (state.params, states, references, horizons), forward * infer_batch,
             infer_batch)]


def main() -> None:
    p = c.parser("gpu_ceilings", __doc__.splitlines()[0])
    p.add_argument("--preset", default="paper", help="training preset whose step is analysed")
    p.add_argument("--matmul-n", type=int, default=8192, help="square matmul size")
    p.add_argument("--copy-mib", type=int, default=2048, help="copy test size in MiB")
    p.add_argument("--infer-batch", type=int, default=65536, help="sequences in the batched inference")
    p.add_argument("--repeats", type=int, default=30)
    args = c.parse(p, {"preset": "tiny", "matmul_n": 256, "copy_mib": 16, "infer_batch": 256, "repeats": 5})

    ceilings = {"bf16_matmul_flops": c.matmul_rate(jnp.bfloat16, args.matmul_n, args.repeats),
                "f32_matmul_flops": c.matmul_rate(jnp.float32, args.matmul_n, args.repeats),
                "f32_highest_matmul_flops": c.matmul_rate(jnp.float32, args.matmul_n, args.repeats,
                                                          precision=lax.Precision.HIGHEST),
                "copy_bytes_per_s": c.copy_bandwidth(args.copy_mib << 20, args.repeats)}
    print("ceilings: " + ", ".join(f"{k} {v:.4g}" for k, v in ceilings.items()))
    rows = []
    for name, fn, fn_args, hand_flops, batch in workloads(args.preset, args.infer_batch):
        compiled, cost = c.compile_with_cost(fn, *fn_args)
        timing = c.median_time(compiled, [fn_args], args.repeats)
        floor_flops = cost["flops"] / ceilings["f32_matmul_flops"]
        floor_bytes = cost["bytes"] / ceilings["copy_bytes_per_s"]
        floor = max(floor_flops, floor_bytes)
        rows.append({"workload": name, "batch": batch, "xla_flops": cost["flops"], "hand_matmul_flops": hand_flops,
                     "xla_bytes": cost["bytes"], "floor_flops_s": floor_flops,
                     "floor_flops_bf16_s": cost["flops"] / ceilings["bf16_matmul_flops"],
                     "floor_bytes_s": floor_bytes, "bound": "flops" if floor_flops > floor_bytes else "bytes",
                     "measured_s": timing["median_s"], "over_floor": timing["median_s"] / floor,
                     "achieved_flops": cost["flops"] / timing["median_s"], **{f"timing_{k}": v for k, v in timing.items()}})
    c.print_table(rows, ["workload", "batch", "xla_flops", "hand_matmul_flops", "xla_bytes", "floor_flops_s",
                         "floor_bytes_s", "bound", "measured_s", "over_floor"])
    c.write_json(args.out, args, {"ceilings": ceilings, "workloads": rows})


if __name__ == "__main__":
    main()
