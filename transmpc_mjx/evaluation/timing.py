"""Run time (docs/problem.md#metrics, the paper's Fig. 7): time per control sequence of learned controllers and IPOPT.

For each horizon, IPOPT (``mpc.ipopt_for``: on the plant's own model) drives the plant along a
benchmark path, or a reference drawn from a set-point task (``closed_loop_study.reference_runs``),
so every solve is warm-started from the previous one, as in deployment. Those loops give each
N's (state, reference) inputs; the timed calls then replay them: IPOPT (one solver per N, so
each replays its own warm-started sequence) and every learned controller (jit, batch 1, on the
CPU even where JAX has an accelerator: IPOPT runs there) on exactly the same inputs, in blocks
of :data:`BLOCK` calls back to back (a learned controller's opened by :data:`BLOCK_WARMUP`
untimed calls; IPOPT's first solve of a block is reported apart), the blocks of every N and
controller taken in turn. A
change of the machine's speed during the run (a shared or throttled core) then hits every N and
controller alike instead of one N's block: ratios and the flatness over N are read within the
same stretch of time. Both timings are of the user-facing call, input validation included.
Medians (and the 99th percentile of the wall time: a control loop feels the jitter) drop the
first ``n_warmup`` calls of each. Controllers of other backends (ONNX Runtime,
``load_controller(..., backend="onnxruntime")``) are timed the same way; batch throughput is
measured for the JAX controllers only, on JAX's default device, which the result names.

By default every call finds its own data in the caches (IPOPT's previous solve, the policy's
previous call): the fastest case. ``flush_mb`` reads a buffer of that many MB before every timed
call, IPOPT's and the policies' alike, as other software running between two control steps
would: the cold case (a few MB evict the caches of a laptop or server core). ``idle_ms`` sleeps
that long before every timed call (after the flush, if any), as a control loop idles between
its steps (50 ms at 20 Hz): the first call after idle time is slower (docs/benchmarks.md).
"""
from __future__ import annotations

import os
import platform
import time

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

from transmpc_mjx.closed_loop import simulate_controller
from transmpc_mjx.controller import LEARNED, Controller, HorizonSet
from transmpc_mjx.evaluation.accuracy import batched_apply
from transmpc_mjx.evaluation.closed_loop_study import reference_runs
from transmpc_mjx.mpc import IpoptOptions, ipopt_for
from transmpc_mjx.plants.base import Plant


def cpu_name() -> str:
    """The CPU model (from /proc/cpuinfo where there is one), for the record of a timing."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def before_each_call(flush_mb: float = 0.0, idle_ms: float = 0.0):
    """What runs, untimed, before every timed call (None for nothing): read ``flush_mb`` of memory,
    evicting what the caches held, then sleep ``idle_ms``."""
    if not 0 <= flush_mb < np.inf:
        raise ValueError(f"the cache flush size must be a finite number >= 0 MB, got {flush_mb}")
    if not 0 <= idle_ms < np.inf:
        raise ValueError(f"the idle time before each call must be a finite number >= 0 ms, got {idle_ms}")
    buffer = np.ones(int(flush_mb * 2**20 / 8)) if flush_mb else None

    def before():
        if buffer is not None:
            buffer.sum()
        if idle_ms:
            time.sleep(idle_ms / 1e3)
    return before if flush_mb or idle_ms else None


def timed_call(controller, state, reference, before=None):
    """``controller(state, reference)`` with its wall time and the process CPU time it used
    (``before()``, if given, runs first, untimed).

    CPU time is what the call would take on an otherwise idle machine (single-threaded callers);
    on a shared machine the wall time also counts the time other processes held the cores.
    """
    if before is not None:
        before()
    wall, cpu = time.perf_counter(), time.process_time()
    actions = controller(state, reference)
    return actions, (time.perf_counter() - wall, time.process_time() - cpu)


def stats(times) -> dict:
    """``{"wall", "cpu", "wall_p99"}`` seconds of a list of :func:`timed_call` times."""
    wall, cpu = np.asarray(times, float).reshape(-1, 2).T
    return {"wall": float(np.median(wall)), "cpu": float(np.median(cpu)), "wall_p99": float(np.percentile(wall, 99))}


def call_times(controller, pairs, repeats: int, warmup: int = 5) -> dict:
    """:func:`stats` of ``repeats`` calls cycling through the (state, reference) ``pairs``."""
    calls = [pairs[i % len(pairs)] for i in range(warmup + repeats)]
    return stats([timed_call(controller, x, r)[1] for x, r in calls][warmup:])


BLOCK = 10  # timed calls back to back per (controller, N) before the next one's turn
# Untimed calls that open each learned controller's block, on the block's first input: after
# another program ran (or the core idled for 50 ms) the first calls of the paper-size ONNX graph
# took about 3-4x as long for about 2 ms on the 2-core EPYC (docs/benchmarks.md), so a block of 10
# would time that transient where the project measures calls back to back. IPOPT gets none (a
# repeated solve would be warm-started from itself): the first solve of each of its blocks follows
# other work, so its median is over the other nine, and those first solves are reported apart.
BLOCK_WARMUP = 10


def on_cpu(controller):
    """The same controller (or horizon set) with its parameters on the host CPU."""
    if isinstance(controller, HorizonSet):
        return HorizonSet({n: on_cpu(m) for n, m in controller.members.items()}, controller.name)
    if not isinstance(controller, Controller):  # another backend: it runs where it was built
        return controller
    cpu = jax.devices("cpu")[0]
    return Controller(controller.policy, jax.device_put(controller.params, cpu), controller.name)


def throughput(controller, states, references, batch_sizes, repeats: int = 5) -> dict:
    """Sequences per second of the vmapped policy at its largest horizon for each batch size."""
    controller = controller.at(max(n for n in range(1, controller.n_max + 1) if controller.serves(n)))
    apply, policy = batched_apply(controller.policy), controller.policy
    result = {}
    for batch in batch_sizes:
        index = np.arange(batch) % len(states)
        x = jnp.asarray(states[index], jnp.float32)
        refs = jnp.asarray(references[index], jnp.float32)
        apply(controller.params, x, refs, policy.n_max).block_until_ready()
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            apply(controller.params, x, refs, policy.n_max).block_until_ready()
            times.append(time.perf_counter() - start)
        result[int(batch)] = batch / float(np.median(times))
    return result


def run_timing(plant: Plant, controllers: dict, horizons, n_calls: int = 100, n_warmup: int = 10,
               path: str = "sine", batch_sizes=(1, 64, 1024), options: IpoptOptions | None = None,
               progress: bool = True, flush_mb: float = 0.0, idle_ms: float = 0.0) -> dict:
    """Median time per sequence for IPOPT and each learned controller per N, their ratio, and the
    learned controllers' batch throughput.

    ``path`` is the reference of a path task; a set-point task drives on one reference drawn from
    its task (``draw-0``, seed 0); ``flush_mb``, ``idle_ms``: cold caches, an idle core (module docstring). Returns
    ``{"horizons", "ipopt": {N: times}, "controllers": {name: {N: times}}, "ratio": {name: {N:
    ipopt / policy}}, "throughput": {name: {batch: sequences/s}}, ...}`` where times and ratios are
    ``{"wall": s, "cpu": s}`` (see :func:`timed_call`).
    """
    before = before_each_call(flush_mb, idle_ms)
    horizons = sorted(horizons)
    n_steps = n_warmup + n_calls
    n_rows = n_steps + max([*horizons, *(c.n_max for c in controllers.values())]) + 1
    label, table, _ = reference_runs(plant, [path] if plant.task.tracks_paths else [], n_rows, draws=1)[0]
    result = {"machine": f"{cpu_name()}, {os.cpu_count()} cores", "throughput_device": str(jax.devices()[0]),
              "horizons": horizons, "n_calls": n_calls, "n_warmup": n_warmup, "path": label, "flush_mb": flush_mb, "idle_ms": idle_ms,
              "block": BLOCK, "block_warmup": BLOCK_WARMUP, "ipopt_first_in_block": {},
              "ipopt": {}, "controllers": {name: {} for name in controllers}, "ratio": {name: {} for name in controllers}}
    solvers = {horizon: ipopt_for(plant, max(horizons), options or IpoptOptions()) for horizon in horizons}
    inputs = {}
    for horizon, solver in tqdm(solvers.items(), desc="IPOPT loops", unit="N", disable=not progress):
        states = simulate_controller(plant, solver, table, horizon, n_steps).states
        inputs[horizon] = [(states[k], table[k + 1: k + 1 + horizon]) for k in range(n_steps)]  # what IPOPT was given
        solver.reset()  # the timed replay starts as the loop did
    cpu_controllers = {name: on_cpu(c) for name, c in controllers.items()}
    timed = [(name, h, c) for h in horizons  # per N: IPOPT (None), then the learned controllers
             for name, c in [(None, solvers[h]), *cpu_controllers.items()] if name is None or c.serves(h)]
    times = {(name, h): [] for name, h, _ in timed}
    with jax.default_device(jax.devices("cpu")[0]):
        for start in tqdm(range(0, n_steps, BLOCK), desc="timing", unit="block", disable=not progress):
            for name, horizon, controller in timed:
                block = inputs[horizon][start:start + BLOCK]
                for _ in range(0 if name is None else BLOCK_WARMUP):
                    controller(*block[0])
                times[name, horizon] += [timed_call(controller, x, r, before)[1] for x, r in block]
    for (name, horizon), calls in times.items():
        if name is not None:
            result["controllers"][name][horizon] = stats(calls[n_warmup:])
            continue
        # IPOPT's solve that opens a block follows other work (no warm-up: see BLOCK_WARMUP), so its median
        # is over the solves that follow one of its own, like every timed call of a learned block
        kept = [(i % BLOCK == 0, t) for i, t in enumerate(calls) if i >= n_warmup]
        following = [t for first, t in kept if not first]
        if not following:  # every timed solve opens a block (a run of one call per block): all of them count
            result["ipopt"][horizon] = stats([t for _, t in kept])
            continue
        result["ipopt"][horizon] = stats(following)
        if len(following) < len(kept):
            result["ipopt_first_in_block"][horizon] = stats([t for first, t in kept if first])
    for name, by_horizon in result["controllers"].items():
        result["ratio"][name] = {h: {k: result["ipopt"][h][k] / t[k] for k in t} for h, t in by_horizon.items()}
    states = np.stack([x for x, _ in inputs[horizons[-1]]])
    result["throughput"] = {
        name: throughput(controller, states, np.stack([table[k + 1: k + 1 + controller.n_max] for k in range(n_steps)]),
                         batch_sizes)
        for name, controller in controllers.items() if isinstance(controller, LEARNED)}
    return result
