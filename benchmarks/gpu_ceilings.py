"""The two ceilings (matmul rate, copy bandwidth), the FLOPs and bytes of one learning step and of
one batched inference (XLA cost analysis, with a hand count of the matmul FLOPs), their floors,
and measured time over floor.

Matmul rates are measured for float32 at jax's default precision, at "tensorfloat32" and at
"float32" (full), and for bf16 operands; the error of each against full float32 says which mode
the default really is on this device. The floors use the default float32 rate (what the
learning step and the float32 inference run at) and the larger of XLA's FLOP count and the hand
count (XLA counts a scan body once, see ``xla_counts_loop_trips``); the byte floor uses the
arguments + outputs of the call (each read or written once), XLA's "bytes accessed" is reported
beside it.
"""
from __future__ import annotations

from pathlib import Path

import _common as c
import jax
import jax.numpy as jnp

MODES = (("f32_default", jnp.float32, None), ("tf32", jnp.float32, "tensorfloat32"),
         ("f32_full", jnp.float32, "float32"), ("bf16", jnp.bfloat16, None))


def workloads(preset: str, infer_batch: int, run_dir: Path | None):
    """(name, jitted function, args, hand-counted FLOPs, batch, least bytes or None: the call's
    arguments + outputs) of one learning step and one batched
    inference of ``preset`` (parameters from ``run_dir`` for the inference when given)."""
    from transmpc_mjx.training import build, preset_config

    config = preset_config(preset)
    policy, trainer = build(config)
    state = trainer.init(jax.random.PRNGKey(0))
    params, learn_forward = state.params, c.policy_flops(policy)
    if run_dir is not None:
        from transmpc_mjx import load_controller

        controller = load_controller(run_dir)
        policy, params = controller.policy, jax.tree.map(jnp.asarray, controller.params)
    forward = c.policy_flops(policy)
    learn = jax.jit(trainer._learn_phase)
    learn_args = (state.params, state.opt_state, state.buffer, jax.random.PRNGKey(1))
    # least bytes of a learning step: parameters and optimiser state read and written once, and
    # the sampled minibatch rows read (not the whole replay buffer, which is an argument)
    tree_bytes = sum(x.nbytes for x in jax.tree.leaves((state.params, state.opt_state)))
    row_bytes = sum(x.nbytes // x.shape[0] for x in jax.tree.leaves(state.buffer) if x.ndim and x.shape[0] > 1)
    learn_bytes = 2 * tree_bytes + config.batch_size * row_bytes
    states, references = c.random_problems(policy.plant, policy.n_max, infer_batch, seed=2)
    horizons = jnp.full(infer_batch, policy.n_max, jnp.int32)
    infer = jax.jit(jax.vmap(policy.apply, in_axes=(None, 0, 0, 0)))
    # backward through the matmuls costs twice the forward pass; horizons average (N_max + 1) / 2
    # but the padded forward pass always runs N_max + 1 tokens
    return [("learning step", learn, learn_args, 3 * learn_forward * config.batch_size, config.batch_size,
             learn_bytes),
            ("batched inference", infer, (params, states, references, horizons), forward * infer_batch,
             infer_batch, None)]


def main() -> None:
    p = c.parser("gpu_ceilings", __doc__.splitlines()[0])
    p.add_argument("--preset", default="paper", help="training preset whose step is analysed")
    p.add_argument("--run-dir", type=Path, help="trained run folder for the inference (default: random parameters)")
    p.add_argument("--matmul-n", type=int, default=8192, help="square matmul size")
    p.add_argument("--copy-mib", type=int, default=2048, help="copy test size in MiB")
    p.add_argument("--infer-batch", type=int, default=65536, help="sequences in the batched inference")
    p.add_argument("--repeats", type=int, default=30)
    args = c.parse(p, {"preset": "tiny", "matmul_n": 256, "copy_mib": 16, "infer_batch": 256, "repeats": 5})

    ceilings = {f"{name}_matmul_flops": c.matmul_rate(dtype, args.matmul_n, args.repeats, precision)
                for name, dtype, precision in MODES}
    ceilings["copy_bytes_per_s"] = c.copy_bandwidth(args.copy_mib << 20, args.repeats)
    errors = {f"{name}_rel_error": c.matmul_error(dtype, precision) for name, dtype, precision in MODES}
    default_error = errors["f32_default_rel_error"]
    default_mode = "f32_full" if default_error < 1e-5 else "tf32" if default_error < 1e-3 else "bf16"
    print("ceilings: " + ", ".join(f"{k} {v:.4g}" for k, v in ceilings.items()))
    print("errors vs full float32: " + ", ".join(f"{k} {v:.3g}" for k, v in errors.items())
          + f" -> jax's default float32 matmul behaves as {default_mode}")
    rate, bandwidth = ceilings["f32_default_matmul_flops"], ceilings["copy_bytes_per_s"]
    rows = []
    for name, fn, fn_args, hand_flops, batch, least_bytes in workloads(args.preset, args.infer_batch, args.run_dir):
        compiled, cost = c.compile_with_cost(fn, *fn_args)
        if least_bytes is not None:
            cost["io_bytes"] = float(least_bytes)
        timing = c.median_time(compiled, [fn_args], args.repeats)
        flops = max(cost["flops"], hand_flops)
        floor_flops = flops / rate
        floor_bytes = (cost["io_bytes"] or 0.0) / bandwidth
        floor = max(floor_flops, floor_bytes)
        rows.append({"workload": name, "batch": batch, "xla_flops": cost["flops"], "hand_matmul_flops": hand_flops,
                     "xla_bytes": cost["bytes"], "io_bytes": cost["io_bytes"], "temp_bytes": cost["temp_bytes"],
                     "floor_flops_s": floor_flops, "floor_flops_bf16_s": flops / ceilings["bf16_matmul_flops"],
                     "floor_bytes_s": floor_bytes, "floor_xla_bytes_s": cost["bytes"] / bandwidth,
                     "bound": "flops" if floor_flops > floor_bytes else "bytes",
                     "measured_s": timing["median_s"], "over_floor": timing["median_s"] / floor,
                     "achieved_flops": flops / timing["median_s"],
                     "of_f32_default_rate": flops / timing["median_s"] / rate,
                     **{f"timing_{k}": v for k, v in timing.items()}})
    c.print_table(rows, ["workload", "batch", "xla_flops", "hand_matmul_flops", "xla_bytes", "io_bytes",
                         "floor_flops_s", "floor_bytes_s", "floor_xla_bytes_s", "bound", "measured_s", "over_floor"])
    c.write_json(args.out, args, {"ceilings": ceilings, "matmul_errors": errors, "default_f32_behaves_as": default_mode,
                                  "xla_counts_loop_trips": c.cost_counts_loop_trips(), "workloads": rows})


if __name__ == "__main__":
    main()
