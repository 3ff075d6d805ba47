"""Training throughput of ``Trainer.run_chunk``: learning steps/s and (state, horizon) samples/s,
with the sampling phase and the learning step timed apart, and an optional profile."""
from __future__ import annotations

import collections
import gzip
import json
import time
from pathlib import Path

import _common as c
import jax


def time_chunks(trainer, state, n_chunks: int):
    """Seconds of each of ``n_chunks`` chunks after one warm-up chunk (compilation) and the final state."""
    state, _ = trainer.run_chunk(state)
    jax.block_until_ready(state)
    seconds = []
    for _ in range(n_chunks):
        start = time.perf_counter()
        state, summary = trainer.run_chunk(state)
        jax.block_until_ready((state, summary))
        seconds.append(time.perf_counter() - start)
    return seconds, state


def phase_times(trainer, state, repeats: int) -> dict:
    """Median seconds of one sampling phase and one learning step, each jitted on its own."""
    sample = jax.jit(trainer._sample_phase)
    learn = jax.jit(trainer._learn_phase)
    key = jax.random.PRNGKey(3)
    return {"sample_phase_s": c.median_time(sample, [(state.params, state.envs, key)], repeats)["median_s"],
            "learn_step_s": c.median_time(learn, [(state.params, state.opt_state, state.buffer, key)],
                                          repeats)["median_s"]}


def top_ops(trace_dir: str, count: int = 15) -> list[dict]:
    """The ops with the most total time in a profile: the device's "XLA Ops" line if there is one
    (nested lines such as "XLA Modules" would count the same time twice), else host ops."""
    events = json.load(gzip.open(next(Path(trace_dir).rglob("*.trace.json.gz"))))["traceEvents"]
    threads = {(e["pid"], e["tid"]) for e in events
               if e.get("ph") == "M" and e.get("name") == "thread_name" and e["args"]["name"] == "XLA Ops"}
    totals = collections.Counter()
    for e in events:
        if "dur" in e and not e["name"].startswith("$") and (not threads or (e["pid"], e.get("tid")) in threads):
            totals[e["name"]] += e["dur"]
    total = sum(totals.values()) or 1.0
    return [{"op": name[:60], "ms": us / 1e3, "share": us / total} for name, us in totals.most_common(count)]


def main() -> None:
    p = c.parser("train_throughput", __doc__.splitlines()[0])
    p.add_argument("--preset", default="paper")
    p.add_argument("--plant", default="vehicle")
    p.add_argument("--dynamics", default="analytic", choices=("analytic", "mjx"))
    p.add_argument("--chunk", type=int, help="iterations per device call (default: the preset's)")
    p.add_argument("--chunks", type=int, default=3, help="timed chunks after the warm-up chunk")
    p.add_argument("--repeats", type=int, default=20, help="repeats of each phase timed apart")
    p.add_argument("--profile", help="write a jax.profiler trace of one chunk to this folder")
    args = c.parse(p, {"preset": "tiny", "chunks": 2, "repeats": 3})
    from transmpc_mjx.training import build, preset_config

    overrides = {"chunk": args.chunk, "checkpoint_every": args.chunk}
    config = preset_config(args.preset, plant=args.plant, dynamics=args.dynamics, **overrides)
    _, trainer = build(config)
    state = trainer.init(jax.random.PRNGKey(config.seed))
    seconds, state = time_chunks(trainer, state, args.chunks)
    per_step = sorted(seconds)[len(seconds) // 2] / config.chunk
    phases = phase_times(trainer, state, args.repeats)
    row = {"preset": args.preset, "dynamics": args.dynamics, "chunk": config.chunk, "batch": config.batch_size,
           "n_envs": config.n_envs, "steps_per_s": 1 / per_step, "samples_per_s": config.batch_size / per_step,
           "env_steps_per_s": config.n_envs / per_step, "step_ms": 1e3 * per_step,
           "sample_ms": 1e3 * phases["sample_phase_s"], "learn_ms": 1e3 * phases["learn_step_s"],
           "chunk_seconds": seconds}
    row["rest_ms"] = row["step_ms"] - row["sample_ms"] - row["learn_ms"]
    if args.profile:
        with jax.profiler.trace(args.profile):
            state, summary = trainer.run_chunk(state)
            jax.block_until_ready((state, summary))
        row["profile"], row["top_ops"] = args.profile, top_ops(args.profile)
        c.print_table(row["top_ops"], ["op", "ms", "share"])
    c.print_table([row], ["preset", "dynamics", "batch", "n_envs", "steps_per_s", "samples_per_s", "step_ms",
                          "sample_ms", "learn_ms", "rest_ms"])
    c.write_json(args.out, args, row)


if __name__ == "__main__":
    main()
