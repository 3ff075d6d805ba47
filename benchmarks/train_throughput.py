"""Training throughput of ``Trainer.run_chunk``: learning steps/s and (state, horizon) samples/s,
optionally with the sampling phase and the learning step timed apart, and an optional profile of
one chunk whose top device ops are reported.

Any registered policy (``--policy transmpc|mlp|bigru|mamba|ttt``) and either dynamics backend;
the model sizes are the preset's (baselines read the keys they know: d_embed, d_ff, ...).
"""
from __future__ import annotations

import collections
import contextlib
import fcntl
import gzip
import json
import re
import time
from pathlib import Path

import _common as c
import jax


def time_chunks(trainer, state, n_chunks: int, lock_file: str | None = None):
    """(compile seconds, the compiled chunk, seconds of the warm-up chunk and of each of ``n_chunks``
    timed chunks after it, the final state). Everything that runs on the device holds ``lock_file``."""
    start = time.perf_counter()
    run_chunk = trainer.run_chunk.lower(state).compile()
    compile_s = time.perf_counter() - start
    seconds = []
    with exclusive(lock_file):
        for _ in range(1 + n_chunks):
            start = time.perf_counter()
            state, summary = run_chunk(state)
            jax.block_until_ready((state, summary))
            seconds.append(time.perf_counter() - start)
    return compile_s, run_chunk, seconds[0], seconds[1:], state


@contextlib.contextmanager
def exclusive(lock_file: str | None):
    """Hold an exclusive lock on ``lock_file`` (none: no lock): benchmarks started side by side
    compile in parallel and take turns on the GPU for their timed part."""
    if lock_file is None:
        yield
        return
    with open(lock_file, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def phase_times(trainer, state, repeats: int, phases: set[str]) -> dict:
    """Median seconds of one sampling phase and/or one learning step, each jitted on its own."""
    key, result = jax.random.PRNGKey(3), {}
    if "sample" in phases:
        result["sample_ms"] = 1e3 * c.median_time(jax.jit(trainer._sample_phase),
                                                  [(state.params, state.envs, key)], repeats)["median_s"]
    if "learn" in phases:
        result["learn_ms"] = 1e3 * c.median_time(jax.jit(trainer._learn_phase),
                                                 [(state.params, state.opt_state, state.buffer, key)],
                                                 repeats)["median_s"]
    return result


HOST_WRAPPERS = ("ThunkExecutor", "while", "end:")  # XLA CPU events that span the ops inside them


def top_ops(trace_dir: str, count: int | None = 15, by_kind: bool = False) -> tuple[str, list[dict]]:
    """(source, ops with the most total time) of a profile. Source: the device's "XLA Ops" lines if
    there are any (nested lines such as "XLA Modules" would count the same time twice), else the
    GPU's stream lines (kernels), else every host event but XLA CPU's executor and loop wrappers.
    ``count`` None: all of them. ``by_kind``: ops summed over their instances (the numeric suffix of
    each name dropped), for programs such as a scan body of MJX made of thousands of small ops."""
    files = sorted(Path(trace_dir).rglob("*.trace.json.gz"))
    if not files:
        return f"no *.trace.json.gz under {trace_dir}", []
    events = json.load(gzip.open(files[-1]))["traceEvents"]
    meta = [e for e in events if e.get("ph") == "M"]
    processes = {e.get("pid"): e.get("args", {}).get("name", "") for e in meta if e.get("name") == "process_name"}
    lines = {(e.get("pid"), e.get("tid")): e.get("args", {}).get("name", "") for e in meta
             if e.get("name") == "thread_name"}
    xla_ops = {k for k, name in lines.items() if name == "XLA Ops"}
    streams = {k for k, name in lines.items() if name.startswith("Stream") and "GPU" in processes.get(k[0], "")}
    source, chosen = ("XLA Ops", xla_ops) if xla_ops else ("GPU streams", streams) if streams else ("host", None)
    totals, counts = collections.Counter(), collections.Counter()
    for e in events:
        name = str(e.get("name", ""))
        if "dur" not in e or name.startswith("$") or (chosen is None and name.startswith(HOST_WRAPPERS)):
            continue
        if chosen is None or (e.get("pid"), e.get("tid")) in chosen:
            name = re.sub(r"[._]\d+$", "", name) if by_kind else name
            totals[name] += e["dur"]
            counts[name] += 1
    total = sum(totals.values()) or 1.0
    return source, [{"op": name[:70], "ms": us / 1e3, "share": us / total, "count": counts[name]}
                    for name, us in totals.most_common(count)]


def main() -> None:
    p = c.parser("train_throughput", __doc__.splitlines()[0])
    p.add_argument("--preset", default="paper")
    p.add_argument("--plant", default="vehicle")
    p.add_argument("--dynamics", default="analytic", choices=("analytic", "mjx"))
    p.add_argument("--policy", default="transmpc", help="registered policy: transmpc, mlp, bigru, mamba, ttt")
    p.add_argument("--chunk", type=int, help="iterations per device call (default: the preset's)")
    p.add_argument("--chunks", type=int, default=3, help="timed chunks after the warm-up chunk")
    p.add_argument("--phases", default="sample,learn",
                   help="phases to jit and time apart (comma list of sample, learn; '' for none)")
    p.add_argument("--repeats", type=int, default=20, help="repeats of each phase timed apart")
    p.add_argument("--profile", help="write a jax.profiler trace of one chunk to this folder")
    p.add_argument("--lock", help="time only while holding an exclusive lock on this file (compile outside it)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=JSON",
                   help="config override as in python -m train, e.g. --set rollout_unroll=20")
    args = c.parse(p, {"preset": "tiny", "chunks": 2, "repeats": 3})
    from transmpc_mjx.policies import count_parameters
    from transmpc_mjx.training import build, parse_overrides, preset_config

    base = preset_config(args.preset)
    chunk = args.chunk or base.chunk
    # steps only shapes the learning-rate schedule here; keep the preset's, rounded to the chunk
    overrides = {"chunk": chunk, "checkpoint_every": chunk, "steps": chunk * max(1, base.steps // chunk),
                 **parse_overrides(args.set)}
    config = preset_config(args.preset, plant=args.plant, dynamics=args.dynamics, policy=args.policy, **overrides)
    policy, trainer = build(config)
    state = trainer.init(jax.random.PRNGKey(config.seed))
    compile_s, run_chunk, warm_up, seconds, state = time_chunks(trainer, state, args.chunks, args.lock)
    per_step = sorted(seconds)[len(seconds) // 2] / config.chunk
    row = {"preset": args.preset, "policy": args.policy, "dynamics": args.dynamics,
           "rollout_unroll": config.rollout_unroll, "model": config.model,
           "parameters": count_parameters(state.params), "chunk": config.chunk, "batch": config.batch_size,
           "n_envs": config.n_envs, "steps_per_s": 1 / per_step, "samples_per_s": config.batch_size / per_step,
           "env_steps_per_s": config.n_envs / per_step, "step_ms": 1e3 * per_step,
           "compile_s": compile_s, "warm_up_chunk_s": warm_up,
           "chunk_seconds": seconds}
    with exclusive(args.lock):
        row.update(phase_times(trainer, state, args.repeats, {s for s in args.phases.split(",") if s}))
    if "sample_ms" in row and "learn_ms" in row:
        row["rest_ms"] = row["step_ms"] - row["sample_ms"] - row["learn_ms"]
    if args.profile:
        try:  # a profiler failure (no CUPTI, ...) must not lose the throughput numbers
            with exclusive(args.lock), jax.profiler.trace(args.profile, create_perfetto_trace=True):
                state, summary = run_chunk(state)
                jax.block_until_ready((state, summary))
            row["profile"] = args.profile
            row["top_ops_source"], row["top_ops"] = top_ops(args.profile)
            print(f"top ops of one chunk of {config.chunk} iterations ({row['top_ops_source']}):")
            c.print_table(row["top_ops"], ["op", "ms", "share"])
        except Exception as error:  # noqa: BLE001
            row["profile_error"] = f"{type(error).__name__}: {error}"[:500]
            print(f"profile failed: {row['profile_error']}")
    c.print_table([row], ["policy", "dynamics", "rollout_unroll", "parameters", "batch", "n_envs", "steps_per_s", "samples_per_s",
                          "step_ms", "sample_ms", "learn_ms", "rest_ms", "compile_s"])
    c.write_json(args.out, args, row)


if __name__ == "__main__":
    main()
