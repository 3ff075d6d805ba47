"""MJX learning-step rate by how the physics is differentiated: a few variants of one MJX plant,
compiled side by side and timed in turn on the same training state.

A variant names ``make_step``'s options: ``reverse`` (plain autodiff through the sub-step
scan, the old default), ``remat`` (``jax.checkpoint`` on each sub-step), ``forward`` (the
control step's VJP from its forward-mode Jacobian), each optionally ``+unrollK`` (K sub-steps
per compiled loop iteration). The timed unit is the training iteration of ``Trainer`` (sampling
phase and learning step, without the per-chunk evaluation), ``--chunk`` of them per device call;
chunks of the variants alternate, so load on a shared machine hits them alike. Printed last: a
table of iterations/s, differentiated physics sub-steps/s (batch x N_max x sub-steps per
iteration), speed-up over the first variant, compile seconds, XLA's temporary memory and the
loss of the first chunk relative to the first variant's (same state, so only rounding differs).

    python benchmarks/mjx_step.py --preset paper --variants reverse remat forward [--out FILE.json]
"""
from __future__ import annotations

import concurrent.futures
import dataclasses
import time

import _common as c
import jax
import numpy as np
from train_throughput import exclusive

GRADIENTS = ("reverse", "remat", "forward")


def step_options(variant: str) -> dict:
    """``make_step`` options of a variant name such as ``forward+unroll10``."""
    gradient, _, unroll = variant.partition("+unroll")
    if gradient not in GRADIENTS or (unroll and not unroll.isdigit()):
        raise ValueError(f"variant {variant!r}: expected one of {GRADIENTS}, optionally +unroll<K>")
    return {"gradient": gradient, "unroll": int(unroll or 1)}


def build_variant(config, variant: str):
    """(trainer, its initial state, the jitted chunk of training iterations) for one variant: the
    config's MJX plant built with the variant's step options, its training task from the config."""
    from transmpc_mjx.plants import get_plant, mjx_robots
    from transmpc_mjx.policies import make_policy
    from transmpc_mjx.training.loop import Trainer

    if config.plant == "vehicle":
        plant = mjx_robots.make_vehicle_mjx(**step_options(variant))
    else:
        plant = mjx_robots.make_diffdrive_mjx(variant=config.plant, **step_options(variant))
    task = get_plant(config.plant, "analytic", config.task)
    plant = dataclasses.replace(plant, sample_training_reference=task.sample_training_reference,
                                sample_initial_state=task.sample_initial_state)
    policy = make_policy(config.policy, plant, config.n_max, **config.model)
    trainer = Trainer(config, plant, policy)
    chunk = jax.jit(lambda state: jax.lax.scan(trainer._iteration, state, None, length=config.chunk), donate_argnums=0)
    return trainer, trainer.init(jax.random.PRNGKey(config.seed)), chunk


def compile_all(config, variants: list[str]) -> list[dict]:
    """Trace each variant in turn, then compile them all at once (XLA compiles in its own
    threads, so a many-core host overlaps them)."""
    rows = []
    for variant in variants:
        start = time.perf_counter()
        trainer, state, chunk = build_variant(config, variant)
        rows.append({"variant": variant, "state": state, "lowered": chunk.lower(state),
                     "substeps": trainer.plant.extra["substeps"], "trace_s": time.perf_counter() - start})

    def compile_one(row):
        start = time.perf_counter()
        row["compiled"] = row.pop("lowered").compile()
        row["compile_s"] = time.perf_counter() - start
        memory = row["compiled"].memory_analysis()
        row["temp_MB"] = memory.temp_size_in_bytes / 2**20 if memory is not None else None

    with concurrent.futures.ThreadPoolExecutor(len(rows)) as pool:
        list(pool.map(compile_one, rows))
    return rows


def time_all(rows: list[dict], n_chunks: int, lock_file: str | None) -> None:
    """One warm-up chunk, then ``n_chunks`` timed chunks of every variant in rotation."""
    with exclusive(lock_file):
        for round_ in range(1 + n_chunks):
            for row in rows:
                start = time.perf_counter()
                row["state"], metrics = row["compiled"](row["state"])
                jax.block_until_ready((row["state"], metrics))
                seconds = time.perf_counter() - start
                if round_ == 0:
                    row["first_chunk_loss"] = float(np.mean(metrics["loss"]))
                else:
                    row.setdefault("chunk_seconds", []).append(seconds)


def main() -> None:
    p = c.parser("mjx_step", __doc__.splitlines()[0])
    p.add_argument("--preset", default="paper")
    p.add_argument("--plant", default="vehicle", choices=("vehicle", "diffdrive", "diffdrive-smooth"))
    p.add_argument("--policy", default="transmpc")
    p.add_argument("--variants", nargs="+", default=["reverse", "remat", "forward"],
                   help="gradient[+unrollK] with gradient one of reverse, remat, forward; the first is the baseline")
    p.add_argument("--chunk", type=int, default=10, help="training iterations per device call")
    p.add_argument("--chunks", type=int, default=3, help="timed chunks per variant after the warm-up chunk")
    p.add_argument("--lock", help="time only while holding an exclusive lock on this file (compile outside it)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=JSON", help="config override as in python -m train")
    args = c.parse(p, {"preset": "tiny", "chunk": 2, "chunks": 1})
    from transmpc_mjx.training import parse_overrides, preset_config

    for variant in args.variants:
        step_options(variant)  # refuse a bad name before anything compiles
    config = preset_config(args.preset, plant=args.plant, dynamics="mjx", policy=args.policy,
                           **{"chunk": args.chunk, "checkpoint_every": args.chunk, "steps": args.chunk,
                              **parse_overrides(args.set)})
    start = time.perf_counter()
    rows = compile_all(config, args.variants)
    setup_s = time.perf_counter() - start
    time_all(rows, args.chunks, args.lock)
    base = rows[0]
    results = []
    for row in rows:
        rate = config.chunk / float(np.median(row["chunk_seconds"]))
        results.append({
            "variant": row["variant"], "steps_per_s": rate,
            "substeps_per_s": rate * config.batch_size * config.n_max * row["substeps"],
            "speedup": rate * float(np.median(base["chunk_seconds"])) / config.chunk,
            "trace_s": row["trace_s"], "compile_s": row["compile_s"], "temp_MB": row["temp_MB"],
            "loss_rel_diff": abs(row["first_chunk_loss"] - base["first_chunk_loss"]) / abs(base["first_chunk_loss"]),
            "chunk_seconds": row["chunk_seconds"]})
    print(f"device: {jax.devices()[0].device_kind}; preset {args.preset}, plant {args.plant}, batch "
          f"{config.batch_size}, N_max {config.n_max}, {config.chunk} iterations per chunk; "
          f"setup (trace + parallel compile) {setup_s:.0f} s")
    c.print_table(results, ["variant", "steps_per_s", "substeps_per_s", "speedup", "compile_s", "temp_MB",
                            "loss_rel_diff"])
    c.write_json(args.out, args, {"setup_s": setup_s, "batch": config.batch_size, "n_max": config.n_max,
                                  "chunk": config.chunk, "variants": results})


if __name__ == "__main__":
    main()
