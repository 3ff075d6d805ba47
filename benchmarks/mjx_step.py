"""MJX learning-step rate by how the physics is differentiated: a few variants of one MJX plant,
compiled side by side and timed in turn on the same training state.

A variant names ``make_step``'s options: ``reverse`` (plain autodiff through the sub-step
scan, the old default), ``remat`` (``jax.checkpoint`` on each sub-step), ``forward`` (the
control step's VJP from its forward-mode Jacobian), each optionally ``+unrollK`` (K sub-steps
per compiled loop iteration) and ``+library`` / ``+solves`` / ``+all`` (which of MJX's small
linear-algebra calls are written out as elementwise code, ``make_step``'s ``linalg``). The timed unit is the training iteration of ``Trainer`` (sampling
phase and learning step, without the per-chunk evaluation), ``--chunk`` of them per device call;
chunks of the variants alternate, so load on a shared machine hits them alike. Printed last: a
table of iterations/s, differentiated physics sub-steps/s (batch x N_max x sub-steps per
iteration), speed-up over the first variant, compile seconds, XLA's temporary memory and the
loss of the first call relative to the first variant's (same state, so only rounding differs).
``--physics`` times the physics alone instead: the rollout cost's value and gradient for the
preset's batch of training resets, without the policy. ``--profile DIR`` adds a trace of one
call per variant and its op kinds with the most time.

    python benchmarks/mjx_step.py --preset paper --variants reverse remat forward [--physics] [--out FILE.json]
"""
from __future__ import annotations

import concurrent.futures
import dataclasses
import gzip
import time
from pathlib import Path

import _common as c
import jax
import numpy as np
from train_throughput import exclusive, top_ops

from transmpc_mjx.plants.mjx_plant import GRADIENTS, LINALG


def step_options(variant: str) -> dict:
    """``make_step`` options of a variant name such as ``forward+unroll10`` or ``remat+all``."""
    gradient, *modifiers = variant.split("+")
    options = {"gradient": gradient, "unroll": 1}
    for modifier in modifiers:
        if modifier in LINALG and "linalg" not in options:
            options["linalg"] = modifier
        elif modifier.startswith("unroll") and modifier[6:].isdigit():
            options["unroll"] = int(modifier[6:])
        else:  # unknown, or a second linalg
            gradient = None
    if gradient not in GRADIENTS:
        raise ValueError(f"variant {variant!r}: expected one of {GRADIENTS}, optionally +unroll<K> and "
                         f"+{' or +'.join(LINALG)}")
    return options


def make_plant(config, variant: str):
    """The config's MJX plant built with the variant's step options, its training task (reset
    and reference distributions) from the config."""
    from transmpc_mjx.plants import get_plant, mjx_robots

    if config.plant == "vehicle":
        plant = mjx_robots.make_vehicle_mjx(**step_options(variant))
    else:
        plant = mjx_robots.make_diffdrive_mjx(variant=config.plant, **step_options(variant))
    task = get_plant(config.plant, "analytic", config.task)
    return dataclasses.replace(plant, sample_training_reference=task.sample_training_reference,
                               sample_initial_state=task.sample_initial_state)


def training_chunk(config, plant):
    """(jitted chunk of ``config.chunk`` training iterations, its arguments, ``(arguments,
    outputs) -> (next arguments, loss)``, iterations per call)."""
    from transmpc_mjx.policies import make_policy
    from transmpc_mjx.training.loop import Trainer

    trainer = Trainer(config, plant, make_policy(config.policy, plant, config.n_max, **config.model))
    chunk = jax.jit(lambda state: jax.lax.scan(trainer._iteration, state, None, length=config.chunk), donate_argnums=0)
    advance = lambda args, out: ((out[0],), float(np.mean(out[1]["loss"])))
    return chunk, (trainer.init(jax.random.PRNGKey(config.seed)),), advance, config.chunk


def physics_gradient(config, plant):
    """The physics alone, as :func:`training_chunk` returns it: value and gradient (with respect
    to the actions) of the mean N_max-step cost of ``batch_size`` training resets under uniform
    random inputs, no policy."""
    from transmpc_mjx.cost import rollout_cost

    keys = jax.random.split(jax.random.PRNGKey(config.seed), 3)
    tables = jax.vmap(lambda k: plant.sample_training_reference(k, config.n_max + 1))(
        jax.random.split(keys[0], config.batch_size))
    states = jax.vmap(lambda k, t: plant.embed(plant.sample_initial_state(k, t)))(
        jax.random.split(keys[1], config.batch_size), tables)
    actions = jax.random.uniform(keys[2], (config.batch_size, config.n_max, len(plant.u_low)),
                                 minval=np.asarray(plant.u_low), maxval=np.asarray(plant.u_high))
    mean_cost = lambda a, s, r: jax.vmap(lambda *row: rollout_cost(plant, *row, config.n_max)[0])(s, a, r).mean()
    return jax.jit(jax.value_and_grad(mean_cost)), (actions, states, tables[:, 1:]), \
        lambda args, out: (args, float(out[0])), 1


def compile_all(config, variants: list[str], workload) -> list[dict]:
    """Trace each variant's ``workload`` in turn, then compile them all at once (XLA compiles in
    its own threads, so a many-core host overlaps them)."""
    rows = []
    for variant in variants:
        start = time.perf_counter()
        plant = make_plant(config, variant)
        function, args, advance, per_call = workload(config, plant)
        rows.append({"variant": variant, "args": args, "advance": advance, "per_call": per_call,
                     "lowered": function.lower(*args), "substeps": plant.extra["substeps"],
                     "trace_s": time.perf_counter() - start})

    def compile_one(row):
        start = time.perf_counter()
        row["compiled"] = row.pop("lowered").compile()
        row["compile_s"] = time.perf_counter() - start
        memory = row["compiled"].memory_analysis()
        row["temp_MB"] = memory.temp_size_in_bytes / 2**20 if memory is not None else None

    with concurrent.futures.ThreadPoolExecutor(len(rows)) as pool:
        list(pool.map(compile_one, rows))
    return rows


def write_hlo(rows: list[dict], directory: str) -> None:
    """The compiled program of each variant as XLA optimised it (its fusions are the kernels a
    profile names), gzipped."""
    Path(directory).mkdir(parents=True, exist_ok=True)
    for row in rows:
        with gzip.open(Path(directory) / f"{row['variant'].replace('+', '_')}.hlo.txt.gz", "wt") as f:
            f.write(row["compiled"].as_text())


def time_all(rows: list[dict], n_calls: int, lock_file: str | None) -> None:
    """One warm-up call, then ``n_calls`` timed calls of every variant in rotation (wall and
    process CPU seconds: on a shared CPU the latter is the steadier measure of the work)."""
    with exclusive(lock_file):
        for round_ in range(1 + n_calls):
            for row in rows:
                wall, cpu = time.perf_counter(), time.process_time()
                out = jax.block_until_ready(row["compiled"](*row["args"]))
                wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
                row["args"], loss = row["advance"](row["args"], out)
                if round_ == 0:
                    row["first_loss"] = loss
                else:
                    row.setdefault("seconds", []).append(wall)
                    row.setdefault("cpu_seconds", []).append(cpu)


def profile_all(rows: list[dict], directory: str, lock_file: str | None) -> None:
    """A ``jax.profiler`` trace of one call of each variant into ``directory/<variant>``: its op
    count and the op kinds with the most time (``train_throughput.top_ops(by_kind=True)``)."""
    for row in rows:
        trace_dir = f"{directory}/{row['variant']}"
        with exclusive(lock_file), jax.profiler.trace(trace_dir):
            out = jax.block_until_ready(row["compiled"](*row["args"]))
        row["args"], _ = row["advance"](row["args"], out)
        row["top_ops_source"], ops = top_ops(trace_dir, None, by_kind=True)
        row["op_events"], row["top_ops"] = sum(op["count"] for op in ops), ops[:20]
        row["top_instances"] = top_ops(trace_dir, 12)[1]  # single kernels, named as in the HLO
        print(f"{row['variant']}: {row['op_events']} ops in one call ({row['top_ops_source']}); most time:")
        c.print_table(row["top_ops"], ["op", "ms", "share", "count"])


def summary(rows: list[dict], config) -> list[dict]:
    """Per variant: steps/s (medians of the timed calls; wall and CPU), differentiated sub-steps/s,
    speed-up over the first variant, compile, memory, and the first loss against the first's."""
    base, results = rows[0], []
    for row in rows:
        rate = row["per_call"] / float(np.median(row["seconds"]))
        results.append({
            "variant": row["variant"], "steps_per_s": rate,
            "substeps_per_s": rate * config.batch_size * config.n_max * row["substeps"],
            "speedup": float(np.median(base["seconds"]) / np.median(row["seconds"])),
            "cpu_speedup": float(np.median(base["cpu_seconds"]) / np.median(row["cpu_seconds"])),
            "trace_s": row["trace_s"], "compile_s": row["compile_s"], "temp_MB": row["temp_MB"],
            "loss_rel_diff": abs(row["first_loss"] - base["first_loss"]) / abs(base["first_loss"]),
            "seconds": row["seconds"], "cpu_seconds": row["cpu_seconds"],
            **{k: row[k] for k in ("op_events", "top_ops_source", "top_ops", "top_instances") if k in row}})
    return results


def main() -> None:
    p = c.parser("mjx_step", __doc__.splitlines()[0])
    p.add_argument("--preset", default="paper")
    p.add_argument("--plant", default="vehicle", choices=("vehicle", "diffdrive", "diffdrive-smooth"))
    p.add_argument("--policy", default="transmpc")
    p.add_argument("--variants", nargs="+", default=["reverse", "remat", "forward"],
                   help="gradient[+unrollK][+library|+solves|+all] with gradient one of reverse, remat, forward; the first is "
                        "the baseline")
    p.add_argument("--physics", action="store_true",
                   help="time the physics alone: the rollout cost's gradient for the preset's batch, no policy")
    p.add_argument("--chunk", type=int, default=10, help="training iterations per device call")
    p.add_argument("--chunks", type=int, default=3, help="timed calls per variant after the warm-up call")
    p.add_argument("--profile", metavar="DIR", help="also trace one call of each variant into DIR/<variant>")
    p.add_argument("--hlo", metavar="DIR", help="write each variant's optimised HLO to DIR/<variant, + as _>.hlo.txt.gz")
    p.add_argument("--lock", help="time only while holding an exclusive lock on this file (compile outside it)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=JSON",
                   help="config override as in python -m train")
    args = c.parse(p, {"preset": "tiny", "chunk": 2, "chunks": 1})
    from transmpc_mjx.training import parse_overrides, preset_config

    for variant in args.variants:
        step_options(variant)  # refuse a bad name before anything compiles
    config = preset_config(args.preset, plant=args.plant, dynamics="mjx", policy=args.policy,
                           **{"chunk": args.chunk, "checkpoint_every": args.chunk, "steps": args.chunk,
                              **parse_overrides(args.set)})
    start = time.perf_counter()
    rows = compile_all(config, args.variants, physics_gradient if args.physics else training_chunk)
    setup_s = time.perf_counter() - start
    if args.hlo:
        write_hlo(rows, args.hlo)
    time_all(rows, args.chunks, args.lock)
    if args.profile:
        profile_all(rows, args.profile, args.lock)
    results = summary(rows, config)
    unit = "physics gradients" if args.physics else f"training iterations ({config.chunk} per call)"
    print(f"device: {jax.devices()[0].device_kind}; preset {args.preset}, plant {args.plant}, batch "
          f"{config.batch_size}, N_max {config.n_max}; steps are {unit}; "
          f"setup (trace + parallel compile) {setup_s:.0f} s")
    c.print_table(results, ["variant", "steps_per_s", "substeps_per_s", "speedup", "cpu_speedup", "compile_s",
                            "temp_MB", "loss_rel_diff"])
    c.write_json(args.out, args, {"setup_s": setup_s, "batch": config.batch_size, "n_max": config.n_max,
                                  "chunk": config.chunk, "physics_only": args.physics, "variants": results})


if __name__ == "__main__":
    main()
